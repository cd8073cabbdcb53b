"""What the supervisor decides, without ROS: its states, switch requests, the start, faults.

The supervisor node forwards one controller's commands to the plant; this module holds the
rules it follows, so that they are tested offline:

- :class:`SupervisorSettings` is its parameter schema (one definition for the node, the CLI and
  the docs);
- :class:`ControllerState` and :class:`RunState` are the states of each controller and of the
  run; :data:`CONTROLLER_TRANSITIONS` and :data:`RUN_TRANSITIONS` list every legal change with
  its cause, in one place, and anything else is refused (:class:`IllegalTransition`);
- :class:`Board` keeps each controller's state, accepts or refuses switch requests with a
  reason, turns "as soon as possible" or "at sim time t" into the plant step the switch takes
  effect at, and holds the start and stall rules (:meth:`Board.start_candidate`,
  :meth:`Board.overdue`);
- :class:`Run` is the run's state and the switch under way (:class:`Handover`);
- the observers (recorder, viewers) are waited for at the start only, by
  :class:`hosm_ros.startgate.StartGate` (the plant and the controllers use it too);
- :class:`RunMembership` tells this run's messages from another run's (``run_id``);
- :class:`EnvelopeMonitor` watches the active controller's sliding variable: ``|s|`` above the
  envelope in ``envelope_fraction`` of the last ``envelope_steps`` steps is a fault (a
  divergence, or a sustained limit cycle larger than the envelope).

The start, decided here: the run starts with ``active_controller`` (empty: the first) at step
0. A controller that does not answer the plant's state 0 is *missing*, and no longer waited
for, after ``command_timeout`` (at least ``DISCOVERY_GRACE``, 5 s, for discovery) if it has no
DDS endpoints (never started, killed), after
``start_timeout`` if it has (a controller waits for its own observers before its first
answer; one stopped with SIGSTOP keeps its endpoints and never answers); both counted from
state 0, or from the moment the supervisor's observers listen if that is later. If the one to
start with is missing (or refuses to take over), the run starts with ``fallback_controller``,
or without one with the first of ``controllers`` that answered, and says so (a fault event).
A missing controller that answers later becomes standby and can be switched to. If no
controller has answered within ``start_timeout``, the run cannot start: the supervisor says
why and ends (exit code 3).

Joining and leaving, decided here too (``controllers`` is live, as ros2_control's
``load_controller`` and ``unload_controller``): a name added joins the board *unconfigured*
and becomes standby once it answers a state; until then it is never waited for (a joiner
counts only once it has answered), so a slow or absent joiner cannot stall a lockstep run. A
name removed leaves the board if :data:`LEAVE_RULES` allow its state and no switch involves it
(:meth:`Board.leave_refusal`): the active controller, the fallback, the target of a pending
switch and the last controller stay, and the removal is refused with the reason.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import re
from collections import deque
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from plant_sim.schema import Constraint, Schema, param


#: Wall-clock seconds a controller without endpoints in this node's graph is still waited for
#: at the start (its endpoints may not be discovered yet), when ``command_timeout`` is shorter.
DISCOVERY_GRACE = 5.0

class ControllerState(enum.Enum):
    """Where one supervised controller stands (``SupervisorStatus.STATE_*`` in the status)."""

    UNCONFIGURED = 'unconfigured'   # named in ``controllers``; no answer yet
    MISSING = 'missing'             # no answer to the plant's first state within command_timeout
    STANDBY = 'standby'             # answers every state; its commands are not forwarded
    ACTIVE = 'active'               # its commands are forwarded to the plant
    FAILED = 'failed'               # stopped answering, sent a non-finite command or left the envelope


UNCONFIGURED, MISSING, STANDBY, ACTIVE, FAILED = (
    ControllerState.UNCONFIGURED, ControllerState.MISSING, ControllerState.STANDBY, ControllerState.ACTIVE,
    ControllerState.FAILED)

#: Every legal change of a controller's state, with its cause. Anything else is refused.
CONTROLLER_TRANSITIONS: dict[tuple[ControllerState, ControllerState], str] = {
    (UNCONFIGURED, STANDBY): 'it answers a state (with a finite command)',
    (UNCONFIGURED, MISSING): 'no answer to the first state within command_timeout',
    (MISSING, STANDBY): 'it answers after all',
    (STANDBY, ACTIVE): 'a switch to it (it answered the state and took over)',
    (STANDBY, FAILED): 'lockstep: no answer to a state within command_timeout; or it would not take over',
    (ACTIVE, STANDBY): 'a switch to another controller',
    (ACTIVE, FAILED): 'a fault: no command in time, a non-finite command, |s| outside the envelope',
    (FAILED, STANDBY): 'a finite command again',
}


#: Whether a controller in each state may leave the run (be removed from ``controllers``) while
#: it goes on: None, it is dropped with its subscriptions; else the reason it stays.
LEAVE_RULES: dict[ControllerState, str | None] = {
    UNCONFIGURED: None,
    MISSING: None,
    STANDBY: None,
    FAILED: None,
    ACTIVE: 'it is the active controller: switch to another one first',
}


class RunState(enum.Enum):
    """Where the supervised run stands."""

    STARTING = 'starting'           # before the first command: state 0, observers, a controller to start with
    ACTIVATING = 'activating'       # set_active(true) sent to a switch's target; its answer awaited
    HANDING_OVER = 'handing over'   # the target took over; the outgoing controller is being made standby
    RUNNING = 'running'             # the active controller's commands are forwarded
    HALTED = 'halted'               # nobody in charge after a fault: the plant waits for a switch
    FINISHED = 'finished'           # the plant's final state came
    FAULTED = 'faulted'             # no controller could start within start_timeout: the supervisor ends


STARTING, ACTIVATING, HANDING_OVER, RUNNING, HALTED, FINISHED, FAULTED = (
    RunState.STARTING, RunState.ACTIVATING, RunState.HANDING_OVER, RunState.RUNNING, RunState.HALTED,
    RunState.FINISHED, RunState.FAULTED)

#: Every legal change of the run's state, with its cause. Anything else is refused.
RUN_TRANSITIONS: dict[tuple[RunState, RunState], str] = {
    (STARTING, ACTIVATING): 'observers listen (or start_timeout passed) and the controller to start with '
                            'answered state 0',
    (STARTING, FAULTED): 'no controller answered state 0 within start_timeout',
    (ACTIVATING, HANDING_OVER): 'the target took over and answered with its command',
    (ACTIVATING, STARTING): 'the first activation was refused: the next controller is tried',
    (ACTIVATING, RUNNING): 'a switch was refused: the active controller goes on',
    (ACTIVATING, HALTED): 'a switch was refused and nobody is in charge',
    (HANDING_OVER, RUNNING): 'the outgoing controller is standby (or did not confirm in time): the target\'s '
                             'command is forwarded',
    (RUNNING, ACTIVATING): 'a switch is due and its target answered the state',
    (RUNNING, HALTED): 'the active controller failed',
    (HALTED, ACTIVATING): 'a switch (the fallback, a request) is due and its target answered the state',
    **{(state, FINISHED): 'the plant\'s final state' for state in (STARTING, ACTIVATING, HANDING_OVER, RUNNING,
                                                                     HALTED)},
}


class IllegalTransition(RuntimeError):
    """A state change that the transition tables do not allow (a bug in the caller)."""


def _check_transition(table: Mapping[tuple[Any, Any], str], what: str, old: Any, new: Any) -> None:
    if (old, new) not in table:
        msg = f'{what}: {old.value} -> {new.value} is not a legal transition'
        raise IllegalTransition(msg)


#: A ROS node name (rcl's rule): each controller's topics are ``/<name>/command`` and ``/<name>/status``.
NODE_NAME = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')


def _nondecreasing(values: Sequence[float]) -> bool:
    return all(a <= b for a, b in zip(values, values[1:]))


@dataclass(frozen=True)
class SupervisorSettings:
    """The supervisor's parameters."""

    controllers: tuple[str, ...] = param([], doc='controller node names it manages; set it while running: a name '
                                         'added joins the run (standby once it answers a state), one removed '
                                         'leaves it (not the active one, nor the fallback)')
    active_controller: str = param('', doc='the controller that commands the plant (empty: the first); set it '
                                   'to switch')
    fallback_controller: str = param('', doc='taken over when the active controller fails (empty: none)')
    bumpless: bool = param(True, doc='switches take over from the command in force (parameter and schedule)')
    schedule_times: tuple[float, ...] = param([], unit='s', doc='sim times of scheduled switches', min=0.0)
    schedule_controllers: tuple[str, ...] = param([], doc='the controller each scheduled switch hands over to')
    dt: float = param(1e-3, unit='s', doc='the plant\'s control period', min=0.0, min_exclusive=True,
                      read_only=True)
    mode: str = param('lockstep', doc='the plant\'s mode', choices=('lockstep', 'realtime'), read_only=True)
    command_timeout: float = param(1.0, unit='s (wall)', doc='no command from the active controller for this '
                                   'long is a fault', min=0.0, min_exclusive=True)
    envelope: float = param(0.0, unit='s units', doc='|s| above this in envelope_fraction of the last '
                            'envelope_steps steps is a fault (0: off)', min=0.0)
    envelope_steps: int = param(200, doc='the window of steps the envelope is judged over', min=1)
    envelope_fraction: float = param(0.5, doc='|s| outside the envelope in this fraction of the window is a fault '
                                     '(1: every step of it; 0.5 catches limit cycles of amplitude above '
                                     '1.41 envelope)', min=0.0, max=1.0, min_exclusive=True)
    required_subscribers: int = param(1, doc='command subscribers (the plant, the recorder) to wait for before '
                                      'the first command (never again once running)', min=0)
    required_readers: tuple[str, ...] = param([], doc='nodes that must listen on plant/command before the first '
                                              'command, by name (a viewer cannot stand in for the recorder)')
    required_event_subscribers: int = param(0, doc='event subscribers (the recorder) to wait for before the first '
                                            'command (never again once running)', min=0)
    start_timeout: float = param(30.0, unit='s (wall)', doc='wait at most this long for the required subscribers '
                                 '(then start with a warning), and for a controller to answer the plant\'s state 0 '
                                 '(then end: the run cannot start); 0: wait for ever', min=0.0, max=3600.0)
    run_id: str = param('', doc='the run supervised: plant states, commands and statuses of another run are '
                        'ignored (empty: the run of the first plant state at step 0)', read_only=True)

    CONSTRAINTS = (
        Constraint('controllers names each controller once', lambda p: len(set(p['controllers'])) ==
                   len(p['controllers'])),
        Constraint('controllers are node names (letters, digits and underscores, not starting with a digit)',
                   lambda p: all(NODE_NAME.fullmatch(c) for c in p['controllers'])),
        Constraint('schedule_controllers has one entry per schedule_times entry',
                   lambda p: len(p['schedule_controllers']) == len(p['schedule_times'])),
        Constraint('schedule_times is nondecreasing', lambda p: _nondecreasing(p['schedule_times'])),
        Constraint('schedule_controllers are among controllers',
                   lambda p: set(p['schedule_controllers']) <= set(p['controllers'])),
        Constraint('active_controller is one of controllers (empty: the first; the one in charge cannot leave '
                   'before a switch to another)', lambda p: p['active_controller'] in ('', *p['controllers'])),
        Constraint('fallback_controller is empty or one of controllers (the fallback cannot leave before another, '
                   'or none, is chosen)',
                   lambda p: not p['fallback_controller'] or p['fallback_controller'] in p['controllers']),
    )


