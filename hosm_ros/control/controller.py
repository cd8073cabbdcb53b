"""A controller as a plant sees it: channels of reference, sliding variable, law and output.

:class:`Controller` turns a measurement (the plant's outputs at step k, time t) into the
command ``u[k]``, one entry per channel (one per plant input, Khan 2003 §6.3 decouples a MIMO
plant into such channels). For each channel it evaluates the reference at ``t``, the sliding
variable ``s``, state-dependent gains, applies the control direction, steps the law and passes
the law's output through the output stage:

- ``form = direct``: the law's output is the command (plus an optional equivalent-control
  estimate ``u_hat' = (u - u_hat) / T_f``, MODELS.md §4, for plants that need a large mean
  input);
- ``form = dynamic`` (chattering-free, §5.2.1): the law's output is ``v = u'`` and an
  integrator inside the controller makes a continuous ``u``; with limits and
  ``anti_windup_gain = k_aw > 0`` the integrator input is ``v - k_aw (u_unlimited - u)``
  (§7.5.4, Fig. 7.42);
- ``feedforward``: known parts of the drift fed back (eq. 5.45, eq. 6.29), added to ``u``;
- ``u_min``/``u_max``: the command limits (e.g. pumps only push: ``q >= 0``).

Laws that need ``s'`` (twisting, the prescribed law, DSM, ...) get it, per
``derivative_source``, from ``surface_derivatives`` (expressions of measured outputs), from
Levant's differentiator on ``s`` (the default), or as ``NaN`` so that the law uses its own
sampled increments.

Both the offline runner and the ROS controller node call this class; neither adds logic.
Every integration is explicit Euler with the law's sample time ``dt``.

One run or a batch of runs (``hosm sweep``, shapes as in :mod:`plant_sim.arrays`): after
:meth:`Controller.configure_runs` with one set of values per run, :meth:`Controller.step` takes
the outputs ``(ny, B)`` and returns per channel ``(B,)`` arrays, run ``j``'s entries being what a
controller configured with run ``j``'s values alone returns. References (schedules share their
times), gains, gain expressions, limits, control directions, initial commands and the output
stage's numbers may differ between the runs; choices, expressions and the lengths of the
per-channel lists may not (one definition steps every run). Where one run would give NaN for
a channel (a non-finite ``s``, feedforward, gain or command), the batch gives NaN in that run
and the others go on; that run's internal states may then hold NaN too, which the driver
ignores since the run has ended.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from hosm_ros.control.differentiator import DIFFERENTIATOR_SCHEMA, DifferentiatorSettings, LevantDifferentiator
from hosm_ros.control.dynamic_sliding import DynamicSlidingMode, TerminalSurfaceSMC
from hosm_ros.control.expressions import Expression, ExpressionError, check as check_expressions
from hosm_ros.control.first_order import FirstOrderSMC, ReachingLaw
from hosm_ros.control.khan import KhanLaw
from hosm_ros.control.law import GAIN_BOUND, Law
from hosm_ros.control.mvem_dsm import MvemSlidingMode
from hosm_ros.control.pid import PID
from hosm_ros.control.second_order import DriftAlgorithm, PrescribedLaw, SubOptimal, Twisting
from hosm_ros.control.super_twisting import SuperTwistingLaw
from hosm_ros.control.sliding import SURFACE_VARIABLES, Surface, SurfaceError, missing_outputs
from plant_sim.arrays import is_batch
from plant_sim.batch import stack_params
from plant_sim.model import ModelError
from plant_sim.schema import Constraint, ParamSpec, Schema, SchemaError, param


#: Largest magnitude of a command, a command limit and a set point, in the plant's units: far
#: beyond any actuator or output range of the plants here (the IC engine's speed in rpm is
#: about 1e3), far below where arithmetic overflows. With no ``u_min``/``u_max`` the command is
#: limited to +-COMMAND_BOUND, so that no absurd u ever reaches a plant.
COMMAND_BOUND = 1e6
REFERENCE_BOUND = 1e6
#: Latest sim time a reference schedule may name (s, about 30 years).
TIME_BOUND = 1e9

#: The control laws a controller can host, by the name of its ``algorithm`` parameter.
LAWS: dict[str, type] = {law.name: law for law in (
    KhanLaw, FirstOrderSMC, ReachingLaw, PID, Twisting, SubOptimal, PrescribedLaw, DriftAlgorithm,
    SuperTwistingLaw, DynamicSlidingMode, TerminalSurfaceSMC, MvemSlidingMode)}


def _nondecreasing(values: Sequence[float]) -> bool:
    return all(a <= b for a, b in zip(values, values[1:]))


def _one_or_n(values: Sequence[Any], n: int) -> bool:
    return len(values) in (1, n)


@dataclass(frozen=True)
class Tracking:
    """What each channel tracks and how its ``s`` is formed.

    Channel ``i`` makes output ``tracked_outputs[i]`` follow its reference; its sliding
    variable is the expression ``surfaces[i]`` of the outputs, ``t``, ``r`` (the channel's
    reference) and ``e`` (tracked output minus ``r``). The defaults are the DC motor's
    position surface (Khan 2003, eq. 7.3) ``s = s1 (theta - theta_r) + omega`` with
    ``s1 = 5``: the thesis leaves ``s1`` open; an independent simulation found 2 % settling of
    a 200 deg step between 2.15 s (s1 = 1) and 0.55 s (s1 = 10), and 5 gives about 0.7 s with
    ``omega`` far from the 3000 rpm limit.

    The reference is ``reference`` (one value per channel) or, when ``reference_times`` is not
    empty, a schedule: row ``j`` of ``reference_values`` (``channels`` values per row, rows one
    after the other) at sim time ``reference_times[j]``. With ``reference_interpolation = hold``
    each row holds until the next time (set-point steps); with ``linear`` the reference moves
    in a straight line from each point to the next (ramps, Khan 2003 §7.5.3), starting from
    ``reference`` at ``t = 0``, and holds the last row.
    """

    tracked_outputs: tuple[str, ...] = param(['theta'], doc='output each channel makes follow its reference')
    surfaces: tuple[str, ...] = param(['5*e + omega'], doc='sliding variable of each channel: an expression of '
                                      'the outputs, t, r (reference) and e (tracked output - r)')
    reference: tuple[float, ...] = param([0.0], unit='output units', doc='set point of each channel',
                                         min=-REFERENCE_BOUND, max=REFERENCE_BOUND, per_channel=True)
    reference_times: tuple[float, ...] = param([], unit='s', doc='sim times of scheduled set-point changes',
                                               min=0.0, max=TIME_BOUND)
    reference_values: tuple[float, ...] = param([], unit='output units',
                                                doc='set points from reference_times on, one row of channels each',
                                                min=-REFERENCE_BOUND, max=REFERENCE_BOUND)
    control_direction: tuple[float, ...] = param([1.0], doc='sign of the input gain per channel (one value, or one '
                                                 'per channel): +1 if more u raises s\'\'', min=-1.0, max=1.0,
                                                 per_channel=True)
    reference_interpolation: str = param('hold', doc='between scheduled points: hold (steps) or linear (ramps)',
                                         choices=('hold', 'linear'))
    surface_derivatives: tuple[str, ...] = param([], doc='ds/dt of each channel from measured outputs, for laws '
                                                 'that need it (e.g. "dy"); empty: see derivative_source')
    derivative_source: str = param('differentiator', doc='where a law that needs ds/dt gets it: measured '
                                   '(surface_derivatives), differentiator (Levant\'s, on s) or difference (the '
                                   'law\'s own sampled increments)', choices=('measured', 'differentiator', 'difference'))

    CONSTRAINTS = (
        Constraint('tracked_outputs is not empty', lambda p: len(p['tracked_outputs']) > 0),
        Constraint('surfaces has one entry per tracked_outputs entry',
                   lambda p: len(p['surfaces']) == len(p['tracked_outputs'])),
        Constraint('reference has one entry per tracked_outputs entry',
                   lambda p: len(p['reference']) == len(p['tracked_outputs'])),
        Constraint('reference_values has one row of tracked_outputs entries per reference_times entry',
                   lambda p: len(p['reference_values']) == len(p['reference_times']) * len(p['tracked_outputs'])),
        Constraint('reference_times is nondecreasing', lambda p: _nondecreasing(p['reference_times'])),
        Constraint('surface_derivatives has one entry per tracked_outputs entry, or none',
                   lambda p: len(p['surface_derivatives']) in (0, len(p['tracked_outputs']))),
        Constraint('derivative_source measured needs surface_derivatives',
                   lambda p: p['derivative_source'] != 'measured' or len(p['surface_derivatives']) > 0),
        Constraint('control_direction entries are +1 or -1, one or one per channel',
                   lambda p: _one_or_n(p['control_direction'], len(p['tracked_outputs']))
                   and all(d in (-1.0, 1.0) for d in p['control_direction'])),
    )

    @property
    def channels(self) -> int:
        return len(self.tracked_outputs)

    def reference_at(self, t: float) -> tuple[float, ...]:
        times = self.reference_times
        j = bisect.bisect_right(times, t + 1e-9)  # stamps are whole nanoseconds
        n = self.channels
        if self.reference_interpolation == 'hold' or j == len(times):
            return self.reference if j == 0 else self.reference_values[(j - 1) * n:j * n]
        t0, start = (0.0, self.reference) if j == 0 else (times[j - 1], self.reference_values[(j - 1) * n:j * n])
        end = self.reference_values[j * n:(j + 1) * n]
        w = (t - t0) / (times[j] - t0) if times[j] > t0 else 1.0
        return tuple(a + w * (b - a) for a, b in zip(start, end))

    def setpoints(self) -> list[tuple[float, ...]]:
        """Every set point the schedule asks for, in order."""
        n = self.channels
        return [self.reference, *(self.reference_values[j * n:(j + 1) * n] for j in range(len(self.reference_times)))]


@dataclass(frozen=True)
class OutputStage:
    """How the law's output becomes the command (see the module docstring)."""

    form: str = param('direct', doc='direct: the law gives u; dynamic: the law gives du/dt, integrated here',
                      choices=('direct', 'dynamic'))
    initial_command: tuple[float, ...] = param([], unit='u', doc='u at the start, one or per channel (empty: 0): '
                                               'the integrator of the dynamic form, the equivalent-control estimate, '
                                               'or the law\'s own state (its output at s = 0)',
                                               min=-COMMAND_BOUND, max=COMMAND_BOUND, per_channel=True)
    u_min: tuple[float, ...] = param([], unit='u', doc=f'lower command limit, one or per channel (empty: '
                                     f'-{COMMAND_BOUND:g})', min=-COMMAND_BOUND, max=COMMAND_BOUND, per_channel=True)
    u_max: tuple[float, ...] = param([], unit='u', doc=f'upper command limit, one or per channel (empty: '
                                     f'{COMMAND_BOUND:g})', min=-COMMAND_BOUND, max=COMMAND_BOUND, per_channel=True)
    anti_windup_gain: float = param(0.0, unit='1/s', doc='dynamic form: k_aw of the integrator input '
                                    'v - k_aw (u_unlimited - u); 0: none (the integrator winds up)',
                                    min=0.0, max=GAIN_BOUND)
    equivalent_control_time: float = param(0.0, unit='s', doc='direct form: time constant T_f of the '
                                           'equivalent-control estimate added to u (0: off)', min=0.0, max=TIME_BOUND)
    feedforward: tuple[str, ...] = param([], doc='known drift fed back, per channel: an expression of the outputs, '
                                         't, r and e added to u (empty: none)')
    gain_expressions: tuple[str, ...] = param([], doc='state-dependent gains, evaluated in order every step: '
                                              '"u0 = abs(5*cos(y) - 3) + 2" (every channel) or "w1.u0 = ..." (the '
                                              'channel tracking w1); may use the outputs, t, r, e, s and the gains')

    CONSTRAINTS = (
        Constraint('u_min <= u_max', lambda p: not p['u_min'] or not p['u_max'] or all(
            lo <= hi for lo, hi in zip(_broadcast(p['u_min'], 64), _broadcast(p['u_max'], 64)))),
        Constraint('anti_windup_gain needs form dynamic',
                   lambda p: p['anti_windup_gain'] == 0 or p['form'] == 'dynamic'),
        Constraint('equivalent_control_time needs form direct',
                   lambda p: p['equivalent_control_time'] == 0 or p['form'] == 'direct'),
    )


