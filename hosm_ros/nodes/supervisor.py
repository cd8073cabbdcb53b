"""Supervisor node: exactly one controller commands the plant; switches are step-exact and bumpless.

Every controller it manages runs supervised (``supervised: true``): it receives every plant
state, keeps its law's state tracking and publishes its command on ``/<name>/command``. The
supervisor forwards the active controller's command to ``plant/command`` and nobody else's,
so no step goes without a command and none gets two.

A switch (``~/switch_controller`` service, the ``active_controller`` parameter, or
``schedule_times``/``schedule_controllers``) takes effect at a plant step: as soon as possible
(the step the plant waits for) or the first step at a given sim time. At that step the
supervisor calls the target's ``~/set_active``: bumpless, the target initialises its law from
the command in force and the state (``takeover``) and answers with its command for that step,
which is forwarded; the jump of ``u`` is measured and recorded. The active controller fails
when it stops answering (``command_timeout``), sends a non-finite command, or its sliding
variable leaves the envelope; the supervisor then hands over to ``fallback_controller`` at
once. Without a ready fallback the run is halted (the plant waits in lockstep, holds the
command in realtime) until a controller is switched to or one answers again: then the
fallback, or else the one that answered, takes over, bumpless. Its status (``~/status``,
transient local: the ``STATE_*`` constants per controller) and every request, switch and
fault (``~/events``) are recorded.

The states of the controllers and of the run, their transitions, the start rule (a controller
missing at step 0) and the stall rule are in :mod:`hosm_ros.supervision`; this node applies
them to messages. Observers (``required_subscribers``, ``required_event_subscribers``) are
waited for before the first command only, for at most ``start_timeout``; one that leaves later
is reported and never holds the loop. The supervisor follows one run (``run_id``; empty: the
run of the first plant state at step 0): plant states, commands and statuses of another run
are ignored and reported once per run; its forwarded commands and set_active requests carry
its run id.

Controllers join and leave while the run goes on, as with ros2_control's spawner: setting
``controllers`` to a list with a new name subscribes to its command and status topics and
puts it on the board, unconfigured; once its ``~/set_active`` service is up the supervisor
*adopts* it (``set_active(active=false)`` with the run id: a controller started by hand with
an empty ``run_id`` takes it, so the name is all a user gives), and its first answer to a
state makes it standby, ready to be switched to. A name removed (not the active controller,
nor the fallback, nor one a switch involves) is dropped with its subscriptions and client.
Each join and leave is an event; the latched status lists every controller with its state.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from hosm_msgs.msg import ControlCommand, ControllerStatus, PlantState, SupervisorEvent, SupervisorStatus
from hosm_msgs.srv import SetActive, SwitchController
from hosm_ros.nodes.common import (COMMAND_TOPIC, DATA_QOS, EVENTS_QOS, STATE_TOPIC, SUPERVISOR_EVENTS_TOPIC,
                                   SUPERVISOR_STATUS_TOPIC, HosmNode, run)
from hosm_ros.nodes.params import SchemaParameters
from hosm_ros.startgate import StartGate
from hosm_ros.supervision import (ACTIVATING, ACTIVE, FAILED, FAULTED, FINISHED, HALTED, HANDING_OVER, MISSING,
                                  RUNNING, STANDBY, STARTING, SUPERVISOR_SCHEMA, UNCONFIGURED, Board,
                                  EnvelopeMonitor, Handover, Request, Run, RunMembership,
                                  SupervisorSettings, SwitchRefused, Verdict)

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: A missing controller never came up: it shows as unconfigured (the message has no code of its own).
STATE_CODES = {UNCONFIGURED: SupervisorStatus.STATE_UNCONFIGURED, MISSING: SupervisorStatus.STATE_UNCONFIGURED,
               STANDBY: SupervisorStatus.STATE_STANDBY, ACTIVE: SupervisorStatus.STATE_ACTIVE,
               FAILED: SupervisorStatus.STATE_FAILED}
KINDS = {'request': SupervisorEvent.KIND_REQUEST, 'refused': SupervisorEvent.KIND_REFUSED,
         'switch': SupervisorEvent.KIND_SWITCH, 'fault': SupervisorEvent.KIND_FAULT,
         'recovered': SupervisorEvent.KIND_RECOVERED}
#: Commands kept per controller (steps), for a switch that waits for the target's answer.
KEEP = 64
#: set_active asked this many times without an answer: the target cannot take over.
ACTIVATION_ATTEMPTS = 3
#: Exit code of a supervisor whose run could not start (no controller answered).
CANNOT_START = 3
#: Wall seconds the last words (events, status) of a supervisor that ends wait to be acknowledged.
ACK_TIMEOUT = 0.5
#: Wall seconds between two looks at the observers (a recorder that left is reported).
OBSERVER_CHECK_PERIOD = 1.0


@dataclasses.dataclass
class Adoption:
    """A joining (or missing) controller being handed the run: the request in flight, when it
    was sent, and the refusal last reported (each said once)."""

    future: Any = None
    sent_at: float = -math.inf
    done: bool = False
    reported: str = ''


class SupervisorNode(HosmNode):
    def __init__(self, node_name: str = 'supervisor', **kwargs: Any):
        super().__init__(node_name, **kwargs)
        self._own_update = False
        self._params = SchemaParameters(self, SUPERVISOR_SCHEMA, self._changed, extra_check=self._check)
        self.settings = SUPERVISOR_SCHEMA.build(SupervisorSettings, self._params.values)
        s = self.settings
        if not s.controllers:
            msg = 'controllers is empty: name the controller nodes to supervise'
            raise ValueError(msg)
        now = time.monotonic()
        self.board = Board(s.controllers, s.active_controller or s.controllers[0], s.dt)
        self.run = Run(now)
        self.runs = RunMembership(s.run_id)
        self.envelope = EnvelopeMonitor(s.envelope, s.envelope_steps, s.envelope_fraction)
        self._commands: dict[str, dict[int, ControlCommand]] = {c: {} for c in s.controllers}
        self._undecided: list[tuple[str, ControlCommand]] = []   # commands that came before the run was known
        self._state: PlantState | None = None
        self._first_state_at: float | None = None
        self._awaiting_since = 0.0
        self._last_forward = 0.0
        self._forwarded = -1
        self._observers_checked_at = 0.0
        self._no_plant_reported = False
        self._unreachable_reported = False
        self._last_event = ''
        self._plant_pub = self.create_publisher(ControlCommand, COMMAND_TOPIC, DATA_QOS)
        self._forwarded_msg = ControlCommand()
        self._status_pub = self.create_publisher(SupervisorStatus, SUPERVISOR_STATUS_TOPIC, LATCHED)
        self._events_pub = self.create_publisher(SupervisorEvent, SUPERVISOR_EVENTS_TOPIC, EVENTS_QOS)
        self.gate = StartGate({}, now)
        self._aim_gate()
        self._state_topic = self.create_subscription(PlantState, STATE_TOPIC, self._on_state, DATA_QOS).topic_name
        self._set_active = {}
        self._command_subs = {}
        self._status_subs = {}
        self._adoptions: dict[str, Adoption] = {}
        for name in s.controllers:
            self._attach(name)
        self.create_service(SwitchController, '~/switch_controller', self._on_switch_service)
        for t, target in zip(s.schedule_times, s.schedule_controllers):
            self.board.schedule(target, self.board.step_of(t), s.bumpless)
        self.create_timer(0.01, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._publish_status()
        run_id = f'run {s.run_id}' if s.run_id else 'the run of the first plant state'
        self.get_logger().info(f'supervising {", ".join(s.controllers)} ({run_id}); {self.board.first} from step 0')

    # -- parameters -------------------------------------------------------------------
    def _check(self, values: dict[str, Any]) -> list[str]:
        """What the run's state forbids in the candidate ``values`` (the schema passed them): a
        controller leaving that must stay (:meth:`Board.change_refusals`; the schema already
        keeps the active_controller and the fallback_controller), a switch to one not ready."""
        board = getattr(self, 'board', None)
        if self._own_update or board is None:
            return []
        reasons = []
        if tuple(values['controllers']) != tuple(board.states):
            reasons += board.change_refusals(values['controllers'], values['fallback_controller'],
                                             self._switching())
        target = values['active_controller']
        if target != self._params.values['active_controller'] and target != board.active:
            if target not in board.states:
                reasons.append(f'{target} joins only now: it can be switched to once it answers a state')
            elif board.refusal(target):
                reasons.append(board.refusal(target))
        return reasons

    def _switching(self) -> set[str]:
        """The controllers of the switch under way: its target and the one handing over."""
        handover = self.run.handover
        return {handover.request.target, handover.previous} - {''} if handover else set()

    def _changed(self, changes: dict[str, Any]) -> None:
        self.settings = SUPERVISOR_SCHEMA.build(SupervisorSettings, self._params.values)
        self.envelope = EnvelopeMonitor(self.settings.envelope, self.settings.envelope_steps,
                                        self.settings.envelope_fraction)
        self._aim_gate()
        if 'controllers' in changes and tuple(changes['controllers']) != tuple(self.board.states):
            self._change_controllers(changes['controllers'])
        target = changes.get('active_controller')
        if target is not None and not self._own_update and target != self.board.active:
            self._request(target, None, self.settings.bumpless, 'parameter')

    # -- joining and leaving ------------------------------------------------------------
    def _attach(self, name: str) -> None:
        """Subscribe to ``name``'s command and status, and make its set_active client."""
        self._commands[name] = {}
        self._command_subs[name] = self.create_subscription(
            ControlCommand, f'/{name}/command', lambda msg, n=name: self._on_command(n, msg), DATA_QOS)
        self._status_subs[name] = self.create_subscription(
            ControllerStatus, f'/{name}/status', lambda msg, n=name: self._on_status(n, msg), DATA_QOS)
        self._set_active[name] = self.create_client(SetActive, f'/{name}/set_active')

    def _detach(self, name: str) -> None:
        """Drop ``name``'s subscriptions, client, kept commands and adoption."""
        self.destroy_subscription(self._command_subs.pop(name))
        self.destroy_subscription(self._status_subs.pop(name))
        adoption = self._adoptions.pop(name, None)
        client = self._set_active.pop(name)
        if adoption is not None and adoption.future is not None and not adoption.future.done():
            client.remove_pending_request(adoption.future)
        self.destroy_client(client)
        self._commands.pop(name, None)
        self._undecided = [(n, m) for n, m in self._undecided if n != name]

    def _change_controllers(self, controllers: tuple[str, ...]) -> None:
        """``controllers`` was set (the change was checked): joiners attached and put on the
        board unconfigured, leavers dropped; an event for each."""
        joined, left = self.board.change(controllers)
        k = self._awaiting()
        for name, state in left.items():
            self._detach(name)
            self._event('request', 'parameter', name, name, False, k, math.nan,
                        f'{name} leaves the run (it was {state.value}): its subscriptions and client are dropped',
                        text=f'leave (parameter): {name}, {state.value}')
        for name in joined:
            self._attach(name)
            self._event('request', 'parameter', name, name, False, k, math.nan,
                        f'{name} joins the run: unconfigured, standby once it answers a state',
                        text=f'join (parameter): {name}, standby once it answers a state')
        self._try_forward()     # in lockstep a leaver may have been the one the forward waited for

    def _adopt(self, now: float) -> None:
        """Hand the run to each joiner (and each controller missing at the start) that offers
        set_active: ``set_active(active=false)`` with the run id, which a controller started by
        hand with an empty run_id takes. Asked again every command_timeout until it says yes;
        a refusal (a controller of another run) is reported once per reason."""
        if not self.runs.known or self.run.ended:
            return
        for name in [*self.board.joining, *(c for c, st in self.board.states.items() if st is MISSING)]:
            adoption = self._adoptions.setdefault(name, Adoption())
            client = self._set_active[name]
            if adoption.done or now - adoption.sent_at < self.settings.command_timeout \
                    or not client.service_is_ready():
                continue
            if adoption.future is not None and not adoption.future.done():
                client.remove_pending_request(adoption.future)     # unanswered: asked again
            adoption.sent_at = now
            adoption.future = client.call_async(SetActive.Request(active=False, step=self._awaiting(),
                                                                  bumpless=False, run_id=self.runs.run_id or ''))
            adoption.future.add_done_callback(lambda f, n=name, a=adoption: self._adoption_answered(n, a, f))

    def _adoption_answered(self, name: str, adoption: Adoption, future: Any) -> None:
        if self._adoptions.get(name) is not adoption or future is not adoption.future:
            return                  # it left, or this answer is to an earlier request
        result = future.result()
        if result is not None and result.ok:
            adoption.done = True
            self.get_logger().info(f'{name} adopted into run {self.runs.run_id or "(none)"}: standby until it '
                                   'is switched to')
        elif result is not None and result.message != adoption.reported:
            adoption.reported = result.message
            self._event('refused', 'parameter', name, name, False, self._awaiting(), math.nan,
                        f'{name} does not join: {result.message}')

    def _request(self, target: str, at_step: int | None, bumpless: bool, source: str) -> tuple[bool, str, int]:
        step = self._awaiting() if at_step is None else max(at_step, self._awaiting())
        try:
            req = self.board.request(target, step, bumpless, source)
        except SwitchRefused as exc:
            self._event('refused', source, self.board.active, target, bumpless, step, math.nan, str(exc))
            return False, str(exc), 0
        self._event('request', source, self.board.active, target, bumpless, req.step, math.nan, '')
        self._try_forward()
        return True, f'{target} from step {req.step}', req.step

    def _on_switch_service(self, request: SwitchController.Request,
                           response: SwitchController.Response) -> SwitchController.Response:
        at = None
        if request.at_time:
            at = self.board.step_of(request.time.sec + request.time.nanosec * 1e-9)
        response.ok, response.message, response.effective_step = self._request(
            request.target, at, request.bumpless, 'service')
        return response

    # -- messages -----------------------------------------------------------------------
    def _awaiting(self) -> int:
        return 0 if self._state is None else self._state.step + (self._state.step <= self._forwarded)

    def _on_state(self, msg: PlantState) -> None:
        if self.runs.plant_state(msg.run_id, msg.step, self._state_topic) is not Verdict.OURS:
            self._report_foreign()
            return
        if self._undecided:
            # the run is known now: judge the commands that came before its first state
            undecided, self._undecided = self._undecided, []
            for name, command in undecided:
                self._on_command(name, command)
        if self.run.ended:
            return
        if msg.final:
            self._state = msg
            self.run.to(FINISHED, time.monotonic())
            self.get_logger().info(f'the plant\'s final state (step {msg.step}): the run is finished')
            return
        if self._state is not None and msg.step <= self._state.step and msg.step <= self._forwarded:
            # the plant asked again for a step already answered: answer again
            return
        now = time.monotonic()
        if self._state is None or msg.step != self._state.step:
            self._awaiting_since = now      # a new step, not the same one published again
        if self._first_state_at is None:
            self._first_state_at = now
        self._state = msg
        self._try_forward()

    def _on_command(self, name: str, msg: ControlCommand) -> None:
        verdict = self.runs.controller_message(msg.run_id, f'/{name}/command')
        if verdict is Verdict.UNDECIDED:
            self._undecided = [*self._undecided[-KEEP * len(self._commands):], (name, msg)]
            return
        if verdict is Verdict.FOREIGN:
            self._report_foreign()
            return
        if self.run.ended or name not in self._commands:
            return                  # the run is over, or name left (a message already on its way)
        kept = self._commands[name]
        if kept and msg.step < next(reversed(kept)):
            kept = self._commands[name] = dict(sorted({**kept, msg.step: msg}.items()))   # out of order: rare
        else:
            kept[msg.step] = msg
        if len(kept) > KEEP:
            del kept[next(iter(kept))]    # the oldest step: the keys are kept in ascending order
        if all(math.isfinite(u) for u in msg.input):
            joining = name in self.board.joining
            left = self.board.answering(name)
            if joining and left is UNCONFIGURED:
                self._event('recovered', 'parameter', name, name, False, msg.step, math.nan,
                            f'{name} joined: it answers the plant\'s states (standby)')
            elif left is FAILED:
                self._event('recovered', 'fault', name, name, False, msg.step, math.nan, f'{name} answers again')
            elif left is MISSING:
                self._event('recovered', 'fault', name, name, False, msg.step, math.nan,
                            f'{name} answers (it was missing at the start)')
            if left in (FAILED, MISSING) and self.run.state is HALTED:
                self._resume(name)
        self._try_forward()

    def _resume(self, recovered: str) -> None:
        """A halted run (nobody in charge) goes on once a controller answers again: the fallback
        if it is ready, else ``recovered``, takes over bumpless at the state the plant waits for
        (unless a switch is asked for already)."""
        if self.board.pending:
            return
        fallback = self.settings.fallback_controller
        target = fallback if fallback and self.board.ready(fallback) else recovered
        self._request(target, None, True, 'fault')

    def _on_status(self, name: str, msg: ControllerStatus) -> None:
        verdict = self.runs.controller_message(msg.run_id, f'/{name}/status')
        if verdict is Verdict.FOREIGN:
            self._report_foreign()
        if verdict is not Verdict.OURS or name != self.board.active or self._state is None or self.run.ended \
                or name not in self._status_subs:
            return
        reason = self.envelope.update(msg.sliding_variable)
        if reason:
            self.envelope.reset()
            self._fault(name, reason, commands_usable=all(math.isfinite(v) for v in msg.sliding_variable))

    def _report_foreign(self) -> None:
        if self.runs.report:
            self.get_logger().error(self.runs.report)

    # -- the loop -----------------------------------------------------------------------
    def _observer_counts(self) -> dict[str, int]:
        return {self._plant_pub.topic_name: self._plant_pub.get_subscription_count(),
                self._events_pub.topic_name: self._events_pub.get_subscription_count()}

    def _aim_gate(self) -> None:
        """The listeners the start waits for, from the settings."""
        s, plant = self.settings, self._plant_pub.topic_name
        self.gate.required = {plant: s.required_subscribers, self._events_pub.topic_name: s.required_event_subscribers}
        self.gate.readers = {plant: s.required_readers}

    def _observers_ready(self) -> bool:
        """Before the first command: the required subscribers listen, or start_timeout passed."""
        return self.gate_open(self.gate, self._observer_counts(), self.settings.start_timeout)

    def _switches_reachable(self) -> bool:
        """Before the first command: the set_active service of every controller that has answered
        is matched (discovery matches a service's topics apart from the command topic; in realtime
        a switch asked for before then would wait command_timeout while the plant moves on), or
        start_timeout passed since the first state (then the run starts, saying which it cannot reach)."""
        if self._unreachable_reported or self._first_state_at is None:
            return True
        unmatched = [c for c in self._set_active if self.board.ready(c) and not self._set_active[c].service_is_ready()]
        if not unmatched:
            return True
        limit = self.settings.start_timeout
        if not limit or time.monotonic() - self._first_state_at <= limit:
            return False
        self._unreachable_reported = True
        self.get_logger().warning(f'set_active of {", ".join(unmatched)} not matched after {limit:g} s (wall): '
                                  'starting anyway; a switch to them waits for it')
        return True

    def _try_forward(self) -> None:
        """Forward the active controller's command for the state the plant waits for, or carry
        out the switch due at it, as soon as everyone it needs has answered that state."""
        state = self._state
        if state is None or state.final or self.run.state not in (STARTING, RUNNING, HALTED):
            return
        k = state.step
        if k <= self._forwarded:
            return
        starting = self.run.state is STARTING
        if starting and not (self._observers_ready() and self._switches_reachable()):
            return
        if starting and self.board.due(k) is None:
            self._start_with_another(k)
        req = self.board.due(k)
        if req is not None:
            if req.target == self.board.active:
                self.board.done(k)   # already in charge
            elif (self.board.ready(req.target) and k in self._commands[req.target] and not self._behind(k)
                  and self._outgoing_answered(k)):
                self._ask_to_take_over(Handover(req, state))
                return
            else:
                return              # the target has not answered this state yet
        active = self.board.active
        cmd = self._commands[active].get(k) if active else None
        if cmd is None or self._behind(k):
            return
        if not all(math.isfinite(u) for u in cmd.input):
            self._fault(active, f'non-finite command {list(cmd.input)} at step {k}')
            return
        self._forward(cmd, k)

    def _start_with_another(self, k: int) -> None:
        """The controller to start with is missing or would not take over: the next ready one
        (the fallback, else the first that answered) starts the run; none yet: wait."""
        candidate = self.board.start_candidate(self.settings.fallback_controller)
        if candidate is not None:
            self.board.request(candidate, k, False, 'fault')

    def _behind(self, k: int) -> list[str]:
        """The controllers the forward of state ``k`` waits for (lockstep: every one that answers,
        see :meth:`Board.awaited`) that have not answered it yet."""
        active = self.board.active
        return [c for c in self.board.awaited(self.settings.mode == 'lockstep')
                if c != active and k not in self._commands[c]]

    def _outgoing_answered(self, k: int) -> bool:
        """Lockstep: the controller handing over has answered state ``k`` (as the active one)
        before it is made standby, so its status for ``k`` is the same in every run."""
        active = self.board.active
        if self.settings.mode != 'lockstep' or not active:
            return True
        return k in self._commands[active]

    def _forward(self, cmd: ControlCommand, k: int) -> None:
        """Publish ``cmd`` for step ``k`` on the plant's command topic under this run's id. One
        message object, filled in at every step (building one was a third of a forward's cost)."""
        out = self._forwarded_msg
        out.header = cmd.header
        out.step = k
        out.controller = cmd.controller
        out.run_id = self.runs.run_id or ''
        out.input_names = cmd.input_names
        out.input = cmd.input
        self._plant_pub.publish(out)
        self._forwarded = k
        self._last_forward = time.monotonic()

    # -- switching ----------------------------------------------------------------------
    def _ask_to_take_over(self, handover: Handover) -> None:
        """set_active(true) to the switch's target. A service not matched yet (discovery) is
        not called: the attempt is then late, like an unanswered one, and asked again."""
        now = time.monotonic()
        if self.run.state is ACTIVATING:
            self.run.retry(handover, now)
        else:
            self.run.to(ACTIVATING, now, handover)
        req = handover.request
        client = self._set_active[req.target]
        if not client.service_is_ready():
            return
        future = client.call_async(SetActive.Request(active=True, step=handover.state.step, bumpless=req.bumpless,
                                                     run_id=self.runs.run_id or ''))
        future.add_done_callback(lambda f, h=handover: self._activation_answered(h, f.result()))

    def _activation_answered(self, handover: Handover, result: SetActive.Response | None) -> None:
        if self.run.state is ACTIVATING and self.run.current(handover):
            self._took_over(handover, result)
        # else: given up on (no answer in time); the switch was asked again or refused

    def _activation_late(self) -> None:
        """No answer to set_active in time (a reply can be lost while DDS matches the service's
        reply topic): ask again, at most ACTIVATION_ATTEMPTS times; then the target cannot take over."""
        handover = self.run.handover
        target = handover.request.target
        why = (f'did not answer set_active within {self.settings.command_timeout:g} s'
               if self._set_active[target].service_is_ready() else 'does not offer set_active')
        if handover.attempt < ACTIVATION_ATTEMPTS:
            self.get_logger().warning(f'{target} {why}; asking again ({handover.attempt + 1} of '
                                      f'{ACTIVATION_ATTEMPTS})')
            self._ask_to_take_over(handover.again())
            return
        self._refused(handover, f'{target} {why} ({ACTIVATION_ATTEMPTS} attempts)', fail=True)

    def _refused(self, handover: Handover, why: str, fail: bool = False) -> None:
        """The switch did not happen. At the start (or with ``fail``) its target is failed, so
        that the next ready controller is tried."""
        req, k = handover.request, handover.state.step
        self.board.done(k)
        started = self._forwarded >= 0
        if (fail or not started) and self.board.states[req.target] is STANDBY:
            self._report_dropped(self.board.fail(req.target))
        self.run.to(Run.settled(started, self.board.active), time.monotonic())
        self._event('refused', req.source, self.board.active, req.target, req.bumpless, k, math.nan, why)
        self._try_forward()

    def _took_over(self, handover: Handover, result: SetActive.Response | None) -> None:
        req, state = handover.request, handover.state
        if result is None or not result.ok or not all(math.isfinite(u) for u in result.command) \
                or self.board.states[req.target] is not STANDBY:
            why = ('no answer' if result is None else result.message if not result.ok else
                   'non-finite command' if not all(math.isfinite(u) for u in result.command) else
                   f'{req.target} is {self.board.states[req.target].value}')
            self._refused(handover, why)
            return
        self.board.done(state.step)
        # In realtime the plant may have moved on while the request travelled: the target took
        # over at the newer state it had (under the same held command).
        k = max(state.step, result.taken_at)
        if k > state.step and self._state is not None and self._state.step == k:
            state = self._state
        previous = self.board.switched(req.target)
        self.envelope.reset()
        in_force = list(state.input)
        bump = max((abs(a - b) for a, b in zip(result.command, in_force)), default=0.0) if k > 0 else 0.0
        command = ControlCommand(header=state.header, step=k, controller=req.target,
                                 input_names=list(state.input_names), input=list(result.command))
        handing = dataclasses.replace(handover, previous=previous, command=command, step=k, bump=bump)
        self.run.to(HANDING_OVER, time.monotonic(), handing)
        # the outgoing controller is standby before the plant can publish step k + 1
        client = self._set_active.get(previous)
        if client is not None and client.service_is_ready():
            client.call_async(SetActive.Request(active=False, step=k, bumpless=False, run_id=self.runs.run_id or '')
                              ).add_done_callback(lambda _f, h=handing: self._handed_over(h))
        else:
            self._handed_over(handing)

    def _handed_over(self, handover: Handover) -> None:
        if self.run.state is not HANDING_OVER or not self.run.current(handover):
            return                  # already done (its answer came after the tick gave up on it)
        self.run.to(RUNNING, time.monotonic())
        req = handover.request
        self._forward(handover.command, handover.step)
        self._event('switch', req.source, handover.previous, req.target, req.bumpless, handover.step, handover.bump,
                    '')
        self._sync_parameter()

    # -- faults -------------------------------------------------------------------------
    def _fault(self, name: str, reason: str, commands_usable: bool = False) -> None:
        """``name``, the active controller, failed. Hand over to the fallback; without one, a
        controller whose commands are still usable (an envelope fault) keeps commanding,
        otherwise the plant waits (the run is halted until a controller is activated or answers
        again, see :meth:`_resume`)."""
        if self.board.states.get(name) is not ACTIVE:
            return
        k = self._awaiting()
        fallback = self.settings.fallback_controller
        usable = bool(fallback) and fallback != name and self.board.ready(fallback)
        if not usable and commands_usable:
            self._event('fault', 'fault', name, '', True, k, math.nan, reason)
            self.get_logger().error(f'{name}: {reason}; no fallback available: it keeps commanding')
            return
        self._report_dropped(self.board.fail(name))
        if self.run.state is RUNNING:
            self.run.to(HALTED, time.monotonic())
        self._event('fault', 'fault', name, fallback if usable else '', True, k, math.nan, reason)
        if usable:
            self.board.request(fallback, k, True, 'fault')
            self._try_forward()
        else:
            self.get_logger().error(f'{name} failed ({reason}) and no fallback is available: the plant waits '
                                    'until a controller answers again or is activated')

    def _missing(self, name: str) -> None:
        """``name`` did not answer the plant's first state in time: not waited for any more; if
        the run was to start with it, it starts with the next ready controller."""
        k = self._awaiting()
        dropped = self.board.miss(name)
        wait = self.settings.start_timeout if self._has_endpoints(name) else self.settings.command_timeout
        reason = (f'missing: no command for the plant\'s first state within {wait:g} s (wall)'
                  f'{"" if self._has_endpoints(name) else " and no endpoints"}')
        if name == self.board.first and self._forwarded < 0:
            to = self.board.start_candidate(self.settings.fallback_controller) or ''
            self._event('fault', 'fault', name, to, False, k, math.nan,
                        f'{reason}; the run starts with {to or "the first controller that answers"}')
        else:
            self._event('fault', 'fault', name, '', False, k, math.nan, f'{reason}; not waited for')
        self._report_dropped(dropped)

    def _report_dropped(self, dropped: list[Request]) -> None:
        """Switches to a controller that failed or is missing do not happen: say so."""
        for req in dropped:
            if req.source != 'start':
                state = self.board.states[req.target].value
                self._event('refused', req.source, self.board.active, req.target, req.bumpless, req.step, math.nan,
                            f'{req.target} is {state}: the switch at step {req.step} is dropped')

    def _cannot_start(self) -> None:
        """No controller answered within start_timeout: the run cannot start; end, saying why."""
        states = ', '.join(f'{c}: {s.value}' for c, s in self.board.states.items())
        why = (f'no controller answered the plant\'s first state within {self.settings.start_timeout:g} s (wall) '
               f'({states}): the run cannot start')
        self.run.to(FAULTED, time.monotonic())
        self._event('fault', 'fault', '', '', False, self._awaiting(), math.nan, why)
        self.get_logger().error(why)
        for pub in (self._events_pub, self._status_pub):
            pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))     # the reason reaches the recorder
        self.exit_code = CANNOT_START
        self.finished = True

    # -- the clock ------------------------------------------------------------------------
    def _tick(self) -> None:
        if self.run.ended:
            return
        now = time.monotonic()
        stale = now - self.run.since > self.settings.command_timeout
        if self.run.state is ACTIVATING and stale:
            self._activation_late()
        elif self.run.state is HANDING_OVER and stale:
            self.get_logger().warning('the outgoing controller did not confirm standby; switching anyway')
            self._handed_over(self.run.handover)
        self._apply_start_rules(now)
        if self.run.ended:
            return
        self._adopt(now)
        self._try_forward()
        if self.run.state in (RUNNING, HALTED):
            self._apply_stall_rule(now)
        self._watch_observers(now)

    def _start_clock(self) -> float | None:
        """When the controllers' time to answer the first state began: its arrival, or the
        moment the observers listened if that was later (None before both)."""
        if self._first_state_at is None or self.gate.opened_at is None:
            return None
        return max(self._first_state_at, self.gate.opened_at)

    def _apply_start_rules(self, now: float) -> None:
        """Controllers silent for command_timeout after the first state are missing; no
        controller to start with after start_timeout: the run cannot start."""
        limit = self.settings.start_timeout
        if self._state is None:
            if limit and not self._no_plant_reported and now - self.gate.created_at > limit:
                self._no_plant_reported = True
                self.get_logger().warning(f'no plant state of this run on {self._state_topic} after {limit:g} s '
                                          '(wall); still waiting for the plant')
            return
        clock = self._start_clock()
        if clock is None:
            return
        for name in self.board.missing_at_start(now - clock, self._has_endpoints, self.settings.command_timeout,
                                                limit):
            self._missing(name)
        if (self.run.state is STARTING and limit and now - clock > limit
                and self.board.start_candidate(self.settings.fallback_controller) is None):
            self._cannot_start()

    def _has_endpoints(self, name: str) -> bool:
        """``name`` has a command publisher matched here: its process is up (or stopped)."""
        return self._command_subs[name].get_publisher_count() > 0

    def _apply_stall_rule(self, now: float) -> None:
        """The state the plant waits for is unanswered for command_timeout: the controllers
        that should have answered fail (:meth:`Board.overdue`)."""
        state = self._state
        if state is None or state.final or self._forwarded >= state.step:
            return
        lockstep = self.settings.mode == 'lockstep'
        # lockstep: late since the plant asked for the step (or the last forward); realtime: the
        # plant goes on under the held command, so late since the last forwarded command
        since = max(self._awaiting_since, self._last_forward) if lockstep else self._last_forward
        timeout = self.settings.command_timeout
        if now - since <= timeout:
            return
        k = state.step
        reason = f'no command within {timeout:g} s (wall) for step {k}'
        for name in self.board.overdue([c for c, kept in self._commands.items() if k not in kept], lockstep):
            if name == self.board.active:
                self._fault(name, reason)
            else:
                self._report_dropped(self.board.fail(name))     # a standby controller that stopped answering
                self._event('fault', 'fault', name, '', False, k, math.nan, f'standby: {reason}')
        self._try_forward()

    def _watch_observers(self, now: float) -> None:
        """Once a second: an observer that left is reported (it is never waited for again)."""
        if not self.gate.open or now - self._observers_checked_at < OBSERVER_CHECK_PERIOD:
            return
        self._observers_checked_at = now
        for loss in self.gate.losses(self._observer_counts()):
            self.get_logger().warning(loss)

    # -- reporting ----------------------------------------------------------------------
    def _sync_parameter(self) -> None:
        """Keep ``active_controller`` showing who is in charge (a switch from any source)."""
        self._own_update = True
        try:
            self.set_parameters([Parameter('active_controller', Parameter.Type.STRING, self.board.active)])
        finally:
            self._own_update = False

    def _event(self, kind: str, source: str, from_c: str, to_c: str, bumpless: bool, step: int, bump: float,
               reason: str, text: str = '') -> None:
        """Publish an event and the status; ``text`` (else one made from the kind) is logged
        and shown as the status's last event."""
        stamp = self._state.header.stamp if self._state is not None else None
        msg = SupervisorEvent(step=self._state.step if self._state else 0, kind=KINDS[kind], source=source,
                              from_controller=from_c, to_controller=to_c, bumpless=bumpless, effective_step=step,
                              bump=float(bump), reason=reason)
        if stamp is not None:
            msg.header.stamp = stamp
        self._events_pub.publish(msg)
        t = step * self.settings.dt
        text = {'request': f'request ({source}): {to_c} from step {step}',
                'refused': f'refused ({source}): {to_c}: {reason}',
                'switch': f'switch ({source}): {from_c or "-"} -> {to_c} at step {step} (t = {t:g} s), '
                          f'{"bumpless" if bumpless else "not bumpless"}, bump {bump:.4g}',
                'fault': f'fault: {from_c + ": " if from_c else ""}{reason}; fallback {to_c or "none"}',
                'recovered': f'recovered: {reason}'}[kind] if not text else text
        self._last_event = text
        if kind in ('fault', 'refused'):
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)
        self._publish_status()

    def _publish_status(self) -> None:
        msg = SupervisorStatus()
        if self._state is not None:
            msg.header.stamp, msg.step = self._state.header.stamp, self._state.step
        msg.active_controller = self.board.active
        msg.active_state = STATE_CODES[self.board.states[self.board.active]] if self.board.active else \
            SupervisorStatus.STATE_UNCONFIGURED
        msg.controllers = list(self.board.states)
        msg.controller_states = [STATE_CODES[v] for v in self.board.states.values()]
        msg.last_event = self._last_event
        self._status_pub.publish(msg)


def main(args: list[str] | None = None) -> int:
    return run(SupervisorNode, args)
