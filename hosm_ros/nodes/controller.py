"""Controller node: one control law from ``hosm_ros.control`` on a plant's state topic.

Subscribes to ``plant/state``; publishes ``plant/command`` (hosm_msgs/ControlCommand, one
entry per channel = per plant input) and ``~/status`` (hosm_msgs/ControllerStatus) for every
new state. ``algorithm`` (read-only) chooses the law; its gains, the sliding variables and the
references are parameters, validated by the schemas and changeable while running (effective
from the next state).

``plant_model`` (read-only) names the plant's model; with it, the model's parameters are
mirrored as read-only ``plant.<name>`` parameters (``hosm launch`` copies the plant node's
values) and every reference is checked against the plant's feasibility rules: a set point
the plant cannot hold is refused with the plant's reason.

A controller follows one run (``run_id``; empty: the first plant it sees at step 0) and
ignores, loudly, the states of any other plant on its topic. Its subscribers are waited for
before its first answer only, for at most ``start_timeout``: an observer that leaves later
never holds the loop.
"""

from __future__ import annotations

import dataclasses
import math
import time
from array import array
from dataclasses import dataclass
from typing import Any

from rclpy.clock import Clock, ClockType

from hosm_msgs.msg import ControlCommand, ControllerStatus, PlantState
from hosm_msgs.srv import SetActive
from hosm_ros.control.controller import LAWS, Controller, ControlStep, controller_schema, in_input_unit
from hosm_ros.control.sliding import SurfaceError
from hosm_ros.nodes.common import (COMMAND_TOPIC, DATA_QOS, STATE_TOPIC, STATUS_TOPIC, SUPERVISED_COMMAND_TOPIC,
                                   HosmNode, run)
from hosm_ros.nodes.params import SchemaParameters
from hosm_ros.runs import RunFilter
from hosm_ros.startgate import StartGate
from plant_sim.disturbance import DisturbanceSchedule, disturbance_parameters
from plant_sim import MODELS
from plant_sim.schema import Schema, param


@dataclass(frozen=True)
class ControllerNodeSettings:
    algorithm: str = param('khan', doc='control law', choices=tuple(LAWS), read_only=True)
    dt: float = param(1e-3, unit='s', doc='sample time of the law (the plant\'s control period)',
                      min=0.0, min_exclusive=True, read_only=True)
    required_subscribers: int = param(1, doc='command subscribers to wait for before answering', min=0)
    required_status_subscribers: int = param(0, doc='status subscribers to wait for before answering', min=0)
    required_readers: tuple[str, ...] = param([], doc='nodes that must listen on the command topic before the '
                                              'first answer, by name (a viewer cannot stand in for the recorder)')
    plant_model: str = param('', doc='model of the plant, for set-point checks (empty: no checks)',
                             choices=('', *MODELS), read_only=True)
    supervised: bool = param(False, doc='a supervisor forwards the commands: publish them on ~/command and '
                             'start in standby until it activates this controller', read_only=True)
    run_id: str = param('', doc='the run to follow: answer only its plant\'s states (empty: the first plant '
                        'seen at step 0)', read_only=True)
    start_timeout: float = param(30.0, unit='s (wall)', doc='wait at most this long for the required '
                                 'subscribers before the first answer, then answer with a warning (0: wait for ever)',
                                 min=0.0, max=3600.0)


NODE_SCHEMA = Schema.from_dataclass(ControllerNodeSettings)


