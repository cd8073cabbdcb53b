"""What every hosm_ros node shares: topic names, QoS, and a clean ``main``.

``run(node_factory)`` initialises rclpy without its own signal handlers, installs handlers
for SIGINT and SIGTERM that only ask the node to stop, spins until then (or until the node
says it has finished), lets the node finish its work (the recorder drains and closes its
bag) and shuts down without a traceback. ``run_members`` does the same for several nodes in one
process and one executor (the ``container`` executable, ``hosm launch --composed``).
"""

from __future__ import annotations

import os
import signal
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.timer import Timer

from hosm_ros import realtime
from hosm_ros.environment import prepare
from hosm_ros.nodes.params import AtomicParameterService
from hosm_ros.startgate import StartGate, node_names
from hosm_ros.teardown import DEFAULT_BOUND, exit_within

STATE_TOPIC = 'plant/state'
COMMAND_TOPIC = 'plant/command'
STATUS_TOPIC = '~/status'
#: Where a supervised controller publishes its commands (the supervisor forwards the active one's).
SUPERVISED_COMMAND_TOPIC = '~/command'
SUPERVISOR_STATUS_TOPIC = '~/status'
SUPERVISOR_EVENTS_TOPIC = '~/events'
CLOCK_TOPIC = '/clock'

#: Data topics: reliable, keep-last with room for a slow subscriber such as the recorder.
DATA_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
#: The supervisor's events, kept like /rosout: a subscriber that asks for transient-local
#: durability (the recorder, Foxglove) gets the last 1000 even if it matched after they happened.
EVENTS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Latched status: late joiners get the last message.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


class HosmNode(Node):
    """A node that can finish by itself (``finished``) and be asked to stop.

    Its parameter services are :class:`AtomicParameterService`: the standard six, with a
    ``SetParameters`` request (``ros2 param load`` of a file) applied as one change.
    """

    exit_code = 0
    _finished = False

    def __init__(self, node_name: str, **kwargs):
        super().__init__(node_name, start_parameter_services=False, **kwargs)
        self.parameter_service = AtomicParameterService(self)
        #: Called when the node finishes (:func:`run_members` wakes its executor with it).
        self.on_finished: Callable[[], None] = lambda: None

    @property
    def finished(self) -> bool:
        """Whether the node has finished by itself (the plant's run is complete, the recorder
        cannot write, the supervisor cannot start); setting it wakes the process's spin."""
        return self._finished

    @finished.setter
    def finished(self, value: bool) -> None:
        self._finished = value
        if value:
            self.on_finished()

    def on_stop(self, executor: Executor) -> None:
        """Called once after spinning ends, before the node is destroyed."""

    def listeners(self, topic: str) -> set[str]:
        """The names (and full names) of the nodes that subscribe to ``topic``, from the graph."""
        return set().union(*(node_names(i.node_namespace, i.node_name)
                             for i in self.get_subscriptions_info_by_topic(topic)))

    def gate_open(self, gate: StartGate, counts: Mapping[str, int], timeout: float) -> bool:
        """Whether ``gate`` lets this node's start go on (``counts``: matched subscribers per
        topic); a start that goes on short of listeners after ``timeout`` is logged."""
        if gate.open:
            return True
        ready = gate.check(counts, time.monotonic(), timeout, {t: self.listeners(t) for t in gate.named})
        if gate.warning:
            self.get_logger().warning(gate.warning)
        return ready


def make_executor() -> Executor:
    """rclpy's C++ events executor (about 1.4x the steps per second of the Python one in
    lockstep, see bench/); ``HOSM_EXECUTOR=single`` selects the SingleThreadedExecutor."""
    if os.environ.get('HOSM_EXECUTOR', 'events') == 'single':
        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


#: Wall-clock seconds the executor spins between two looks at a stop request (a signal's
#: handler only asks for the stop, which the spin loop then sees).
SPIN_SLICE = 0.05
#: The clock of the slice's timer: wall time, whatever the nodes' time source.
STEADY = Clock(clock_type=ClockType.STEADY_TIME)
#: Wall-clock seconds a stopping node gives its readers, all publishers together, to
#: acknowledge what it published last (so the recorder has a controller's last command).
ACK_BOUND = 1.0


def _wait_for_acks(node: Node, bound: float) -> None:
    """Until every reliable reader has every sample of every publisher, or ``bound`` passes."""
    from rclpy.duration import Duration
    deadline = time.monotonic() + bound
    for pub in list(node.publishers):
        left = deadline - time.monotonic()
        if left <= 0:
            return
        pub.wait_for_all_acked(Duration(seconds=left))


#: How a member of :func:`run_members` ended: its configuration was refused, it finished by
#: itself, or the process stopped it (a signal, the end of the run).
CONFIGURATION, FINISHED, STOPPED = 'configuration', 'finished', 'stopped'


@dataclass(frozen=True)
class Member:
    """One node of a process that :func:`run_members` spins.

    ``name`` labels its configuration error ('' for a process of one node: the program's name
    says it); ``ends_run``: its end stops every node of the process (the plant), which then
    exits with its code; ``stops_last``: stopped after every other node has left the executor,
    so that it drains alone what they published (the recorder).
    """

    factory: Callable[[], HosmNode]
    name: str = ''
    ends_run: bool = True
    stops_last: bool = False