def _in_range(spec: ParamSpec, value: float) -> bool:
    """``value`` is finite and within ``spec``'s min and max."""
    if not math.isfinite(value) or (spec.max is not None and value > spec.max):
        return False
    return spec.min is None or value > spec.min or (value == spec.min and not spec.min_exclusive)


def _gain_or_nan(spec: ParamSpec, value: Any) -> Any:
    """``value`` where it is a gain :func:`_in_range` accepts, NaN where not (per run)."""
    if not is_batch(value):
        return value if _in_range(spec, value) else math.nan
    ok = np.isfinite(value)
    if spec.max is not None:
        ok &= value <= spec.max
    if spec.min is not None:
        ok &= (value > spec.min) | ((value == spec.min) & (not spec.min_exclusive))
    return np.where(ok, value, math.nan)


def _faulty(*values: Any) -> Any:
    """Whether any of ``values`` is not finite: a bool for floats, per run for a batch."""
    if not any(is_batch(v) for v in values):
        return not all(math.isfinite(v) for v in values)
    ok = np.ones(np.shape(next(v for v in values if is_batch(v))), dtype=bool)
    for v in values:
        ok &= np.isfinite(v)
    return ~ok


def _checked(klass: type, schema: Schema, values: Mapping[str, Any]) -> Any:
    """``klass`` of ``schema``'s entries of ``values``, which :meth:`Controller.check` has
    coerced and validated already (``schema.build`` would check each run's values again)."""
    return klass(**{name: values[name] for name in schema.specs})


