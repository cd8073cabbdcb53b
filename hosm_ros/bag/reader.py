"""Read the suite's bags (or any rosbag2 bag), decoding from the definitions they embed.

A bag is a rosbag2 folder (metadata.yaml and its storage files) or a single MCAP file, as
``ros2 bag info`` takes either. MCAP storage is read with the ``mcap`` library's indexed
reader, which opens only the chunks that hold the topics asked for (so listing three
supervisor events does not decompress the whole run), and decoded with a rosbags typestore
built from the schemas the file embeds; sqlite3 storage is read with rosbags. Everything
that reads messages out of a bag goes through :func:`messages`.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag2 import Reader, ReaderError
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.base import TypesysError
from rosbags.typesys.store import Typestore

from hosm_ros.bag.writer import BagError

MCAP_MAGIC = b'\x89MCAP0\r\n'
#: What separates a type's definition from those of its dependencies in a ros2msg schema.
DEFINITION_SEPARATOR = '=' * 80 + '\n'


@dataclass(frozen=True)
class TopicSummary:
    name: str
    msgtype: str
    count: int
    serialization_format: str


@dataclass(frozen=True)
class BagInfo:
    path: Path
    files: tuple[str, ...]
    size: int
    storage: str
    distro: str
    start_ns: int
    end_ns: int
    message_count: int
    topics: tuple[TopicSummary, ...]
    custom_data: dict[str, str]

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9 if self.message_count else 0.0


def info(path: str | Path) -> BagInfo:
    """What ``ros2 bag info`` tells about a bag folder (metadata.yaml, checked against the
    storage) or an MCAP file (its summary section): nothing here reads a message."""
    path = Path(path)
    if path.is_file() and path.suffix == '.mcap':
        return _mcap_file_info(path)
    _check_folder(path)
    try:
        meta = yaml.safe_load((path / 'metadata.yaml').read_text(encoding='utf-8'))
        if not isinstance(meta, dict) or not isinstance(meta.get('rosbag2_bagfile_information'), dict):
            msg = f'cannot read bag {path}: its metadata.yaml is not rosbag2 metadata'
            raise BagError(msg)
        meta = meta['rosbag2_bagfile_information']
        _check_storage_files(path, meta)
        with Reader(path) as reader:
            topics = tuple(
                TopicSummary(c.topic, c.msgtype, c.msgcount, getattr(c.ext, 'serialization_format', 'cdr'))
                for c in sorted(reader.connections, key=lambda c: c.topic))
            count = reader.message_count
        start = int(meta['starting_time']['nanoseconds_since_epoch']) if count else 0
        files = tuple(str(f) for f in meta.get('relative_file_paths', []))
        size = sum((path / f).stat().st_size for f in files if (path / f).exists())
        return BagInfo(path, files, size, str(meta['storage_identifier']), str(meta.get('ros_distro') or ''),
                       start, start + int(meta['duration']['nanoseconds']) if count else 0, count,
                       topics, {str(k): str(v) for k, v in (meta.get('custom_data') or {}).items()})
    except (ReaderError, OSError, KeyError, TypeError, ValueError, yaml.YAMLError) as exc:
        msg = f'cannot read bag {path}: {exc}'
        raise BagError(msg) from exc


def _check_folder(path: Path) -> None:
    """Refuse at once what is no bag folder, and a bag whose recorder never closed it."""
    if not path.exists():
        msg = f'no bag at {path}'
        raise BagError(msg)
    if not path.is_dir():
        msg = (f'{path} is not a bag: a bag is the folder that holds metadata.yaml and the storage files, '
               f'or an .mcap file')
        raise BagError(msg)
    if not (path / 'metadata.yaml').exists():
        msg = (f'{path} has no metadata.yaml: its recorder stopped before closing it. '
               f'Recover what it holds with: hosm bag reindex {path}')
        raise BagError(msg)


def _check_storage_files(path: Path, meta: dict) -> None:
    """Every storage file metadata.yaml names is there, and an MCAP file ends as MCAP files end.

    A file cut short (copied in part, or written by a recorder killed after it wrote the
    metadata of an earlier split) loses its summary and end magic; rosbags then says only
    that the magic is invalid, so the way out is named here.
    """
    for name in meta.get('relative_file_paths') or []:
        file = path / str(name)
        if not file.is_file():
            msg = f'cannot read bag {path}: its storage file {name} is missing'
            raise BagError(msg)
        if file.suffix == '.mcap' and not _ends_as_mcap(file):
            msg = (f'{file} is cut short (no MCAP footer): recover its complete records with: '
                   f'hosm bag reindex {path}')
            raise BagError(msg)


def _starts_as_mcap(file: Path) -> bool:
    with file.open('rb') as f:
        return f.read(len(MCAP_MAGIC)) == MCAP_MAGIC


def _ends_as_mcap(file: Path) -> bool:
    size = file.stat().st_size
    if size < 2 * len(MCAP_MAGIC):
        return False
    with file.open('rb') as f:
        f.seek(size - len(MCAP_MAGIC))
        return f.read() == MCAP_MAGIC


def _mcap_file_info(file: Path) -> BagInfo:
    """A bag of one MCAP file, from its summary section (statistics, channels, schemas).

    The run's custom data and the ROS distro come from the rosbag2 metadata record the file
    embeds (custom data, else from the metadata.yaml of the bag folder the file belongs to).
    """
    if not _starts_as_mcap(file):
        msg = f'{file} is not a bag: it does not start as an MCAP file does (no MCAP magic)'
        raise BagError(msg)
    if not _ends_as_mcap(file):
        msg = (f'{file} is cut short (no MCAP footer): recover its complete records with: '
               f'hosm bag reindex {file.parent if (file.parent / "metadata.yaml").exists() else file}')
        raise BagError(msg)
    try:
        with file.open('rb') as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            record = next((m.metadata for m in reader.iter_metadata() if m.name == 'rosbag2'), {})
    except (McapError, OSError, ValueError, KeyError) as exc:
        msg = f'cannot read bag {file}: {exc}'
        raise BagError(msg) from exc
    if summary is None or summary.statistics is None:
        msg = f'{file} has no MCAP summary: recover its records with: hosm bag reindex {file}'
        raise BagError(msg)
    stats = summary.statistics
    counts: dict[tuple[str, str], int] = {}
    formats: dict[tuple[str, str], str] = {}
    for cid, channel in summary.channels.items():
        schema = summary.schemas.get(channel.schema_id)
        key = (channel.topic, schema.name if schema else '')
        counts[key] = counts.get(key, 0) + stats.channel_message_counts.get(cid, 0)
        formats[key] = channel.message_encoding
    meta = _yaml_mapping(record.get('serialized_metadata', ''))
    custom = meta.get('custom_data') or _folder_custom_data(file)
    # rosbag2's MCAP plugin keeps the distro under ROS_DISTRO; rosbags and hosm_ros in the metadata too
    distro = str(meta.get('ros_distro') or record.get('ROS_DISTRO') or '')
    count = stats.message_count
    return BagInfo(file, (file.name,), file.stat().st_size, 'mcap', distro,
                   stats.message_start_time if count else 0, stats.message_end_time if count else 0, count,
                   tuple(TopicSummary(topic, msgtype, n, formats[(topic, msgtype)])
                         for (topic, msgtype), n in sorted(counts.items())),
                   {str(k): str(v) for k, v in custom.items()})


def _yaml_mapping(text: str) -> dict:
    """The mapping a YAML text holds (rosbag2 metadata, bare or under its top key); {} if none."""
    try:
        data = yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        return {}
    if isinstance(data, dict) and isinstance(data.get('rosbag2_bagfile_information'), dict):
        data = data['rosbag2_bagfile_information']
    return data if isinstance(data, dict) else {}


def _folder_custom_data(file: Path) -> dict:
    """The custom data of the bag folder whose metadata.yaml lists ``file``, or {}."""
    meta_file = file.parent / 'metadata.yaml'
    try:
        meta = _yaml_mapping(meta_file.read_text(encoding='utf-8')) if meta_file.is_file() else {}
    except OSError:
        return {}
    listed = {Path(str(p)).name for p in meta.get('relative_file_paths') or []}
    custom = meta.get('custom_data') if file.name in listed else None
    return custom if isinstance(custom, dict) else {}


def mcap_files(path: str | Path) -> list[Path]:
    """The MCAP files of a bag in recording order: the file itself, or those metadata.yaml lists
    (empty for a sqlite3 bag)."""
    path = Path(path)
    if path.is_file():
        return [path] if path.suffix == '.mcap' else []
    meta_file = path / 'metadata.yaml'
    meta = _yaml_mapping(meta_file.read_text(encoding='utf-8')) if meta_file.is_file() else {}
    if meta.get('storage_identifier') != 'mcap':
        return []
    return [path / str(name) for name in meta.get('relative_file_paths') or []]


def definition_types(msgtype: str, msgdef: str, encoding: str = 'ros2msg') -> dict:
    """The types a schema defines: ``msgtype`` and every dependency embedded after it."""
    if encoding == 'ros2idl':
        return get_types_from_idl(msgdef)
    parts = msgdef.split(DEFINITION_SEPARATOR)
    types = get_types_from_msg(parts[0], msgtype)
    for part in parts[1:]:
        head, _, body = part.partition('\n')
        name = head.removeprefix('MSG: ').strip()
        types.update(get_types_from_msg(body, name if '/msg/' in name else name.replace('/', '/msg/', 1)))
    return types


class _Decoder:
    """CDR to message objects, with the types registered from each schema the first time it is seen.

    Types the store has already (the ROS 2 core) keep their definitions; the rest come from
    the bag, so that hosm_msgs decode with no workspace sourced.
    """

    def __init__(self) -> None:
        self.store: Typestore = get_typestore(Stores.ROS2_KILTED)
        self._seen: set[int] = set()

    def decode(self, schema: Any, data: bytes) -> Any:
        if schema.id not in self._seen:
            types = definition_types(schema.name, schema.data.decode(), schema.encoding)
            self.store.register({k: v for k, v in types.items() if k not in self.store.fielddefs})
            self._seen.add(schema.id)
        return self.store.deserialize_cdr(data, schema.name)


def _mcap_messages(files: list[Path], wanted: set[str] | None) -> Iterator[tuple[str, int, Any]]:
    decoder = _Decoder()
    for file in files:
        with file.open('rb') as f:
            reader = make_reader(f)
            for schema, channel, message in reader.iter_messages(topics=sorted(wanted) if wanted else None,
                                                                 log_time_order=True):
                yield channel.topic, message.log_time, decoder.decode(schema, message.data)


def messages(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any]]:
    """``(topic, timestamp_ns, message)`` in time order, decoded from the bag's own definitions."""
    wanted = set(topics) if topics is not None else None
    if wanted is not None and not wanted:
        return          # none asked, none read
    try:
        files = mcap_files(path)
    except (OSError, yaml.YAMLError) as exc:
        msg = f'cannot read bag {path}: {exc}'
        raise BagError(msg) from exc
    if files:
        try:
            yield from _mcap_messages(files, wanted)
        except (McapError, TypesysError, OSError, ValueError, KeyError, EOFError) as exc:
            msg = f'cannot read bag {path}: {exc}'
            raise BagError(msg) from exc
        return
    try:
        with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_KILTED)) as reader:
            connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
            if not connections:
                return
            for connection, timestamp, raw in reader.messages(connections=connections):
                yield connection.topic, timestamp, reader.deserialize(raw, connection.msgtype)
    except (AnyReaderError, ReaderError, OSError) as exc:
        msg = f'cannot read bag {path}: {exc}'
        raise BagError(msg) from exc