SUPERVISOR_SCHEMA = Schema.from_dataclass(SupervisorSettings)


@dataclass(frozen=True)
class Request:
    """A switch to ``target`` from plant step ``step`` on."""

    target: str
    step: int
    bumpless: bool
    source: str            # service | parameter | schedule | fault


class SwitchRefused(ValueError):
    """A switch request that cannot be carried out, with the reason."""


class Board:
    """Controllers' states, the active one and the switches waiting for their step.

    The states change only through :meth:`set`, which follows :data:`CONTROLLER_TRANSITIONS`;
    the active controller is the one whose state is ACTIVE (at most one).
    """

    def __init__(self, controllers: Sequence[str], active: str, dt: float):
        if not controllers:
            msg = 'a supervisor needs at least one controller'
            raise ValueError(msg)
        self.dt = dt
        self.states = {name: UNCONFIGURED for name in controllers}
        #: joined while the supervisor ran and not answered yet: never waited for
        self.joining: set[str] = set()
        #: the controller the run starts with; nobody commands before step 0
        self.first = active or controllers[0]
        self.pending: list[Request] = [Request(self.first, 0, False, 'start')]

    @property
    def active(self) -> str:
        return next((name for name, state in self.states.items() if state is ACTIVE), '')

    def set(self, name: str, new: ControllerState) -> None:
        """Change ``name``'s state; raise :class:`IllegalTransition` for a change not in the table."""
        _check_transition(CONTROLLER_TRANSITIONS, name, self.states[name], new)
        self.states[name] = new

    def ready(self, name: str) -> bool:
        """``name`` answers states: it can take over."""
        return self.states.get(name) in (STANDBY, ACTIVE)

    def step_of(self, t: float) -> int:
        """The first plant step at or after sim time ``t``."""
        return max(0, math.ceil(t / self.dt - 1e-9))

    def refusal(self, target: str) -> str | None:
        """Why a switch to ``target`` cannot be asked for now, or None."""
        if target not in self.states:
            return f'unknown controller {target!r} (controllers: {", ".join(self.states)})'
        state = self.states[target]
        if state is FAILED:
            return f'{target} has failed; it can be activated again once it answers'
        if state is MISSING:
            return (f'{target} is missing (it did not answer the plant\'s first state); it can be activated once '
                    'it answers')
        if state is UNCONFIGURED:
            return f'{target} is not ready (no state answered yet)'
        return None

    def request(self, target: str, step: int, bumpless: bool, source: str) -> Request:
        """Queue a switch, or raise :class:`SwitchRefused` saying why not."""
        reason = self.refusal(target)
        if reason:
            raise SwitchRefused(reason)
        return self._queue(Request(target, step, bumpless, source))

    def schedule(self, target: str, step: int, bumpless: bool) -> Request:
        """Queue a scheduled switch (made before anyone answered: its target is judged when due)."""
        if target not in self.states:
            raise SwitchRefused(self.refusal(target))
        return self._queue(Request(target, step, bumpless, 'schedule'))

    def _queue(self, req: Request) -> Request:
        self.pending = sorted([*self.pending, req], key=lambda r: r.step)
        return req

    def due(self, step: int) -> Request | None:
        """The request to carry out at plant step ``step`` (the latest of those due), if any;
        it stays queued until :meth:`done` says it was carried out or refused."""
        due = [r for r in self.pending if r.step <= step]
        return due[-1] if due else None

    def done(self, step: int) -> None:
        """Every request due at ``step`` is settled (the latest carried out, older superseded)."""
        self.pending = [r for r in self.pending if r.step > step]

    def switched(self, target: str) -> str:
        """``target`` is active now; return the controller it replaced ('' if none)."""
        previous = self.active
        if previous:
            self.set(previous, STANDBY)
        self.set(target, ACTIVE)
        return previous

    def fail(self, name: str) -> list[Request]:
        """``name`` failed: its pending requests are dropped (and returned, to be reported)."""
        self.set(name, FAILED)
        return self._drop(name)

    def miss(self, name: str) -> list[Request]:
        """``name`` did not answer the first state in time: missing, its requests dropped."""
        self.set(name, MISSING)
        return self._drop(name)

    def _drop(self, name: str) -> list[Request]:
        dropped = [r for r in self.pending if r.target == name]
        self.pending = [r for r in self.pending if r.target != name]
        return dropped

    def answering(self, name: str) -> ControllerState | None:
        """``name`` sent a finite command: an unconfigured, missing or failed controller is
        standby now (a joiner is one of the run from then on). Returns the state it left (None
        when it was answering already)."""
        state = self.states.get(name)
        if state in (UNCONFIGURED, MISSING, FAILED):
            self.set(name, STANDBY)
            self.joining.discard(name)
            return state
        return None

    # -- joining and leaving ------------------------------------------------------------
    def join(self, name: str) -> None:
        """``name`` joins the running supervisor: unconfigured, and not waited for until it
        has answered a state (:meth:`awaited`), nor ever declared missing."""
        if name in self.states:
            msg = f'{name} is supervised already'
            raise ValueError(msg)
        self.states[name] = UNCONFIGURED
        self.joining.add(name)

    def leave_refusal(self, name: str, fallback: str, switching: Collection[str] = ()) -> str | None:
        """Why ``name`` cannot leave now, or None. ``switching``: the controllers of the
        switch under way (its target and the one handing over)."""
        if name not in self.states:
            return f'{name} is not supervised (controllers: {", ".join(self.states)})'
        reason = LEAVE_RULES[self.states[name]]
        if reason is None and name == fallback:
            reason = 'it is the fallback_controller: choose another fallback first'
        if reason is None and name in switching:
            reason = 'a switch to or from it is under way: remove it once the switch is done'
        pending = [r for r in self.pending if r.target == name]
        if reason is None and pending:
            r = pending[0]
            why = 'the run starts with it' if r.source == 'start' else f'a switch to it is due at step {r.step} ' \
                f'({r.source})'
            reason = f'{why}: remove it once that is done'
        return f'{name} cannot leave: {reason}' if reason else None

    def change_refusals(self, controllers: Sequence[str], fallback: str, switching: Collection[str] = ()) -> list[str]:
        """Why the supervised set cannot become ``controllers`` now (empty: it can): each
        controller removed must be free to leave, and one at least stays."""
        if not controllers:
            return ['controllers cannot be empty: one controller at least stays supervised']
        leaving = [c for c in self.states if c not in controllers]
        return [r for c in leaving if (r := self.leave_refusal(c, fallback, switching))]

    def change(self, controllers: Sequence[str]) -> tuple[list[str], dict[str, ControllerState]]:
        """The supervised set becomes ``controllers`` (:meth:`change_refusals` said it may):
        the names joined, and those that left with the state each had."""
        left = {c: self.leave(c) for c in list(self.states) if c not in controllers}
        joined = [c for c in controllers if c not in self.states]
        for c in joined:
            self.join(c)
        self.order(controllers)
        return joined, left

    def leave(self, name: str) -> ControllerState:
        """``name`` leaves (:meth:`leave_refusal` said it may); returns the state it had."""
        reason = self.leave_refusal(name, fallback='')
        if reason:
            raise SwitchRefused(reason)   # a bug in the caller, which asks first
        self.joining.discard(name)
        return self.states.pop(name)

    def order(self, controllers: Sequence[str]) -> None:
        """Keep the states in the order of ``controllers`` (the order the status shows)."""
        self.states = {c: self.states[c] for c in controllers if c in self.states}

    # -- the start and stall rules ------------------------------------------------------
    def start_candidate(self, fallback: str, exclude: Collection[str] = ()) -> str | None:
        """Whom the run starts with: the first controller (``active_controller``) if it is
        ready; else ``fallback`` if ready; else the first ready one in ``controllers`` order;
        None while nobody is ready. ``exclude``: controllers not to consider."""
        order = [self.first, fallback, *self.states]
        return next((c for c in order if c and c not in exclude and self.ready(c)), None)

    def unanswered_at_start(self) -> list[str]:
        """The controllers that have not answered yet (joiners apart: they are never missing)."""
        return [c for c, state in self.states.items() if state is UNCONFIGURED and c not in self.joining]

    def missing_at_start(self, waited: float, has_endpoints: Callable[[str], bool], command_timeout: float,
                         start_timeout: float) -> list[str]:
        """The controllers not answering the first state that are given up on after ``waited``
        seconds: one without endpoints (never started, or dead) after ``command_timeout``; one
        whose endpoints are there after ``start_timeout`` (0: never), since a controller waits
        for its own observers before its first answer, as the supervisor does (one stopped
        with SIGSTOP keeps its endpoints and never answers: it is missing then too)."""
        def given_up(name: str) -> bool:
            if not has_endpoints(name):
                # DDS discovery between two processes can take seconds on a loaded machine: a
                # controller the plant already sees may not be in this node's graph yet
                return waited > max(command_timeout, DISCOVERY_GRACE)
            return bool(start_timeout) and waited > max(start_timeout, command_timeout)
        return [c for c in self.unanswered_at_start() if given_up(c)]

    def overdue(self, behind: Collection[str], lockstep: bool) -> list[str]:
        """Of the controllers ``behind`` (no command for the state the plant waits for, for
        command_timeout), the ones that fail: the active one, and in lockstep (where the plant
        waits for every controller) a standby one. In realtime a standby one may lag."""
        return [c for c in behind if self.states.get(c) is ACTIVE or (lockstep and self.states.get(c) is STANDBY)]

    def awaited(self, lockstep: bool) -> list[str]:
        """In lockstep every controller that answers (or may still: unconfigured at the start)
        answers each state before it is forwarded, so that all see every state and two runs
        agree; the missing and failed ones are not waited for, nor a joiner until it has
        answered a state (it cannot stall the run). In realtime nobody is waited for."""
        if not lockstep:
            return []
        return [c for c, state in self.states.items()
                if state is STANDBY or (state is UNCONFIGURED and c not in self.joining)]