def _own(value: Any) -> Any:
    """``value`` as a state of its own: a copy of a per-run array (states are updated in place)."""
    return np.array(value) if is_batch(value) else value


def _per_run(values: Sequence[float]) -> Any:
    """One value per run: the float when every run has it, else the ``(B,)`` array."""
    first = values[0]
    return first if all(v == first for v in values) else np.array(values, dtype=float)


#: Parameters that must be the same in every run of a batch besides the non-numeric ones:
#: the schedule's times (one bisection for every run), and the differentiator's settings
#: (one differentiator design per channel).
SHARED_IN_BATCH = ('reference_times', *DIFFERENTIATOR_SCHEMA.specs)
#: The output stage's numbers that are given (non-zero) in every run of a batch or in none.
GIVEN_IN_EVERY_RUN = ('initial_command', 'equivalent_control_time')


def _numeric_gains(law: type) -> list[str]:
    """The gains of ``law`` a gain expression may set (numbers, not choices or switches)."""
    return [name for name, spec in law.schema.specs.items() if spec.kind in ('double', 'integer')]


def _broadcast(values: Sequence[float], n: int) -> tuple[float, ...]:
    return tuple(values) * n if len(values) == 1 else tuple(values)


TRACKING_SCHEMA = Schema.from_dataclass(Tracking)
OUTPUT_SCHEMA = Schema.from_dataclass(OutputStage)
_ASSIGNMENT = re.compile(r'^\s*(?:([A-Za-z_]\w*)\.)?([A-Za-z_]\w*)\s*=(?!=)(.*)$')


