"""Write rosbag2 bags: metadata version 9, MCAP (default) or sqlite3, definitions embedded.

A bag is a folder with one storage file per split (``<name>_0.mcap``, ``<name>_1.mcap``,
...) and a ``metadata.yaml`` written when the bag is closed, as ``ros2 bag record`` makes
them; each storage file is written under its final name from the start, as rosbag2 does.

MCAP files are written with the ``mcap`` library's ``Writer``: profile ``ros2``, ``ros2msg``
schemas with the installed ``.msg`` text (:mod:`hosm_ros.bag.definitions`), channels with
``offered_qos_profiles`` and ``topic_type_hash`` as rosbag2's MCAP plugin writes them, a CRC
on every chunk, on the data section and on the summary, and at the end a ``rosbag2``
metadata record: ``serialized_metadata`` (the bag's metadata as metadata.yaml holds it:
final file names, ``ros_distro``, the run's ``custom_data``) and ``ROS_DISTRO``. sqlite3
files are written in rosbag2's sqlite3 schema 4 with Python's sqlite3 (per-message zstd
for ``compression: zstd``, as rosbag2's ``message`` mode). rosbags gives the type hashes and
the QoS dump and reads the bags; it does not write them.

``flush()`` puts everything received so far on disk (MCAP: closes the pending chunk;
sqlite3: commits), so a killed recorder loses at most what came after the last flush, and
``hosm bag reindex`` recovers the rest.
"""

from __future__ import annotations

import os
import sqlite3
import struct
import sys
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from importlib import metadata as dist_metadata
from io import StringIO
from pathlib import Path
from typing import BinaryIO, Protocol

import mcap
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2.metadata import dump_qos_v9
from ruamel.yaml import YAML

from hosm_ros.bag.definitions import ros2msg_definition
from hosm_ros.bag.typestore import TypestoreError, typestore_with
from hosm_ros.environment import ros_distro

if sys.version_info >= (3, 14):
    from compression import zstd
else:
    from backports import zstd

STORAGES = ('mcap', 'sqlite3')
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

    @classmethod
    def from_rosbags(cls, qos: Qos) -> QosInfo:
        def ns(t: QosTime) -> int:
            return t.sec * 1_000_000_000 + t.nsec
        return cls(qos.history.value, qos.depth, qos.reliability.value, qos.durability.value, ns(qos.deadline),
                   ns(qos.lifespan), qos.liveliness.value, ns(qos.liveliness_lease_duration),
                   qos.avoid_ros_namespace_conventions)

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


@lru_cache(maxsize=1)
def _library() -> str:
    """What the MCAP header names as its writer: this package, then the mcap library."""
    try:
        version = dist_metadata.version('hosm_ros')
    except dist_metadata.PackageNotFoundError:
        version = 'unknown'
    return f'hosm_ros {version}; {LIBRARY_IDENTIFIER}'


def _yaml_text(data: object) -> str:
    """Block-style YAML, as rosbag2 and rosbags write metadata and QoS profiles."""
    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    text = StringIO()
    yaml.dump(data, text)
    return text.getvalue()


@dataclass
class _Topic:
    msgtype: str
    qos: tuple[QosInfo, ...]
    msgdef: str
    digest: str
    count: int = 0

    @property
    def qos_yaml(self) -> str:
        """The offered QoS profiles as rosbag2 stores them beside the topic (a YAML list)."""
        return _yaml_text(dump_qos_v9([q.to_rosbags() for q in self.qos])).strip()


@dataclass
class _Split:
    name: str
    start: int
    end: int
    count: int


class _StorageFile(Protocol):
    """One storage file of a bag, open for writing."""

    def add_topic(self, topic: str, info: _Topic) -> None: ...
    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None: ...
    def size(self) -> int: ...
    def flush(self) -> None: ...
    def close(self, serialized_metadata: str, distro: str) -> None: ...
    def abort(self) -> None: ...


#: Bytes a Message record adds to its data (opcode, length, channel, sequence, two times).
_MESSAGE_RECORD = 1 + 8 + 2 + 4 + 8 + 8
#: A Message record's head (MCAP spec, "Message" op 0x05): opcode, record length, channel id,
#: sequence, log time, publish time, little-endian; the data follows.
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')