@dataclass(frozen=True)
class Handover:
    """A switch under way: the request, the plant state it is carried out at (a PlantState),
    the attempt (set_active is asked again when unanswered) and, once the target took over,
    what is forwarded when the outgoing controller is standby."""

    request: Request
    state: Any
    attempt: int = 1
    previous: str = ''
    command: Any = None
    step: int = 0
    bump: float = 0.0

    def again(self) -> Handover:
        """The next attempt (a new object: an answer to an earlier one is recognised as stale)."""
        return dataclasses.replace(self, attempt=self.attempt + 1)


class Run:
    """The run's state (:class:`RunState`), since when (wall clock) and the switch under way.

    It changes only through :meth:`to`, which follows :data:`RUN_TRANSITIONS`; an answer that
    comes for a handover no longer current (given up on, retried) is recognised by identity.
    """

    def __init__(self, now: float):
        self.state = STARTING
        self.since = now
        self.handover: Handover | None = None

    def to(self, new: RunState, now: float, handover: Handover | None = None) -> None:
        _check_transition(RUN_TRANSITIONS, 'run', self.state, new)
        self.state, self.since = new, now
        self.handover = handover if new in (ACTIVATING, HANDING_OVER) else None

    def retry(self, handover: Handover, now: float) -> None:
        """Activating again (the same switch, a new attempt): no change of state."""
        if self.state is not ACTIVATING:
            msg = f'run: a retry while {self.state.value}'
            raise IllegalTransition(msg)
        self.handover, self.since = handover, now

    def current(self, handover: Handover) -> bool:
        """``handover`` is the switch under way (not one given up on)."""
        return self.handover is handover

    @property
    def ended(self) -> bool:
        return self.state in (FINISHED, FAULTED)

    @staticmethod
    def settled(started: bool, active: str) -> RunState:
        """Where a refused switch leaves the run: still starting if no command was forwarded
        yet, running if somebody is in charge, halted if nobody is."""
        if not started:
            return STARTING
        return RUNNING if active else HALTED


