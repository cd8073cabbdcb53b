"""A run as arrays: what the plant, the controllers and the commands did, step by step.

Read from a bag with :mod:`hosm_ros.bag.reader` (so from the bag's own definitions), for
metrics, plots and export. Time is sim time in seconds, from the messages' header stamps.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hosm_ros.bag.reader import BagInfo, info, messages
from hosm_ros.bag.writer import BagError

PLANT_STATE = 'hosm_msgs/msg/PlantState'
CONTROL_COMMAND = 'hosm_msgs/msg/ControlCommand'
CONTROLLER_STATUS = 'hosm_msgs/msg/ControllerStatus'
SUPERVISOR_STATUS = 'hosm_msgs/msg/SupervisorStatus'
SUPERVISOR_EVENT = 'hosm_msgs/msg/SupervisorEvent'
PARAMETER_EVENT = 'rcl_interfaces/msg/ParameterEvent'
EVENT_KINDS = ('request', 'refused', 'switch', 'fault', 'recovered')


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


@dataclass
class PlantTrace:
    topic: str
    plant: str
    t: np.ndarray
    step: np.ndarray
    output_names: tuple[str, ...]
    output: np.ndarray          # steps x outputs
    input_names: tuple[str, ...]
    applied: np.ndarray         # input applied over the period that ended at this step
    state_names: tuple[str, ...]
    state: np.ndarray
    counters: np.ndarray        # steps x (commands missed, late, rejected)
    mode: str = ''              # lockstep | realtime, as the plant said
    #: wall-clock seconds each state was published after it was due; NaN where the bag's
    #: PlantState has no such field (recorded before it was added)
    lateness: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass
class ControllerTrace:
    topic: str
    name: str
    algorithm: str
    t: np.ndarray
    step: np.ndarray
    active: np.ndarray
    reference: np.ndarray       # steps x channels
    error: np.ndarray
    s: np.ndarray
    command: np.ndarray
    channels: tuple[str, ...] = ()   # the output each channel tracks

    def channel_label(self, i: int) -> str:
        return self.channels[i] if i < len(self.channels) else f'channel {i}'


    def active_segments(self) -> list[slice]:
        """Maximal runs of samples with this controller active and the same set point.

        A set point is a constant reference (every channel), or a ramp: a reference that moves
        on every sample (``reference_interpolation: linear``) is one segment, not one per step.
        """
        n = len(self.reference)
        if not n:
            return []
        r = np.asarray(self.reference, dtype=float).reshape(n, -1)
        active = np.asarray(self.active, dtype=bool)
        changes = np.any(r[1:] != r[:-1], axis=1)         # changes[i]: sample i + 1's reference is not i's
        moving = np.zeros(n, dtype=bool)                   # on a ramp: it moves to the next sample and from the last
        moving[:-1] = changes & np.concatenate(([True], changes[:-1]))
        # a segment starts where being active, being on a ramp or (off ramps) the set point changes
        new = (active[1:] != active[:-1]) | (moving[1:] != moving[:-1]) | (~moving[1:] & ~moving[:-1] & changes)
        starts = np.concatenate(([0], np.flatnonzero(new) + 1))
        ends = np.concatenate((starts[1:], [n]))
        return [slice(int(a), int(b)) for a, b in zip(starts, ends) if active[a]]

    def is_ramp(self, segment: slice) -> bool:
        ref = self.reference[segment]
        return len(ref) > 1 and bool(np.any(ref[-1] != ref[0]))


@dataclass
class Event:
    t: float
    text: str
    kind: str = ''            # request | refused | switch | fault | recovered (from the events topic)
    step: int = -1            # the effective step
    source: str = ''
    from_controller: str = ''
    to_controller: str = ''
    bumpless: bool = False
    bump: float = float('nan')
    reason: str = ''


@dataclass
class Run:
    path: Path
    plant: PlantTrace | None
    controllers: dict[str, ControllerTrace]
    commands: dict[int, np.ndarray] = field(default_factory=dict)   # step -> commanded input
    events: list[Event] = field(default_factory=list)
    custom_data: dict[str, str] = field(default_factory=dict)
    types: dict[str, tuple[str, ...]] = field(default_factory=dict)   # message type -> its topics in the bag
    #: node name (no leading slash) -> its parameters as /parameter_events told them, latest value
    parameters: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def dt(self) -> float:
        """The sample time: the plant's step, else the controllers' (a bag without plant state)."""
        times = [self.plant.t] if self.plant is not None else []
        times += [c.t for c in self.controllers.values()]
        steps = [np.diff(t) for t in times if len(t) >= 2]
        return float(np.median(steps[0])) if steps else float('nan')


class NoRunData(BagError):
    """A readable bag that holds none of what a verb needs (no plant state, no controller status)."""


def require_plant(run: Run, what: str) -> PlantTrace:
    """The run's plant trace, or a clear :class:`NoRunData` saying why there is ``nothing to <what>``."""
    if run.plant is not None and len(run.plant.t):
        return run.plant
    if PLANT_STATE in run.types:
        msg = (f'no message on {", ".join(run.types[PLANT_STATE])} in {run.path} (the run stopped before '
               f'step 0): nothing to {what}')
    else:
        msg = f'no plant state ({PLANT_STATE}) in {run.path}: nothing to {what}{_holds(run)}'
    raise NoRunData(msg)


