"""Messages as flat columns: ``output.theta``, ``header.stamp``, ``input[0]`` ...

A float64[] field with a parallel string[] field named ``<field>_names`` gives one column
per name; other arrays give ``field[i]``; nested messages give dotted names; a
``header.stamp`` (or any builtin_interfaces/Time) becomes seconds. Strings and name lists are
kept out of numeric tables.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hosm_ros.bag.reader import messages


def _is_time(value: Any) -> bool:
    return type(value).__name__ == 'builtin_interfaces__msg__Time' or (
        is_dataclass(value) and {f.name for f in fields(value)} == {'sec', 'nanosec'})


def flatten(msg: Any, prefix: str = '') -> dict[str, float]:
    """Numeric columns of one message."""
    out: dict[str, float] = {}
    if _is_time(msg):
        out[prefix.rstrip('.')] = msg.sec + msg.nanosec * 1e-9
        return out
    names = {f.name for f in fields(msg)}
    for f in fields(msg):
        value = getattr(msg, f.name)
        key = f'{prefix}{f.name}'
        if f.name.endswith('_names') or isinstance(value, str):
            continue
        if is_dataclass(value):
            out.update(flatten(value, f'{key}.'))
        elif isinstance(value, (bool, int, float, np.integer, np.floating, np.bool_)):
            out[key] = float(value)
        elif isinstance(value, (list, np.ndarray)) and len(value) and not isinstance(value[0], str):
            labels = getattr(msg, f'{f.name}_names', None) if f'{f.name}_names' in names else None
            labels = list(labels) if labels is not None and len(labels) == len(value) else None
            if is_dataclass(value[0]):
                for i, item in enumerate(value):
                    out.update(flatten(item, f'{key}[{i}].'))
                continue
            for i, item in enumerate(value):
                out[f'{key}.{labels[i]}' if labels else f'{key}[{i}]'] = float(item)
    return out


@dataclass
class Table:
    """One topic as columns; ``time`` is sim time in seconds (header stamp, else bag time)."""

    topic: str
    columns: dict[str, np.ndarray]

    @property
    def time(self) -> np.ndarray:
        return self.columns['time']


def tables(path: str | Path, topics: Iterable[str]) -> dict[str, Table]:
    rows: dict[str, list[dict[str, float]]] = {}
    for topic, stamp, msg in messages(path, list(topics)):
        row = flatten(msg)
        time = row.pop('header.stamp', None)
        row = {'time': stamp * 1e-9 if time is None else time, **row}
        rows.setdefault(topic, []).append(row)
    out = {}
    for topic, items in rows.items():
        names = list(dict.fromkeys(k for row in items for k in row))
        out[topic] = Table(topic, {n: np.array([row.get(n, np.nan) for row in items]) for n in names})
    return out


def write_csv(table: Table, path: Path) -> None:
    names = list(table.columns)
    data = np.column_stack([table.columns[n] for n in names]) if names else np.zeros((0, 0))
    header = ','.join(names)
    np.savetxt(path, data, delimiter=',', header=header, comments='', fmt='%.17g')


def write_parquet(table: Table, path: Path) -> None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:
        msg = 'Parquet export needs pyarrow (pip install pyarrow); CSV needs nothing more'
        raise RuntimeError(msg) from exc
    pq.write_table(pa.table({k: v for k, v in table.columns.items()}), path)


def file_name(topic: str) -> str:
    return topic.strip('/').replace('/', '__') or 'root'