class _MessageAppender:
    """``Writer.add_message`` of the mcap library (1.6.0, the version constraints.txt pins) in
    one struct pack: the same bytes in the chunk, the same message index entry, the same
    statistics, at about a sixth of its cost (issue 13: the recorder takes 8 messages a plant
    step of motor_switching, add_message was ~24 us each). It works on the writer's private
    state, so it is used only with that version, for a chunked writer; otherwise (:meth:`for_writer`
    gives None) messages go through ``add_message``. test_bag_writer checks that both give
    the same file bytes."""

    VERSION = '1.6.0'

    def __init__(self, writer: McapWriter):
        self._writer = writer
        self._statistics = writer._Writer__statistics
        self._chunk = writer._Writer__chunk_builder
        self._chunk_size = writer._Writer__chunk_size
        self._finalize = writer._Writer__finalize_chunk

    @classmethod
    def for_writer(cls, writer: McapWriter) -> _MessageAppender | None:
        if mcap.__version__ != cls.VERSION or getattr(writer, '_Writer__chunk_builder', None) is None:
            return None
        return cls(writer)

    def add(self, channel: int, timestamp_ns: int, data: bytes) -> None:
        """``add_message(channel, log_time=timestamp_ns, data=data, publish_time=timestamp_ns)``."""
        stats, chunk = self._statistics, self._chunk
        if stats.message_count == 0:
            stats.message_start_time = timestamp_ns
        else:
            stats.message_start_time = min(timestamp_ns, stats.message_start_time)
        stats.message_end_time = max(timestamp_ns, stats.message_end_time)
        stats.channel_message_counts[channel] += 1
        stats.message_count += 1
        if chunk.num_messages == 0:
            chunk.message_start_time = timestamp_ns
        else:
            chunk.message_start_time = min(chunk.message_start_time, timestamp_ns)
        chunk.message_end_time = max(chunk.message_end_time, timestamp_ns)
        index = chunk.message_indices.get(channel)
        if not index:
            index = chunk.message_indices[channel] = MessageIndex(channel_id=channel, records=[])
        buffer = chunk.record_writer._buffer     # replaced by a new one at each chunk's end
        index.records.append((timestamp_ns, buffer.tell()))
        chunk.num_messages += 1
        buffer.write(_MESSAGE_HEAD.pack(Opcode.MESSAGE, len(data) + _MESSAGE_RECORD - 9, channel, 0, timestamp_ns,
                                        timestamp_ns))
        buffer.write(data)
        if buffer.tell() > self._chunk_size:
            self._finalize()


class _McapFile:
    """An MCAP file as rosbag2's MCAP plugin writes it, with every CRC the format has."""

    CHUNK_SIZE = 1 << 20

    def __init__(self, path: Path, compression: str):
        self.path = path
        self._file: BinaryIO = path.open('xb')
        self._mcap = McapWriter(self._file, chunk_size=self.CHUNK_SIZE,
                                compression=CompressionType.ZSTD if compression == 'zstd' else CompressionType.NONE,
                                enable_crcs=True, enable_data_crcs=True)
        self._mcap.start(profile='ros2', library=_library())
        self._appender = _MessageAppender.for_writer(self._mcap)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._written = self._file.tell()     # bytes handed to the file (chunks closed so far)
        self._pending = 0                     # bytes of messages in the chunk in progress

    def add_topic(self, topic: str, info: _Topic) -> None:
        if info.msgtype not in self._schemas:
            self._schemas[info.msgtype] = self._mcap.register_schema(info.msgtype, 'ros2msg', info.msgdef.encode())
        self._channels[topic] = self._mcap.register_channel(
            topic, 'cdr', self._schemas[info.msgtype],
            {'offered_qos_profiles': info.qos_yaml, 'topic_type_hash': info.digest})

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        if self._appender is not None:
            self._appender.add(self._channels[topic], timestamp_ns, data)
        else:
            self._mcap.add_message(self._channels[topic], log_time=timestamp_ns, data=data,
                                   publish_time=timestamp_ns)
        position = self._file.tell()
        if position != self._written:         # the chunk was full and went to the file
            self._written, self._pending = position, 0
        else:
            self._pending += len(data) + _MESSAGE_RECORD

    def size(self) -> int:
        """The file so far and the chunk in progress (uncompressed)."""
        return self._written + self._pending

    def flush(self) -> None:
        self._mcap.flush()
        self._written, self._pending = self._file.tell(), 0

    def close(self, serialized_metadata: str, distro: str) -> None:
        self._mcap.flush()           # the last chunk first: the metadata record follows every message
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': serialized_metadata, 'ROS_DISTRO': distro})
        self._mcap.finish()
        self._file.close()

    def abort(self) -> None:
        self._file.close()


