"""Recorder node: every topic of the run (or a chosen list) into a rosbag2 bag.

Messages are taken serialized (no decoding) and written with :class:`BagWriter`; bag timestamps are
sim time at reception: the time of the last /clock message recorded (or wall time with
``timestamps: wall``). The bag is created at start (a bad path is refused at once)
and finalised when the node stops: on SIGINT/SIGTERM it first drains what has arrived.
"""

from __future__ import annotations

import importlib
import struct
import time
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from hosm_ros.bag.selection import TopicSelection
from hosm_ros.bag.writer import COMPRESSIONS, STORAGES, BagError, BagWriter, QosInfo
from hosm_ros.nodes.common import CLOCK_TOPIC, HosmNode, run
from hosm_ros.nodes.params import SchemaParameters
from plant_sim.schema import Schema, param


@dataclass(frozen=True)
class RecorderSettings:
    output: str = param('', doc='bag directory to create (empty: rosbag2_<date>-<time> here)', read_only=True)
    storage: str = param('mcap', doc='storage plugin', choices=tuple(STORAGES), read_only=True)
    compression: str = param('none', doc='zstd: compressed MCAP chunks (sqlite3: per message)',
                             choices=COMPRESSIONS, read_only=True)
    topics: tuple[str, ...] = param([], doc='topics to record (empty: every topic discovered)', read_only=True)
    topic_regex: str = param('', doc='record only topics matching this regular expression (empty: all)',
                             read_only=True)
    exclude_regex: str = param('', doc='do not record topics matching this regular expression', read_only=True)
    max_bag_size: int = param(0, unit='bytes', doc='start a new storage file at this size (0: never)', min=0,
                              read_only=True)
    max_bag_duration: float = param(0.0, unit='s', doc='start a new storage file after this span of bag time '
                                    '(0: never)', min=0.0, read_only=True)
    flush_period: float = param(1.0, unit='s (wall)', doc='put what was received on disk this often; '
                                'a killed recorder loses at most this much', min=0.0, min_exclusive=True,
                                read_only=True)
    custom_data: tuple[str, ...] = param([], doc='key=value pairs stored in metadata.yaml and in every storage '
                                         'file (the run: scenario, run id, ...)', read_only=True)
    timestamps: str = param('sim', doc='bag timestamps: sim (the last /clock recorded, like ros2 bag '
                            '--use-sim-time) or wall (system time)', choices=('sim', 'wall'), read_only=True)
    discovery_period: float = param(0.1, unit='s (wall)', doc='how often to look for new topics',
                                    min=0.0, min_exclusive=True, read_only=True)


SCHEMA = Schema.from_dataclass(RecorderSettings)


