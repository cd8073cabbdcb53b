"""What a sweep runs: ``--grid``, ``--vary``, ``--set`` parsed, drawn and checked before any run.

Syntax (``TARGET`` is ``NODE:PARAM``, or ``NODE:PARAM[i]`` for entry ``i`` of a vector
parameter such as a plant's ``initial_state`` or a controller's ``reference``):

- ``--grid TARGET=LO:HI:N``: ``N`` values from ``LO`` to ``HI``, both ends included
  (:func:`numpy.linspace`); ``--grid TARGET=V1,V2,...``: the listed values (``=V`` alone: one);
  ``--grid TARGET,TARGET,...=...``: one axis that gives its value to every target listed (the
  plant's and the law's ``dt`` together: ``motor_plant:dt,controller:dt=1e-3,5e-4``);
- ``--vary TARGET=uniform:LO:HI``, ``normal:MEAN:STD`` or ``loguniform:LO:HI``, with ``-n N``
  draws from ``--seed S``; an integer (the noise ``seed``) draws with ``integers:LO:HI``;
- ``--set NODE:PARAM=VALUE``: a fixed override, exactly as ``hosm launch --set`` takes it.

Decisions, with their reasons:

- A number written ``P%`` is the scenario's value ``v`` (its files with the ``--set``s) changed
  by ``P`` percent, ``v (1 + P/100)``: ``uniform:-20%:+20%`` is ``0.8 v`` to ``1.2 v`` (the
  issue's own example); a standard deviation written ``P%`` is ``P/100 |v|``.
- ``plant`` names the scenario's plant node and ``controller`` its controller when no node has
  that name (the issue writes ``plant:J``; the motor's node is ``motor_plant``); the table and
  its ``set`` column name the real nodes, so that ``hosm launch`` takes a row's ``set`` as it is.
- Runs are the grid's points in the order of the ``--grid`` options, the last one varying
  fastest, each with the same ``n`` draws (common random numbers: the difference between two
  points is not blurred by different draws); the draw index varies fastest of all.
- The draws come from one :func:`numpy.random.default_rng` seeded with ``--seed`` (default 0),
  ``n`` values per ``--vary`` option in the order given, before any run: the seed fixes them,
  the chunking and the workers do not. ``loguniform`` is ``exp`` of a uniform draw of ``log``.
- What may vary: any parameter of the plant's model, disturbances or simulation settings, its
  ``initial_state`` and ``duration``, the controller's law and channels, and its ``dt``; not a
  list of strings (``surfaces``: give it with ``--set``) nor a node setting that does not change
  the run (``mode``, timeouts). A vector parameter that is not per channel varies one entry at a
  time (``initial_state[1]``). A batch carries numbers per run (a ``double``, an entry of a
  ``double_array``, the noise ``seed``); any other parameter (``dt``, ``duration``, an
  integrator, a choice, a flag, an integer such as ``substeps``) *shapes* the runs: the runs
  that share its values are batched together (:attr:`Plan.shaping`, :func:`runner.chunks`), so
  the table is the same whichever kinds vary. A choice or string is swept with ``--grid`` as a
  list; a number given with ``%`` must be a double.
- ``--duration D`` is ``--set PLANT:duration=D``, as a plant node takes it, so a row's ``set``
  reproduces its run's length too.

Every run's values are checked by the schemas before any run (:meth:`Baseline.problems`: the
model's, the disturbances', the simulation's, the controller's :meth:`~hosm_ros.control.Controller.check`,
which knows e.g. ``lam > u0`` of Khan's law), and the first refused run is named with why.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import re
import shlex
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import yaml

from hosm_ros import offline
from hosm_ros import scenario as scenario_mod
from hosm_ros.cli import overrides as overrides_mod
from hosm_ros.cli.errors import did_you_mean
from plant_sim import MODELS, SimulationSettings
from plant_sim.disturbance import disturbance_parameters
from plant_sim.schema import ParamSpec, Schema, SchemaError

#: The distributions of ``--vary`` and their two numbers (``integers``: for an integer parameter).
DISTRIBUTIONS = {'uniform': ('LO', 'HI'), 'normal': ('MEAN', 'STD'), 'loguniform': ('LO', 'HI'),
                 'integers': ('LO', 'HI')}
#: Parameters that the runs of one batch share even though they are numbers: they step together.
FIXED_OVER_BATCH = ('dt', 'duration')
#: Kinds of parameter that a batch carries per run (numbers), and integers it carries too (the
#: noise seed: each run draws its own seed's noise).
VARYING_KINDS = ('double', 'double_array')
PER_RUN_INTEGERS = ('seed',)
#: Kinds that do not vary at all (a list of strings is given whole, with ``--set``).
FIXED_KINDS = ('string_array',)
#: Node settings that change the run, and so may vary: the rest (mode, timeouts) do not.
VARYING_NODE_SETTINGS = ('initial_state', 'duration', 'dt')
#: The supervisor's settings that change an offline run (not its time-outs and observers).
VARYING_SUPERVISOR_SETTINGS = ('controllers', 'active_controller', 'fallback_controller', 'bumpless', 'schedule_times',
                               'schedule_controllers', 'envelope', 'envelope_steps', 'envelope_fraction')

_TARGET = re.compile(r'(?P<node>[^:\s]+):(?P<name>[A-Za-z_][A-Za-z0-9_.]*)(\[(?P<index>\d+)\])?$')

Overrides = dict[str, dict[str, Any]]


class SpecError(ValueError):
    """A sweep specification that is malformed or that the scenario refuses (one line)."""


@dataclass(frozen=True)
class Number:
    """A number as written: absolute, or ``relative`` (``P%``: ``value`` is ``P``)."""

    value: float
    relative: bool = False

    def offset(self, base: float) -> float:
        """The number, or ``base (1 + P/100)`` for ``P%``."""
        return base * (1.0 + self.value / 100.0) if self.relative else self.value

    def scale(self, base: float) -> float:
        """The number, or ``P/100 |base|`` for ``P%`` (a spread)."""
        return abs(base) * self.value / 100.0 if self.relative else self.value


@dataclass(frozen=True)
class Target:
    """``node:name`` or ``node:name[index]`` (``node`` as resolved to the scenario's node)."""

    node: str
    name: str
    index: int | None = None

    @property
    def label(self) -> str:
        return f'{self.node}:{self.name}' + ('' if self.index is None else f'[{self.index}]')


@dataclass(frozen=True)
class Axis:
    """A ``--grid`` option: its targets (one, or several given the same value) and values."""

    targets: tuple[Target, ...]
    values: tuple[Any, ...]

    @property
    def target(self) -> Target:
        return self.targets[0]

    @property
    def label(self) -> str:
        return ','.join(t.label for t in self.targets)

    @property
    def numeric(self) -> bool:
        """Whether the values are numbers (an axis of numbers; else of names, in the order given)."""
        return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in self.values)


