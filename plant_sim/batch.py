"""Parameters of a batch of runs: many parameter records stacked into one, and one run's taken back.

A batch of ``B`` runs (``hosm sweep``) steps one model, one law and one controller whose
numeric parameters are ``(B,)`` arrays where they vary over the runs and plain numbers where
every run shares them (:mod:`plant_sim.arrays` states the shapes). :func:`stack_params` makes
such a record from one record per run; :func:`pick_params` gives run ``i``'s record back (for a
message about that run, or to rebuild its single-run model). The same functions serve model
parameters, simulation settings and law gains.

The module also holds the per-run sine of the academic examples and :func:`ops`, the per-run operations picked once for a
whole state vector (:class:`SingleRun`, :class:`Batch`), which the plant models' right-hand
sides use to stay as fast as before for one run.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from numbers import Real
from typing import Any, TypeVar

import numpy as np

from plant_sim.arrays import Value, elementwise, stack
from plant_sim.model import ModelError

P = TypeVar('P')


def _numeric(value: Any) -> bool:
    return isinstance(value, Real) and not isinstance(value, bool)


def _numeric_tuple(value: Any) -> bool:
    return isinstance(value, tuple) and all(_numeric(v) for v in value)


def stack_params(items: Sequence[P]) -> P:
    """One record of the dataclass type of ``items`` that holds all of them, one run each.

    A field equal in every item keeps its value; a numeric field that differs becomes a float
    array ``(B,)``, a tuple of numbers that differs (of one length in every item) an array
    ``(len, B)``; any other field that differs (a choice, a bool, a string, an expression, tuples
    of different lengths) is refused with :class:`ModelError` naming it, since a batch steps one
    definition for every run.
    """
    items = list(items)
    if not items:
        msg = 'stack_params needs at least one parameter record'
        raise ModelError(msg)
    kind = type(items[0])
    if not dataclasses.is_dataclass(kind) or any(type(item) is not kind for item in items):
        msg = f'stack_params needs records of one dataclass type, got {sorted({type(i).__name__ for i in items})}'
        raise ModelError(msg)
    changes: dict[str, Any] = {}
    for field in dataclasses.fields(kind):
        values = [getattr(item, field.name) for item in items]
        first = values[0]
        if all(_same(v, first) for v in values[1:]):
            continue
        if all(_numeric(v) for v in values):
            changes[field.name] = np.array(values, dtype=float)
        elif all(_numeric_tuple(v) for v in values) and len({len(v) for v in values}) == 1:
            changes[field.name] = np.array(values, dtype=float).T
        else:
            shown = ', '.join(sorted({repr(v) for v in values})[:4])
            msg = (f'{kind.__name__}.{field.name} differs between the runs ({shown}): only numeric parameters '
                   f'can vary over a batch; run the other values as separate batches')
            raise ModelError(msg)
    return dataclasses.replace(items[0], **changes) if changes else items[0]


def _same(a: Any, b: Any) -> bool:
    if type(a) is not type(b) and not (_numeric(a) and _numeric(b)):
        return False
    try:
        return bool(a == b)
    except (TypeError, ValueError):   # arrays, objects without a truth value for ==
        return a is b


def pick_params(stacked: P, i: int) -> P:
    """Run ``i``'s record from a record of :func:`stack_params` (arrays give their entry ``i``)."""
    changes: dict[str, Any] = {}
    for field in dataclasses.fields(stacked):   # type: ignore[arg-type]
        value = getattr(stacked, field.name)
        if isinstance(value, np.ndarray) and value.ndim == 1:
            changes[field.name] = float(value[i])
        elif isinstance(value, np.ndarray) and value.ndim == 2:
            changes[field.name] = tuple(float(v) for v in value[:, i])
    return dataclasses.replace(stacked, **changes) if changes else stacked


def batch_size(params: Any) -> int | None:
    """The number of runs a record of :func:`stack_params` is for (None: every field shared)."""
    sizes = {np.shape(v)[-1] for f in dataclasses.fields(params)
             if isinstance(v := getattr(params, f.name), np.ndarray) and v.ndim > 0}
    if len(sizes) > 1:
        msg = f'{type(params).__name__}: fields for different numbers of runs {sorted(sizes)}'
        raise ModelError(msg)
    return sizes.pop() if sizes else None