def format_info(bag: BagInfo) -> str:
    """``ros2 bag info`` layout, plus the run's custom data."""
    def stamp(ns: int) -> str:
        return f'{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}'
    lines = [
        f'Files:             {", ".join(bag.files)}',
        f'Bag size:          {_size(bag.size)}',
        f'Storage id:        {bag.storage}',
        f'ROS Distro:        {bag.distro}',
        f'Duration:          {bag.duration_s:.9f}s',
        f'Start:             {stamp(bag.start_ns)} (sim time, s)',
        f'End:               {stamp(bag.end_ns)} (sim time, s)',
        f'Messages:          {bag.message_count}',
    ]
    width = max((len(t.name) for t in bag.topics), default=0)
    twidth = max((len(t.msgtype) for t in bag.topics), default=0)
    for i, t in enumerate(bag.topics):
        head = 'Topic information: ' if i == 0 else ' ' * 19
        lines.append(f'{head}Topic: {t.name:<{width}} | Type: {t.msgtype:<{twidth}} | '
                     f'Count: {t.count} | Serialization Format: {t.serialization_format}')
    for key, value in sorted(bag.custom_data.items()):
        lines.append(f'{key + ":":<19}{value}')
    return '\n'.join(lines)


def _size(n: int) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024 or unit == 'GiB':
            return f'{n:.1f} {unit}' if unit != 'B' else f'{n} B'
        n /= 1024
    return f'{n} B'
