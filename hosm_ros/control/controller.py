"""A controller as a plant sees it: a sliding variable, a reference and a control law.

:class:`Controller` turns a measurement (the plant's outputs at step k, time t) into the
command ``u[k]``: it evaluates the reference at ``t``, the sliding variable ``s``, applies the
control direction and steps the law. It is what both the offline runner and the ROS
controller node call; neither adds logic of its own.
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol


from hosm_ros.control.khan import KhanLaw
from hosm_ros.control.sliding import LinearSurface
from plant_sim.schema import Constraint, Schema, SchemaError, param


class Law(Protocol):
    """What every control law offers (one channel)."""

    name: str
    schema: Schema
    internal_names: tuple[str, ...]
    dt: float

    def step(self, y: float) -> float: ...
    def reset(self) -> None: ...
    def takeover(self, u_now: float, y: float) -> None: ...
    def internal(self) -> tuple[float, ...]: ...
    def set_gains(self, gains: Any) -> None: ...


#: The control laws a controller can host, by the name of its ``algorithm`` parameter.
LAWS: dict[str, type] = {'khan': KhanLaw}


def _nondecreasing(values: Sequence[float]) -> bool:
    return all(a <= b for a, b in zip(values, values[1:]))


@dataclass(frozen=True)
class Tracking:
    """What is tracked and how ``s`` is formed: ``s = sum c_i (y_i - r_i)``.

    The defaults are the DC motor's position surface (Khan 2003, eq. 7.3)
    ``s = s1 (theta - theta_r) + omega`` with ``s1 = 5``: the thesis leaves ``s1`` open; an
    independent simulation found 2 % settling of a 200 deg step between 2.15 s (s1 = 1) and
    0.55 s (s1 = 10), and 5 gives about 0.7 s with ``omega`` far from the 3000 rpm limit.
    The reference is ``reference`` or, when ``reference_times`` is not empty, the piecewise
    constant schedule ``reference_values[i]`` from sim time ``reference_times[i]`` on (before
    the first time, ``reference``).
    """

    surface_outputs: tuple[str, ...] = param(['theta', 'omega'], doc='outputs y_i in the sliding variable')
    surface_gains: tuple[float, ...] = param([5.0, 1.0], doc='coefficients c_i of the sliding variable', min=0.0, min_exclusive=True)
    tracked_output: str = param('theta', doc='output that follows the reference')
    reference: float = param(0.0, unit='output units', doc='set point (used before/without a schedule)')
    reference_times: tuple[float, ...] = param([], unit='s', doc='sim times of scheduled set-point changes', min=0.0)
    reference_values: tuple[float, ...] = param([], unit='output units', doc='set points from reference_times on')
    control_direction: int = param(1, doc='sign of the input gain G: +1 if more u raises s\'\'', min=-1, max=1)

    CONSTRAINTS = (
        Constraint('surface_gains has one entry per surface_outputs entry',
                   lambda p: len(p['surface_gains']) == len(p['surface_outputs'])),
        Constraint('tracked_output is one of surface_outputs',
                   lambda p: p['tracked_output'] in p['surface_outputs']),
        Constraint('reference_values has one entry per reference_times entry',
                   lambda p: len(p['reference_values']) == len(p['reference_times'])),
        Constraint('reference_times is nondecreasing', lambda p: _nondecreasing(p['reference_times'])),
        Constraint('control_direction is +1 or -1', lambda p: p['control_direction'] in (-1, 1)),
    )

    def reference_at(self, t: float) -> float:
        i = bisect.bisect_right(self.reference_times, t + 1e-9)  # stamps are whole nanoseconds
        return self.reference if i == 0 else self.reference_values[i - 1]


TRACKING_SCHEMA = Schema.from_dataclass(Tracking)


def controller_schema(algorithm: str) -> Schema:
    """The full parameter schema of a controller hosting ``algorithm``."""
    law = law_class(algorithm)
    clash = set(law.schema.specs) & set(TRACKING_SCHEMA.specs)
    if clash:
        msg = f'law {algorithm} reuses tracking parameter names {sorted(clash)}'
        raise SchemaError(msg)
    return Schema([*law.schema, *TRACKING_SCHEMA],
                  [*law.schema.constraints, *TRACKING_SCHEMA.constraints])


def law_class(algorithm: str) -> type:
    if algorithm not in LAWS:
        msg = f'unknown algorithm {algorithm!r}; available: {", ".join(sorted(LAWS))}'
        raise SchemaError(msg)
    return LAWS[algorithm]


class ControlStep(NamedTuple):
    """What a controller computed for one step."""

    u: float
    s: float
    reference: float


class Controller:
    """Reference + sliding variable + law, stepped on a plant's outputs."""

    def __init__(self, algorithm: str, values: Mapping[str, Any] | None = None, dt: float = 1e-3):
        self.algorithm = algorithm
        self.schema = controller_schema(algorithm)
        law_type = law_class(algorithm)
        self.values: dict[str, Any] = self.schema.defaults()
        self._tracking = Tracking()
        self.law: Law = law_type(dt=dt)
        self.configure(values or {})

    @property
    def dt(self) -> float:
        return self.law.dt

    def check(self, changes: Mapping[str, Any]) -> list[str]:
        """Reasons why applying ``changes`` would be refused (empty: acceptable)."""
        unknown = [n for n in changes if n not in self.schema]
        if unknown:
            return [f'unknown parameter {n} for algorithm {self.algorithm}' for n in unknown]
        return self.schema.validate({**self.values, **changes})

    def configure(self, changes: Mapping[str, Any]) -> None:
        """Apply ``changes`` (validated as a whole); internal states carry over."""
        reasons = self.check(changes)
        if reasons:
            raise SchemaError('; '.join(reasons))
        self.values.update(changes)
        law_type = type(self.law)
        self.law.set_gains(law_type.schema.build(law_type.Gains, self.values))
        self._tracking = TRACKING_SCHEMA.build(Tracking, self.values)
        tr = self._tracking
        self.surface = LinearSurface(tr.surface_outputs, tr.surface_gains, tr.tracked_output)

    def advisories(self) -> list[str]:
        return self.schema.advisories(self.values)

    def sliding_variable(self, t: float, y: Sequence[float], output_names: Sequence[str]) -> tuple[float, float]:
        r = self._tracking.reference_at(t)
        return self.surface.value(y, r, output_names), r

    def tracking_error(self, y: Sequence[float], output_names: Sequence[str], reference: float) -> float:
        """Tracked output minus reference."""
        return float(y[list(output_names).index(self._tracking.tracked_output)]) - reference

    def step(self, t: float, y: Sequence[float], output_names: Sequence[str]) -> ControlStep:
        s, r = self.sliding_variable(t, y, output_names)
        u = self.law.step(self._tracking.control_direction * s)
        return ControlStep(u, s, r)

    def takeover(self, u_now: float, t: float, y: Sequence[float], output_names: Sequence[str]) -> None:
        """Initialise the law so that its next command at ``(t, y)`` equals ``u_now``."""
        s, _ = self.sliding_variable(t, y, output_names)
        self.law.takeover(u_now, self._tracking.control_direction * s)

    def reset(self) -> None:
        self.law.reset()

    def internal(self) -> dict[str, float]:
        return dict(zip(self.law.internal_names, self.law.internal()))