def law_class(algorithm: str) -> type:
    if algorithm not in LAWS:
        msg = f'unknown algorithm {algorithm!r}; available: {", ".join(sorted(LAWS))}'
        raise SchemaError(msg)
    return LAWS[algorithm]


def _per_channel(spec: ParamSpec) -> ParamSpec:
    """A law's scalar gain as a controller parameter: one value, or one per channel."""
    if spec.kind != 'double':
        return spec
    return dataclasses.replace(spec, kind='double_array', default=(spec.default,), per_channel=True)


def controller_schema(algorithm: str) -> Schema:
    """The full parameter schema of a controller hosting ``algorithm``.

    The law's own cross-parameter constraints (``lam > u0``) hold per channel and are checked
    by :meth:`Controller.check`, not here.
    """
    law = law_class(algorithm)
    cached = _CONTROLLER_SCHEMAS.get(law)
    if cached is None:
        parts = [Schema([_per_channel(s) for s in law.schema]), TRACKING_SCHEMA, OUTPUT_SCHEMA, DIFFERENTIATOR_SCHEMA]
        names = [set(p.specs) for p in parts]
        clash = {n for i, a in enumerate(names) for b in names[i + 1:] for n in a & b}
        if clash:
            msg = f'law {algorithm} reuses controller parameter names {sorted(clash)}'
            raise SchemaError(msg)
        cached = _CONTROLLER_SCHEMAS[law] = (tuple(spec for p in parts for spec in p),
                                             tuple(c for p in parts[1:] for c in p.constraints))
    return Schema(*cached)


#: The specs and constraints of :func:`controller_schema` per law class (frozen; each call gets a
#: schema of its own): a batch's checks and every run's overrides ask for the same schema.
_CONTROLLER_SCHEMAS: dict[type, tuple[tuple[ParamSpec, ...], tuple[Constraint, ...]]] = {}


#: The laws' symbol for the unit of the control input, as a word of a unit (``u``, ``u/s``).
_INPUT_UNIT = re.compile(r'(?<![A-Za-z_])u(?![A-Za-z_])')


def in_input_unit(schema: Schema, unit: str) -> Schema:
    """``schema`` with the laws' symbolic input unit ``u`` written as the plant's (``V``,
    ``cm^3/s``), for descriptors that say ``lam [V]`` and ``W [V/s]`` instead of ``[u]``."""
    specs = [dataclasses.replace(s, unit=_INPUT_UNIT.sub(unit, s.unit)) if s.unit else s for s in schema]
    return Schema(specs, list(schema.constraints))


class ControlStep(NamedTuple):
    """What a controller computed for one step, one entry per channel."""

    u: tuple[float, ...]
    s: tuple[float, ...]
    reference: tuple[float, ...]
    error: tuple[float, ...]


def _parse_gain_expressions(texts: Sequence[str], gain_names: Sequence[str],
                            channels: Sequence[str]) -> list[tuple[str | None, str, str]]:
    """``"u0 = expr"`` (every channel) or ``"w1.u0 = expr"`` (the channel tracking w1)."""
    rules = []
    for text in texts:
        m = _ASSIGNMENT.match(text)
        if not m:
            msg = f'{text!r}: a gain expression reads "name = expression" or "channel.name = expression"'
            raise ExpressionError(msg)
        channel, name, expr = m.group(1), m.group(2), m.group(3)
        if name not in gain_names:
            msg = f'{text!r}: {name} is not a gain of this law (gains: {", ".join(gain_names)})'
            raise ExpressionError(msg)
        if channel is not None and channel not in channels:
            msg = f'{text!r}: no channel tracks {channel} (channels: {", ".join(channels)})'
            raise ExpressionError(msg)
        rules.append((channel, name, expr))
    return rules


class _Channel:
    """One channel: surface, law and output stage state."""

    def __init__(self, law: Law, surface: Surface, direction: float):
        self.law = law
        self.surface = surface
        self.direction = direction
        self.integrator = 0.0  # dynamic form: the command before limits
        self.u_hat = 0.0       # equivalent-control estimate
        self.lower = -COMMAND_BOUND
        self.upper = COMMAND_BOUND
        self.feedforward: Expression | None = None
        self.feedforward_text = ''
        self.gain_rules: list[tuple[str, Expression]] = []
        self.gain_texts: list[tuple[str, str]] = []
        self.gain_values: dict[str, float] = {}
        self.derivative_text = ''
        self.derivative: Expression | None = None
        self.differentiator: LevantDifferentiator | None = None
        self.ds = math.nan   # the derivative the law was given at the last step
        self.start: Any = None   # initial_command of this channel (None: none given)


