"""Plant node: a ``plant_sim`` model stepped in lockstep with its controller, or in real time.

Publishes ``plant/state`` (hosm_msgs/PlantState) and ``/clock``, and, while somebody listens,
``plant/signals``: the same state as the model's own message, each signal a field
(hosm_msgs/<Model>Signals, see ``plant_sim.signals``), for viewers that plot by name; subscribes to
``plant/command`` (hosm_msgs/ControlCommand, one entry per model input). Parameters: the node
settings below, the model's parameters (``plant_sim``'s dataclass for the model) and the
simulation settings, all validated. Each disturbance input ``d`` (``load_torque``, ``leak1``,
``road``, ...) has three live parameters: its value ``d`` and a schedule ``d_times`` /
``d_values`` (from sim time ``d_times[i]`` on, ``d_values[i]``; before the first time, ``d``),
so a scenario file scripts an experiment; a change takes effect at the next step. A
disturbance with named levels (a road surface) takes the level names.

The run ends at ``duration`` or when the model says so (a vehicle that has stopped).

A plant belongs to one run (``run_id``, stamped on every state) and takes commands of that
run only; foreign commands, a second plant on ``plant/state`` or a second commander on
``plant/command`` are reported loudly (see ``hosm_ros.runs``). Subscribers are waited for
before step 0 only, for at most ``start_timeout``; once running nothing an observer does
(a recorder dying, a viewer leaving) holds the loop. A lockstep run whose awaited command
does not come within ``stall_timeout`` ends with that reason (exit code 3).

- ``lockstep``: state k is published, and step k is integrated only when the command for
  step k has arrived. Reliable delivery makes a resend unnecessary except for a reader that
  joins late: an unanswered state is published again when a new state subscriber appears, or
  after ``resend_period``.
- ``realtime``: a wall-clock timer steps the plant every ``dt`` with the last command held;
  periods without a fresh command and commands that come too late are counted.
"""

from __future__ import annotations

import array
import dataclasses
import importlib
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock as ClockMsg

from hosm_msgs.msg import ControlCommand, PlantState
from hosm_ros.nodes.common import CLOCK_TOPIC, COMMAND_TOPIC, DATA_QOS, STATE_TOPIC, HosmNode, run
from hosm_ros.nodes.params import SchemaParameters
from hosm_ros.runs import ADVICE, RunFilter, new_run_id
from hosm_ros.scenario import PLANT_EXECUTABLES
from hosm_ros.startgate import StartGate
from plant_sim import MODELS, ModelError, Simulation, SimulationSettings
from plant_sim.disturbance import DisturbanceSchedule, disturbance_parameters
from plant_sim.schema import Schema, SchemaError, param
from plant_sim.signals import TOPIC as SIGNALS_TOPIC
from plant_sim.signals import fields as signal_fields
from plant_sim.signals import message_name


@dataclass(frozen=True)
class PlantNodeSettings:
    """How the plant node runs (not the physics)."""

    model: str = param('motor', doc='plant model', choices=tuple(MODELS), read_only=True)
    mode: str = param('lockstep', doc='lockstep: wait for each command; realtime: wall-clock steps',
                      choices=('lockstep', 'realtime'), read_only=True)
    duration: float = param(0.0, unit='s', doc='sim time after which the run ends (0: run until stopped)', min=0.0)
    required_subscribers: int = param(1, doc='state subscribers to wait for before step 0', min=0)
    required_readers: tuple[str, ...] = param([], doc='nodes that must listen on plant/state before step 0, by '
                                              'name (a viewer that listens cannot stand in for the recorder)')
    required_signal_readers: tuple[str, ...] = param([], doc='nodes that must listen on plant/signals before '
                                                     'step 0, by name (the recorder)')
    required_clock_subscribers: int = param(0, doc='/clock subscribers to wait for before step 0', min=0)
    initial_state: tuple[float, ...] = param([], doc='x(0) (empty: the model\'s documented start)', read_only=True)
    resend_period: float = param(5.0, unit='s (wall)', doc='lockstep: publish an unanswered state again after '
                                 'this (or at once when a new subscriber appears)', min=0.0, min_exclusive=True)
    progress_period: float = param(0.0, unit='s (wall)', doc='log how far the run is this often (sim time, '
                                   'steps/s, time to go); 0: never (hosm launch sets 5 on a terminal)', min=0.0)
    run_id: str = param('', doc='the run this plant belongs to, stamped on every state; commands of another '
                        'run are refused (empty: a new unique id)', read_only=True)
    start_timeout: float = param(30.0, unit='s (wall)', doc='wait at most this long for the required '
                                 'subscribers before step 0, then start with a warning (0: wait for ever)',
                                 min=0.0, max=3600.0)
    stall_timeout: float = param(20.0, unit='s (wall)', doc='lockstep (and realtime before its first command): '
                                 'end the run when the awaited command has not come for this long, for step 0 '
                                 'this plus start_timeout (0: never)', min=0.0, max=86400.0)


