"""Write rosbag2 bags: metadata version 9, MCAP (default) or sqlite3, definitions embedded."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from rosbags.interfaces import Connection, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer, WriterError

from hosm_ros.bag.typestore import TypestoreError, typestore_with

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
COMPRESSIONS = ('none', 'zstd')


class BagError(RuntimeError):
    """A bag cannot be written or read."""


@dataclass(frozen=True)
class QosInfo:
    """A QoS profile as plain numbers (the enum values ROS 2 and rosbags share)."""

    history: int
    depth: int
    reliability: int
    durability: int
    deadline_ns: int
    lifespan_ns: int
    liveliness: int
    liveliness_lease_ns: int
    avoid_ros_namespace_conventions: bool = False

    def to_rosbags(self) -> Qos:
        def t(ns: int) -> QosTime:
            return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)
        return Qos(QosHistory(self.history), self.depth, QosReliability(self.reliability),
                   QosDurability(self.durability), t(self.deadline_ns), t(self.lifespan_ns),
                   QosLiveliness(self.liveliness), t(self.liveliness_lease_ns),
                   self.avoid_ros_namespace_conventions)


def check_output(path: Path) -> None:
    """Refuse, at once and clearly, a bag path that exists or cannot be created."""
    if path.exists():
        msg = f'bag {path} exists already; choose another output (bags are never overwritten)'
        raise BagError(msg)
    parent = path.parent if str(path.parent) else Path('.')
    existing = parent
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
        msg = f'cannot create bag {path}: {existing} is not a writable directory'
        raise BagError(msg)


class BagWriter:
    """A rosbag2 writer that takes serialized CDR messages topic by topic.

    ``storage``: ``mcap`` (default; chunked and indexed, profile ros2, ros2msg schemas) or
    ``sqlite3``. ``compression``: ``zstd`` compresses MCAP chunks (the file stays indexed)
    or, for sqlite3, each message; ``none`` by default.
    """

    def __init__(self, path: str | Path, storage: str = 'mcap', compression: str = 'none',
                 custom_data: Mapping[str, str] | None = None):
        self.path = Path(path)
        if storage not in STORAGES:
            msg = f'storage must be one of {", ".join(STORAGES)}, not {storage!r}'
            raise BagError(msg)
        if compression not in COMPRESSIONS:
            msg = f'compression must be one of {", ".join(COMPRESSIONS)}, not {compression!r}'
            raise BagError(msg)
        check_output(self.path)
        self._writer = Writer(self.path, version=9, storage_plugin=STORAGES[storage])
        if compression == 'zstd':
            mode = CompressionMode.STORAGE if storage == 'mcap' else CompressionMode.MESSAGE
            self._writer.set_compression(mode, CompressionFormat.ZSTD)
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(key, value)
        try:
            self._writer.open()
        except (WriterError, OSError) as exc:
            msg = f'cannot create bag {self.path}: {exc}'
            raise BagError(msg) from exc
        self._connections: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}
        self.closed = False

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[QosInfo] = ()) -> None:
        if topic in self._connections:
            return
        try:
            store = typestore_with([msgtype])
        except TypestoreError as exc:
            raise BagError(str(exc)) from exc
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=store, serialization_format='cdr',
            offered_qos_profiles=[q.to_rosbags() for q in qos])
        self.counts[topic] = 0

    def has_topic(self, topic: str) -> bool:
        return topic in self._connections

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        self._writer.write(self._connections[topic], timestamp_ns, data)
        self.counts[topic] += 1

    def close(self) -> None:
        """Finalise the bag: write the storage's index and metadata.yaml."""
        if not self.closed:
            self.closed = True
            self._writer.close()