def clock_stamp_ns(data: bytes) -> int:
    """The time in a serialized rosgraph_msgs/Clock (CDR: 4-byte header, int32 sec, uint32 nanosec)."""
    sec, nanosec = struct.unpack_from('<iI' if data[1] == 1 else '>iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def message_class(msgtype: str) -> Any:
    """The Python class of ``pkg/msg/Name``."""
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def _qos_info(profile: QoSProfile) -> QosInfo:
    return QosInfo(
        history=int(profile.history), depth=int(profile.depth), reliability=int(profile.reliability),
        durability=int(profile.durability), deadline_ns=profile.deadline.nanoseconds,
        lifespan_ns=profile.lifespan.nanoseconds, liveliness=int(profile.liveliness),
        liveliness_lease_ns=profile.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def _subscription_qos(offered: list[QoSProfile]) -> QoSProfile:
    """Like ros2 bag: reliable / transient-local only if every publisher offers it."""
    reliable = bool(offered) and all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = bool(offered) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=1000,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class RecorderNode(HosmNode):
    def __init__(self, node_name: str = 'recorder', **kwargs: Any):
        super().__init__(node_name, **kwargs)
        values = SchemaParameters(self, SCHEMA).values
        self.settings = SCHEMA.build(RecorderSettings, values)
        output = self.settings.output or datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
        custom = dict(item.split('=', 1) for item in self.settings.custom_data if '=' in item)
        self._selection = TopicSelection.build((self.resolve_topic_name(t) for t in self.settings.topics),
                                               self.settings.topic_regex, self.settings.exclude_regex)
        try:
            self.bag = BagWriter(output, self.settings.storage, self.settings.compression, custom,
                                 self.settings.max_bag_size, round(self.settings.max_bag_duration * 1e9))
        except BagError as exc:
            raise ValueError(str(exc)) from exc
        self._failed = False
        # Sim time from the /clock messages taken here: no time source of its own.
        self._sim_time = self.settings.timestamps == 'sim'
        self._now_ns = 0
        self._record_clock = self._selected(CLOCK_TOPIC)
        self._recorded: dict[str, Any] = {}
        self._last_message = time.monotonic()
        # A wall-clock timer: sim time stands still until the plant starts.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.settings.discovery_period, self._discover, clock=steady)
        self.create_timer(self.settings.flush_period, self._flush, clock=steady)
        self._discover()
        self.get_logger().info(f'recording to {self.bag.path} ({self.settings.storage})')

    def _selected(self, topic: str) -> bool:
        """Whether the user asked for ``topic`` (list, include and exclude patterns)."""
        return self._selection.selects(topic)

    def _subscribed(self, topic: str) -> bool:
        """Selected, or /clock, which gives sim-time timestamps even when not recorded."""
        return self._selected(topic) or (self._sim_time and topic == CLOCK_TOPIC)

    def _discover(self) -> None:
        if self._failed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or not self._subscribed(topic):
                continue
            if len(types) != 1:
                self.get_logger().warning(f'{topic} has several types {types}; not recorded')
                self._recorded[topic] = None
                continue
            offered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
            if not offered:
                continue
            msgtype = types[0]
            try:
                cls = message_class(msgtype)
                if self._selected(topic):
                    self.bag.add_topic(topic, msgtype, [_qos_info(q) for q in offered])
            except (ImportError, AttributeError, ValueError, BagError) as exc:
                self.get_logger().warning(f'{topic} ({msgtype}) not recorded: {exc}')
                self._recorded[topic] = None
                continue
            self._recorded[topic] = self.create_subscription(
                cls, topic, lambda data, topic=topic: self._on_message(topic, data),
                _subscription_qos(offered), raw=True)

    def _on_message(self, topic: str, data: bytes) -> None:
        if self._sim_time and topic == CLOCK_TOPIC:
            self._now_ns = clock_stamp_ns(data)
            if not self._record_clock:
                return
        if self._failed:
            return
        stamp = self._now_ns if self._sim_time else time.time_ns()
        try:
            self.bag.write(topic, stamp, data)
        except OSError as exc:
            self._fail(exc)
        self._last_message = time.monotonic()

    def _flush(self) -> None:
        if not self._failed:
            try:
                self.bag.flush()
            except OSError as exc:
                self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        """Writing failed (disk full, file too large, I/O error): say so and stop recording."""
        self._failed = True
        self.exit_code = 3
        self.finished = True
        self.get_logger().error(
            f'recording stopped: cannot write {self.bag.path}: {exc}. What was flushed is kept; '
            f'recover it with: hosm bag reindex {self.bag.path}')

    def on_stop(self, executor: Executor) -> None:
        """Take what has arrived (until 0.2 s without a message, at most 2 s), then close."""
        deadline = time.monotonic() + 2.0
        self._last_message = time.monotonic()
        while not self._failed and time.monotonic() - self._last_message < 0.2 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
        try:
            self.bag.close()
        except OSError as exc:
            self.exit_code = 3
            self.get_logger().error(f'bag {self.bag.path} could not be finalised ({exc}); '
                                    f'recover it with: hosm bag reindex {self.bag.path}')
            return
        total = sum(self.bag.counts.values())
        self.get_logger().info(f'bag {self.bag.path} closed: {total} messages on {len(self.bag.counts)} topics')


def main(args: list[str] | None = None) -> int:
    return run(RecorderNode, args)
