"""A sweep's rows as one table (Parquet, or CSV on request) and its worst cases.

Columns, in order: ``run``; ``draw`` (Monte Carlo: the draw's index, the same draws at every
grid point); each varied parameter (``node:param`` or ``node:param[i]``, its absolute value);
``converged`` and ``end_reason``; the channels' figures ``<output>.<figure>``
(:mod:`~hosm_ros.sweep.figures_of_merit`); the ABS's ``stopping_distance`` and
``stopping_time``; ``steps``; ``set``, the run's ``--set`` arguments at full precision
(``hosm launch SCENARIO <set>`` or :func:`hosm_ros.offline.simulate` with
:func:`~hosm_ros.sweep.spec.parse_set_arguments` of it repeats the run alone). The file's
metadata keeps the scenario, the seed and the sweep's options.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hosm_ros.sweep import figures_of_merit
from hosm_ros.sweep.spec import Plan

#: The table formats, by file suffix.
FORMATS = ('.parquet', '.csv')
#: The figures the worst-case table shows, per channel (and the ABS's stopping distance).
WORST_FIGURES = ('settling_time', 'overshoot_percent', 'iae', 'sup_s_after_convergence', 'chattering_tv_per_s',
                 'saturated_samples')


class TableError(ValueError):
    """A table file that cannot be written (an unknown suffix)."""


def check_path(path: Path) -> None:
    """Refuse a table path whose suffix is not a known format (before any run)."""
    if path.suffix.lower() not in FORMATS:
        msg = f'--out {path}: the table is .parquet or .csv, not {path.suffix or "no suffix"!r}'
        raise TableError(msg)


def columns(plan: Plan, rows: Sequence[Mapping[str, Any]]) -> dict[str, list[Any]]:
    """The table's columns (see the module docstring), rows in run order."""
    out: dict[str, list[Any]] = {'run': [r['run'] for r in rows]}
    specs = {r.index: r for r in plan.runs}
    if plan.draws:
        out['draw'] = [specs[r['run']].draw for r in rows]
    for j, label in enumerate(plan.columns):
        out[label] = [specs[r['run']].values[j] for r in rows]
    first = ['converged', 'end_reason']
    names = list(dict.fromkeys(k for r in rows for k in r if k not in ('run', 'set', *first, 'steps')))
    for name in [*first, *names, 'steps', 'set']:
        out[name] = [r.get(name) for r in rows]
    return out


def to_arrow(plan: Plan, rows: Sequence[Mapping[str, Any]], options: Mapping[str, Any] | None = None):
    """The rows as a :class:`pyarrow.Table`, the sweep's description in its metadata."""
    import pyarrow as pa
    cols = columns(plan, rows)
    meta = {'scenario': plan.scenario, 'seed': plan.seed, 'draws': plan.n, **(options or {})}
    return pa.table(cols, metadata={'hosm_sweep': json.dumps(meta)})


def write(table, path: Path) -> Path:
    """Write ``table`` to ``path`` (.parquet or .csv); the folder is made when missing."""
    check_path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == '.csv':
        from pyarrow import csv
        csv.write_csv(table, path)
    else:
        import pyarrow.parquet as pq
        pq.write_table(table, path)
    return path


def read(path: Path):
    """A table written by :func:`write` (for tests and notebooks)."""
    if path.suffix.lower() == '.csv':
        from pyarrow import csv
        return csv.read_csv(path)
    import pyarrow.parquet as pq
    return pq.read_table(path)


def _number(value: Any) -> float:
    return math.nan if value is None else float(value)


def worst_cases(rows: Sequence[Mapping[str, Any]], tracked: Sequence[str]) -> list[tuple[str, float, float, int, str]]:
    """Per figure: (column, median, worst, the worst run, its ``set``); a figure that is NaN in
    some run (a step never settled) has its worst there (NaN)."""
    names = [f'{name}.{figure}' for name in tracked for figure in WORST_FIGURES]
    names += [n for n in ('stopping_distance', 'stopping_time') if rows and n in rows[0]]
    out = []
    for column in names:
        values = np.array([_number(r.get(column)) for r in rows])
        if not len(values):
            continue
        nan = np.isnan(values)
        if column.endswith('steady_state_error'):
            values = np.abs(values)
        worst = int(np.argmax(nan)) if nan.any() else int(np.argmax(values))
        median = float(np.median(values[~nan])) if (~nan).any() else math.nan
        out.append((column, median, float(values[worst]), int(rows[worst]['run']), str(rows[worst]['set'])))
    return out


def format_worst(rows: Sequence[Mapping[str, Any]], tracked: Sequence[str]) -> str:
    """The worst-case table as text, with how many runs converged."""
    lines = [f'{"figure":<36}{"median":>12}{"worst":>12}{"run":>7}  set of the worst run']
    for column, median, worst, run, text in worst_cases(rows, tracked):
        worst_text = 'never' if math.isnan(worst) and 'settl' in column else f'{worst:.4g}'
        lines.append(f'{column:<36}{median:>12.4g}{worst_text:>12}{run:>7}  {text}')
    ok = sum(bool(r.get('converged')) for r in rows)
    ended = sum(any(w in str(r.get('end_reason')) for w in figures_of_merit.ABNORMAL) for r in rows)
    lines.append(f'converged: {ok} of {len(rows)} runs' + (f'; {ended} ended on a non-finite command' if ended else ''))
    return '\n'.join(lines)
