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
- ``realtime``: the plant keeps the wall clock from the moment the command for step 0 arrives:
  state k is due at ``start + k dt`` on the monotonic clock (``start`` one period before that
  command came, so that state 1 is due at once), with the last command held. A stepping thread
  of the node's own sleeps until each due time (an absolute deadline, not a periodic rclpy
  timer: a 1 kHz rclpy timer here falls behind by whole periods, see bench/bench_realtime.py)
  and publishes; the step itself is integrated as soon as its command arrives (in the
  subscription's callback), so that at the due time only the publish is left. A period whose
  command has not arrived by its due time is integrated then with the last command held
  (``commands_missed``); a command that comes after its period has passed is counted
  (``commands_late``) and held from then on. Every state carries its ``lateness``: the
  wall-clock seconds by which it was published after its due time (taken just before the
  publish call; lockstep: 0). With ``HOSM_RT_PRIORITY`` (see ``hosm_ros.realtime``) the
  stepping thread runs under ``SCHED_FIFO`` too (threads inherit the policy of the process), one
  priority above the process (a choice: ``hosm launch --rt-priority N`` gives every node N, and
  a woken thread does not preempt a running one of equal priority, so a controller or the
  recorder computing at the due time would delay the state by its callback). A stepping thread
  that has fallen behind integrates every period it owes, pausing briefly between them, so
  that the node's callbacks, the other nodes and (composed) the other nodes' callbacks still
  run; a stop that catches it in a publish ends it quietly.

What a state costs on the critical path: the reused PlantState (its constant fields, the names,
the run id, set once) gets the step's values and goes out right after ``/clock`` (which gives a
recorder the step's time), ``plant/signals`` after it, then the bookkeeping (progress,
subscriber counts).
"""

from __future__ import annotations

import array
import dataclasses
import importlib
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.executors import Executor
from rosgraph_msgs.msg import Clock as ClockMsg

from hosm_msgs.msg import ControlCommand, PlantState
from hosm_ros import realtime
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
#: Wall-clock seconds between the node's housekeeping ticks (start gate, resends, stall, graph
#: checks; the steps themselves never wait for it). A choice: 50 checks a second are plenty
#: for things that happen on a human time scale.
TICK = 0.02
#: Longest sleep of the realtime stepping thread before it looks whether it must stop (a choice:
#: a node asked to stop waits at most this long for the thread).
STEPPER_POLL = 0.05
#: Wall-clock seconds the stepping thread pauses between two steps it owes when it has fallen
#: behind (a choice: a twentieth of a 1 kHz period, enough for the kernel to run another thread).
BEHIND_PAUSE = 5e-5
SIM_SCHEMA = Schema.from_dataclass(SimulationSettings)


def _doubles(values: np.ndarray) -> array.array:
    """float64[] fields take an array('d') without checking element by element."""
    return array.array('d', np.asarray(values, dtype=np.float64).tobytes())


class PlantNode(HosmNode):
    #: The realtime stepping thread, once the clock has started (a node whose construction
    #: failed has none, and is still destroyed by rclpy's shutdown).
    _stepper: threading.Thread | None = None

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
        self._signal_fields = signal_fields(model_type)
        self._clock_pub = self.create_publisher(ClockMsg, CLOCK_TOPIC, DATA_QOS)
        # the messages of every step, built once: each step sets only what changes
        self._state_msg = PlantState(plant=model.name, mode=self.settings.mode, run_id=self.run_id,
                                     state_names=self._names[0], output_names=self._names[1],
                                     input_names=self._names[2], disturbance_names=self._names[3])
        self._clock_msg = ClockMsg(clock=self._state_msg.header.stamp)       # the same Time object
        self._signals = signals_type(header=self._state_msg.header, run_id=self.run_id)
        # realtime: the stepping thread and the subscription's callback share the simulation
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._pending = False              # realtime: the next state is integrated, not yet published
        self._final_published = False
        self.create_subscription(ControlCommand, COMMAND_TOPIC, self._on_command, DATA_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.started = False
        self.missed = self.late = self.rejected = 0
        self._last_publish = 0.0
        self._readers_at_publish = 0
        self._finished_at: float | None = None
        self._held_u = self.sim.model.limit_input(self.sim.u)   # limited, as every held input
        self._due_step = 1                 # realtime: the step of the next state to publish
        self._clock_start: float | None = None
        self._awaiting_since = time.monotonic()
        self._gate = StartGate({}, self._awaiting_since)
        self._progress_at, self._progress_step = 0.0, 0
        self._ending = ''
        self._graph_checked_at = 0.0
        self._graph_reported: set[str] = set()
        self.create_timer(TICK, self._tick, clock=steady)
        self.get_logger().info(
            f'{model.name} plant, {self.settings.mode}, dt={self.dt:g} s, run {self.run_id}, '
            f'waiting for {self.settings.required_subscribers} subscriber(s)'
            + (f' ({", ".join(self.settings.required_readers)})' if self.settings.required_readers else ''))

    # -- parameters -------------------------------------------------------------------
    # (under the lock: in realtime the stepping thread may be integrating a step)
    def _settings_changed(self, changes: dict[str, Any]) -> None:
        with self._lock:
            self.settings = dataclasses.replace(self.settings, **changes)

    def _model_changed(self, changes: dict[str, Any]) -> None:
        params = self._model_schema.build(self._params_type, self._model_params.values)
        with self._lock:
            self.sim.model = type(self.sim.model)(params)

    def _sim_changed(self, changes: dict[str, Any]) -> None:
        settings = SIM_SCHEMA.build(SimulationSettings, self._sim_params.values)
        with self._lock:
            self.sim.configure(settings)

    def _disturbance_changed(self, changes: dict[str, Any]) -> None:
        schedule = DisturbanceSchedule(type(self.sim.model), self._disturbances.values)
        with self._lock:
            self._schedule = schedule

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
        """One period with ``u`` (limited by :meth:`_command_input`) held and the disturbances in
        force over it."""
        self.sim.step(u, self._schedule.at(self.sim.t), limited=True)

    def _fill_state(self) -> None:
        """The simulation's current state into the reused PlantState: the fields that change."""
        sim, msg = self.sim, self._state_msg
        t = msg.header.stamp                    # also the /clock message's and plant/signals' stamp
        t.sec, t.nanosec = divmod(round(sim.k * self.dt * 1e9), 1_000_000_000)
        msg.step = sim.k
        msg.final = self._is_final()
        msg.state, msg.output = _doubles(sim.x), _doubles(sim.measure())
        msg.input, msg.disturbance = _doubles(sim.u), _doubles(sim.d)

    def _send_state(self, lateness: float) -> bool:
        """Publish /clock, the filled state (the controllers wait for it) and plant/signals, then
        the bookkeeping; whether it was the final state. /clock and plant/signals go out only
        while someone subscribes (both volatile: a message nobody matched reaches nobody).

        /clock goes first although nobody in the loop reads it: a recorder stamps each message
        with the last /clock it has (as ``ros2 bag record --use-sim-time`` does), so state k and
        the commands answering it are logged at t_k, where viewers plot them by log time. After
        the state it would log state k at t_(k-1), and up to 18 ms off under load (measured).
        """
        msg = self._state_msg
        msg.commands_missed, msg.commands_late, msg.commands_rejected = self.missed, self.late, self.rejected
        msg.lateness = lateness
        if self._clock_pub.get_subscription_count():   # volatile: nobody matched, nobody would get it
            self._clock_pub.publish(self._clock_msg)
        self._state_pub.publish(msg)
        if self._signals_pub.get_subscription_count():
            self._publish_signals(msg)
        self._last_publish = self._awaiting_since = now = time.monotonic()
        self._readers_at_publish = self._state_pub.get_subscription_count()
        if msg.final:
            self._final_published = True
        elif self.settings.progress_period and now - self._progress_at >= self.settings.progress_period:
            self._log_progress(now)
        return msg.final

    def _publish_state(self) -> None:
        """Publish the current state at once (lockstep, and state 0); the final one ends the run."""
        self._fill_state()
        if self._send_state(0.0):
            self._finish()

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
        """``state`` on plant/signals, each signal a field of the model's message (its header and
        run id are the state's own objects, set once)."""
        signals, groups = self._signals, {'state': state.state, 'output': state.output, 'input': state.input,
                                          'disturbance': state.disturbance}
        signals.step = state.step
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

    def _tick(self) -> None:
        """Housekeeping every TICK: the start, resends and the stall of an unanswered state, the end."""
        if self._linger():
            return
        if not self.started:
            if self._ready():
                self._start()       # state 0 (realtime: the clock starts with its command)
        elif self._clock_start is None and not self._stalled():
            self._resend_unanswered()
        self._check_graph()

    def _on_command(self, msg: ControlCommand) -> None:
        if not self.started or self._finished_at is not None or self._final_published:
            return
        if not self._runs.accept(msg.run_id):
            if self._runs.report:
                self.get_logger().error(f'command for step {msg.step} from {msg.controller or "?"} refused: '
                                        f'{self._runs.report}')
            return
        if self.settings.mode == 'realtime':
            self._realtime_command(msg)
            return
        if msg.step != self.sim.k:
            return  # a duplicate answer to a state published again
        self._step(self._command_input(msg))
        self._publish_state()

    # -- realtime ---------------------------------------------------------------------
    def _realtime_command(self, msg: ControlCommand) -> None:
        """Hold the command; the one for the period under way is integrated at once, its state
        published by the stepping thread when due."""
        with self._lock:
            if self._final_published:
                return
            closing = self._clock_start is None
            if closing and msg.step != 0:
                return
            current = self._due_step - 1        # the step of the last state published
            if msg.step < current:
                self.late += 1
            self._held_u = self._command_input(msg)
            if msg.step == current and not self._pending:
                self._step(self._held_u)
                self._fill_state()
                self._pending = True
            if closing:
                # The loop is closed: real time starts now, state 1 due at once.
                self._started_at = time.monotonic()
                self._clock_start = self._started_at - self.dt
                self._stepper = threading.Thread(target=self._realtime_loop, name=f'{self.get_name()} steps',
                                                 daemon=True)
                self._stepper.start()            # it takes the lock once this callback lets it go

    def _realtime_loop(self) -> None:
        """The stepping thread: publish each state at its due time (integrating it then if its
        command has not come), until the final state or a stop."""
        realtime.raise_thread_priority()
        while not self._stop.is_set():
            due = self._clock_start + self._due_step * self.dt     # only this thread moves _due_step
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(min(wait, STEPPER_POLL))
                continue
            try:
                with self._lock:
                    if not self._pending:
                        self.missed += 1
                        self._step(self._held_u)
                        self._fill_state()
                    self._pending = False
                    self._due_step += 1
                    final = self._send_state(time.monotonic() - due)
            except Exception:   # noqa: BLE001  (re-raised unless the node is being torn down)
                if self._stop.is_set() or not self.context.ok():
                    return      # a stop caught the thread in a publish: nothing more to send
                raise
            if final:
                self._finish()
                return
            if self._clock_start + self._due_step * self.dt <= time.monotonic():
                # behind: the next state is due already. A real pause, not a bare yield: under
                # SCHED_FIFO a yield keeps the core (and the interpreter) from every thread of a
                # lower priority, which is the node's own executor and every other node.
                time.sleep(BEHIND_PAUSE)

    def _stop_stepper(self) -> None:
        stepper = self._stepper
        if stepper is None:
            return
        self._stop.set()
        if stepper is not threading.current_thread():
            stepper.join(timeout=2 * STEPPER_POLL + ACK_TIMEOUT * 3)

    def on_stop(self, executor: Executor) -> None:
        self._stop_stepper()

    def destroy_node(self) -> None:
        self._stop_stepper()
        super().destroy_node()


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