def run(factory: Callable[[], HosmNode], args: Sequence[str] | None = None) -> int:
    """Create the node with ``factory`` and spin it until it finishes or a signal arrives.

    The stop handlers come first: a signal during ``rclpy.init`` or the factory only asks to
    stop, the node is then destroyed before it spins (the recorder closes its empty bag).
    A signal before the factory skips it: nothing of the run exists yet.
    """
    return run_members([Member(factory)], args)


def run_members(members: Sequence[Member], args: Sequence[str] | None = None,
                on_end: Callable[[str, int, str], None] = lambda name, code, how: None) -> int:
    """:func:`run` of several nodes in one process and one executor (``hosm_ros container``).

    The nodes are created in order; a configuration error of one is one line naming it and
    exit code 2 (the nodes created before it are stopped). The process stops when a member
    that ``ends_run`` finishes, on a signal, or when every node has finished; a node that
    finishes by itself before that is stopped and removed, and the others go on. ``on_end``
    hears each member's end: its ``name``, exit code and how it ended (:data:`CONFIGURATION`,
    :data:`FINISHED` by itself, or :data:`STOPPED` by the process).
    The exit code is the first ``ends_run`` member's, else the first non-zero one.
    """
    stop = {'requested': False}

    def request_stop(signum: int, frame: object) -> None:
        stop['requested'] = True

    program = os.path.basename(sys.argv[0])
    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    prepare()
    try:
        priority_note = realtime.apply_from_environment()   # before rclpy starts its threads
    except realtime.PriorityError as exc:
        print(f'[{program}] error: {exc}', file=sys.stderr)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        return 2
    rclpy.init(args=list(sys.argv if args is None else args),
               signal_handler_options=SignalHandlerOptions.NO)
    nodes: dict[int, HosmNode] = {}   # by index in members, in order
    executor = make_executor()
    configuration_error = False
    try:
        for i, member in enumerate(members):
            if stop['requested']:
                break
            nodes[i] = member.factory()
    except (ValueError, OSError, ParameterException) as exc:
        # A configuration error (bad parameter, unusable bag path): say what, no traceback.
        label = f'{members[len(nodes)].name}: ' if members[len(nodes)].name else ''
        print(f'[{program}] error: {label}{exc}', file=sys.stderr)
        on_end(members[len(nodes)].name, 2, CONFIGURATION)
        configuration_error = True
    if priority_note and nodes:
        log = nodes[min(nodes)].get_logger()
        (log.info if priority_note.startswith(realtime.APPLIED) else log.warning)(priority_note)
    spinning = dict(nodes)
    ended: dict[int, int] = {}

    def end(i: int) -> None:
        node = spinning.pop(i)
        try:
            node.on_stop(executor)   # e.g. the recorder finalises its bag
            _wait_for_acks(node, ACK_BOUND)
        finally:
            executor.remove_node(node)
            ended[i] = node.exit_code
            on_end(members[i].name, node.exit_code, FINISHED if node.finished else STOPPED)

    # The executor spins in its own loop (C++ for the events executor) until a node finishes
    # or SPIN_SLICE passes (for a signal's stop request to be seen), not one callback a call:
    # a lockstep step is several callbacks, and spin_once's return to Python after each cost
    # about 7 % of the composed mode's steps per second (measured here, old and new runs
    # alternating). The slice is a steady-clock timer's: the events executor's
    # spin_until_future_complete does not return at its timeout while callbacks keep coming,
    # as in a lockstep loop.
    finishing = Future()
    slicer: tuple[HosmNode, Timer] | None = None   # a spinning node and the slice's timer on it

    def wake() -> None:
        if not finishing.done():
            finishing.set_result(None)

    def keep_slicer() -> None:
        nonlocal slicer
        if slicer is not None and slicer[0] in spinning.values():
            return
        if slicer is not None:
            slicer[0].destroy_timer(slicer[1])
        node = next(iter(spinning.values()), None)
        slicer = None if node is None else (node, node.create_timer(SPIN_SLICE, wake, clock=STEADY))

    try:
        for node in spinning.values():
            node.on_finished = wake
            executor.add_node(node)
        keep_slicer()
        while spinning and not stop['requested'] and not configuration_error:
            executor.spin_until_future_complete(finishing, timeout_sec=SPIN_SLICE)
            if finishing.done():
                finishing = Future()
            done = [i for i, node in spinning.items() if node.finished]
            if any(members[i].ends_run for i in done):
                break
            for i in done:
                end(i)
            keep_slicer()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        try:
            for last in (False, True):
                for i in [i for i in spinning if members[i].stops_last is last]:
                    end(i)
        finally:
            if configuration_error:
                code = 2
            else:
                codes = [ended.get(i, node.exit_code) for i, node in nodes.items()]
                leading = [ended.get(i, node.exit_code) for i, node in nodes.items() if members[i].ends_run]
                code = leading[0] if leading else next((c for c in codes if c), 0)
            if nodes:
                exit_within(DEFAULT_BOUND, code)   # the DDS teardown can livelock: see teardown.py
            for node in nodes.values():
                node.destroy_node()
            rclpy.try_shutdown()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    return code