class Controller:
    """Reference + sliding variable + law + output stage per channel, stepped on outputs.

    ``setpoint_problems`` (optional) is the plant's feasibility check,
    ``{output: value} -> [reasons]``; references it refuses are refused by :meth:`check`.

    ``plant_outputs`` (optional) are the plant model's output names. With them, :meth:`check`
    refuses a tracked output, surface, surface derivative, feedforward or gain expression
    that names anything else (besides ``t``, ``r``, ``e``, and ``s`` and the gains in a gain
    expression), with the close matches. Without them the names can only be checked against
    the outputs of the first state: :meth:`step` then raises :class:`SurfaceError` with the
    reason on every state until the parameters are corrected (the node reports it once and
    sends no command), since a value already applied cannot be refused any more.
    """

    def __init__(self, algorithm: str, values: Mapping[str, Any] | None = None, dt: float = 1e-3,
                 setpoint_problems: Callable[[dict[str, float]], list[str]] | None = None,
                 plant_outputs: Sequence[str] | None = None):
        self.algorithm = algorithm
        self.schema = controller_schema(algorithm)
        self._law_type = law_class(algorithm)
        self._dt = dt
        self.setpoint_problems = setpoint_problems
        self.plant_outputs = None if plant_outputs is None else tuple(plant_outputs)
        self.values: dict[str, Any] = self.schema.defaults()
        self._channels: list[_Channel] = []
        self._names: tuple[str, ...] = ()
        self.runs: int | None = None   # the number of runs of a batch (None: one run)
        self.configure(values or {})
        self.reset()

    @property
    def dt(self) -> float:
        return self._dt

    @property
    def channels(self) -> int:
        return len(self._channels)

    @property
    def tracked_outputs(self) -> list[str]:
        """The output each channel tracks, in channel order."""
        return list(self._tracking.tracked_outputs)

    # -- parameters -------------------------------------------------------------------
    def _law_values(self, values: Mapping[str, Any], i: int) -> dict[str, Any]:
        """Channel ``i``'s scalar law parameters from the per-channel arrays."""
        out = {}
        for spec in self._law_type.schema:
            v = values[spec.name]
            out[spec.name] = (v[0] if len(v) == 1 else v[i]) if spec.kind == 'double' else v
        return out

    def _normalise(self, changes: Mapping[str, Any]) -> dict[str, Any]:
        """Schema values (the schema's one conversion): lists as tuples, ints as floats, one
        number or string where the parameter takes one per channel."""
        return self.schema.coerce(changes)

    def check(self, changes: Mapping[str, Any]) -> list[str]:
        """Reasons why applying ``changes`` would be refused (empty: acceptable)."""
        unknown = [n for n in changes if n not in self.schema]
        if unknown:
            return [f'unknown parameter {n} for algorithm {self.algorithm}' for n in unknown]
        values = {**self.values, **self._normalise(changes)}
        reasons = self.schema.validate(values)
        if reasons:
            return reasons
        n = len(values['tracked_outputs'])
        label = (lambda i: f'channel {values["tracked_outputs"][i]}: ') if n > 1 else (lambda i: '')
        for spec in self.schema:
            if spec.kind == 'double_array' and spec.name in self._law_type.schema and not _one_or_n(values[spec.name], n):
                reasons.append(f'{spec.name} needs one value or one per channel ({n}), not {len(values[spec.name])}')
        for name in ('u_min', 'u_max', 'initial_command'):
            if values[name] and not _one_or_n(values[name], n):
                reasons.append(f'{name} needs no value, one, or one per channel ({n}), not {len(values[name])}')
        if values['feedforward'] and len(values['feedforward']) != n:
            reasons.append(f'feedforward needs one expression per channel ({n}), not {len(values["feedforward"])}')
        if reasons:
            return reasons
        if getattr(self._law_type, 'derivative_required', False) and values['derivative_source'] == 'difference':
            reasons.append(f'{self.algorithm} needs ds/dt: derivative_source must be measured or differentiator')
        for i in range(n):
            reasons += [label(i) + r for r in self._law_type.schema.validate(self._law_values(values, i))]
        outputs = self.plant_outputs
        if outputs is not None and (missing := missing_outputs(values['tracked_outputs'], outputs)):
            reasons.append(f'tracked_outputs: {missing}')
        variables = None if outputs is None else (*outputs, *SURFACE_VARIABLES)
        reasons += check_expressions([*values['surfaces'], *values['feedforward'], *values['surface_derivatives']],
                                     variables)
        gains = list(self._law_type.schema.specs)
        try:
            rules = _parse_gain_expressions(values['gain_expressions'], _numeric_gains(self._law_type),
                                            values['tracked_outputs'])
            reasons += check_expressions([expr for _, _, expr in rules],
                                         None if variables is None else (*variables, 's', *gains))
        except ExpressionError as exc:
            reasons.append(str(exc))
        if not reasons and self.setpoint_problems is not None:
            tracked = values['tracked_outputs']
            schedule = TRACKING_SCHEMA.build(Tracking, values)
            for point in dict.fromkeys(schedule.setpoints()):
                problems = self.setpoint_problems(dict(zip(tracked, point)))
                shown = ', '.join(f'{name} = {v:g}' for name, v in zip(tracked, point))
                reasons += [f'set point {shown} is infeasible: {p}' for p in problems]
        return reasons

    def configure(self, changes: Mapping[str, Any]) -> None:
        """Apply ``changes`` (validated as a whole); internal states carry over."""
        reasons = self.check(changes)
        if reasons:
            raise SchemaError('; '.join(reasons))
        self.values.update(self._normalise(changes))
        v = self.values
        self._tracking = TRACKING_SCHEMA.build(Tracking, v)
        self._output = OUTPUT_SCHEMA.build(OutputStage, v)
        n = self._tracking.channels
        directions = _broadcast(self._tracking.control_direction, n)
        rules = _parse_gain_expressions(v['gain_expressions'], _numeric_gains(self._law_type), v['tracked_outputs'])
        old = self._channels
        channels = []
        for i in range(n):
            surface = Surface(v['surfaces'][i], v['tracked_outputs'][i])
            shared = channels and hasattr(channels[0].law, 'channel')   # a MIMO law: one core, a view per channel
            law = old[i].law if i < len(old) else channels[0].law.channel(i) if shared else self._law_type(dt=self._dt)
            ch = old[i] if i < len(old) else _Channel(law, surface, directions[i])
            ch.surface, ch.direction = surface, directions[i]
            law.set_gains(self._law_type.schema.build(self._law_type.Gains, self._law_values(v, i)))
            ch.lower = _broadcast(v['u_min'], n)[i] if v['u_min'] else -COMMAND_BOUND
            ch.upper = _broadcast(v['u_max'], n)[i] if v['u_max'] else COMMAND_BOUND
            ch.feedforward_text = v['feedforward'][i] if v['feedforward'] else ''
            ch.derivative_text = v['surface_derivatives'][i] if v['surface_derivatives'] else ''
            settings = DIFFERENTIATOR_SCHEMA.build(DifferentiatorSettings, v)
            wanted = law.needs_derivative and v['derivative_source'] == 'differentiator'
            if not wanted:
                ch.differentiator = None
            elif ch.differentiator is None or ch.differentiator.settings != settings:
                ch.differentiator = LevantDifferentiator.from_settings(settings, self._dt)
                ch.differentiator.settings = settings
            ch.gain_texts = [(name, expr) for channel, name, expr in rules if channel in (None, v['tracked_outputs'][i])]
            ch.start = _broadcast(v['initial_command'], n)[i] if v['initial_command'] else None
            channels.append(ch)
        self._channels = channels
        self._names = ()  # expressions are compiled against the plant's outputs at the next step
        self.runs = None

    def configure_runs(self, values: Sequence[Mapping[str, Any]],
                       setpoint_problems: Sequence[Callable[[dict[str, float]], list[str]]] | None = None) -> None:
        """Configure a batch of ``len(values)`` runs, run ``j`` with ``values[j]`` on top of the
        current values (each checked by :meth:`check` as a single :meth:`configure`, with
        ``setpoint_problems[j]``, run ``j``'s plant's check, when given, else the controller's).

        Numeric parameters (references, gains, limits, directions, initial commands, the output
        stage's numbers) may differ between the runs; choices, expressions, the lengths of the
        per-channel lists and :data:`SHARED_IN_BATCH` may not, and :data:`GIVEN_IN_EVERY_RUN`
        is given in every run or in none. Call :meth:`reset` before the
        first step.
        """
        runs = [dict(v) for v in values]
        if not runs:
            msg = 'configure_runs needs the values of at least one run'
            raise SchemaError(msg)
        own = self.setpoint_problems
        try:
            for j, changes in enumerate(runs):
                if setpoint_problems is not None:
                    self.setpoint_problems = setpoint_problems[j]
                reasons = self.check(changes)
                if reasons:
                    msg = f'run {j}: ' + '; '.join(reasons)
                    raise SchemaError(msg)
        finally:
            self.setpoint_problems = own
        full = [{**self.values, **self._normalise(changes)} for changes in runs]
        for name in SHARED_IN_BATCH:
            if any(v[name] != full[0][name] for v in full):
                msg = f'{name} differs between the runs: every run of a batch shares it'
                raise SchemaError(msg)
        for name in GIVEN_IN_EVERY_RUN:
            if len({bool(v[name]) for v in full}) > 1:
                msg = f'{name} is given (non-zero) in some runs and not in others: a batch shares the output stage'
                raise SchemaError(msg)
        try:
            # the per-channel numbers stepping uses (directions, limits, starts) are set per
            # channel below, so a run may give one value where another gives one per channel
            per_channel = {'control_direction': (1.0,), 'u_min': (), 'u_max': (), 'initial_command': ()}
            tracking = stack_params([_checked(Tracking, TRACKING_SCHEMA, {**v, **per_channel}) for v in full])
            output = stack_params([_checked(OutputStage, OUTPUT_SCHEMA, {**v, **per_channel}) for v in full])
            law = self._law_type
            gains = [stack_params([_checked(law.Gains, law.schema, self._law_values(v, i)) for v in full])
                     for i in range(len(full[0]['tracked_outputs']))]
        except ModelError as exc:
            raise SchemaError(str(exc)) from None
        self.setpoint_problems = None   # run 0's values are checked above
        try:
            self.configure(runs[0])
        finally:
            self.setpoint_problems = own
        self._tracking, self._output = tracking, output
        n = self.channels
        for i, ch in enumerate(self._channels):
            ch.law.set_gains(gains[i])
            ch.direction = _per_run([_broadcast(v['control_direction'], n)[i] for v in full])
            ch.lower = _per_run([_broadcast(v['u_min'], n)[i] if v['u_min'] else -COMMAND_BOUND for v in full])
            ch.upper = _per_run([_broadcast(v['u_max'], n)[i] if v['u_max'] else COMMAND_BOUND for v in full])
            ch.start = _per_run([_broadcast(v['initial_command'], n)[i] for v in full]) if ch.start is not None \
                else None
        self._t_f_on = bool(np.all(output.equivalent_control_time > 0))   # the same in every run
        self.runs = len(runs)

    def advisories(self) -> list[str]:
        n = self._tracking.channels
        label = (lambda i: f'channel {self._tracking.tracked_outputs[i]}: ') if n > 1 else (lambda i: '')
        return [label(i) + a for i in range(n)
                for a in self._law_type.schema.advisories(self._law_values(self.values, i))]

    # -- stepping ---------------------------------------------------------------------
    def _bind(self, output_names: Sequence[str]) -> None:
        names = tuple(output_names)
        variables = (*names, *SURFACE_VARIABLES)
        gains = list(self._law_type.schema.specs)
        for ch in self._channels:
            ch.surface.bind(names)
            try:
                ch.feedforward = Expression(ch.feedforward_text, variables) if ch.feedforward_text else None
                ch.derivative = Expression(ch.derivative_text, variables) if ch.derivative_text else None
                ch.gain_rules = [(g, Expression(text, (*variables, 's', *gains))) for g, text in ch.gain_texts]
            except ExpressionError as exc:
                raise SurfaceError(str(exc)) from exc
        self._names = names

    def _update_gains(self, ch: _Channel, env: list[Any]) -> None:
        """Evaluate the channel's gain expressions in order; a value outside the gain's range
        (e.g. ``lam = 1e308``, or a negative ``u0``) becomes NaN: a fault, not a gain (per run
        in a batch, whose gains may be ``(B,)``)."""
        gains = ch.law.gains
        specs = self._law_type.schema.specs
        values = [float(g) if isinstance(g, (int, float)) else g if is_batch(g) else 0.0
                  for g in (getattr(gains, name) for name in specs)]
        index = {g: i for i, g in enumerate(self._law_type.schema.specs)}
        updates = {}
        for name, expr in ch.gain_rules:
            value = _gain_or_nan(specs[name], expr([*env, *values]))
            values[index[name]] = value
            updates[name] = value
        ch.gain_values = updates
        ch.law.set_gains(dataclasses.replace(gains, **updates))

    def _derivative(self, ch: _Channel, env: list[float], s: float) -> float:
        """``ds/dt`` for a law that needs it (NaN otherwise, or with ``derivative_source: difference``)."""
        if not ch.law.needs_derivative:
            return math.nan
        if ch.derivative is not None and self._tracking.derivative_source == 'measured':
            return ch.derivative(env)
        if ch.differentiator is not None:
            return ch.differentiator.update(s)[1]
        return math.nan

    def step(self, t: float, y: Sequence[float], output_names: Sequence[str]) -> ControlStep:
        """The command for outputs ``y`` at time ``t``; NaN entries mean "no valid command"."""
        if tuple(output_names) != self._names:
            self._bind(output_names)
        refs = self._tracking.reference_at(t)
        if self.runs is None:
            return self._step(t, y, output_names, refs, self._output.equivalent_control_time > 0)
        with np.errstate(all='ignore'):
            return self._step_batch(t, y, output_names, refs)

    def _step(self, t: float, y: Any, output_names: Sequence[str], refs: Any, t_f_on: bool) -> ControlStep:
        dt, dynamic = self._dt, self._output.form == 'dynamic'
        k_aw, t_f = self._output.anti_windup_gain, self._output.equivalent_control_time
        us, ss, es = [], [], []
        if self._channels and hasattr(self._channels[0].law, 'observe'):
            self._channels[0].law.observe(t, y, output_names)   # a MIMO law reads the whole measurement
        for ch, r in zip(self._channels, refs):
            e = ch.surface.error(y, r)
            env = [*y, t, r, e]
            s = ch.surface.value_at(env)
            ss.append(s)
            es.append(e)
            if ch.gain_rules:
                self._update_gains(ch, [*env, s])
                if _faulty(*ch.gain_values.values()):
                    us.append(math.nan)
                    continue
            ff = ch.feedforward(env) if ch.feedforward is not None else 0.0
            if not (math.isfinite(s) and math.isfinite(ff)):
                us.append(math.nan)  # the law's state is left untouched
                continue
            ds = self._derivative(ch, env, s)
            ch.ds = ds
            v = ch.law.step(ch.direction * s, ch.direction * ds)
            wanted = (ch.integrator if dynamic else v + ch.u_hat) + ff
            if not math.isfinite(wanted):
                us.append(math.nan)   # e.g. a law state overflowed: no command, never inf
                continue
            u = min(ch.upper, max(ch.lower, wanted))
            if dynamic:
                ch.integrator += dt * (v - k_aw * (wanted - u))
            elif t_f_on:
                ch.u_hat += dt * (u - ch.u_hat) / t_f
            us.append(u)
        return ControlStep(tuple(us), tuple(ss), refs, tuple(es))

    def _step_batch(self, t: float, y: Any, output_names: Sequence[str], refs: Any) -> ControlStep:
        """:meth:`_step` for a batch (under ``numpy.errstate(all='ignore')``): each channel's
        ``(B,)`` operations only, every choice that is the same at every step made at
        :meth:`configure_runs` (a run's fault is a mask: its command NaN, its states unused)."""
        dt, dynamic, t_f_on = self._dt, self._output.form == 'dynamic', self._t_f_on
        k_aw, t_f = self._output.anti_windup_gain, self._output.equivalent_control_time
        us, ss, es = [], [], []
        if self._channels and hasattr(self._channels[0].law, 'observe'):
            self._channels[0].law.observe(t, y, output_names)   # a MIMO law reads the whole measurement
        rows = list(y)
        for ch, r in zip(self._channels, refs):
            e = ch.surface.error(y, r)
            env = [*rows, t, r, e]
            s = ch.surface.batch_value(env)
            ss.append(s)
            es.append(e)
            ok = np.isfinite(s)
            if ch.gain_rules:
                self._update_gains(ch, [*env, s])
                ok &= np.logical_not(_faulty(*ch.gain_values.values()))   # a bool where every gain is shared
            ff = 0.0
            if ch.feedforward is not None:
                ff = ch.feedforward.batch(env, quiet=True)
                ok &= np.isfinite(ff)
            ds = self._derivative(ch, env, s)
            ch.ds = ds
            direction = ch.direction
            if direction.__class__ is float and direction == 1.0:
                v = ch.law.step(s, ds)   # 1.0 * s is s
            else:
                v = ch.law.step(direction * s, direction * ds)
            wanted = ch.integrator if dynamic else v + ch.u_hat if t_f_on else v   # u_hat is 0 without T_f
            if ch.feedforward is not None:
                wanted = wanted + ff
            ok &= np.isfinite(wanted)
            u = np.maximum(ch.lower, wanted)
            u = np.minimum(ch.upper, u, out=u) if u.__class__ is np.ndarray else np.minimum(ch.upper, u)
            if dynamic:
                ch.integrator = ch.integrator + dt * (v - k_aw * (wanted - u))
            elif t_f_on:
                ch.u_hat = ch.u_hat + dt * (u - ch.u_hat) / t_f
            us.append(np.where(ok, u, math.nan))
        return ControlStep(tuple(us), tuple(ss), tuple(refs), tuple(es))

    def takeover(self, u_now: Sequence[float], t: float, y: Sequence[float], output_names: Sequence[str]) -> None:
        """Initialise every channel so that its next command at ``(t, y)`` equals ``u_now``."""
        if tuple(output_names) != self._names:
            self._bind(output_names)
        refs = self._tracking.reference_at(t)
        dynamic, t_f = self._output.form == 'dynamic', self._output.equivalent_control_time
        for ch, r, u in zip(self._channels, refs, u_now):
            env = [*y, t, r, ch.surface.error(y, r)]
            s = ch.surface.value_at(env)
            if ch.gain_rules:
                self._update_gains(ch, [*env, s])
            ff = ch.feedforward(env) if ch.feedforward is not None else 0.0
            ds = ch.derivative(env) if ch.derivative is not None else ch.ds
            if ch.differentiator is not None and not math.isfinite(ch.ds):
                ch.differentiator.reset(s)   # a standby controller's differentiator starts here
            y_law, dy_law = ch.direction * s, ch.direction * ds
            if dynamic:
                ch.integrator = float(u) - ff
                ch.law.takeover(0.0, y_law, dy_law)
            elif t_f > 0:
                ch.u_hat = float(u) - ff
                ch.law.takeover(0.0, y_law, dy_law)
            else:
                ch.law.takeover(float(u) - ff, y_law, dy_law)

    def reset(self) -> None:
        """Back to the start: laws reset, integrators at ``initial_command`` (per run in a batch;
        ``equivalent_control_time`` is zero in every run of a batch or in none)."""
        equivalent = bool(np.all(self._output.equivalent_control_time > 0))
        for ch in self._channels:
            start = ch.start
            ch.law.reset()
            if ch.differentiator is not None:
                ch.differentiator.reset()
            ch.ds = math.nan
            ch.integrator = _own(start) if start is not None else 0.0
            ch.u_hat = _own(start) if start is not None and equivalent else 0.0
            if start is not None and self._output.form == 'direct' and not equivalent:
                ch.law.takeover(_own(start), 0.0, 0.0)   # e.g. super-twisting's integrator at u(0)

    def internal(self) -> dict[str, float]:
        """Internal states by name (prefixed ``<tracked output>.`` with several channels)."""
        out: dict[str, float] = {}
        multi = self.channels > 1
        for ch in self._channels:
            prefix = f'{ch.surface.tracked}.' if multi else ''
            out.update({prefix + n: v for n, v in zip(ch.law.internal_names, ch.law.internal())})
            if self._output.form == 'dynamic':
                out[prefix + 'integrator'] = ch.integrator
            elif self._output.equivalent_control_time > 0:
                out[prefix + 'u_hat'] = ch.u_hat
            out.update({prefix + n: v for n, v in ch.gain_values.items()})
            if ch.law.needs_derivative:
                out[prefix + 'ds'] = ch.ds
        return out