class Verdict(enum.Enum):
    """Whose a message is."""

    OURS = 'ours'
    FOREIGN = 'foreign'
    UNDECIDED = 'undecided'         # the run is not known yet (no plant state at step 0 seen)


#: Said with every report of another run's traffic: the cure.
ISOLATION_ADVICE = 'give each run its own ROS_DOMAIN_ID'


class RunMembership:
    """The run the supervisor supervises, and the other runs' traffic it ignores.

    With ``run_id`` given (``hosm launch`` gives every node of a run the same), a message is
    this run's when it carries that id. Without one, the supervisor adopts the id of the first
    plant state at step 0 it sees (a plant waits there for its first command; one past it is
    driven by another supervisor). An empty id is an id like any other: nodes that stamp none
    are one run. Until the run is known, controllers' messages are UNDECIDED (to be judged
    once it is). Each foreign run is reported once (:attr:`report`).
    """

    def __init__(self, run_id: str = ''):
        self.run_id: str | None = run_id or None
        self.report = ''
        self.ignored = 0
        self._reported: set[str] = set()

    @property
    def known(self) -> bool:
        return self.run_id is not None

    def plant_state(self, run_id: str, step: int, topic: str) -> Verdict:
        """A plant state on ``topic``: adopts its run at step 0 when none is known yet."""
        if self.run_id is None and step == 0:
            self.run_id = run_id
        if self.run_id is None:
            return self._foreign(run_id, f'a plant already at step {step} (run {_shown(run_id)}) publishes on '
                                         f'{topic}: driven by another supervisor, ignored (set run_id to join it)')
        if run_id == self.run_id:    # the every-step case first: no report text made for it
            self.report = ''
            return Verdict.OURS
        return self._judge(run_id, f'a plant of another run (id {_shown(run_id)}) publishes on {topic}')

    def controller_message(self, run_id: str, topic: str) -> Verdict:
        """A command or status on ``topic`` (``/<name>/command``, ``/<name>/status``)."""
        self.report = ''
        if self.run_id is None:
            return Verdict.UNDECIDED
        if run_id == self.run_id:
            return Verdict.OURS
        return self._judge(run_id, f'a controller of another run (id {_shown(run_id)}) publishes on {topic}')

    def _judge(self, run_id: str, what: str) -> Verdict:
        self.report = ''
        if run_id == self.run_id:
            return Verdict.OURS
        return self._foreign(run_id, f'{what}: ignored (this supervisor follows run {_shown(self.run_id)})')

    def _foreign(self, run_id: str, what: str) -> Verdict:
        self.report = ''
        self.ignored += 1
        if run_id not in self._reported:
            self._reported.add(run_id)
            self.report = f'{what}; {ISOLATION_ADVICE}'
        return Verdict.FOREIGN


