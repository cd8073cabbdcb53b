"""Recover a bag whose recorder was killed: no metadata.yaml, no MCAP summary, no commit.

The recorder writes MCAP chunks as they fill and every ``flush_period`` (and commits sqlite3
as often), so a SIGKILL or a power cut leaves whole chunks on disk. :func:`reindex` reads
every complete record, skips the truncated tail, and writes a new, complete bag (storage
index, summary, metadata.yaml) next to the damaged one, which it never modifies, with the
recorder's own :class:`BagWriter` (CRCs, the rosbag2 metadata record, this distro) and the
message definitions the damaged bag holds.

MCAP files are read with the ``mcap`` library's ``StreamReader`` (record by record, one
chunk in memory at a time, chunk CRCs checked where the writer set them); a record cut by
the end of the file, a chunk that does not decompress or fails its CRC end the recovery of
that file there. sqlite3 files are read with sqlite3.
"""

from __future__ import annotations

import shutil
import sqlite3
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from mcap.exceptions import EndOfFile, McapError
from mcap.records import Channel as McapChannel
from mcap.records import Chunk, DataEnd, Footer, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from zstandard import ZstdError
from rosbags.interfaces import Qos
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_typestore

from hosm_ros.bag.reader import MCAP_MAGIC as MAGIC
from hosm_ros.bag.reader import definition_types
from hosm_ros.bag.writer import BagError, BagWriter, QosInfo

if sys.version_info >= (3, 14):
    from compression import zstd
else:
    from backports import zstd

ZSTD_MAGIC = b'\x28\xb5\x2f\xfd'
#: What a damaged chunk raises while it is decompressed, checked and split into records.
_DAMAGED = (McapError, EndOfFile, ZstdError, ValueError, RuntimeError, EOFError, IndexError, OSError)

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


class _ExactReads:
    """A file whose ``read(n)`` gives ``n`` bytes or raises EndOfFile, and counts what it gave.

    The mcap readers take a short read at the end of a file as the rest of a record; a record
    cut by the end of the file must end the recovery instead.
    """

    def __init__(self, file: BinaryIO):
        self.file = file
        self.pos = 0

    def read(self, n: int = -1) -> bytes:
        data = self.file.read(n)
        if n >= 0 and len(data) < n:
            raise EndOfFile()
        self.pos += len(data)
        return data


def scan_mcap(path: Path, progress: Callable[[int], None] | None = None) -> Recovered:
    """Every complete schema, channel and message in an MCAP file, in file order.

    ``progress(bytes_read)`` is called after each chunk.
    """
    out = Recovered()
    size = path.stat().st_size
    with path.open('rb') as f:
        head = f.read(len(MAGIC))
        if len(head) < len(MAGIC) and MAGIC.startswith(head):
            out.lost_bytes = size     # killed before its header reached the disk: nothing in it
            return out
        if head != MAGIC:
            msg = f'{path} is not an MCAP file'
            raise BagError(msg)
        f.seek(0)
        stream = _ExactReads(f)
        schemas: dict[int, Schema] = {}
        good_end, complete = len(MAGIC), False
        records = StreamReader(stream, emit_chunks=True, validate_crcs=True).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except _DAMAGED:
                break         # a record cut by the end of the file, or an unreadable one
            if isinstance(record, (DataEnd, Footer)):
                complete = True
                break
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except _DAMAGED:
                    break     # a damaged chunk: stop before it
                out.chunks += 1
                for item in inner:
                    _take(out, schemas, item)
                if progress:
                    progress(stream.pos)
            else:
                _take(out, schemas, record)
            good_end = stream.pos
    out.lost_bytes = 0 if complete else size - good_end
    return out