class ControllerNode(HosmNode):
    def __init__(self, node_name: str = 'controller', **kwargs: Any):
        super().__init__(node_name, **kwargs)
        node = SchemaParameters(self, NODE_SCHEMA, self._settings_changed)
        self.settings = NODE_SCHEMA.build(ControllerNodeSettings, node.values)
        self.controller = Controller(self.settings.algorithm, dt=self.settings.dt)
        self.controller.setpoint_problems = self._plant_check()
        schema = controller_schema(self.settings.algorithm)
        units = set(MODELS[self.settings.plant_model][0].input_units) if self.settings.plant_model else set()
        if len(units) == 1:
            schema = in_input_unit(schema, units.pop())   # 'lam [V]' rather than 'lam [u]'
        self._params = SchemaParameters(self, schema,
                                        self._gains_changed, extra_check=self.controller.check,
                                        defaults=self.controller.values)
        self.controller.configure(self._params.values)
        self.controller.reset()  # integrators start at initial_command
        supervised = self.settings.supervised
        self._command_pub = self.create_publisher(ControlCommand, SUPERVISED_COMMAND_TOPIC if supervised
                                                  else COMMAND_TOPIC, DATA_QOS)
        self._active = not supervised
        self._last_state: PlantState | None = None
        self._last_status: ControllerStatus | None = None
        if supervised:
            self.create_service(SetActive, '~/set_active', self._on_set_active)
        self._status_pub = self.create_publisher(ControllerStatus, STATUS_TOPIC, DATA_QOS)
        self.create_subscription(PlantState, STATE_TOPIC, self._on_state, DATA_QOS)
        self._last_step = -1
        self._last_command: ControlCommand | None = None
        self._waiting: PlantState | None = None
        # Needed only until the first answer (then nothing is ever waited for again): cancelled
        # then, since rclpy's events executor inspects the callback's signature at every call.
        self._waiting_timer = self.create_timer(0.01, self._answer_waiting,
                                                clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._failed_reason = ''
        self._runs = RunFilter(self.settings.run_id, 'plant state')
        self._gate = StartGate({}, time.monotonic())
        self._answered = False   # once it has answered, observers never hold it again
        # One command and one status, filled in at every step (building them was most of a
        # step's cost); the fields that are the same at every step are set once, here or when
        # the parameters they come from change. The values published are the same.
        self._name = self.get_name()
        self._command = ControlCommand(controller=self._name)
        self._status = ControllerStatus(controller=self._name, algorithm=self.settings.algorithm)
        self._advisories: list[str] = []
        self._report_advisories()
        self.get_logger().info(f'{self.settings.algorithm} controller, dt={self.settings.dt:g} s')

    def _plant_check(self) -> Any:
        """The plant model's set-point check, with the model built from ``plant.*``; also tells
        the controller the model's output names, so that names are checked when set."""
        if not self.settings.plant_model:
            return None
        model_type, params_type = MODELS[self.settings.plant_model]
        self.controller.plant_outputs = tuple(model_type.output_names)
        model_schema = Schema.from_dataclass(params_type)
        disturbances = disturbance_parameters(model_type)
        mirrored = Schema([dataclasses.replace(spec, name=f'plant.{spec.name}', read_only=True)
                           for spec in [*model_schema, *disturbances]])
        values = SchemaParameters(self, mirrored).values
        model = model_type(model_schema.build(params_type, {n: values[f'plant.{n}'] for n in model_schema.specs}))
        d = DisturbanceSchedule(model_type, {n: values[f'plant.{n}'] for n in disturbances.specs}).at(0.0)
        return lambda setpoint: model.setpoint_problems(setpoint, d)

    def _settings_changed(self, changes: dict[str, Any]) -> None:
        self.settings = NODE_SCHEMA.build(ControllerNodeSettings, {**self.settings.__dict__, **changes})

    def _gains_changed(self, changes: dict[str, Any]) -> None:
        self.controller.configure(changes)
        if 'initial_command' in changes and self._last_step < 0:
            self.controller.reset()
        self._failed_reason = ''
        shown = ', '.join(f'{k}={v}' for k, v in changes.items())
        self.get_logger().info(f'parameters set: {shown} (from the next step)')
        self._report_advisories()

    def _report_advisories(self) -> None:
        """Log the law's advisories; they and the tracked outputs go in every status from now."""
        self._advisories = self.controller.advisories()
        self._status.advisories = self._advisories
        self._status.channels = self.controller.tracked_outputs
        for advisory in self._advisories:
            self.get_logger().warning(f'advisory: {advisory}')

    def _ready(self) -> bool:
        """Before the first answer: every required subscriber listens, or ``start_timeout`` passed."""
        if self._answered:
            return True
        s, command, status = self.settings, self._command_pub.topic_name, self._status_pub.topic_name
        self._gate.required = {command: s.required_subscribers, status: s.required_status_subscribers}
        self._gate.readers = {command: s.required_readers}
        return self.gate_open(self._gate, {command: self._command_pub.get_subscription_count(),
                                           status: self._status_pub.get_subscription_count()}, s.start_timeout)

    def _answer_waiting(self) -> None:
        if self._waiting is not None and self._ready():
            self._on_state(self._waiting)

    def _on_state(self, msg: PlantState) -> None:
        if not self._runs.accept(msg.run_id, msg.step):
            if self._runs.report and self.settings.supervised and not self._runs.adopted:
                # a supervised controller started by hand joins a run under way once adopted
                self.get_logger().warning(f'state {msg.step} of plant {msg.plant!r} (run {msg.run_id or "(none)"}) '
                                          'ignored until a supervisor adopts this controller: add it to the '
                                          'supervisor\'s controllers (or start it with run_id)')
            elif self._runs.report:
                self.get_logger().error(f'state {msg.step} of plant {msg.plant!r}: {self._runs.report}')
            return
        if msg.final or msg.step < self._last_step:
            return
        if msg.step == self._last_step:
            if self._last_command is not None:
                self._command_pub.publish(self._last_command)  # the plant asked again
            return
        if not self._ready():
            self._waiting = msg  # answered as soon as every subscriber listens
            return
        self._waiting = None
        self._last_state = msg
        self._compute(msg)

    def _compute(self, msg: PlantState) -> ControlCommand | None:
        """Step the law on state ``msg``, publish the command and the status."""
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        reason = ''
        if len(msg.input_names) != self.controller.channels:
            reason = (f'the plant has {len(msg.input_names)} input(s) ({", ".join(msg.input_names)}) '
                      f'but this controller has {self.controller.channels} channel(s)')
        else:
            try:
                result = self.controller.step(t, msg.output, msg.output_names)
            except SurfaceError as exc:
                reason = str(exc)
        if reason:
            if reason != self._failed_reason:
                self._failed_reason = reason
                self.get_logger().error(f'cannot control this plant: {reason}')
            return None
        if not all(math.isfinite(u) for u in result.u):
            reason = f'non-finite command {list(result.u)} from s={list(result.s)}'
            if not self._failed_reason.startswith('non-finite'):   # once per episode, not every step
                self.get_logger().error(f'step {msg.step}: {reason}; not sent (said once until it is finite again)')
            self._failed_reason = reason
            return None
        self._failed_reason = ''
        self._last_step = msg.step
        if not self._answered:
            self._answered = True
            self._waiting_timer.cancel()
        return self._publish(msg, result)

    def _publish(self, msg: PlantState, result: ControlStep) -> ControlCommand:
        """Publish the command and the status of the law's ``result`` on state ``msg``."""
        # The command first: the plant waits for it; the status only goes to observers.
        command = self._command
        command.header = msg.header
        command.step = msg.step
        command.run_id = msg.run_id
        if command.input_names != msg.input_names:
            command.input_names = msg.input_names
        command.input = u = array('d', result.u)
        self._last_command = command
        self._command_pub.publish(command)
        status = self._status
        status.header.stamp = msg.header.stamp
        status.step = msg.step
        status.run_id = msg.run_id
        status.active = self._active
        status.reference = array('d', result.reference)
        status.error = array('d', result.error)
        status.sliding_variable = array('d', result.s)
        status.command = u
        internal = self.controller.internal()
        names = list(internal)
        if status.internal_names != names:
            status.internal_names = names
        status.internal = array('d', internal.values())
        if self._status_pub.get_subscription_count():   # volatile: nobody matched, nobody would get it
            self._status_pub.publish(status)
        self._last_status = status
        return command

    def _on_set_active(self, request: SetActive.Request, response: SetActive.Response) -> SetActive.Response:
        """The supervisor hands the plant to this controller from ``request.step`` (or takes it away).

        Active and bumpless: the law is initialised from the command in force (the plant's input
        over the last period) and the state of that step, then stepped on it again, so that its
        command continues the one in force. Not bumpless: the command it computed in standby.
        """
        if request.run_id and self._runs.adopted and request.run_id != self._runs.run_id:
            response.ok = False
            response.message = f'this controller follows run {self._runs.run_id}, not {request.run_id}'
            self.get_logger().error(f'set_active from a supervisor of another run ({request.run_id}) refused')
            return response
        if request.run_id and not self._runs.adopted:
            # adopted by a supervisor that lists this controller (it joins a run under way, as
            # with ros2_control's spawner the name is all a user gives): follow its run
            self._runs.run_id = request.run_id
            self.get_logger().info(f'joined run {request.run_id}: standby, answering its plant\'s states')
        if not request.active:
            self._active = False
            response.ok, response.message = True, 'standby'
            return response
        state = self._last_state
        if state is None or state.step < request.step:
            have = 'no state' if state is None else f'state {state.step}'
            response.ok, response.message = False, f'cannot take over at step {request.step}: have {have}'
            return response
        # In lockstep the plant waits, so the state is the one asked for. In realtime it may have
        # moved on while the request travelled: take over at the newest state instead.
        response.taken_at = state.step
        self._active = True
        if request.bumpless:
            t = state.header.stamp.sec + state.header.stamp.nanosec * 1e-9
            try:
                self.controller.takeover(list(state.input), t, state.output, state.output_names)
            except SurfaceError as exc:
                response.ok, response.message = False, str(exc)
                return response
            command = self._compute(state)
        else:
            command = self._last_command
            if self._last_status is not None and self._last_status.step == state.step:
                self._last_status.active = True   # the status of this step, now in charge
                self._status_pub.publish(self._last_status)
        if command is None:
            response.ok, response.message = False, f'no valid command at step {state.step}'
            return response
        response.ok, response.message = True, 'active' + (' (bumpless)' if request.bumpless else '')
        response.command = list(command.input)
        return response


def main(args: list[str] | None = None) -> int:
    return run(ControllerNode, args)