@contextmanager
def _as_os_error() -> Iterator[None]:
    """sqlite3's I/O failures (a full disk, a file too large) as the OSError the MCAP file raises."""
    try:
        yield
    except sqlite3.OperationalError as exc:
        raise OSError(f'sqlite3: {exc}') from exc


class _Sqlite3File:
    """A ``.db3`` file in rosbag2's sqlite3 schema 4 (the one ``ros2 bag`` writes since Iron)."""

    SCHEMA = """
    CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
    CREATE TABLE metadata(id INTEGER PRIMARY KEY, metadata_version INTEGER NOT NULL, metadata TEXT NOT NULL);
    CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
                        serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL,
                        type_description_hash TEXT NOT NULL);
    CREATE TABLE message_definitions(id INTEGER PRIMARY KEY, topic_type TEXT NOT NULL, encoding TEXT NOT NULL,
                                     encoded_message_definition TEXT NOT NULL, type_description_hash TEXT NOT NULL);
    CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, timestamp INTEGER NOT NULL,
                          data BLOB NOT NULL);
    CREATE INDEX timestamp_idx ON messages (timestamp ASC);
    """

    def __init__(self, path: Path, compression: str, distro: str):
        self.path = path
        if path.exists():
            msg = f'{path} exists already'
            raise FileExistsError(msg)
        self._db = sqlite3.connect(path)
        self._db.executescript(self.SCHEMA)
        self._db.execute('INSERT INTO schema(schema_version, ros_distro) VALUES (4, ?)', (distro,))
        self._compress = compression == 'zstd'
        self._ids: dict[str, int] = {}
        self._types: set[str] = set()
        self._uncommitted = 0

    def add_topic(self, topic: str, info: _Topic) -> None:
        if info.msgtype not in self._types:
            self._db.execute('INSERT INTO message_definitions (topic_type, encoding, encoded_message_definition, '
                             'type_description_hash) VALUES (?, ?, ?, ?)',
                             (info.msgtype, 'ros2msg', info.msgdef, info.digest))
            self._types.add(info.msgtype)
        cursor = self._db.execute('INSERT INTO topics (name, type, serialization_format, offered_qos_profiles, '
                                  'type_description_hash) VALUES (?, ?, ?, ?, ?)',
                                  (topic, info.msgtype, 'cdr', info.qos_yaml, info.digest))
        self._ids[topic] = int(cursor.lastrowid)

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        blob = zstd.compress(data) if self._compress else data
        with _as_os_error():
            self._db.execute('INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)',
                             (self._ids[topic], timestamp_ns, blob))
        self._uncommitted += len(blob)

    def size(self) -> int:
        """The database file and what the open transaction adds to it."""
        return self.path.stat().st_size + self._uncommitted

    def flush(self) -> None:
        with _as_os_error():
            self._db.commit()
        self._uncommitted = 0

    def close(self, serialized_metadata: str, distro: str) -> None:
        with _as_os_error():
            self._db.execute('INSERT INTO metadata (metadata_version, metadata) VALUES (?, ?)',
                             (9, serialized_metadata))
            self._db.commit()
        self._db.close()

    def abort(self) -> None:
        self._db.close()


