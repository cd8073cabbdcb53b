"""Read the suite's bags (or any rosbag2 bag) with rosbags, decoding from embedded definitions."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag2 import Reader, ReaderError
from rosbags.typesys import Stores, get_typestore

from hosm_ros.bag.repair import MAGIC as MCAP_MAGIC
from hosm_ros.bag.writer import BagError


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
    """What ``ros2 bag info`` tells about a bag (metadata.yaml, checked against the storage)."""
    path = Path(path)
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
        msg = f'{path} is not a bag: a bag is the folder that holds metadata.yaml and the storage files'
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


def _ends_as_mcap(file: Path) -> bool:
    size = file.stat().st_size
    if size < 2 * len(MCAP_MAGIC):
        return False
    with file.open('rb') as f:
        f.seek(size - len(MCAP_MAGIC))
        return f.read() == MCAP_MAGIC


def messages(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any]]:
    """``(topic, timestamp_ns, message)`` in time order, decoded from the bag's own definitions."""
    wanted = set(topics) if topics is not None else None
    if wanted is not None and not wanted:
        return          # rosbags reads every topic when given no connection: none asked, none read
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