@dataclass(frozen=True)
class Draw:
    """A ``--vary`` option resolved to absolute numbers: ``law`` with ``a``, ``b``."""

    target: Target
    law: str
    a: float
    b: float

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        if self.law == 'integers':
            return rng.integers(int(self.a), int(self.b) + 1, n)
        if self.law == 'uniform':
            return rng.uniform(self.a, self.b, n)
        if self.law == 'normal':
            return rng.normal(self.a, self.b, n)
        return np.exp(rng.uniform(math.log(self.a), math.log(self.b), n))


@dataclass(frozen=True)
class RunSpec:
    """One run: its index, grid point and draw (-1: none), varied values and overrides."""

    index: int
    point: tuple[int, ...]
    draw: int
    values: tuple[Any, ...]
    overrides: Overrides

    @property
    def set_text(self) -> str:
        """The run's ``--set`` arguments at full precision, shell-quoted (``hosm launch`` takes them)."""
        return set_arguments(self.overrides)


@dataclass(frozen=True)
class Plan:
    """A checked sweep: the scenario, the fixed overrides, the axes, draws and runs."""

    scenario: str
    fixed: Overrides
    axes: tuple[Axis, ...]
    draws: tuple[Draw, ...]
    n: int
    seed: int
    runs: tuple[RunSpec, ...]
    tracked: tuple[str, ...] = ()       # the output each channel tracks
    state_names: tuple[str, ...] = ()   # the plant model's states
    shaping: tuple[int, ...] = ()       # the columns whose values shape a batch (runs differing there are apart)
    batched: bool = True                # the runs are batched (a supervised scenario: one simulate per run)

    @property
    def targets(self) -> tuple[Target, ...]:
        """The varied targets, one per column: the grid axes' (in order), then the draws'."""
        return tuple(t for a in self.axes for t in a.targets) + tuple(d.target for d in self.draws)

    @property
    def columns(self) -> tuple[str, ...]:
        """The varied parameters' column names, grid axes first."""
        return tuple(t.label for t in self.targets)

    def shape_of(self, run: RunSpec) -> tuple[Any, ...]:
        """The values of ``run`` that shape its batch (:attr:`shaping`): runs that share them
        may be stepped together."""
        return tuple(run.values[i] for i in self.shaping)

    def shaping_overrides(self, run: RunSpec) -> Overrides:
        """``run``'s overrides of the parameters that shape its batch (whole parameters)."""
        out: Overrides = {}
        for i in self.shaping:
            t = self.targets[i]
            out.setdefault(t.node, {})[t.name] = run.overrides[t.node][t.name]
        return out


