"""The shape every plant model has: named signals, ``f(t, x, u, d)``, ``h(x)`` and limits.

A model is plain data plus two functions, as in python-control's ``NonlinearIOSystem``: the
right-hand side ``f(t, x, u, d)`` of ``x' = f`` and the output map ``y = h(x)``. ``d`` holds
the disturbance inputs (load torque, leak, road change, ...), which a simulation takes from a
schedule, so that the model itself has no clock and no hidden state.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class ModelError(ValueError):
    """Raised for inconsistent model parameters or signals."""


class Model(abc.ABC):
    """A continuous-time plant ``x' = f(t, x, u, d)``, ``y = h(x)``.

    Subclasses set the class attributes below and implement :meth:`f` and :meth:`h`.

    Attributes
    ----------
    name
        Short identifier used in messages and bags (``"motor"``).
    state_names, input_names, output_names, disturbance_names
        Names of the entries of ``x``, ``u``, ``y`` and ``d``, in order.
    input_units, output_units
        The unit of each input and output, in the order of the names (``'V'``, ``'cm^3/s'``;
        ``'1'`` for a dimensionless signal), for axes, tables and exports.
    time_unit
        The unit of the model's time (``'s'``; the tunnel diode runs in ``'ns'``).
    """

    name: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    input_units: tuple[str, ...]
    output_units: tuple[str, ...]
    time_unit: str = 's'
    disturbance_names: tuple[str, ...] = ()
    #: Disturbances that take one of a few named levels (a road surface): ``d`` holds the
    #: index of the level in this tuple; plant nodes take the level names as parameters.
    disturbance_levels: dict[str, tuple[str, ...]] = {}

    @abc.abstractmethod
    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray) -> FloatArray:
        """Right-hand side of ``x' = f(t, x, u, d)``."""

    @abc.abstractmethod
    def h(self, x: FloatArray) -> FloatArray:
        """Outputs ``y = h(x)``."""

    @abc.abstractmethod
    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        """Lower and upper bounds of the physical input, elementwise."""

    @abc.abstractmethod
    def initial_state(self) -> FloatArray:
        """The documented starting state ``x(0)``."""

    def limit_input(self, u: Sequence[float] | FloatArray) -> FloatArray:
        """Clip ``u`` to the input limits; refuse a wrong size or a non-finite value.

        ``u`` is ``(m,)`` for one run or ``(m, B)`` for a batch; the limits broadcast against
        it (a ``(m,)`` bound shared by every run, a ``(m, B)`` one varied over the runs).
        """
        u = np.asarray(u, dtype=float)
        m = len(self.input_names)
        if u.shape == (m,) and (bounds := self._bound_lists()) is not None:
            values = u.tolist()   # one run: on Python floats, 3.2 us a call against the arrays' 4.8 us
            if not all(map(math.isfinite, values)):
                msg = f'{self.name}: non-finite input {values}'
                raise ModelError(msg)
            # the batch's np.minimum(np.maximum(u, lower), upper) entry by entry, ties included (numpy
            # gives its second argument: 0.0 for max(-0.0, 0.0)), so one run equals its batch run
            clipped = [v if v > lo else lo for v, lo in zip(values, bounds[0])]
            return np.array([v if v < hi else hi for v, hi in zip(clipped, bounds[1])])
        if u.shape != (m,) and (u.ndim != 2 or u.shape[0] != m):
            msg = f'{self.name}: expected {m} inputs {self.input_names}, got shape {u.shape}'
            raise ModelError(msg)
        if not np.isfinite(u).all():
            if u.ndim == 1:
                msg = f'{self.name}: non-finite input {u.tolist()}'
            else:
                bad = np.flatnonzero(~np.all(np.isfinite(u), axis=0))
                msg = f'{self.name}: non-finite input in run(s) {bad[:10].tolist()}{" ..." if bad.size > 10 else ""}'
            raise ModelError(msg)
        lower, upper = self._bounds(u.ndim)
        return np.minimum(np.maximum(u, lower), upper)   # np.clip's values for finite u, at a third of its cost

    def _bounds(self, ndim: int) -> tuple[FloatArray, FloatArray]:
        """:meth:`input_limits` in the form that broadcasts against ``ndim``-D inputs, made once:
        the limits are the model's parameters', fixed when it is made (a plant that changes
        parameters makes a new model), and a batch clips every step."""
        cache = self.__dict__.setdefault('_input_bounds', {})
        bounds = cache.get(ndim)
        if bounds is None:
            lower, upper = self.input_limits()
            if ndim == 2:
                lower, upper = _per_run(lower), _per_run(upper)
            bounds = cache[ndim] = (lower, upper)
        return bounds

    def linear_system(self) -> tuple[FloatArray, FloatArray] | None:
        """``(a, g)`` when ``f(t, x, u, d) = a x + g [u; d]`` for every ``t``, ``x``, ``u`` and ``d``
        (a linear time-invariant model), else None (the default: a model says so itself).

        ``a`` is ``(n, n)`` and ``g`` ``(n, m + nd)``, the inputs' columns then the disturbances';
        either is ``(n, n, B)`` / ``(n, m + nd, B)`` when its entries vary over a batch. A
        simulation steps such a model by the matrix its integrator makes of the system
        (:func:`plant_sim.integrators.linear_map`), made once: the integrator's numbers to
        rounding at one matrix-vector product a period instead of its stages' calls of ``f``.
        """
        return None

    def _bound_lists(self) -> tuple[list[float], list[float]] | None:
        """One run's bounds as Python floats, made once (as :meth:`_bounds`); None when the
        limits vary over a batch."""
        cache = self.__dict__.setdefault('_input_bounds', {})
        if 'lists' not in cache:
            lower, upper = self._bounds(1)
            cache['lists'] = (lower.tolist(), upper.tolist()) if lower.ndim == upper.ndim == 1 else None
        return cache['lists']

    def zero_disturbance(self) -> FloatArray:
        return np.zeros(len(self.disturbance_names))

    def setpoint_problems(self, setpoint: Mapping[str, float], disturbance: FloatArray | None = None) -> list[str]:
        """Why the plant cannot hold outputs at ``setpoint`` (``{output name: value}``).

        Empty when the set point is feasible or the model has nothing to say about it. A
        reason names the physics (``"needs a negative pump flow q2 = -0.3"``), so that a
        controller can refuse the reference with it. ``disturbance`` is the disturbance in
        force (default: none).
        """
        return []

    def stop_reason(self, x: FloatArray) -> str | None:
        """Why the run must end at state ``x`` (a vehicle that has stopped), or None (one run)."""
        return None

    @classmethod
    def can_stop(cls) -> bool:
        """Whether a run of this model can end by itself: it has its own :meth:`stop_reason` or
        :meth:`stopped` (a batch need not ask a model that cannot, every step)."""
        return cls.stop_reason is not Model.stop_reason or cls.stopped is not Model.stopped

    def stopped(self, x: FloatArray) -> bool | NDArray[np.bool_]:
        """Whether the run must end at state ``x``: a bool for one run, a ``(B,)`` array for a batch.

        The default: never for a model without a :meth:`stop_reason`; for one run of a model
        with one, whether it gives a reason; a batch of such a model asks it run by run, which
        needs the model's parameters shared by every run (a model whose stop depends on a
        parameter varied over the runs says so itself, elementwise, as the ABS does).
        """
        x = np.asarray(x)
        if x.ndim == 1:
            return self.stop_reason(x) is not None
        if not self.can_stop():
            return np.zeros(x.shape[1], dtype=bool)
        return np.array([self.stop_reason(x[:, i]) is not None for i in range(x.shape[1])], dtype=bool)


def _per_run(bound: FloatArray) -> FloatArray:
    """A ``(m,)`` bound as a ``(m, 1)`` column that broadcasts against ``(m, B)`` inputs."""
    bound = np.asarray(bound, dtype=float)
    return bound[:, None] if bound.ndim == 1 else bound
