"""What every control law offers, and the part of it they all share.

A law works on one channel. :class:`Law` is the interface the controller
relies on; :class:`SampledLaw` is the base the laws of this package derive from: it checks
the sample time, starts the internal state from :meth:`~SampledLaw.reset` and installs the
gains, so a law only says what its state is, how it steps and how it takes over.

Every law serves one run and a batch of runs in the same ``step`` (``plant_sim.arrays``): ``y``
and ``dy`` are floats or arrays ``(B,)``, a gain is a float or ``(B,)`` (from
``plant_sim.batch.stack_params``), and the internal state starts as floats in ``reset`` and
becomes ``(B,)`` by broadcasting at the first batch step. The per-run choices in ``step`` go
through ``plant_sim.arrays`` (``sign``, ``where``) and the functions below, the choices several
laws share (:func:`sign0`, :func:`relay`, :func:`bounded_rate`, :func:`increment`,
:func:`slope`, ...), each in one call with a float test first: the single-run step of a law
costs a few tenths of a microsecond, and every call adds about a tenth. A float is the same in
every run, so a helper may branch on it in Python (and skip work) without branching on a
per-run value.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Protocol

import numpy as np

from plant_sim import arrays
from plant_sim.arrays import Value, elementwise, where
from plant_sim.schema import Schema

#: Largest magnitude of a gain, in the law's own units (V, 1/s, ...): far beyond what any plant
#: here needs (the spacecraft's torque gains are about 1e4), far below where u overflows. Each
#: law builds its schema with ``Schema.from_dataclass(Gains, bound=GAIN_BOUND)``, so that every
#: gain without a bound of its own has this one, stated in its descriptor.
GAIN_BOUND = 1e6


def sign0(x: Value) -> Value:
    """-1, 0 or +1 with 0 for NaN (``1.0 if x > 0 else -1.0 if x < 0 else 0.0``), the
    switching function the laws of ``first_order`` and ``second_order`` have always used."""
    if x.__class__ is float:
        return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
    if arrays.is_batch(x):
        return (x > 0.0) * 1.0 - (x < 0.0)
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def select(c1: Value, a1: Value, c2: Value, a2: Value, default: Value) -> Value:
    """``a1 if c1 else (a2 if c2 else default)`` per run, in one call."""
    if c1.__class__ is bool and c2.__class__ is bool:
        return a1 if c1 else (a2 if c2 else default)
    return arrays.where(c1, a1, arrays.where(c2, a2, default))


def clip(x: Value, lower: float, upper: float) -> Value:
    """``lower if x < lower else upper if x > upper else x`` per run, for shared bounds
    ``lower <= upper``: NaN stays NaN, as the saturations of the first-order law always did (the
    values of ``plant_sim.arrays.clip`` in one call with a float test first)."""
    if x.__class__ is float:
        return lower if x < lower else (upper if x > upper else x)
    if arrays.is_batch(x):
        return np.where(x < lower, lower, np.where(x > upper, upper, x))
    return lower if x < lower else (upper if x > upper else float(x))


sqrt = elementwise(math.sqrt, np.sqrt)


def ssqrt(x: Value) -> Value:
    """``sqrt(|x|) sign(x)`` with ``sign(NaN) = 0`` (:func:`sign0`)."""
    if x.__class__ is float:
        return math.sqrt(abs(x)) * (1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0))
    return sqrt(abs(x)) * sign0(x)


def relay(p: Value, x: Value, big: Value, small: Value) -> Value:
    """``-(big if p > 0 else small) * sign0(x)``: the twisting relay (eq. 3.40, 3.45: the
    larger amplitude while ``s s' > 0``, moving away from ``s = 0``)."""
    if p.__class__ is float and x.__class__ is float:
        return -(big if p > 0.0 else small) * (1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0))
    return -where(p > 0.0, big, small) * sign0(x)


