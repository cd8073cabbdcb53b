"""What every hosm_ros node shares: topic names, QoS, and a clean ``main``.

``run(node_factory)`` initialises rclpy without its own signal handlers, installs handlers
for SIGINT and SIGTERM that only ask the node to stop, spins until then (or until the node
says it has finished), lets the node finish its work (the recorder drains and closes its
bag) and shuts down without a traceback.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from collections.abc import Callable, Mapping, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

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

    finished = False
    exit_code = 0

    def __init__(self, node_name: str, **kwargs):
        super().__init__(node_name, start_parameter_services=False, **kwargs)
        self.parameter_service = AtomicParameterService(self)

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


def run(factory: Callable[[], HosmNode], args: Sequence[str] | None = None) -> int:
    """Create the node with ``factory`` and spin it until it finishes or a signal arrives.

    The stop handlers come first: a signal during ``rclpy.init`` or the factory only asks to
    stop, the node is then destroyed before it spins (the recorder closes its empty bag).
    A signal before the factory skips it: nothing of the run exists yet.
    """
    stop = {'requested': False}

    def request_stop(signum: int, frame: object) -> None:
        stop['requested'] = True

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    prepare()
    try:
        priority_note = realtime.apply_from_environment()   # before rclpy starts its threads
    except realtime.PriorityError as exc:
        print(f'[{os.path.basename(sys.argv[0])}] error: {exc}', file=sys.stderr)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        return 2
    rclpy.init(args=list(sys.argv if args is None else args),
               signal_handler_options=SignalHandlerOptions.NO)
    node: HosmNode | None = None
    executor = make_executor()
    code = 0
    try:
        if not stop['requested']:
            node = factory()
            if priority_note:
                log = node.get_logger()
                (log.info if priority_note.startswith(realtime.APPLIED) else log.warning)(priority_note)
    except (ValueError, OSError, ParameterException) as exc:
        # A configuration error (bad parameter, unusable bag path): say what, no traceback.
        print(f'[{os.path.basename(sys.argv[0])}] error: {exc}', file=sys.stderr)
        code = 2
    try:
        if node is not None:
            executor.add_node(node)
            while not stop['requested'] and not node.finished:
                executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            try:
                node.on_stop(executor)   # e.g. the recorder finalises its bag
                _wait_for_acks(node, ACK_BOUND)
            finally:
                code = node.exit_code
                exit_within(DEFAULT_BOUND, code)   # the DDS teardown can livelock: see teardown.py
                node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code