#: The sine per run (the academic examples' forcing).
sin = elementwise(math.sin, np.sin)


class SingleRun:
    """The per-run operations for one run: Python's and ``math``'s on floats, as before the batch form.

    :func:`ops` gives this or :class:`Batch` for a state, so that a model's right-hand side,
    called a few times a step, picks its operations once per call and stays as cheap as
    Python float arithmetic for one run (the helpers of :mod:`plant_sim.arrays` check the type
    of every argument of every call). Semantics are those of :mod:`plant_sim.arrays`.
    """

    sqrt = staticmethod(math.sqrt)
    sin = staticmethod(math.sin)
    cos, acos, atan = staticmethod(math.cos), staticmethod(math.acos), staticmethod(math.atan)
    exp, log, floor = staticmethod(math.exp), staticmethod(math.log), staticmethod(math.floor)

    # max, min and the clip as conditional expressions: the builtins' results (``max(a, b)`` is
    # ``a`` unless ``b > a``, NaN and ties included) at a third of their cost (120 ns a call
    # against 380 ns, measured on the loaded machine).
    @staticmethod
    def maximum(a: float, b: float) -> float:
        return b if b > a else a

    @staticmethod
    def minimum(a: float, b: float) -> float:
        return b if b < a else a

    @staticmethod
    def clip(x: float, lower: float, upper: float) -> float:
        x = x if x > lower else lower
        return x if x < upper else upper

    @staticmethod
    def where(condition: bool, a: float, b: float) -> float:
        return a if condition else b

    @staticmethod
    def vector(*entries: float) -> np.ndarray:
        return np.array(entries, dtype=float)

    @staticmethod
    def entries(x: np.ndarray) -> list[float]:
        """The entries of ``x`` as Python floats (their arithmetic is numpy's, bit for bit, and faster)."""
        return x.tolist()


class Batch:
    """The per-run operations for a batch: numpy's ufuncs on ``(B,)`` arrays (shared parameters as floats)."""

    maximum = staticmethod(np.maximum)
    minimum = staticmethod(np.minimum)
    sqrt = staticmethod(np.sqrt)
    sin = staticmethod(np.sin)
    cos, acos, atan = staticmethod(np.cos), staticmethod(np.arccos), staticmethod(np.arctan)
    exp, log, floor = staticmethod(np.exp), staticmethod(np.log), staticmethod(np.floor)
    where = staticmethod(np.where)

    @staticmethod
    def vector(*entries: Value) -> np.ndarray:
        """:func:`plant_sim.arrays.stack` of ``(B,)`` rows and shared floats, written row by row
        into one new ``(n, B)`` array (a fifth of the cost of broadcasting and stacking)."""
        for entry in entries:
            if entry.__class__ is np.ndarray and entry.ndim:
                out = np.empty((len(entries), *entry.shape))
                try:
                    for i, value in enumerate(entries):
                        out[i] = value
                except ValueError:   # entries of shapes that broadcast only together
                    return stack(*entries)
                return out
        return stack(*entries)

    @staticmethod
    def clip(x: Value, lower: Value, upper: Value) -> Value:
        return np.minimum(upper, np.maximum(lower, x))

    @staticmethod
    def entries(x: np.ndarray) -> np.ndarray:
        """``x`` itself: ``x[i]`` is the ``(B,)`` row of entry ``i``."""
        return x


def ops(x: np.ndarray) -> type[SingleRun] | type[Batch]:
    """The operations for the state (or any signal vector) ``x``: ``(n,)`` one run, ``(n, B)`` a batch."""
    return Batch if x.ndim == 2 else SingleRun


def column(vector: np.ndarray, like: np.ndarray) -> np.ndarray:
    """A vector of ``n`` shared entries shaped to broadcast against ``like``: ``(n,)`` as it is for
    one run (``like`` of shape ``(n,)``), ``(n, 1)`` against a batch ``(n, B)``; a ``(n, B)``
    vector of per-run entries as it is."""
    return vector[:, None] if like.ndim == 2 and vector.ndim == 1 else vector