def bounded_rate(u: Value, bound: Value, p: Value, x: Value, big: Value, small: Value) -> Value:
    """The rate of an integrated control kept near ``|u| <= bound`` (eq. 3.40, 3.44, 3.45):
    ``-u`` where ``|u| > bound``, else ``relay(p, x, big, small)`` (not computed where a
    float ``u`` is out of a float bound)."""
    if u.__class__ is float and bound.__class__ is float:
        if abs(u) > bound:
            return -u
        if p.__class__ is float and x.__class__ is float:
            return -(big if p > 0.0 else small) * (1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0))
    return where(abs(u) > bound, -u, relay(p, x, big, small))


def per_run(value: Value, like: Value) -> Value:
    """``value`` with one entry per run of ``like``: a float repeated for every run when
    ``like`` is a batch (the state a law returns at its first batch step), ``value`` itself
    otherwise."""
    if arrays.is_batch(like) and not arrays.is_batch(value):
        return np.full(like.shape, value, dtype=float)
    return value


def increment(y: Value, prev: Value) -> Value:
    """``y - prev``, 0 where ``prev`` is NaN (no sample yet): the sampled increment of the laws
    that keep their previous sample (a float ``prev`` is shared by every run)."""
    if prev.__class__ is float:
        return 0.0 if prev != prev else y - prev
    return where(prev == prev, y - prev, 0.0)


def slope(dy: Value, y: Value, prev: Value, period: float = 1.0) -> Value:
    """``dy`` where it is given; where it is NaN (no derivative), the sampled slope
    ``increment(y, prev) / period``. A finite float ``dy`` is returned without computing the
    slope, a NaN float (no derivative in any run) gives the slope itself."""
    if dy.__class__ is float:   # shared by every run: given, or NaN in all of them
        return dy if dy == dy else increment(y, prev) / period
    return where(dy == dy, dy, increment(y, prev) / period)


class Law(Protocol):
    """What every control law offers (one channel; one run or a batch, see the module).

    ``step(y, dy)`` takes the channel's sliding variable (times the control direction) and,
    for laws with ``needs_derivative = True``, its time derivative ``dy`` (measured, or from
    a differentiator); other laws ignore ``dy``. It returns the law's output for this sample
    and advances the internal state to the next one. ``takeover(u_now, y, dy)`` sets the
    internal state so that the next ``step(y, dy)`` returns ``u_now``.
    """

    name: str
    schema: Schema
    Gains: type
    internal_names: tuple[str, ...]
    needs_derivative: bool
    dt: float
    gains: Any

    def step(self, y: float, dy: float = math.nan) -> float: ...
    def reset(self) -> None: ...
    def takeover(self, u_now: float, y: float, dy: float = math.nan) -> None: ...
    def internal(self) -> tuple[float, ...]: ...
    def set_gains(self, gains: Any) -> None: ...


class SampledLaw:
    """Base of the laws: sample time ``dt`` (s, > 0), gains (an instance of ``Gains``, the
    defaults if none are given) and the internal state, set by :meth:`reset` at the start.

    A subclass names ``name``, ``Gains``, ``schema``, ``internal_names`` and
    ``needs_derivative``, and implements ``step`` and ``takeover``. A law with internal state
    overrides :meth:`reset` and :meth:`internal`; one that caches values derived from its
    gains overrides :meth:`set_gains` and calls this one first. Gains change between
    samples and the internal state carries over.
    """

    name: ClassVar[str]
    Gains: ClassVar[type]
    schema: ClassVar[Schema]
    internal_names: ClassVar[tuple[str, ...]] = ()
    needs_derivative = False

    def __init__(self, gains: Any = None, dt: float = 1e-3):
        if not dt > 0:
            msg = f'sample time must be > 0, got {dt}'
            raise ValueError(msg)
        self.dt = float(dt)
        self.reset()
        self.set_gains(self.Gains() if gains is None else gains)

    def set_gains(self, gains: Any) -> None:
        """Change gains between samples; the internal state carries over."""
        self.gains = gains

    def reset(self) -> None:
        """Back to the initial internal state (none: the law is memoryless)."""

    def internal(self) -> tuple[float, ...]:
        """The internal state, in the order of ``internal_names``."""
        return ()