def parse_number(text: str, what: str) -> Number:
    """``'0.3'`` or ``'-20%'`` as a :class:`Number`; refuses anything else with ``what`` in the line."""
    text = text.strip()
    relative = text.endswith('%')
    try:
        value = float(text[:-1] if relative else text)
    except ValueError:
        msg = f'{what}: {text!r} is not a number (or a number with %)'
        raise SpecError(msg) from None
    if not math.isfinite(value):
        msg = f'{what}: {text!r} is not finite'
        raise SpecError(msg)
    return Number(value, relative)


def split_option(option: str, item: str, form: str) -> tuple[str, str]:
    """``'NODE:PARAM=REST'`` -> ``('NODE:PARAM', 'REST')``; refuses a missing ``=``."""
    target, eq, rest = item.partition('=')
    if not eq or not target.strip() or not rest.strip():
        msg = f'{option} takes {form}, not {item!r}'
        raise SpecError(msg)
    return target.strip(), rest.strip()


def parse_target(option: str, text: str, scn: scenario_mod.Scenario) -> Target:
    """``NODE:PARAM[i]`` with ``plant`` / ``controller`` standing for the scenario's nodes."""
    match = _TARGET.match(text)
    if not match:
        msg = f'{option} {text!r}: a target is NODE:PARAM or NODE:PARAM[i] (an entry of a vector)'
        raise SpecError(msg)
    node = match['node']
    names = [n.name for n in scn.nodes]
    if node not in names:
        aliases = {'plant': [scn.plant.name], 'controller': [c.name for c in scn.controllers]}
        if len(aliases.get(node, ())) == 1:
            node = aliases[node][0]
        else:
            msg = (f'{option} {text!r}: scenario {scn.name} has no node {node!r}{did_you_mean(node, names)}; '
                   f'its nodes: {", ".join(names)}')
            raise SpecError(msg)
    index = match['index']
    return Target(node, match['name'], None if index is None else int(index))


def parse_grid(item: str, scn: scenario_mod.Scenario) -> tuple[tuple[Target, ...], list[str], int | None]:
    """``TARGET=LO:HI:N`` -> (targets, [LO, HI], N); ``TARGET=V1,V2`` -> (targets, values, None),
    the values as written (:func:`grid_values` reads them as the parameter's kind);
    ``TARGET,TARGET=...``: several targets on one axis."""
    form = 'NODE:PARAM=LO:HI:N or NODE:PARAM=V1,V2,...'
    text, rest = split_option('--grid', item, form)
    targets = tuple(parse_target('--grid', t.strip(), scn) for t in text.split(','))
    if ':' in rest:
        parts = rest.split(':')
        if len(parts) != 3:
            msg = f'--grid {item!r}: a range is LO:HI:N (three fields), not {rest!r}'
            raise SpecError(msg)
        try:
            n = int(parts[2])
        except ValueError:
            msg = f'--grid {item!r}: N must be a whole number of points, not {parts[2]!r}'
            raise SpecError(msg) from None
        if n <= 0:
            msg = f'--grid {item!r}: N must be at least 1, not {n}'
            raise SpecError(msg)
        return targets, [p.strip() for p in parts[:2]], n
    values = [p.strip() for p in rest.split(',') if p.strip()]
    if not values:
        msg = f'--grid {item!r}: no values'
        raise SpecError(msg)
    return targets, values, None


def _whole(number: Number, what: str) -> int:
    if number.relative or number.value != int(number.value):
        msg = f'{what}: an integer parameter takes whole numbers, not {number.value:g}{"%" if number.relative else ""}'
        raise SpecError(msg)
    return int(number.value)