NODE_SCHEMA = Schema.from_dataclass(PlantNodeSettings)
#: Wall-clock seconds the plant waits for every reader to acknowledge its final state (Fast
#: DDS acknowledges on its heartbeat, every 3 s by default, so this is a bound, not a wait for
#: the ack), then stays up briefly for readers that matched late.
ACK_TIMEOUT = 0.5
LINGER = 0.25
SIM_SCHEMA = Schema.from_dataclass(SimulationSettings)


def stamp(k: int, dt: float) -> Time:
    ns = round(k * dt * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _doubles(values: np.ndarray) -> array.array:
    """float64[] fields take an array('d') without checking element by element."""
    return array.array('d', np.asarray(values, dtype=np.float64).tobytes())


class PlantNode(HosmNode):
    def __init__(self, default_model: str = 'motor', node_name: str = 'plant', **kwargs: Any):
        super().__init__(node_name, **kwargs)
        node = SchemaParameters(self, NODE_SCHEMA, self._settings_changed, defaults={'model': default_model})
        self.settings = NODE_SCHEMA.build(PlantNodeSettings, node.values)
        model_type, params_type = MODELS[self.settings.model]
        model_schema = Schema.from_dataclass(params_type)
        disturbance_schema = disturbance_parameters(model_type)
        names = [set(s.specs) for s in (NODE_SCHEMA, SIM_SCHEMA, model_schema, disturbance_schema)]
        if sum(map(len, names)) != len(set().union(*names)):
            msg = f'parameter names of model {self.settings.model} clash with the node\'s'
            raise SchemaError(msg)
        self._model_params = SchemaParameters(self, model_schema, self._model_changed)
        outputs = model_type.output_names
        self._sim_params = SchemaParameters(self, SIM_SCHEMA, self._sim_changed, extra_check=lambda values: [
            f'noise_std needs one entry per output ({", ".join(outputs)}) or none'
            for std in [values['noise_std']] if std and len(std) != len(outputs)])
        self._disturbances = SchemaParameters(self, disturbance_schema, self._disturbance_changed)
        self._schedule = DisturbanceSchedule(model_type, self._disturbances.values)
        model = model_type(model_schema.build(params_type, self._model_params.values))
        sim_settings = SIM_SCHEMA.build(SimulationSettings, self._sim_params.values)
        x0 = self.settings.initial_state or None
        try:
            self.sim = Simulation(model, sim_settings, x0)
        except ModelError as exc:
            raise ValueError(str(exc)) from exc
        self.sim.d = self._schedule.at(0.0)
        self._names = (list(model.state_names), list(model.output_names), list(model.input_names),
                       list(model.disturbance_names))
        self._params_type = params_type
        self.run_id = self.settings.run_id or new_run_id(self.get_name())
        self._runs = RunFilter(self.run_id, 'command')
        self._model_schema = model_schema
        self.dt = sim_settings.dt

        self._state_pub = self.create_publisher(PlantState, STATE_TOPIC, DATA_QOS)
        # the same state by name, for viewers (published only while somebody listens)
        signals_type = getattr(importlib.import_module('hosm_msgs.msg'), message_name(self.settings.model))
        self._signals_pub = self.create_publisher(signals_type, SIGNALS_TOPIC, DATA_QOS)
        self._signals = signals_type()
        self._signal_fields = signal_fields(model_type)
        self._clock_pub = self.create_publisher(ClockMsg, CLOCK_TOPIC, DATA_QOS)
        self.create_subscription(ControlCommand, COMMAND_TOPIC, self._on_command, DATA_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.started = False
        self.missed = self.late = self.rejected = 0
        self._last_publish = 0.0
        self._readers_at_publish = 0
        self._finished_at: float | None = None
        self._held_u = self.sim.u
        self._held_step = -1
        self._clock_start: float | None = None
        self._awaiting_since = time.monotonic()
        self._gate = StartGate({}, self._awaiting_since)
        self._progress_at, self._progress_step = 0.0, 0
        self._ending = ''
        self._graph_checked_at = 0.0
        self._graph_reported: set[str] = set()
        if self.settings.mode == 'lockstep':
            self.create_timer(0.02, self._lockstep_tick, clock=steady)
        else:
            self.create_timer(self.dt, self._realtime_tick, clock=steady)
        self.get_logger().info(
            f'{model.name} plant, {self.settings.mode}, dt={self.dt:g} s, run {self.run_id}, '
            f'waiting for {self.settings.required_subscribers} subscriber(s)'
            + (f' ({", ".join(self.settings.required_readers)})' if self.settings.required_readers else ''))

    # -- parameters -------------------------------------------------------------------
    def _settings_changed(self, changes: dict[str, Any]) -> None:
        self.settings = dataclasses.replace(self.settings, **changes)

    def _model_changed(self, changes: dict[str, Any]) -> None:
        params = self._model_schema.build(self._params_type, self._model_params.values)
        self.sim.model = type(self.sim.model)(params)

    def _sim_changed(self, changes: dict[str, Any]) -> None:
        self.sim.configure(SIM_SCHEMA.build(SimulationSettings, self._sim_params.values))

    def _disturbance_changed(self, changes: dict[str, Any]) -> None:
        self._schedule = DisturbanceSchedule(type(self.sim.model), self._disturbances.values)

    # -- stepping ---------------------------------------------------------------------
    def _ready(self) -> bool:
        """Before step 0: every required subscriber listens, or ``start_timeout`` has passed."""
        s, state, clock = self.settings, self._state_pub.topic_name, self._clock_pub.topic_name
        signals = self._signals_pub.topic_name
        self._gate.required = {state: s.required_subscribers, clock: s.required_clock_subscribers,
                               signals: len(s.required_signal_readers)}
        self._gate.readers = {state: s.required_readers, signals: s.required_signal_readers}
        return self.gate_open(self._gate, {state: self._state_pub.get_subscription_count(),
                                           clock: self._clock_pub.get_subscription_count(),
                                           signals: self._signals_pub.get_subscription_count()}, s.start_timeout)

    def _check_graph(self) -> None:
        """Once a second: a second plant on plant/state or a second commander on plant/command
        means another run shares these topics. Say so loudly (once per node)."""
        now = time.monotonic()
        if now - self._graph_checked_at < 1.0:
            return
        self._graph_checked_at = now
        for topic, role in ((STATE_TOPIC, 'plant'), (COMMAND_TOPIC, 'commander')):
            name = self.resolve_topic_name(topic)
            nodes = [(i.node_namespace.rstrip('/') + '/' + i.node_name)
                     for i in self.get_publishers_info_by_topic(name)]
            if len(nodes) <= 1:
                continue
            key = f'{role}:{len(nodes)}'
            if key not in self._graph_reported:
                self._graph_reported.add(key)
                what = 'another plant publishes' if role == 'plant' else f'{len(nodes)} nodes publish commands'
                self.get_logger().error(f'{what} on {name} ({", ".join(sorted(nodes))}): two runs share this '
                                        f'domain; this plant takes only run {self.run_id}\'s commands: {ADVICE}')

    def _is_final(self) -> bool:
        if self._ending:
            return True
        d = self.settings.duration
        if d > 0 and self.sim.k * self.dt >= d - 1e-9 * self.dt:
            return True
        reason = self.sim.model.stop_reason(self.sim.x)
        if reason:
            self.get_logger().info(f'step {self.sim.k}: {reason}; the run ends')
        return reason is not None

    def _step(self, u: np.ndarray) -> None:
        """One period with ``u`` held and the disturbances in force over it."""
        self.sim.step(u, self._schedule.at(self.sim.t))

    def _publish_state(self) -> None:
        model, sim = self.sim.model, self.sim
        t = stamp(sim.k, self.dt)
        self._clock_pub.publish(ClockMsg(clock=t))
        msg = PlantState()
        msg.header.stamp = t
        msg.step = sim.k
        msg.plant = model.name
        msg.mode = self.settings.mode
        msg.run_id = self.run_id
        msg.final = self._is_final()
        msg.state_names, msg.output_names, msg.input_names, msg.disturbance_names = self._names
        msg.state, msg.output = _doubles(sim.x), _doubles(sim.measure())
        msg.input, msg.disturbance = _doubles(sim.u), _doubles(sim.d)
        msg.commands_missed, msg.commands_late, msg.commands_rejected = self.missed, self.late, self.rejected
        self._state_msg = msg
        self._state_pub.publish(msg)
        if self._signals_pub.get_subscription_count():
            self._publish_signals(msg)
        self._last_publish = self._awaiting_since = now = time.monotonic()
        self._readers_at_publish = self._state_pub.get_subscription_count()
        if msg.final:
            self._finish()
        elif self.settings.progress_period and now - self._progress_at >= self.settings.progress_period:
            self._log_progress(now)

    def _log_progress(self, now: float) -> None:
        """How far the run is: sim time (of the duration), the rate since the last report, time to go."""
        if self._progress_at:
            rate = (self.sim.k - self._progress_step) / (now - self._progress_at)
            duration, t = self.settings.duration, self.sim.t
            of = f' of {duration:g} s ({100 * t / duration:.0f} %)' if duration else ''
            to_go = (f', about {(duration - t) / self.dt / rate:.0f} s (wall) to go'
                     if duration and rate > 0 else '')
            self.get_logger().info(f'progress: t = {t:.4g} s{of}, step {self.sim.k}, {rate:.0f} steps/s{to_go}')
        self._progress_at, self._progress_step = now, self.sim.k

    def _publish_signals(self, state: PlantState) -> None:
        """``state`` on plant/signals, each signal a field of the model's message."""
        signals, groups = self._signals, {'state': state.state, 'output': state.output, 'input': state.input,
                                          'disturbance': state.disturbance}
        signals.header, signals.step, signals.run_id = state.header, state.step, state.run_id
        for field, group, index in self._signal_fields:
            setattr(signals, field, groups[group][index])
        self._signals_pub.publish(signals)

    def _finish(self) -> None:
        wall = time.monotonic() - self._started_at
        foreign = f', of other runs {self._runs.refused}' if self._runs.refused else ''
        (self.get_logger().error if self._ending else self.get_logger().info)(
            f'run {"ended" if self._ending else "complete"}: {self.sim.k} steps, t = {self.sim.t:g} s in '
            f'{wall:.3f} s wall clock ({self.sim.k / wall:.0f} steps/s); commands missed {self.missed}, '
            f'late {self.late}, rejected {self.rejected}{foreign}')
        timeout = Duration(seconds=ACK_TIMEOUT)
        for pub in (self._state_pub, self._signals_pub, self._clock_pub):
            pub.wait_for_all_acked(timeout)
        self._finished_at = time.monotonic()

    def _command_input(self, msg: ControlCommand) -> np.ndarray:
        """The input a command asks for, or the one in force if the command is unusable."""
        try:
            return self.sim.model.limit_input(np.asarray(msg.input, dtype=float))
        except ModelError as exc:
            self.rejected += 1
            self.get_logger().error(f'command for step {msg.step} refused ({exc}); holding {self.sim.u.tolist()}')
            return self.sim.u

    def _start(self) -> None:
        self.started = True
        self._started_at = time.monotonic()
        self._publish_state()

    def _linger(self) -> bool:
        """After the final state, keep the writers alive briefly so it reaches every reader."""
        if self._finished_at is not None and time.monotonic() - self._finished_at > LINGER:
            self.finished = True
        return self._finished_at is not None

    def _resend_unanswered(self) -> None:
        joined = self._state_pub.get_subscription_count() > self._readers_at_publish
        if joined or time.monotonic() - self._last_publish > self.settings.resend_period:
            self._state_pub.publish(self._state_msg)
            self._last_publish = time.monotonic()
            self._readers_at_publish = self._state_pub.get_subscription_count()

    def _stalled(self) -> bool:
        """The awaited command has not come within ``stall_timeout``: end the run, say why."""
        limit = self.settings.stall_timeout
        if self.sim.k == 0 and limit:
            # step 0: the controllers and the supervisor may still wait for their own observers
            # (their start_timeout) before they answer for the first time
            limit += self.settings.start_timeout
        if not limit or time.monotonic() - self._awaiting_since <= limit:
            return False
        self._ending = (f'stalled: no command for step {self.sim.k} within {limit:g} s (wall); the run ends '
                        f'(no controller of run {self.run_id} answers on this domain)')
        self.get_logger().error(self._ending)
        self.exit_code = 3
        self._publish_state()   # the same state again, final: readers and the bag see the end
        return True

    def _lockstep_tick(self) -> None:
        if self._linger():
            return
        if not self.started:
            if self._ready():
                self._start()
        elif not self._stalled():
            self._resend_unanswered()
        self._check_graph()

    def _on_command(self, msg: ControlCommand) -> None:
        if not self.started or self._finished_at is not None:
            return
        if not self._runs.accept(msg.run_id):
            if self._runs.report:
                self.get_logger().error(f'command for step {msg.step} from {msg.controller or "?"} refused: '
                                        f'{self._runs.report}')
            return
        if self.settings.mode == 'realtime':
            if self._clock_start is None:
                if msg.step != 0:
                    return
                # The loop is closed: real time starts now, with step 0 on time.
                self._clock_start = self._started_at = time.monotonic()
            elif msg.step < self.sim.k:
                self.late += 1
            self._held_u, self._held_step = self._command_input(msg), msg.step
            self._realtime_steps()
            return
        if msg.step != self.sim.k:
            return  # a duplicate answer to a state published again
        self._step(self._command_input(msg))
        self._publish_state()

    def _realtime_steps(self) -> None:
        """Integrate every period the wall clock has reached (late ticks skip none)."""
        now = time.monotonic()
        while self._finished_at is None and self._clock_start + self.sim.k * self.dt <= now:
            if self._held_step != self.sim.k:
                self.missed += 1
            self._step(self._held_u)
            self._publish_state()

    def _realtime_tick(self) -> None:
        if self._linger():
            return
        if not self.started:
            if self._ready():
                self._start()  # state 0; the clock starts with its command
        elif self._clock_start is None:
            if not self._stalled():
                self._resend_unanswered()
        else:
            self._realtime_steps()
        self._check_graph()


def _serve(executable: str, args: list[str] | None) -> int:
    return run(lambda: PlantNode(PLANT_EXECUTABLES[executable], executable), args)


def main(args: list[str] | None = None) -> int:
    """``plant``: any model of ``plant_sim.MODELS`` by its read-only ``model`` parameter."""
    return _serve('plant', args)


def motor_main(args: list[str] | None = None) -> int:
    return _serve('motor_plant', args)


def tanks_main(args: list[str] | None = None) -> int:
    return _serve('tanks_plant', args)


def engine_main(args: list[str] | None = None) -> int:
    return _serve('engine_plant', args)


def abs_main(args: list[str] | None = None) -> int:
    return _serve('abs_plant', args)