def require_controllers(run: Run, what: str) -> dict[str, ControllerTrace]:
    """The run's controller traces, or a clear :class:`NoRunData` saying why there is ``nothing to <what>``."""
    if run.controllers:
        return run.controllers
    if CONTROLLER_STATUS in run.types:
        msg = (f'no message on {", ".join(run.types[CONTROLLER_STATUS])} in {run.path} (the run stopped before '
               f'step 0): nothing to {what}')
    else:
        msg = f'no controller status ({CONTROLLER_STATUS}) in {run.path}: nothing to {what}{_holds(run)}'
    raise NoRunData(msg)


def _holds(run: Run) -> str:
    if not run.types:
        return ' (the bag holds no topic)'
    names = sorted(name for names in run.types.values() for name in names)
    return f' (it holds {", ".join(names)})'


def load(path: str | Path, progress: Callable[[int, int], None] | None = None) -> Run:
    """Read a run; ``progress(done, total)`` is called while messages are read."""
    bag = info(path)
    by_type: dict[str, list[str]] = {}
    for t in bag.topics:
        by_type.setdefault(t.msgtype, []).append(t.name)
    wanted = [n for ty in (PLANT_STATE, CONTROL_COMMAND, CONTROLLER_STATUS, SUPERVISOR_STATUS, SUPERVISOR_EVENT,
                           PARAMETER_EVENT)
              for n in by_type.get(ty, [])]
    total = sum(t.count for t in bag.topics if t.name in wanted)
    plant_rows: list = []
    status_rows: dict[str, list] = {}
    commands: dict[int, np.ndarray] = {}
    events: list[Event] = []
    last_event = ''
    state_topics = set(by_type.get(PLANT_STATE, []))
    status_topics = set(by_type.get(CONTROLLER_STATUS, []))
    # what the plant was sent: /plant/command (supervised controllers publish their own topics)
    command_topics = set(by_type.get(CONTROL_COMMAND, []))
    command_topics = {t for t in command_topics if t.endswith('plant/command')} or command_topics
    event_topics = set(by_type.get(SUPERVISOR_EVENT, []))
    supervisor_topics = set(by_type.get(SUPERVISOR_STATUS, []))
    parameter_topics = set(by_type.get(PARAMETER_EVENT, []))
    parameters: dict[str, dict[str, Any]] = {}
    structured = bool(event_topics)
    for i, (topic, _, msg) in enumerate(messages(path, wanted)):
        if progress and i % 2000 == 0:
            progress(i, total)
        if topic in state_topics:
            plant_rows.append((topic, msg))
        elif topic in status_topics:
            status_rows.setdefault(topic, []).append(msg)
        elif topic in command_topics:
            commands[int(msg.step)] = np.asarray(msg.input, dtype=float)
        elif topic in event_topics:
            events.append(_event(msg))
        elif topic in parameter_topics:
            _take_parameters(parameters, msg)
        elif topic in supervisor_topics and not structured and msg.last_event and msg.last_event != last_event:
            # bags from before the events topic: the switches are read off the latched status
            last_event = msg.last_event
            events.append(Event(_seconds(msg.header.stamp), msg.last_event))
    if progress:
        progress(total, total)
    return Run(Path(path), _plant(plant_rows), _controllers(status_rows), commands, events, bag.custom_data,
               {ty: tuple(names) for ty, names in by_type.items()}, parameters)