def grid_values(item: str, kind: str, parts: Sequence[str], count: int | None, base: Callable[[], float]) -> tuple:
    """The values of a ``--grid`` axis as the kind of its parameter: numbers (``%`` of ``base()``,
    a range for doubles and integers, an integer range only where its points are whole), flags
    (``true``/``false``) or names (a choice, an integrator)."""
    what = f'--grid {item!r}'
    if kind in ('double', 'double_array'):
        numbers = [parse_number(p, what) for p in parts]
        v = base() if any(x.relative for x in numbers) else math.nan
        if count is None:
            return tuple(x.offset(v) for x in numbers)
        return tuple(float(x) for x in np.linspace(numbers[0].offset(v), numbers[1].offset(v), count))
    if kind == 'integer':
        ends = [_whole(parse_number(p, what), what) for p in parts]
        if count is None:
            return tuple(ends)
        points = np.linspace(ends[0], ends[1], count)
        if not np.all(points == np.round(points)):
            msg = f'{what}: {count} points from {ends[0]} to {ends[1]} are not whole numbers (an integer parameter)'
            raise SpecError(msg)
        return tuple(int(x) for x in points)
    if count is not None:
        msg = f'{what}: a range LO:HI:N is for numbers; list the values of a {kind}: V1,V2,...'
        raise SpecError(msg)
    if kind == 'bool':
        flags = [yaml.safe_load(p) for p in parts]
        if not all(isinstance(f, bool) for f in flags):
            msg = f'{what}: a flag takes true or false, not {", ".join(parts)}'
            raise SpecError(msg)
        return tuple(flags)
    return tuple(str(yaml.safe_load(p)) if p[:1] in '\'"' else p for p in parts)


def parse_vary(item: str, scn: scenario_mod.Scenario) -> tuple[Target, str, Number, Number]:
    """``TARGET=LAW:A:B`` -> (target, law, A, B)."""
    form = 'NODE:PARAM=uniform:LO:HI, normal:MEAN:STD or loguniform:LO:HI'
    text, rest = split_option('--vary', item, form)
    target = parse_target('--vary', text, scn)
    parts = rest.split(':')
    if parts[0] not in DISTRIBUTIONS:
        msg = (f'--vary {item!r}: no distribution {parts[0]!r}{did_you_mean(parts[0], DISTRIBUTIONS)}; '
               f'available: {", ".join(DISTRIBUTIONS)}')
        raise SpecError(msg)
    if len(parts) != 3:
        a, b = DISTRIBUTIONS[parts[0]]
        msg = f'--vary {item!r}: {parts[0]} takes {parts[0]}:{a}:{b}, not {rest!r}'
        raise SpecError(msg)
    return target, parts[0], parse_number(parts[1], f'--vary {item!r}'), parse_number(parts[2], f'--vary {item!r}')


def _picked(values: Mapping[str, Any], schema: Schema) -> dict[str, Any]:
    """``values`` of ``schema``'s parameters, on its defaults, as schema values."""
    picked = {k: (tuple(v) if isinstance(v, list) else v) for k, v in values.items() if k in schema.specs}
    return schema.coerce({**schema.defaults(), **picked})


