"""Recover a bag whose recorder was killed: no metadata.yaml, no MCAP summary, no commit.

The recorder writes MCAP chunks as they fill and every ``flush_period`` (and commits sqlite3
as often), so a SIGKILL or a power cut leaves whole chunks on disk. :func:`reindex` reads
every complete record, skips the truncated tail, and writes a new, complete bag (storage
index, summary, metadata.yaml) next to the damaged one, which it never modifies.
"""

from __future__ import annotations

import shutil
import sqlite3
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.interfaces import Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from hosm_ros.bag.writer import BagError

if sys.version_info >= (3, 14):
    from compression import zstd
else:
    from backports import zstd

MAGIC = b'\x89MCAP0\r\n'
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_DATA_END, OP_FOOTER = 0x03, 0x04, 0x05, 0x06, 0x0F, 0x02
SEPARATOR = '=' * 80 + '\n'
ZSTD_MAGIC = b'\x28\xb5\x2f\xfd'


@dataclass
class Channel:
    topic: str
    msgtype: str
    msgdef: str
    qos: list[Qos]
    digest: str = ''
    serialization_format: str = 'cdr'


@dataclass
class Recovered:
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)   # channel, time, data
    lost_bytes: int = 0
    chunks: int = 0


@dataclass
class ReindexReport:
    source: Path
    output: Path
    storage: str
    counts: dict[str, int]
    lost_bytes: int
    chunks: int

    def describe(self) -> str:
        total = sum(self.counts.values())
        lines = [f'recovered {total} messages on {len(self.counts)} topics from {self.source} ({self.storage})']
        lines += [f'  {topic}: {n}' for topic, n in sorted(self.counts.items())]
        if self.storage == 'mcap':
            lines.append(f'{self.chunks} complete chunks read; {self.lost_bytes} bytes of a truncated tail dropped')
        lines.append(f'wrote {self.output}')
        return '\n'.join(lines)


class _Cursor:
    def __init__(self, data: bytes, pos: int = 0):
        self.data, self.pos = data, pos

    def take(self, fmt: str) -> tuple:
        values = struct.unpack_from(fmt, self.data, self.pos)
        self.pos += struct.calcsize(fmt)
        return values

    def string(self) -> str:
        return self.blob('<I').decode()

    def blob(self, size_fmt: str) -> bytes:
        (n,) = self.take(size_fmt)
        out = self.data[self.pos:self.pos + n]
        if len(out) != n:
            raise struct.error('truncated')
        self.pos += n
        return out


def _records(data: bytes, start: int):
    """(opcode, body, end) of every complete record from ``start``; stops at a truncated one."""
    pos = start
    while pos + 9 <= len(data):
        op, length = struct.unpack_from('<BQ', data, pos)
        end = pos + 9 + length
        if end > len(data):
            return
        yield op, data[pos + 9:end], end
        pos = end


def _decompress(body: bytes, compression: str, size: int) -> bytes:
    if compression == '':
        return body
    if compression == 'zstd':
        return zstd.decompress(body)
    if compression == 'lz4':
        from lz4.frame import decompress
        return decompress(body)
    msg = f'unsupported chunk compression {compression!r}'
    raise BagError(msg)


def scan_mcap(path: Path) -> Recovered:
    """Every complete schema, channel and message in an MCAP file, in file order."""
    data = path.read_bytes()
    out = Recovered()
    if MAGIC.startswith(data):
        out.lost_bytes = len(data)     # killed before its header reached the disk: nothing in it
        return out
    if not data.startswith(MAGIC):
        msg = f'{path} is not an MCAP file'
        raise BagError(msg)
    schemas: dict[int, tuple[str, str]] = {}
    good_end = len(MAGIC)
    complete = False

    def handle(op: int, body: bytes) -> None:
        c = _Cursor(body)
        if op == OP_SCHEMA:
            (sid,) = c.take('<H')
            name, _encoding = c.string(), c.string()
            schemas[sid] = (name, c.blob('<I').decode())
        elif op == OP_CHANNEL:
            cid, sid = c.take('<HH')
            topic, encoding = c.string(), c.string()
            meta = _Cursor(c.blob('<I'))
            metadata = {}
            while meta.pos < len(meta.data):
                key = meta.string()
                metadata[key] = meta.string()
            name, msgdef = schemas[sid]
            qos = parse_qos(metadata['offered_qos_profiles']) if metadata.get('offered_qos_profiles') else []
            out.channels[cid] = Channel(topic, name, msgdef, qos, serialization_format=encoding)
        elif op == OP_MESSAGE:
            cid, _seq, log_time, _pub = c.take('<HIQQ')
            out.messages.append((cid, log_time, body[c.pos:]))

    for op, body, end in _records(data, len(MAGIC)):
        if op in (OP_DATA_END, OP_FOOTER):
            complete = True
            break
        if op == OP_CHUNK:
            c = _Cursor(body)
            _start, _stop, size, _crc = c.take('<QQQI')
            compression = c.string()
            try:
                inner = _decompress(c.blob('<Q'), compression, size)
            except (struct.error, zstd.ZstdError, ValueError, RuntimeError):
                break  # a damaged chunk: stop before it
            out.chunks += 1
            for iop, ibody, _ in _records(inner, 0):
                handle(iop, ibody)
        else:
            handle(op, body)
        good_end = end
    if not complete:
        out.lost_bytes = len(data) - good_end
    return out


