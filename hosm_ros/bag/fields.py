"""Messages as flat columns: ``output.theta``, ``header.stamp``, ``input[0]``, ``plant`` ...

Every field of a message becomes columns, so that an export keeps all a bag holds:

- a float64[] field with a parallel string[] field named ``<field>_names`` of the same length
  gives one column per name (``output.theta``); the names live on in the column names;
- other arrays give ``field[i]`` (numbers, strings and nested messages alike);
- nested messages give dotted names; a ``builtin_interfaces/Time`` (``header.stamp``) becomes
  seconds;
- strings, integers and booleans stay what they are (CSV writes them as text, Parquet keeps
  their types); an empty array has no column.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, fields, is_dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from hosm_ros.bag.reader import messages

Value = float | int | bool | str


def _is_time(value: Any) -> bool:
    return _is_time_type(type(value))


@lru_cache(maxsize=None)
def _is_time_type(kind: type) -> bool:
    return kind.__name__ == 'builtin_interfaces__msg__Time' or (
        is_dataclass(kind) and set(_field_names(kind)) == {'sec', 'nanosec'})


_PLAIN = (float, int, str, bool)


def _scalar(value: Any) -> Value:
    if type(value) in _PLAIN:
        return value
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    return str(value)


@lru_cache(maxsize=None)
def _field_names(kind: type) -> tuple[str, ...]:
    """The data fields of a message class: not its constants (UPPER_CASE, as ROS 2 names them)
    nor the type tag rosbags adds."""
    return tuple(f.name for f in fields(kind) if f.name != '__msgtype__' and not f.name.isupper())


def flatten(msg: Any, prefix: str = '') -> dict[str, Value]:
    """Every field of one message as ``{column: value}``."""
    out: dict[str, Value] = {}
    if _is_time(msg):
        out[prefix.rstrip('.')] = msg.sec + msg.nanosec * 1e-9
        return out
    values = {name: getattr(msg, name) for name in _field_names(type(msg))}
    for name, value in values.items():
        key = f'{prefix}{name}'
        if hasattr(value, '__dataclass_fields__'):
            out.update(flatten(value, f'{key}.'))
        elif isinstance(value, (list, tuple, np.ndarray)):
            if name.endswith('_names') and name[:-len('_names')] in values and _paired(values, name[:-len('_names')]):
                continue      # the names of a parallel value array: they are its column names
            items = value.tolist() if isinstance(value, np.ndarray) else value
            if f'{name}_names' in values and _paired(values, name):
                for label, item in zip(values[f'{name}_names'], items):
                    out[f'{key}.{label}'] = _scalar(item)
                continue
            for i, item in enumerate(items):
                if hasattr(item, '__dataclass_fields__'):
                    out.update(flatten(item, f'{key}[{i}].'))
                else:
                    out[f'{key}[{i}]'] = _scalar(item)
        else:
            out[key] = _scalar(value)
    return out


def _paired(values: dict[str, Any], name: str) -> bool:
    """Whether array ``name`` takes its column names from ``<name>_names``: both there, one
    distinct name per number."""
    array, labels = values.get(name), values.get(f'{name}_names')
    if array is None or labels is None or isinstance(array, str) or not len(array) or len(labels) != len(array):
        return False
    first = array[0]
    return (isinstance(first, (int, float, np.integer, np.floating)) and not isinstance(first, (bool, np.bool_))
            and len(set(labels)) == len(labels))


@dataclass
class Table:
    """One topic as columns; ``time`` is sim time in seconds (header stamp, else bag time).

    Numeric columns are float64 (NaN where a message has no such field), integer columns
    int64 when every message has them, boolean columns bool, string columns object arrays
    (None where missing).
    """

    topic: str
    columns: dict[str, np.ndarray]

    @property
    def time(self) -> np.ndarray:
        return self.columns['time']


def _column(values: list[Value | None]) -> np.ndarray:
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, str) for v in present):
        return np.array(values, dtype=object)
    if present and len(present) == len(values) and all(isinstance(v, bool) for v in present):
        return np.array(values, dtype=bool)
    if present and len(present) == len(values) and all(isinstance(v, int) and not isinstance(v, bool)
                                                       for v in present):
        if all(-2**63 <= v < 2**63 for v in present):
            return np.array(values, dtype=np.int64)
    if any(isinstance(v, str) for v in present):
        return np.array([None if v is None else str(v) for v in values], dtype=object)
    return np.array([math.nan if v is None else float(v) for v in values], dtype=float)


def tables(path: str | Path, topics: Iterable[str],
           progress: Callable[[int, int], None] | None = None, total: int = 0) -> dict[str, Table]:
    """The messages of ``topics`` as one table each; ``progress(done, total)`` while reading."""
    rows: dict[str, list[dict[str, Value]]] = {}
    for i, (topic, stamp, msg) in enumerate(messages(path, list(topics))):
        if progress and i % 1000 == 0:
            progress(i, total)
        row = flatten(msg)
        time = row.pop('header.stamp', None)
        row = {'time': stamp * 1e-9 if time is None else time, **row}
        rows.setdefault(topic, []).append(row)
    if progress:
        progress(total, total)
    out = {}
    for topic, items in rows.items():
        names = list(dict.fromkeys(k for row in items for k in row))
        out[topic] = Table(topic, {n: _column([row.get(n) for row in items]) for n in names})
    return out


def _cell(value: Any) -> str:
    if type(value) is float:
        return '' if value != value else repr(value)
    if value is None:
        return ''
    if isinstance(value, (float, np.floating)):
        return '' if math.isnan(value) else repr(float(value))
    if isinstance(value, (bool, np.bool_)):
        return 'true' if value else 'false'
    return str(value)


def write_csv(table: Table, path: Path) -> None:
    """RFC 4180 CSV, a header of column names; floats as repr (round trip exact), empty for missing."""
    names = list(table.columns)
    columns = [table.columns[n] for n in names]
    with path.open('w', newline='', encoding='utf-8') as f:
        writer = csv.writer(f)
        writer.writerow(names)
        for row in zip(*(c.tolist() for c in columns)):
            writer.writerow([_cell(v) for v in row])


def write_parquet(table: Table, path: Path) -> None:
    """Parquet with typed columns (float64, int64, bool, string; missing as null)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    arrays = {}
    for name, column in table.columns.items():
        if column.dtype == object:
            arrays[name] = pa.array(column.tolist(), type=pa.string())
        else:
            arrays[name] = pa.array(column)
    pq.write_table(pa.table(arrays), path)


def file_name(topic: str) -> str:
    return topic.strip('/').replace('/', '__') or 'root'
