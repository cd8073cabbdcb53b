"""Write rosbag2 bags: metadata version 9, MCAP (default) or sqlite3, definitions embedded.

A bag is a folder with one storage file per split (``<name>_0.mcap``, ``<name>_1.mcap``,
...) and a ``metadata.yaml`` written when the bag is closed, as ``ros2 bag record`` makes
them. Each split is written by rosbags in a hidden folder and moved into place when it is
complete. ``flush()`` puts everything received so far on disk (MCAP: closes the pending
chunk; sqlite3: commits), so a killed recorder loses at most what came after the last
flush, and ``hosm bag reindex`` recovers the rest.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from io import StringIO
from pathlib import Path

from rosbags.interfaces import Connection, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import dump_qos_v9
from ruamel.yaml import YAML

from hosm_ros.bag.typestore import TypestoreError, typestore_with

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
SUFFIX = {'mcap': '.mcap', 'sqlite3': '.db3'}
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
    existing = path.parent
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
        msg = f'cannot create bag {path}: {existing} is not a writable directory'
        raise BagError(msg)


@dataclass
class _Topic:
    msgtype: str
    qos: tuple[QosInfo, ...]
    digest: str = ''
    count: int = 0


@dataclass
class _Split:
    name: str
    start: int
    end: int
    count: int


class BagWriter:
    """A rosbag2 writer that takes serialized CDR messages topic by topic.

    ``storage``: ``mcap`` (default; chunked and indexed, profile ros2, ros2msg schemas) or
    ``sqlite3``. ``compression``: ``zstd`` compresses MCAP chunks (the file stays indexed)
    or, for sqlite3, each message. ``max_bytes`` / ``max_duration_ns`` (0: no limit) start a
    new split when the current one reaches that size or span of timestamps.
    """

    def __init__(self, path: str | Path, storage: str = 'mcap', compression: str = 'none',
                 custom_data: Mapping[str, str] | None = None, max_bytes: int = 0, max_duration_ns: int = 0):
        self.path = Path(path)
        if storage not in STORAGES:
            msg = f'storage must be one of {", ".join(STORAGES)}, not {storage!r}'
            raise BagError(msg)
        if compression not in COMPRESSIONS:
            msg = f'compression must be one of {", ".join(COMPRESSIONS)}, not {compression!r}'
            raise BagError(msg)
        check_output(self.path)
        try:
            self.path.mkdir(parents=True)
        except OSError as exc:
            msg = f'cannot create bag {self.path}: {exc}'
            raise BagError(msg) from exc
        self.storage = storage
        self.compression = compression
        self.custom_data = dict(custom_data or {})
        self.max_bytes = max_bytes
        self.max_duration_ns = max_duration_ns
        self.topics: dict[str, _Topic] = {}
        self.splits: list[_Split] = []
        self.closed = False
        self._connections: dict[str, Connection] = {}
        self._open_split()

    @property
    def counts(self) -> dict[str, int]:
        return {name: t.count for name, t in self.topics.items()}

    # -- splits -----------------------------------------------------------------------------
    def _part_dir(self, index: int) -> Path:
        return self.path / f'.{self.path.name}_{index}'

    def _open_split(self) -> None:
        index = len(self.splits)
        writer = Writer(self._part_dir(index), version=9, storage_plugin=STORAGES[self.storage])
        if self.compression == 'zstd':
            mode = CompressionMode.STORAGE if self.storage == 'mcap' else CompressionMode.MESSAGE
            writer.set_compression(mode, CompressionFormat.ZSTD)
        try:
            writer.open()
        except (WriterError, OSError) as exc:
            msg = f'cannot create bag {self.path}: {exc}'
            raise BagError(msg) from exc
        self._writer = writer
        self._connections = {}
        self.splits.append(_Split(f'{self.path.name}_{index}{SUFFIX[self.storage]}', 2**63 - 1, 0, 0))
        for topic in self.topics:
            self._connect(topic)

    def _close_split(self) -> None:
        index = len(self.splits) - 1
        part = self._part_dir(index)
        self._writer.close()
        (part / f'{part.name}{SUFFIX[self.storage]}').replace(self.path / self.splits[-1].name)
        shutil.rmtree(part)

    def _split_size(self) -> int:
        storage = self._writer.storage
        if self.storage == 'mcap':
            return storage.bio.tell() + storage.chunk.bio.tell()
        return storage.path.stat().st_size

    # -- topics and messages ----------------------------------------------------------------
    def add_topic(self, topic: str, msgtype: str, qos: Sequence[QosInfo] = ()) -> None:
        if topic in self.topics:
            return
        self.topics[topic] = _Topic(msgtype, tuple(qos))
        try:
            self._connect(topic)
        except BagError:
            del self.topics[topic]
            raise

    def _connect(self, topic: str) -> None:
        info = self.topics[topic]
        try:
            store = typestore_with([info.msgtype])
        except TypestoreError as exc:
            raise BagError(str(exc)) from exc
        conn = self._writer.add_connection(topic, info.msgtype, typestore=store, serialization_format='cdr',
                                           offered_qos_profiles=[q.to_rosbags() for q in info.qos])
        info.digest = conn.digest
        self._connections[topic] = conn

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        split = self.splits[-1]
        if self.max_duration_ns and split.count and timestamp_ns - split.start >= self.max_duration_ns:
            self._close_split()
            self._open_split()
            split = self.splits[-1]
        self._writer.write(self._connections[topic], timestamp_ns, data)
        self.topics[topic].count += 1
        split.count += 1
        split.start, split.end = min(split.start, timestamp_ns), max(split.end, timestamp_ns)
        if self.max_bytes and self._split_size() >= self.max_bytes:
            self._close_split()
            self._open_split()

    def flush(self) -> None:
        """Put every message written so far on disk."""
        storage = self._writer.storage
        if self.storage == 'mcap':
            if storage.chunk.bio.tell():
                storage.close_chunk()
            storage.bio.flush()
        else:
            storage.conn.commit()

    def close(self) -> None:
        """Finalise the bag: close the last split and write metadata.yaml."""
        if self.closed:
            return
        self.closed = True
        self._close_split()
        self._write_metadata()

    def _write_metadata(self) -> None:
        splits = [s for s in self.splits if s.count] or self.splits[:1]
        start = min((s.start for s in splits if s.count), default=0)
        end = max((s.end for s in splits if s.count), default=0)
        message_mode = self.compression == 'zstd' and self.storage == 'sqlite3'
        info = {
            'version': 9,
            'storage_identifier': self.storage,
            'relative_file_paths': [s.name for s in self.splits],
            'duration': {'nanoseconds': max(0, end - start)},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': sum(s.count for s in self.splits),
            'topics_with_message_count': [
                {'topic_metadata': {'name': name, 'type': t.msgtype, 'serialization_format': 'cdr',
                                    'offered_qos_profiles': dump_qos_v9([q.to_rosbags() for q in t.qos]),
                                    'type_description_hash': t.digest},
                 'message_count': t.count}
                for name, t in self.topics.items()],
            'compression_format': 'zstd' if message_mode else '',
            'compression_mode': 'message' if message_mode else '',
            'files': [{'path': s.name,
                       'starting_time': {'nanoseconds_since_epoch': s.start if s.count else 0},
                       'duration': {'nanoseconds': max(0, s.end - s.start) if s.count else 0},
                       'message_count': s.count} for s in self.splits],
            'custom_data': self.custom_data or None,
            'ros_distro': 'rosbags',
        }
        yaml = YAML(typ='safe')
        yaml.default_flow_style = False
        text = StringIO()
        yaml.dump({'rosbag2_bagfile_information': info}, text)
        tmp = self.path / 'metadata.yaml.tmp'
        tmp.write_text(text.getvalue(), encoding='utf-8')
        tmp.replace(self.path / 'metadata.yaml')