def scan_sqlite3(path: Path) -> Recovered:
    out = Recovered()
    db = sqlite3.connect(f'file:{path}?mode=ro', uri=True)
    try:
        definitions = {row[0]: row[1] for row in db.execute(
            'SELECT topic_type, encoded_message_definition FROM message_definitions')}
        for tid, name, msgtype, fmt, qos, digest in db.execute(
                'SELECT id, name, type, serialization_format, offered_qos_profiles, type_description_hash FROM topics'):
            out.channels[tid] = Channel(name, msgtype, definitions.get(msgtype, ''),
                                        parse_qos(qos) if qos else [], digest or '', fmt)
        # Per-message zstd (compression mode "message") is recognised by the frame's magic
        # number; CDR data starts with its encapsulation header 00 01 / 00 00 instead.
        out.messages = [(tid, ts, zstd.decompress(data) if bytes(data[:4]) == ZSTD_MAGIC else bytes(data))
                        for tid, ts, data in
                        db.execute('SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id')]
    except sqlite3.DatabaseError as exc:
        msg = f'cannot read {path}: {exc}'
        raise BagError(msg) from exc
    finally:
        db.close()
    return out


def rihs01(msgtype: str, msgdef: str) -> str:
    """The type hash of ``msgtype`` from its embedded definition (with its dependencies)."""
    store = get_typestore(Stores.EMPTY)
    parts = msgdef.split(SEPARATOR)
    types = get_types_from_msg(parts[0], msgtype)
    for part in parts[1:]:
        head, _, body = part.partition('\n')
        name = head.removeprefix('MSG: ').strip()
        types.update(get_types_from_msg(body, name if '/msg/' in name else name.replace('/', '/msg/', 1)))
    store.register(types)
    return store.hash_rihs01(msgtype)


def storage_files(bag: Path, suffix: str) -> list[Path]:
    """Storage files of a bag, finished and in progress, in recording order."""
    def order(path: Path) -> tuple[int, str]:
        digits = ''.join(ch for ch in path.stem.rsplit('_', 1)[-1] if ch.isdigit())
        return int(digits or 0), path.name
    return sorted((p for p in bag.rglob(f'*{suffix}') if p.is_file()), key=order)


def reindex(bag: Path, output: Path | None = None) -> ReindexReport:
    """Recover ``bag`` into ``output`` (default ``<bag>_reindexed``); ``bag`` is left as it is."""
    if not bag.is_dir():
        msg = f'{bag} is not a bag directory'
        raise BagError(msg)
    files = storage_files(bag, '.mcap') or storage_files(bag, '.db3')
    if not files:
        msg = f'{bag} has no .mcap or .db3 storage file'
        raise BagError(msg)
    storage = 'mcap' if files[0].suffix == '.mcap' else 'sqlite3'
    output = output or bag.with_name(f'{bag.name}_reindexed')
    if output.exists():
        msg = f'{output} exists already; choose another --output'
        raise BagError(msg)
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    writer = Writer(output, version=9, storage_plugin=plugin)
    counts: dict[str, int] = {}
    lost = chunks = 0
    try:
        writer.open()
        connections: dict[tuple[str, str], object] = {}
        for path in files:
            found = scan_mcap(path) if storage == 'mcap' else scan_sqlite3(path)
            lost += found.lost_bytes
            chunks += found.chunks
            local = {}
            for cid, ch in found.channels.items():
                key = (ch.topic, ch.msgtype)
                if key not in connections:
                    connections[key] = writer.add_connection(
                        ch.topic, ch.msgtype, msgdef=ch.msgdef, rihs01=ch.digest or rihs01(ch.msgtype, ch.msgdef),
                        serialization_format=ch.serialization_format, offered_qos_profiles=ch.qos)
                local[cid] = connections[key]
            for cid, stamp, data in sorted(found.messages, key=lambda m: m[1]):
                conn = local[cid]
                writer.write(conn, stamp, data)
                counts[conn.topic] = counts.get(conn.topic, 0) + 1
        writer.close()
    except Exception:
        writer.abort()
        shutil.rmtree(output, ignore_errors=True)
        raise
    return ReindexReport(bag, output, storage, counts, lost, chunks)