def supervisor_events(path: str | Path, bag: BagInfo | None = None) -> list[Event]:
    """The supervisor's events of a run, reading only the topics that hold them.

    With MCAP storage only the chunks that hold those topics are opened, so this is quick on
    a bag of any length (``hosm bag info``). Bags from before the events topic have them read
    off the latched status.
    """
    bag = bag or info(path)
    event_topics = [t.name for t in bag.topics if t.msgtype == SUPERVISOR_EVENT]
    if event_topics:
        return [_event(msg) for _, _, msg in messages(path, event_topics)]
    events, last = [], ''
    for _, _, msg in messages(path, [t.name for t in bag.topics if t.msgtype == SUPERVISOR_STATUS]):
        if msg.last_event and msg.last_event != last:
            last = msg.last_event
            events.append(Event(_seconds(msg.header.stamp), msg.last_event))
    return events


#: ParameterValue.type -> the field that holds the value (rcl_interfaces/msg/ParameterType).
_PARAMETER_FIELDS = {1: 'bool_value', 2: 'integer_value', 3: 'double_value', 4: 'string_value',
                     5: 'byte_array_value', 6: 'bool_array_value', 7: 'integer_array_value',
                     8: 'double_array_value', 9: 'string_array_value'}


def _take_parameters(parameters: dict[str, dict[str, Any]], msg: Any) -> None:
    """Fold one ParameterEvent into ``parameters`` (node -> name -> value)."""
    node = parameters.setdefault(msg.node.lstrip('/'), {})
    for p in [*msg.new_parameters, *msg.changed_parameters]:
        name = _PARAMETER_FIELDS.get(int(p.value.type))
        if name is not None:
            value = getattr(p.value, name)
            node[p.name] = list(value) if not isinstance(value, (str, bool, int, float)) else value
    for p in msg.deleted_parameters:
        node.pop(p.name, None)


def _event(msg: Any) -> Event:
    kind = EVENT_KINDS[msg.kind] if msg.kind < len(EVENT_KINDS) else str(msg.kind)
    t = _seconds(msg.header.stamp)
    if kind == 'switch':
        text = (f'{msg.from_controller or "-"} -> {msg.to_controller} ({msg.source}, '
                f'{"bumpless" if msg.bumpless else "not bumpless"}, bump {msg.bump:.3g})')
    elif kind == 'fault':
        text = f'fault: {msg.from_controller}: {msg.reason}'
    else:
        text = f'{kind}: {msg.to_controller} {msg.reason}'.strip()
    return Event(t, text, kind, int(msg.effective_step), msg.source, msg.from_controller, msg.to_controller,
                 bool(msg.bumpless), float(msg.bump), msg.reason)


def _plant(rows: list) -> PlantTrace | None:
    if not rows:
        return None
    topics = {topic for topic, _ in rows}
    if len(topics) > 1:
        msg = f'several plant state topics ({", ".join(sorted(topics))}); one plant per run'
        raise BagError(msg)
    msgs = [m for _, m in rows]
    first = msgs[0]
    return PlantTrace(
        rows[0][0], first.plant, np.array([_seconds(m.header.stamp) for m in msgs]),
        np.array([m.step for m in msgs], dtype=np.int64), tuple(first.output_names),
        np.array([m.output for m in msgs], dtype=float), tuple(first.input_names),
        np.array([m.input for m in msgs], dtype=float), tuple(first.state_names),
        np.array([m.state for m in msgs], dtype=float),
        np.array([(m.commands_missed, m.commands_late, m.commands_rejected) for m in msgs], dtype=np.int64),
        first.mode, np.array([getattr(m, 'lateness', np.nan) for m in msgs], dtype=float))


def _controllers(rows: dict[str, list]) -> dict[str, ControllerTrace]:
    out = {}
    for topic, msgs in rows.items():
        first = msgs[0]
        out[first.controller] = ControllerTrace(
            topic, first.controller, first.algorithm, np.array([_seconds(m.header.stamp) for m in msgs]),
            np.array([m.step for m in msgs], dtype=np.int64), np.array([m.active for m in msgs], dtype=bool),
            np.array([m.reference for m in msgs], dtype=float), np.array([m.error for m in msgs], dtype=float),
            np.array([m.sliding_variable for m in msgs], dtype=float),
            np.array([m.command for m in msgs], dtype=float), tuple(getattr(first, 'channels', ()) or ()))
    return out