class Baseline:
    """The scenario with the fixed ``--set``s: the specs and values of its parameters, and the
    checks of a run's overrides (the schemas the plant, the controllers and the supervisor are
    built with)."""

    def __init__(self, scn: scenario_mod.Scenario):
        from hosm_ros.nodes.controller import NODE_SCHEMA as CONTROLLER_NODE_SCHEMA
        from hosm_ros.nodes.plant import NODE_SCHEMA
        from hosm_ros.supervision import SUPERVISOR_SCHEMA
        from plant_sim.model import ModelError
        self.scenario = scn
        self.supervisor_name = scn.supervisor.name if scn.supervisor is not None else None
        try:
            if scn.supervisor is None:
                sim, controller, _ = offline.build(scn)
                self.controllers = {scn.controllers[0].name: controller}
                self.supervisor_values: dict[str, Any] = {}
            else:
                sim, self.controllers, settings, _ = offline.build_supervised(scn)
                self.supervisor_values = {f.name: getattr(settings, f.name) for f in dataclasses.fields(settings)}
        except (SchemaError, ModelError, scenario_mod.ScenarioError, ValueError) as exc:
            msg = f'scenario {scn.name} with these --set values cannot run: {exc}'
            raise SpecError(msg) from None
        self.supervisor_schema = SUPERVISOR_SCHEMA
        self.plant_name = scn.plant.name
        #: the first controller: a supervised run's figures are judged on its channels
        self.controller_name = next(iter(self.controllers))
        self.controller = self.controllers[self.controller_name]
        self.controller_values = {c.name: {**c.file_parameters(), **c.parameters} for c in scn.controllers}
        self.plant_values = {**scn.plant.file_parameters(), **scn.plant.parameters}
        model_type, params_type = MODELS[self._model_name()]
        self.plant_schemas = (Schema.from_dataclass(params_type), disturbance_parameters(model_type),
                              Schema.from_dataclass(SimulationSettings))
        self.node_schema = NODE_SCHEMA
        self.controller_node_schema = CONTROLLER_NODE_SCHEMA
        self.initial_state = tuple(float(v) for v in sim.x)
        self.state_names = tuple(sim.model.state_names)
        self.dt = float(sim.settings.dt)
        self.duration = float(scn.duration)
        self.model_type, self.params_type = model_type, params_type
        self.limits = sim.model.input_limits()
        self.tracked = tuple(self.controller.values['tracked_outputs'])
        others = {name: tuple(c.values['tracked_outputs']) for name, c in self.controllers.items()}
        if any(tracked != self.tracked for tracked in others.values()):
            msg = (f'scenario {scn.name}: its controllers track different outputs '
                   f'({", ".join(f"{n}: {list(t)}" for n, t in others.items())}); a sweep judges one set of channels')
            raise SpecError(msg)

    def _model_name(self) -> str:
        return str(self.plant_values.get('model') or scenario_mod.PLANT_EXECUTABLES[self.scenario.plant.executable])

    def _schemas(self, option: str, target: Target) -> tuple[list[Schema], Schema]:
        """The schemas of ``target``'s node that a run is built from, and its node settings'."""
        if target.node == self.plant_name:
            return [*self.plant_schemas, self.node_schema], self.node_schema
        if target.node in self.controllers:
            return [self.controllers[target.node].schema, self.controller_node_schema], self.controller_node_schema
        if target.node == self.supervisor_name:
            return [self.supervisor_schema], self.supervisor_schema
        msg = f'{option} {target.label}: only the plant, the controllers and the supervisor are run offline'
        raise SpecError(msg)

    def spec(self, option: str, target: Target) -> ParamSpec:
        """The schema entry of a varied target; refuses one that cannot vary (module docstring)."""
        schemas, settings = self._schemas(option, target)
        spec = next((s.specs[target.name] for s in schemas if target.name in s.specs), None)
        varying = VARYING_SUPERVISOR_SETTINGS if target.node == self.supervisor_name else VARYING_NODE_SETTINGS
        if spec is None or (spec.name in settings.specs and spec.name not in varying
                            and not any(spec.name in s.specs for s in schemas if s is not settings)):
            kind = 'a node setting' if spec is not None else 'not a model, simulation or law parameter'
            msg = f'{option} {target.label}: cannot vary over the runs ({kind}); the model\'s and the law\'s do'
            raise SpecError(msg)
        if spec.kind in FIXED_KINDS:
            msg = f'{option} {target.label}: {spec.name} is a list of strings: give it whole with --set'
            raise SpecError(msg)
        if spec.kind == 'double_array' and target.index is None and not spec.per_channel:
            msg = f'{option} {target.label}: {spec.name} is a vector: vary one entry, {target.label}[i]'
            raise SpecError(msg)
        if spec.kind != 'double_array' and target.index is not None:
            msg = f'{option} {target.label}: {spec.name} is not a vector, it has no entries'
            raise SpecError(msg)
        return spec

    def shapes(self, target: Target, spec: ParamSpec) -> bool:
        """Whether ``target`` shapes a batch (runs that differ in it are not stepped together)
        rather than being carried per run (module docstring): besides the kinds that are not
        numbers, ``dt`` and ``duration``, a controller's numbers that a batch shares
        (:data:`~hosm_ros.control.controller.SHARED_IN_BATCH`: the reference schedule's times,
        the differentiator's settings; :data:`~hosm_ros.control.controller.GIVEN_IN_EVERY_RUN`, the
        output stage's initial command and equivalent control)."""
        from hosm_ros.control.controller import GIVEN_IN_EVERY_RUN, SHARED_IN_BATCH
        if spec.name in FIXED_OVER_BATCH:
            return True
        if target.node in self.controllers and spec.name in (*SHARED_IN_BATCH, *GIVEN_IN_EVERY_RUN):
            return True
        per_run_integer = spec.name in PER_RUN_INTEGERS and target.node == self.plant_name
        return not (spec.kind in VARYING_KINDS or per_run_integer)

    def value(self, target: Target) -> Any:
        """The scenario's value of ``target``'s parameter (a float or a tuple of floats)."""
        if target.node in self.controllers:
            if target.name == 'dt':
                return float(self.controller_values[target.node].get('dt', self.dt))
            return self.controllers[target.node].values[target.name]
        if target.node == self.supervisor_name:
            return self.supervisor_values[target.name]
        if target.name == 'initial_state':
            return self.initial_state
        if target.name == 'duration':
            return self.duration
        for schema in self.plant_schemas:
            if target.name in schema.specs:
                return _picked(self.plant_values, schema)[target.name]
        raise KeyError(target.name)

    def entry(self, option: str, target: Target) -> float:
        """The scenario's number at ``target`` (the base of ``%``); refuses an index out of range."""
        value = self.value(target)
        if not isinstance(value, tuple):
            return float(value)
        if target.index is not None:
            if target.index >= len(value):
                msg = (f'{option} {target.label}: {target.name} has {len(value)} entries '
                       f'(0 to {len(value) - 1}) in scenario {self.scenario.name}')
                raise SpecError(msg)
            return float(value[target.index])
        if len(set(value)) > 1:
            msg = f'{option} {target.label}: {target.name} differs per channel {list(value)}: vary one entry, [i]'
            raise SpecError(msg)
        return float(value[0]) if value else math.nan

    def input_limits(self, overrides: Mapping[str, Mapping[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
        """The plant's input limits in a run with ``overrides`` (the run's own model)."""
        plant = overrides.get(self.plant_name, {})
        if not any(name in self.plant_schemas[0].specs for name in plant):
            return self.limits
        values = {**self.plant_values, **plant}
        return self.model_type(self.params_type(**_picked(values, self.plant_schemas[0]))).input_limits()

    def run_duration(self, overrides: Mapping[str, Mapping[str, Any]]) -> float:
        """A run's sim time: a plant ``duration`` override, else the scenario's."""
        return float(overrides.get(self.plant_name, {}).get('duration') or self.duration)

    def problems(self, overrides: Mapping[str, Mapping[str, Any]]) -> list[str]:
        """Why the plant or the controller would refuse a run with ``overrides`` (empty: none)."""
        reasons = []
        plant = overrides.get(self.plant_name, {})
        setpoints = None     # the run's own plant's set-point check, when its model or disturbances change
        if plant:
            values = {**self.plant_values, **plant}
            for schema in self.plant_schemas:
                reasons += schema.validate(_picked(values, schema))
            x0 = values.get('initial_state')
            if x0 and len(x0) != len(self.state_names):
                reasons.append(f'initial_state needs {len(self.state_names)} entries {self.state_names}')
            reasons += self._setting_problems(plant, self.node_schema, self.plant_values)
            if not reasons and any(k in self.plant_schemas[0].specs or k in self.plant_schemas[1].specs for k in plant):
                setpoints = self._setpoint_check(values)
        for name, controller in self.controllers.items():
            given = overrides.get(name, {})
            law = {k: v for k, v in given.items() if k not in self.controller_node_schema.specs}
            if law or setpoints is not None:
                own = controller.setpoint_problems
                if setpoints is not None:
                    controller.setpoint_problems = setpoints
                try:
                    found = controller.check(law)
                finally:
                    controller.setpoint_problems = own
                reasons += [f'{name}: {r}' if len(self.controllers) > 1 else r for r in found]
            reasons += self._setting_problems(given, self.controller_node_schema, self.controller_values[name])
        if self.supervisor_name is not None:
            reasons += self._setting_problems(overrides.get(self.supervisor_name, {}), self.supervisor_schema,
                                              self.supervisor_values, VARYING_SUPERVISOR_SETTINGS)
        return reasons

    def _setpoint_check(self, values: Mapping[str, Any]) -> Callable[[dict[str, float]], list[str]]:
        """The set-point check of a run whose plant has ``values``: its own model under its own
        disturbances at t = 0, as the batch checks each run (a plant constant can make a set
        point infeasible: the tanks' pipe, for one)."""
        from plant_sim.disturbance import DisturbanceSchedule
        model = self.model_type(self.params_type(**_picked(values, self.plant_schemas[0])))
        d_schema = self.plant_schemas[1]
        d0 = DisturbanceSchedule(self.model_type, {**d_schema.defaults(), **offline._pick(values, d_schema)}).at(0.0)
        return lambda sp: model.setpoint_problems(sp, d0)

    @staticmethod
    def _setting_problems(given: Mapping[str, Any], schema: Schema, values: Mapping[str, Any],
                          varying: Sequence[str] = VARYING_NODE_SETTINGS) -> list[str]:
        """What ``schema`` (a node's settings) says of the settings among ``given``."""
        settings = {k: v for k, v in given.items() if k in schema.specs and k in varying}
        if not settings:
            return []
        return schema.validate(_picked({**values, **settings}, schema))


def _fixed(scn: scenario_mod.Scenario, sets: Sequence[str], duration: float | None) -> Overrides:
    try:
        fixed = overrides_mod.parse(sets)
    except overrides_mod.OverrideError as exc:
        raise SpecError(str(exc)) from None
    if duration is not None:
        if not duration > 0 or not math.isfinite(duration):
            msg = f'--duration must be > 0 s, not {duration:g}'
            raise SpecError(msg)
        fixed.setdefault(scn.plant.name, {})['duration'] = float(duration)
    return fixed


def plan(scn: scenario_mod.Scenario, grids: Sequence[str] = (), varies: Sequence[str] = (),
         sets: Sequence[str] = (), n: int | None = None, seed: int = 0, duration: float | None = None) -> Plan:
    """The checked runs of a sweep of ``scn`` (see the module docstring); :class:`SpecError`
    with one line for the first problem, before anything runs."""
    if n is not None and n <= 0:
        msg = f'-n must be at least 1 draw, not {n}'
        raise SpecError(msg)
    if n is not None and not varies:
        msg = '-n draws need a --vary NODE:PARAM=LAW:A:B to draw'
        raise SpecError(msg)
    if varies and n is None:
        msg = '--vary needs -n N, the number of draws'
        raise SpecError(msg)
    fixed = _fixed(scn, sets, duration)
    grid_items = [parse_grid(item, scn) for item in grids]
    vary_items = [parse_vary(item, scn) for item in varies]
    targets = [t for g in grid_items for t in g[0]] + [v[0] for v in vary_items]
    labels = [t.label for t in targets]
    repeated = sorted({label for label in labels if labels.count(label) > 1})
    if repeated:
        msg = f'{", ".join(repeated)} is given more than once (one --grid or --vary per parameter)'
        raise SpecError(msg)
    try:
        overrides_mod.check(scn, fixed, recording=False)
    except overrides_mod.OverrideError as exc:
        raise SpecError(str(exc)) from None
    options = ['--grid'] * (len(targets) - len(vary_items)) + ['--vary'] * len(vary_items)
    for option, t in zip(options, targets):
        try:
            overrides_mod.check(scn, {**fixed, t.node: {**fixed.get(t.node, {}), t.name: None}}, recording=False)
        except overrides_mod.OverrideError as exc:
            raise SpecError(option + str(exc).removeprefix('--set')) from None
    base = Baseline(offline.with_overrides(scn, fixed))
    axes, kinds, shaping = [], [], []
    for (axis_targets, parts, count), item in zip(grid_items, grids):
        specs = [base.spec('--grid', t) for t in axis_targets]
        if len({_value_kind(sp) for sp in specs}) > 1:
            msg = (f'--grid {item!r}: the targets of one axis take the same kind of value, not '
                   f'{", ".join(f"{t.label} ({_value_kind(sp)})" for sp, t in zip(specs, axis_targets))}')
            raise SpecError(msg)
        kind = _value_kind(specs[0])
        values = grid_values(item, kind, parts, count, lambda t=axis_targets[0]: base.entry('--grid', t))
        axes.append(Axis(axis_targets, values))
        kinds += [kind] * len(axis_targets)
        shaping += [base.shapes(t, sp) for t, sp in zip(axis_targets, specs)]
    draws = []
    for (target, law, a, b), item in zip(vary_items, varies):
        sp = base.spec('--vary', target)
        kind = _value_kind(sp)
        _check_law(f'--vary {item}', law, kind, a, b)
        v = base.entry('--vary', target) if a.relative or b.relative else math.nan
        draw = Draw(target, law, a.offset(v), b.scale(v) if law == 'normal' else b.offset(v))
        _check_draw(f'--vary {item}', draw)
        draws.append(draw)
        kinds.append(kind)
        shaping.append(base.shapes(target, sp))
    for option, t in zip(options, targets):   # an index out of range is refused even without %
        if t.index is not None:
            base.entry(option, t)
    rng = np.random.default_rng(seed)
    drawn = [d.sample(rng, n) for d in draws] if draws else []
    runs = []
    for point in itertools.product(*(range(len(a.values)) for a in axes)):
        for k in range(n or 1):
            values = tuple(a.values[i] for a, i in zip(axes, point) for _ in a.targets)
            values += tuple(int(col[k]) if d.law == 'integers' else float(col[k]) for d, col in zip(draws, drawn))
            overrides = run_overrides(base, fixed, targets, values)
            runs.append(RunSpec(len(runs), point, k if draws else -1, values, overrides))
    check_runs(base, runs, labels)
    return Plan(scn.name, fixed, tuple(axes), tuple(draws), n or 0, seed, tuple(runs), base.tracked, base.state_names,
                tuple(i for i, shapes in enumerate(shaping) if shapes), offline.batch_problem(scn) is None)


def _value_kind(spec: ParamSpec) -> str:
    """The kind of one value of a target of ``spec``: a number for a vector's entry or a
    per-channel vector given one value (:meth:`Baseline.spec` refuses other vectors)."""
    return 'double' if spec.kind in VARYING_KINDS else spec.kind


def _check_law(option: str, law: str, kind: str, a: Number, b: Number) -> None:
    """A distribution that fits the parameter: ``integers`` (whole numbers) for an integer,
    the others for a double; a choice, flag or name is not drawn."""
    if kind not in ('double', 'integer'):
        msg = f'{option}: a {kind} is not drawn; list its values with --grid NODE:PARAM=V1,V2,...'
        raise SpecError(msg)
    if kind == 'integer' and law != 'integers':
        msg = f'{option}: an integer parameter draws with integers:LO:HI, not {law}'
        raise SpecError(msg)
    if kind == 'double' and law == 'integers':
        msg = f'{option}: integers:LO:HI draws an integer parameter; a number draws with uniform, normal or loguniform'
        raise SpecError(msg)
    if law == 'integers':
        _whole(a, option)
        _whole(b, option)


def _check_draw(option: str, d: Draw) -> None:
    if d.law == 'normal' and not d.b >= 0:
        msg = f'{option}: the standard deviation must be >= 0, not {d.b:g}'
        raise SpecError(msg)
    if d.law != 'normal' and not d.b >= d.a:
        msg = f'{option}: HI ({d.b:g}) must not be below LO ({d.a:g})'
        raise SpecError(msg)
    if d.law == 'loguniform' and not d.a > 0:
        msg = f'{option}: loguniform needs LO > 0, not {d.a:g}'
        raise SpecError(msg)


def run_overrides(base: Baseline, fixed: Overrides, targets: Sequence[Target], values: Sequence[Any]) -> Overrides:
    """The overrides of one run: the fixed ones, each target's value (an entry put into the
    scenario's vector, a whole vector as a list)."""
    out: Overrides = {node: dict(v) for node, v in fixed.items()}
    for target, value in zip(targets, values):
        node = out.setdefault(target.node, {})
        if target.index is None:
            node[target.name] = float(value) if isinstance(value, float) else value
        else:
            vector = list(node.get(target.name) or base.value(target))
            vector[target.index] = float(value)
            node[target.name] = [float(v) for v in vector]
    return out


def check_runs(base: Baseline, runs: Sequence[RunSpec], labels: Sequence[str]) -> None:
    """Refuse the sweep at the first run a schema refuses, naming it, its values and why."""
    bad = []
    for run in runs:
        reasons = base.problems(run.overrides)
        if reasons:
            bad.append((run, reasons))
    if bad:
        run, reasons = bad[0]
        shown = ', '.join(f'{label}={v:.6g}' if isinstance(v, float) else f'{label}={v}'
                          for label, v in zip(labels, run.values))
        more = f' (and {len(bad) - 1} more of the {len(runs)} runs)' if len(bad) > 1 else ''
        msg = f'run {run.index} ({shown or "the fixed --set values"}) is refused: {"; ".join(reasons)}{more}'
        raise SpecError(msg)


def value_text(value: Any) -> str:
    """``value`` as YAML reads it back exactly: floats at full precision (``repr``, with the
    ``.0`` YAML 1.1 needs to read ``1e-05`` as a float), lists in flow style."""
    if isinstance(value, float):
        if not math.isfinite(value):
            return '.nan' if math.isnan(value) else ('.inf' if value > 0 else '-.inf')
        text = repr(value)
        if 'e' in text and '.' not in text:
            mantissa, _, exponent = text.partition('e')
            text = f'{mantissa}.0e{exponent if exponent[0] in "+-" else "+" + exponent}'
        return text
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(value_text(v) for v in value) + ']'
    return _yaml_text(value) if isinstance(value, (str, int, bool)) or value is None else _dumped(value)


def _dumped(value: Any) -> str:
    return yaml.safe_dump(value, default_flow_style=True, width=math.inf).strip().removesuffix('...').strip()


#: The text of a string, whole number, bool or None, dumped once: every run of a sweep repeats
#: the fixed ones (a plant's integrator, its sub-steps), and a dump costs 0.17 ms.
_yaml_text = functools.lru_cache(maxsize=4096)(_dumped)


def set_arguments(overrides: Mapping[str, Mapping[str, Any]]) -> str:
    """``--set NODE:PARAM=VALUE ...`` for ``overrides``, shell-quoted, every value at full precision."""
    words = []
    for node, values in overrides.items():
        for name, value in values.items():
            words += ['--set', f'{node}:{name}={value_text(value)}']
    return shlex.join(words)


def parse_set_arguments(text: str) -> Overrides:
    """The overrides of a row's ``set`` column (the inverse of :func:`set_arguments`)."""
    words = shlex.split(text)
    if words[::2] != ['--set'] * (len(words) // 2) or len(words) % 2:
        msg = f'not a list of --set NODE:PARAM=VALUE: {text!r}'
        raise SpecError(msg)
    return overrides_mod.parse(words[1::2])
