"""Figures of a sweep: the map of a 2-D grid, the curve of a 1-D grid, histograms of a Monte Carlo.

- A grid over two parameters: a map of one figure of merit over the grid (the colour is its
  median over a point's draws, on a log scale when it spans more than two decades), each point
  that did not converge in every draw crossed out with the share that did: the stability and
  performance regions of Khan 2003 §5.4 as a picture.
- A grid over one parameter: the figure against the parameter, points that did not converge
  crossed out.
- Otherwise (Monte Carlo, or more than two grid axes): histograms of the channels' settling
  time, overshoot, IAE and sup |s| after convergence (and the ABS's stopping distance), the
  runs that did not converge counted in the title.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hosm_ros.sweep.spec import Axis, Plan

#: The figures the Monte Carlo histograms show, per channel.
HISTOGRAMS = ('settling_time', 'overshoot_percent', 'iae', 'sup_s_after_convergence')
#: Colour range over which the map goes to a log scale (a choice: two decades).
LOG_SPAN = 100.0


class FigureError(ValueError):
    """A figure that cannot be made (an unknown figure of merit, a bad file name)."""


def metric_column(metric: str | None, tracked: Sequence[str], columns: Sequence[str]) -> str:
    """The table column of ``--metric`` (``iae`` is the first channel's, ``h2.iae`` a named
    channel's); the first channel's IAE by default. Refuses an unknown name with the choices."""
    from hosm_ros.cli.errors import did_you_mean
    if metric is None:
        return f'{tracked[0]}.iae'
    name = metric if metric in columns else f'{tracked[0]}.{metric}'
    if name not in columns:
        msg = (f'--metric {metric!r} is no figure of merit{did_you_mean(metric, columns)}; '
               f'they are: {", ".join(columns)}')
        raise FigureError(msg)
    return name


def _values(rows: Sequence[Mapping[str, Any]], column: str) -> np.ndarray:
    return np.array([math.nan if r.get(column) is None else float(r[column]) for r in rows])


def geometric(values: Sequence[float]) -> bool:
    """Whether ``values`` are positive, spread over at least a decade and evenly spaced on a log
    scale (each ratio within 10 % of the mean ratio): an axis drawn on a log scale."""
    v = np.asarray(values, dtype=float)
    if len(v) < 3 or not np.all(v > 0) or v.max() < 10 * v.min():
        return False
    ratios = np.log(v[1:] / v[:-1])
    return bool(np.all(np.abs(ratios - ratios.mean()) <= 0.1 * abs(ratios.mean())))


def _positions(ax, axis: Axis, which: str) -> np.ndarray:
    """Where ``axis``'s values go on ``which`` ('x' or 'y'): the numbers themselves (on a log
    scale when they are :func:`geometric`, as a grid of sampling periods is), or for names and
    flags (an integrator, a choice) one place each, in the order given, labelled."""
    if axis.numeric:
        if geometric(axis.values):
            getattr(ax, f'set_{which}scale')('log')
        return np.array(axis.values, dtype=float)
    places = np.arange(len(axis.values), dtype=float)
    getattr(ax, f'set_{which}ticks')(places, [str(v) for v in axis.values])
    return places


def _edges(places: np.ndarray, log: bool) -> np.ndarray:
    """The cell edges around ``places`` (midway between neighbours; on a log scale, midway in
    the logarithm), so that every cell is as wide as its neighbours on the scale drawn."""
    p = np.log(places) if log else places
    if len(p) == 1:     # one value (never on a log scale: geometric takes three)
        edges = np.array([p[0] - 0.5, p[0] + 0.5])
    else:
        mid = (p[1:] + p[:-1]) / 2
        edges = np.concatenate([[p[0] - (mid[0] - p[0])], mid, [p[-1] + (p[-1] - mid[-1])]])
    return np.exp(edges) if log else edges


def _grid_map(ax, plan: Plan, rows: Sequence[Mapping[str, Any]], column: str) -> None:
    from matplotlib.colors import LogNorm
    a, b = plan.axes
    shape = (len(a.values), len(b.values))
    value = np.full(shape, math.nan)
    share = np.zeros(shape)
    by_run = {r['run']: r for r in rows}
    for (i, j) in np.ndindex(shape):
        mine = [by_run[r.index] for r in plan.runs if r.point == (i, j) and r.index in by_run]
        v = _values(mine, column)
        value[i, j] = np.median(v[~np.isnan(v)]) if (~np.isnan(v)).any() else math.nan
        share[i, j] = np.mean([bool(r.get('converged')) for r in mine]) if mine else 0.0
    finite = value[np.isfinite(value)]
    log = len(finite) and finite.min() > 0 and finite.max() / finite.min() > LOG_SPAN
    norm = LogNorm(finite.min(), finite.max()) if log else None
    x, y = _positions(ax, b, 'x'), _positions(ax, a, 'y')
    edges_x = _edges(x, ax.get_xscale() == 'log')
    edges_y = _edges(y, ax.get_yscale() == 'log')
    mesh = ax.pcolormesh(edges_x, edges_y, np.ma.masked_invalid(value), shading='flat', cmap='viridis', norm=norm)
    ax.figure.colorbar(mesh, ax=ax, label=column + (' (median over draws)' if plan.draws else ''))
    for (i, j) in np.ndindex(shape):
        if share[i, j] < 1.0:
            ax.plot(x[j], y[i], 'x', color='red', ms=7, mew=1.5)
            if plan.draws:
                ax.annotate(f'{share[i, j]:.0%}', (x[j], y[i]), fontsize=6, color='red', xytext=(3, 3),
                            textcoords='offset points')
    ax.grid(False)   # the cells are the grid
    ax.set_xlabel(b.label)
    ax.set_ylabel(a.label)
    ax.plot([], [], 'x', color='red', label='not converged' + (' in every draw' if plan.draws else ''))
    ax.legend(loc='upper right', fontsize=7)


def _grid_curve(ax, plan: Plan, rows: Sequence[Mapping[str, Any]], column: str) -> None:
    axis = plan.axes[0]
    specs = {r.index: r for r in plan.runs}
    places = _positions(ax, axis, 'x')
    x = np.array([places[specs[r['run']].point[0]] for r in rows])
    v = _values(rows, column)
    ok = np.array([bool(r.get('converged')) for r in rows])
    ax.plot(x[ok], v[ok], 'o', ms=4, label='converged')
    ax.plot(x[~ok], np.where(np.isnan(v[~ok]), np.nanmax(v) if np.isfinite(v).any() else 0.0, v[~ok]), 'x',
            color='red', ms=7, label='not converged (NaN drawn at the top)')
    finite = v[np.isfinite(v)]
    # a log scale past two decades, or past one against a log axis (a power law is then a line)
    span = 10.0 if ax.get_xscale() == 'log' else LOG_SPAN
    if len(finite) and finite.min() > 0 and finite.max() > span * finite.min():
        ax.set_yscale('log')
    ax.set_xlabel(axis.label)
    ax.set_ylabel(column)
    ax.legend(fontsize=7)


def _histograms(fig, rows: Sequence[Mapping[str, Any]], tracked: Sequence[str]) -> None:
    columns = [f'{name}.{h}' for name in tracked for h in HISTOGRAMS]
    if rows and 'stopping_distance' in rows[0]:
        columns.append('stopping_distance')
    n = len(columns)
    cols = min(n, 4)
    axes = fig.subplots(math.ceil(n / cols), cols, squeeze=False).ravel()
    for ax, column in zip(axes, columns):
        v = _values(rows, column)
        finite = v[np.isfinite(v)]
        ax.hist(finite, bins=max(5, min(50, int(math.sqrt(len(finite)) * 2))) if len(finite) else 5)
        missing = len(v) - len(finite)
        ax.set_title(column + (f'\n({missing} runs: never / none)' if missing else ''), fontsize=8)
        ax.set_ylabel('runs')
    for ax in axes[n:]:
        ax.set_visible(False)


def sweep_figure(plan: Plan, rows: Sequence[Mapping[str, Any]], tracked: Sequence[str], column: str,
                 path: Path) -> Path:
    """Draw the sweep's figure (see the module docstring) to ``path`` (PNG, SVG or PDF)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from hosm_ros.bag.plots import STYLE
    ok = sum(bool(r.get('converged')) for r in rows)
    with plt.rc_context(STYLE):
        if len(plan.axes) in (1, 2):
            fig, ax = plt.subplots(figsize=(7.0, 5.0), layout='constrained')
            (_grid_map if len(plan.axes) == 2 else _grid_curve)(ax, plan, rows, column)
        else:
            columns = len(tracked) * len(HISTOGRAMS) + (bool(rows) and 'stopping_distance' in rows[0])
            fig = plt.figure(figsize=(3.2 * min(columns, 4), 2.8 * math.ceil(columns / 4)), layout='constrained')
            _histograms(fig, rows, tracked)
        draws = f', {plan.n} draws (seed {plan.seed})' if plan.draws else ''
        fig.suptitle(f'hosm sweep {plan.scenario}: {len(rows)} runs{draws}, {ok} converged', fontsize=10)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path)
        plt.close(fig)
    return path