@dataclass(frozen=True)
class Units:
    """Units of a run's signals, from the plant model's own data (``output_units``, ...).

    ``unit(name)`` is '' for a name the model does not know (a bag of a model this version
    does not have); '1' marks a dimensionless signal.
    """

    outputs: dict[str, str] = field(default_factory=dict)
    inputs: dict[str, str] = field(default_factory=dict)
    time: str = 's'

    def output(self, name: str) -> str:
        return self.outputs.get(name, '')

    def input(self, name: str) -> str:
        return self.inputs.get(name, '')


def units(run: Run) -> Units:
    """The units of ``run``'s plant signals.

    The model is built with the parameters its controllers mirror (``plant.*`` in the bag's
    /parameter_events), so that a mode that renames inputs (the tank rig's digits) gets its
    own units; without them, the model's defaults.
    """
    from plant_sim import MODELS
    from plant_sim.schema import Schema, SchemaError
    name = run.plant.plant if run.plant is not None else ''
    if name not in MODELS:
        return Units()
    model_type, params_type = MODELS[name]
    mirrored = next((p for p in run.parameters.values() if p.get('plant_model') == name), {})
    values = {k.removeprefix('plant.'): v for k, v in mirrored.items() if k.startswith('plant.')}
    values = values or launched_parameters(run, run.custom_data.get('plant', ''))
    try:
        model = model_type(Schema.from_dataclass(params_type).build(params_type, values))
    except (SchemaError, TypeError, ValueError):
        model = model_type(params_type())
    return Units(dict(zip(model.output_names, model.output_units)), dict(zip(model.input_names, model.input_units)),
                 model.time_unit)


def surfaces(run: Run, controller: str) -> tuple[str, ...]:
    """The sliding surface of each channel of ``controller`` (its ``surfaces`` parameter), or ().

    From the bag's /parameter_events, else the parameters the launcher recorded in the bag's
    custom data; a bag with neither (a recorder that joined late, an older launcher) asks the
    scenario the bag names (custom data ``scenario``), as its files are now.
    """
    value = (run.parameters.get(controller, {}).get('surfaces') or launched_parameters(run, controller).get('surfaces')
             or _scenario_parameter(run, controller, 'surfaces'))
    return tuple(str(v) for v in value) if isinstance(value, (list, tuple)) else ()


def launched_parameters(run: Run, node: str) -> dict[str, Any]:
    """The parameters the launcher gave ``node``, as the bag's custom data keeps them
    (``parameters.<node>``: JSON); {} for a bag without them."""
    import json
    text = run.custom_data.get(f'parameters.{node}', '') if node else ''
    try:
        values = json.loads(text) if text else {}
    except ValueError:
        return {}
    return values if isinstance(values, dict) else {}


def _scenario_parameter(run: Run, node: str, name: str) -> Any:
    """Parameter ``name`` of ``node`` in the installed scenario the run names, or None."""
    scenario_name = run.custom_data.get('scenario', '')
    if not scenario_name:
        return None
    try:
        from ament_index_python.packages import get_package_share_directory

        from hosm_ros import scenario
        from hosm_ros.environment import ensure_ament_prefix
        ensure_ament_prefix()
        params = Path(get_package_share_directory('hosm_ros')) / 'params'
        spec = scenario.load(scenario.find(scenario_name, params), params)
    except Exception:       # noqa: BLE001 - any failure: the bag alone has to do
        return None
    for n in spec.nodes:
        if n.name == node:
            return {**n.file_parameters(), **n.parameters}.get(name)
    return None


def surface_unit(surface: str, tracked: str, output_units: dict[str, str]) -> str:
    """The unit of ``s = surface``: that of the outputs it names when they share one (``5*e + omega``
    has omega's: the coefficient of ``e`` carries the rest), that of the tracked output when it is
    a linear function of ``e`` alone (``e``, ``2*e``); '' when it cannot be told."""
    from hosm_ros.control.expressions import Expression, ExpressionError, free_names
    from hosm_ros.control.sliding import SURFACE_VARIABLES
    named = free_names(surface) - set(SURFACE_VARIABLES)
    found = {output_units.get(n, '') for n in named}
    if named:
        return found.pop() if len(found) == 1 else ''
    try:
        s = Expression(surface, SURFACE_VARIABLES)
    except ExpressionError:
        return ''
    one, two, zero = s([0.0, 0.0, 1.0]), s([0.0, 0.0, 2.0]), s([0.0, 0.0, 0.0])
    linear = (all(np.isfinite([one, two, zero])) and zero == 0.0 and one != 0.0
              and abs(two - 2 * one) <= 1e-12 * abs(one))
    return output_units.get(tracked, '') if linear else ''