def _shown(run_id: str | None) -> str:
    return run_id if run_id else '(none)'


class EnvelopeMonitor:
    """The active controller's sliding variable against an envelope.

    Over the last ``steps`` samples, ``|s|`` (the largest channel's) above ``envelope`` in at
    least ``fraction`` of them is a fault. A divergence is outside all the time; a sustained
    limit cycle of amplitude ``A`` is outside a fraction ``1 - (2/pi) asin(envelope/A)`` of
    the time (2/3 for ``A = 2 envelope``), while a transient (the reaching phase after a set
    point step) passes if it is shorter than ``fraction * steps``. ``fraction = 1`` asks for
    ``steps`` consecutive samples outside.
    """

    def __init__(self, envelope: float, steps: int, fraction: float = 0.5):
        self.envelope, self.steps = envelope, steps
        self.needed = max(1, math.ceil(fraction * steps - 1e-9))
        self.window: deque[float] = deque(maxlen=steps)
        self.outside = 0

    def reset(self) -> None:
        self.window.clear()
        self.outside = 0

    def update(self, s: Sequence[float]) -> str | None:
        if self.envelope <= 0:
            return None
        if not all(math.isfinite(v) for v in s):
            return f'non-finite sliding variable {list(s)}'
        worst = max((abs(v) for v in s), default=0.0)
        if len(self.window) == self.steps and self.window[0] > self.envelope:
            self.outside -= 1
        self.window.append(worst)
        self.outside += worst > self.envelope
        if self.outside >= self.needed:
            return (f'|s| above the envelope {self.envelope:g} in {self.outside} of the last {len(self.window)} '
                    f'steps (peak {max(self.window):.4g})')
        return None
