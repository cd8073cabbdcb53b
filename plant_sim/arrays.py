"""One form for one run and for many: the few operations whose spelling differs between them.

Every model, law and the controller are written once and serve both a single run and a batch
of ``B`` runs stepped together (``hosm sweep``). The convention:

- a per-run number is a ``float`` in a single run and an array of shape ``(B,)`` in a batch;
- a vector of ``n`` signals (states, outputs, inputs, disturbances) is an array of shape
  ``(n,)`` in a single run and ``(n, B)`` in a batch, so ``x[0]`` is the first signal of
  every run either way;
- a parameter (a model constant, a gain) is a ``float`` when every run shares it and an
  array of shape ``(B,)`` when it varies over the runs.

Arithmetic (``+ - * / **``, comparisons, ``abs``) and numpy's ufuncs already mean the same
for both. A Python ``if`` on a per-run value, ``min``/``max``, ``math`` functions and building
a vector from its entries do not: the functions here do, at the cost of one type check on
the single-run path (which stays on Python floats and takes the fast branch: a float is
recognised first, by its class).
"""

from __future__ import annotations

import math
from typing import Any, TypeAlias

import numpy as np

#: A per-run number: a float (one run) or an array of shape (B,) (a batch).
Value: TypeAlias = Any


def is_batch(value: Value) -> bool:
    """Whether ``value`` holds one entry per run (an array with at least one axis)."""
    return isinstance(value, np.ndarray) and value.ndim > 0


def where(condition: Value, a: Value, b: Value) -> Value:
    """``a if condition else b`` per run (both branches are evaluated in a batch)."""
    if condition.__class__ is bool or not is_batch(condition):
        return a if condition else b
    return np.where(condition, a, b)


def sign(x: Value) -> Value:
    """-1, 0 or +1 (NaN for NaN), like :func:`numpy.sign`; a float for a float."""
    if x.__class__ is float or not is_batch(x):
        return 1.0 if x > 0 else -1.0 if x < 0 else (0.0 if x == 0 else x)
    return np.sign(x)


def clip(x: Value, lower: Value, upper: Value) -> Value:
    """``x`` limited to ``[lower, upper]`` per run; NaN stays NaN (a float for floats)."""
    if is_batch(x) or is_batch(lower) or is_batch(upper):
        return np.minimum(np.maximum(x, lower), upper)
    return min(max(x, lower), upper)


def maximum(a: Value, b: Value) -> Value:
    """``max(a, b)`` per run."""
    if is_batch(a) or is_batch(b):
        return np.maximum(a, b)
    return max(a, b)


def minimum(a: Value, b: Value) -> Value:
    """``min(a, b)`` per run."""
    if is_batch(a) or is_batch(b):
        return np.minimum(a, b)
    return min(a, b)


def isfinite(x: Value) -> Value:
    """Whether ``x`` is finite, per run (a bool for a float)."""
    if x.__class__ is float or not is_batch(x):
        return math.isfinite(x)
    return np.isfinite(x)


def spow(x: Value, p: float) -> Value:
    """``|x|^p sign(x)``: the signed power of the homogeneous laws (0 at 0)."""
    if is_batch(x):
        return np.sign(x) * np.abs(x) ** p
    return math.copysign(abs(x) ** p, x) if x else x * 0.0


def elementwise(scalar: Any, ufunc: np.ufunc) -> Any:
    """The function ``x -> scalar(x)`` on one run (a ``math`` function, a float out) and
    ``ufunc(x)`` on a batch."""
    def f(x: Value) -> Value:
        if x.__class__ is float or not is_batch(x):
            return scalar(x)
        return ufunc(x)
    f.__name__ = f.__qualname__ = scalar.__name__
    f.__doc__ = f'``math.{scalar.__name__}`` on one run, ``numpy.{ufunc.__name__}`` on a batch.'
    return f


def as_value(x: Value) -> Value:
    """A float for a 0-d array or numpy scalar (one run), the array itself for a batch."""
    return x if is_batch(x) else float(x)


def stack(*entries: Value) -> np.ndarray:
    """The vector of ``entries``: shape ``(n,)`` from floats, ``(n, B)`` when any is per run
    (the shared ones are repeated for every run)."""
    if any(is_batch(e) for e in entries):
        return np.stack(np.broadcast_arrays(*entries))
    return np.array(entries, dtype=float)


def runs(*values: Value) -> int | None:
    """The number of runs ``B`` that ``values`` are for (None when all are single-run); refuses
    values for different numbers of runs."""
    sizes = {np.shape(v)[-1] for v in values if is_batch(v)}
    if len(sizes) > 1:
        msg = f'values for different numbers of runs: {sorted(sizes)}'
        raise ValueError(msg)
    return sizes.pop() if sizes else None