def _take(out: Recovered, schemas: dict[int, Schema], record: object) -> None:
    """Keep a schema, channel or message record; others (indexes, statistics) are rebuilt."""
    if isinstance(record, Schema):
        schemas[record.id] = record
    elif isinstance(record, McapChannel):
        schema = schemas.get(record.schema_id)
        if schema is None:
            return
        qos = record.metadata.get('offered_qos_profiles')
        out.channels[record.id] = Channel(record.topic, schema.name, schema.data.decode(),
                                          parse_qos(qos) if qos else [], serialization_format=record.message_encoding)
    elif isinstance(record, Message) and record.channel_id in out.channels:
        out.messages.append((record.channel_id, record.log_time, record.data))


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
    store.register(definition_types(msgtype, msgdef))
    return store.hash_rihs01(msgtype)


def storage_files(bag: Path, suffix: str) -> list[Path]:
    """Storage files of a bag, finished and in progress, in recording order."""
    def order(path: Path) -> tuple[int, str]:
        digits = ''.join(ch for ch in path.stem.rsplit('_', 1)[-1] if ch.isdigit())
        return int(digits or 0), path.name
    return sorted((p for p in bag.rglob(f'*{suffix}') if p.is_file()), key=order)


def reindex(bag: Path, output: Path | None = None,
            progress: Callable[[int, int], None] | None = None) -> ReindexReport:
    """Recover ``bag`` (a bag folder, or one MCAP file) into ``output`` (default
    ``<bag>_reindexed``); ``bag`` is left as it is. ``progress(bytes_read, bytes_total)``."""
    if bag.is_file() and bag.suffix == '.mcap':
        files = [bag]
        output = output or bag.with_name(f'{bag.stem}_reindexed')
    elif bag.is_dir():
        files = storage_files(bag, '.mcap') or storage_files(bag, '.db3')
        output = output or bag.with_name(f'{bag.name}_reindexed')
    else:
        msg = f'{bag} is not a bag directory nor an .mcap file'
        raise BagError(msg)
    if not files:
        msg = f'{bag} has no .mcap or .db3 storage file'
        raise BagError(msg)
    storage = 'mcap' if files[0].suffix == '.mcap' else 'sqlite3'
    if output.exists():
        msg = f'{output} exists already; choose another --output'
        raise BagError(msg)
    # the recorder's own writer: CRCs, the rosbag2 metadata record, this distro
    writer = BagWriter(output, storage, 'zstd' if storage == 'mcap' else 'none')
    counts: dict[str, int] = {}
    lost = chunks = 0
    total = sum(f.stat().st_size for f in files)
    try:
        topics: dict[str, str] = {}
        done = 0
        for path in files:
            def read(n: int, offset: int = done) -> None:
                if progress:
                    progress(offset + n, total)
            found = scan_mcap(path, read) if storage == 'mcap' else scan_sqlite3(path)
            done += path.stat().st_size
            lost += found.lost_bytes
            chunks += found.chunks
            for ch in found.channels.values():
                if ch.serialization_format != 'cdr':
                    msg = f'{ch.topic} is {ch.serialization_format!r}, not cdr: not recovered'
                    raise BagError(msg)
                if topics.setdefault(ch.topic, ch.msgtype) != ch.msgtype:
                    msg = f'{ch.topic} has two types in {bag} ({topics[ch.topic]}, {ch.msgtype}): not recovered'
                    raise BagError(msg)
                writer.add_topic(ch.topic, ch.msgtype, [QosInfo.from_rosbags(q) for q in ch.qos],
                                 msgdef=ch.msgdef, digest=ch.digest or rihs01(ch.msgtype, ch.msgdef))
            for cid, stamp, data in sorted(found.messages, key=lambda m: m[1]):
                topic = found.channels[cid].topic
                writer.write(topic, stamp, data)
                counts[topic] = counts.get(topic, 0) + 1
        writer.close()
        if progress:
            progress(total, total)
    except Exception:
        writer.abort()
        shutil.rmtree(output, ignore_errors=True)
        raise
    return ReindexReport(bag, output, storage, counts, lost, chunks)