class BagWriter:
    """A rosbag2 writer that takes serialized CDR messages topic by topic.

    ``storage``: ``mcap`` (default; chunked and indexed, profile ros2, ros2msg schemas, CRCs) or
    ``sqlite3``. ``compression``: ``zstd`` compresses MCAP chunks (the file stays indexed)
    or, for sqlite3, each message. ``custom_data``: the run's key/value pairs (scenario,
    run id, ...), kept in metadata.yaml and inside every storage file. ``max_bytes`` /
    ``max_duration_ns`` (0: no limit) start a new split when the current one reaches that
    size or span of timestamps.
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
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self.distro = ros_distro()
        self.max_bytes = max_bytes
        self.max_duration_ns = max_duration_ns
        self.topics: dict[str, _Topic] = {}
        self.splits: list[_Split] = []
        self.closed = False
        self._open_split()

    @property
    def counts(self) -> dict[str, int]:
        return {name: t.count for name, t in self.topics.items()}

    # -- splits -----------------------------------------------------------------------------
    def _open_split(self) -> None:
        name = f'{self.path.name}_{len(self.splits)}{SUFFIX[self.storage]}'
        try:
            if self.storage == 'mcap':
                self._file: _StorageFile = _McapFile(self.path / name, self.compression)
            else:
                self._file = _Sqlite3File(self.path / name, self.compression, self.distro)
        except (OSError, sqlite3.Error) as exc:
            msg = f'cannot create bag {self.path}: {exc}'
            raise BagError(msg) from exc
        self.splits.append(_Split(name, 2**63 - 1, 0, 0))
        for topic, info in self.topics.items():
            self._file.add_topic(topic, info)

    def _close_split(self) -> None:
        """Finish the current file, with the bag's metadata as it stands (every split so far)."""
        self._file.close(_yaml_text(self._metadata()).strip(), self.distro)

    # -- topics and messages ----------------------------------------------------------------
    def add_topic(self, topic: str, msgtype: str, qos: Sequence[QosInfo] = (), *,
                  msgdef: str | None = None, digest: str | None = None) -> None:
        """Record ``topic``: its definition and type hash go in the bag, the installed .msg text's
        unless given (a recovered bag keeps the definitions it was recorded with)."""
        if topic in self.topics:
            return
        try:
            digest = digest or typestore_with([msgtype]).hash_rihs01(msgtype)
            msgdef = msgdef if msgdef is not None else ros2msg_definition(msgtype)
        except TypestoreError as exc:
            raise BagError(str(exc)) from exc
        info = _Topic(msgtype, tuple(qos), msgdef, digest)
        self._file.add_topic(topic, info)
        self.topics[topic] = info

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        split = self.splits[-1]
        if self.max_duration_ns and split.count and timestamp_ns - split.start >= self.max_duration_ns:
            self._close_split()
            self._open_split()
            split = self.splits[-1]
        self._file.write(topic, timestamp_ns, data)
        self.topics[topic].count += 1
        split.count += 1
        split.start, split.end = min(split.start, timestamp_ns), max(split.end, timestamp_ns)
        if self.max_bytes and self._file.size() >= self.max_bytes:
            self._close_split()
            self._open_split()

    def flush(self) -> None:
        """Put every message written so far on disk."""
        self._file.flush()

    def close(self) -> None:
        """Finalise the bag: close the last split and write metadata.yaml."""
        if self.closed:
            return
        self.closed = True
        self._close_split()
        text = _yaml_text({'rosbag2_bagfile_information': self._metadata()})
        tmp = self.path / 'metadata.yaml.tmp'
        tmp.write_text(text, encoding='utf-8')
        tmp.replace(self.path / 'metadata.yaml')

    def abort(self) -> None:
        """Give up: close the open storage file as it is, write no metadata (the caller removes
        the bag)."""
        if not self.closed:
            self.closed = True
            self._file.abort()

    def _metadata(self) -> dict:
        """rosbag2 metadata (version 9) of the splits written so far, under their final names."""
        splits = [s for s in self.splits if s.count] or self.splits[:1]
        start = min((s.start for s in splits if s.count), default=0)
        end = max((s.end for s in splits if s.count), default=0)
        message_mode = self.compression == 'zstd' and self.storage == 'sqlite3'
        return {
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
            'custom_data': dict(self.custom_data) or None,
            'ros_distro': self.distro,
        }
