"""The figures a control engineer draws of a run: tracking, effort, sliding variable, phase.

Matplotlib with the Agg backend (files only, no display). Every axis names its signal and
unit (from the plant model's ``output_units``/``input_units`` and the controller's surface);
each controller's active stretches are shaded in its colour; switch and fault events are
vertical lines with short labels above the top panel, in rows so that none overlaps another;
legends sit outside the data, to the right of their panel. The phase portrait (s, s') has a
second panel that zooms on the origin, where the sliding motion happens.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from hosm_ros.bag.fields import Table  # noqa: E402
from hosm_ros.bag.run_data import ControllerTrace, Run, Units, surface_unit, surfaces, units  # noqa: E402

STYLE = {'figure.dpi': 110, 'axes.grid': True, 'grid.alpha': 0.3, 'axes.titlesize': 10,
         'axes.labelsize': 9, 'legend.fontsize': 8, 'xtick.labelsize': 8, 'ytick.labelsize': 8,
         'lines.linewidth': 1.1, 'axes.spines.top': False, 'axes.spines.right': False}
COLORS = plt.get_cmap('tab10').colors
#: Legends to the right of their panel, top-aligned with it: never over the data.
OUTSIDE = {'loc': 'upper left', 'bbox_to_anchor': (1.01, 1.0), 'borderaxespad': 0.0}
EVENT_FONT = 7          # points
EVENT_ROW = 10          # points between rows of event labels


def unit_text(unit: str) -> str:
    """``[V]``; ``[-]`` for a dimensionless signal, ``[?]`` for one whose unit is not declared."""
    return '[-]' if unit == '1' else f'[{unit}]' if unit else '[?]'


def axis_label(signals: Sequence[tuple[str, str]]) -> str:
    """``theta [V]``, ``h1, h2 [cm]``, ``x [m], dx [m/s]``: names grouped by their unit, in order."""
    groups: dict[str, list[str]] = {}
    for name, unit in dict.fromkeys(signals):
        groups.setdefault(unit, []).append(name)
    return ', '.join(f'{", ".join(names)} {unit_text(unit)}' for unit, names in groups.items())


def per_time(unit: str, time_unit: str) -> str:
    """The unit of a rate: ``V`` per ``s`` is ``V/s``; ``1/s`` for a dimensionless signal."""
    if not unit:
        return ''
    return f'1/{time_unit}' if unit == '1' else f'{unit}/{time_unit}' if ' ' not in unit else f'({unit})/{time_unit}'


def _active_spans(c: ControllerTrace) -> list[tuple[float, float]]:
    spans, start = [], None
    for i, on in enumerate(c.active):
        if on and start is None:
            start = c.t[i]
        if not on and start is not None:
            spans.append((start, c.t[i]))
            start = None
    if start is not None:
        spans.append((start, c.t[-1]))
    return spans


def _shown(run: Run) -> list:
    """Switches and faults (requests and refusals stay in the bag, not on the figure)."""
    return [e for e in run.events if e.kind in ('', 'switch', 'fault')]


def _event_label(event) -> str:
    if event.kind == 'switch':
        return f'{event.from_controller or "start"} \u2192 {event.to_controller}'
    if event.kind == 'fault':
        return f'fault: {event.from_controller}'
    return event.text if len(event.text) <= 28 else event.text[:27] + '\u2026'


def _decorate(ax: Axes, run: Run) -> None:
    for i, c in enumerate(run.controllers.values()):
        for a, b in _active_spans(c):
            ax.axvspan(a, b, color=COLORS[i % 10], alpha=0.07, lw=0)
    for event in _shown(run):
        ax.axvline(event.t, color='0.3', ls='--', lw=0.8)


def _label_events(fig: Figure, ax: Axes, run: Run) -> list:
    """Short event labels above ``ax``, put in rows so that no two overlap; the title moves up
    above the highest row."""
    labels = [ax.annotate(_event_label(e), (e.t, 1.0), xycoords=('data', 'axes fraction'),
                          xytext=(2, 2), textcoords='offset points', ha='left', va='bottom',
                          fontsize=EVENT_FONT, color='0.25', annotation_clip=False)
              for e in sorted(_shown(run), key=lambda e: e.t)]
    if not labels:
        return labels
    for _ in range(2):           # the layout moves when the rows change: place them twice
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        ends: list[float] = []   # right edge of the last label in each row, display units
        for label in labels:
            label.xyann = (2, 2)
            box = label.get_window_extent(renderer)
            row = next((r for r, end in enumerate(ends) if box.x0 > end + 3), len(ends))
            if row == len(ends):
                ends.append(box.x1)
            ends[row] = box.x1
            label.xyann = (2, 2 + row * EVENT_ROW)
        ax.set_title(ax.get_title(), pad=6 + len(ends) * EVENT_ROW)
    return labels


def _active(c: ControllerTrace, values: np.ndarray) -> np.ndarray:
    return np.where(c.active, values, np.nan)


@dataclass(frozen=True)
class _Channel:
    """One tracked output of one controller, with what its axes need to say."""

    controller: ControllerTrace
    index: int
    label: str            # legend text: controller and, with several channels, the output
    tracked: str
    surface: str
    s_unit: str


def _channels(run: Run, u: Units) -> list[_Channel]:
    out = []
    for name, c in run.controllers.items():
        n = c.reference.shape[1] if c.reference.ndim == 2 else 0
        texts = surfaces(run, name)
        for ch in range(n):
            tracked = c.channel_label(ch)
            surface = texts[ch] if ch < len(texts) else ''
            unit = surface_unit(surface, tracked, u.outputs) if surface else ''
            out.append(_Channel(c, ch, f'{name}, {tracked}' if n > 1 else name, tracked, surface, unit))
    return out


def _sliding_part(s: np.ndarray, active: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Mask of the samples near the sliding surface: in each stretch of one controller and one
    set point, those where |s| is within 5 % of its largest value in that stretch (the
    reaching phases are the rest)."""
    mask = np.zeros(len(s), dtype=bool)
    cuts = np.flatnonzero((np.diff(active.astype(int)) != 0) | (np.diff(reference) != 0)) + 1
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(s)]):
        part = np.abs(s[a:b])
        if not active[a] or not np.isfinite(part).any():
            continue
        mask[a:b] = np.isfinite(part) & (part <= 0.05 * np.nanmax(part))
    return mask


def _phase(ax_p: Axes, ax_z: Axes, channels: list[_Channel], dt: float) -> None:
    """s' against s for each channel; the second panel zooms on the sliding motion near 0."""
    near_s, near_ds = [], []
    for k, ch in enumerate(channels):
        c = ch.controller
        s = _active(c, c.s[:, ch.index])
        ds = np.diff(s) / dt
        ds[np.diff(c.reference[:, ch.index]) != 0] = np.nan   # a set-point step is not a motion of s
        for ax in (ax_p, ax_z):
            ax.plot(s[1:], ds, color=COLORS[k % 10], lw=0.6, label=f's = {ch.surface} ({ch.label})'
                    if ch.surface else ch.label)
        sliding = _sliding_part(c.s[:, ch.index], c.active, c.reference[:, ch.index])[1:] & np.isfinite(ds)
        if sliding.any():
            near_s.append(np.abs(s[1:][sliding]))
            near_ds.append(np.abs(ds[sliding]))
    if near_s:
        xs, ys = np.concatenate(near_s), np.concatenate(near_ds)
        xlim = 1.2 * float(np.nanpercentile(xs, 99.5)) or 1e-12
        ylim = 1.2 * float(np.nanpercentile(ys, 99.5)) or 1e-12
        ax_z.set_xlim(-xlim, xlim)
        ax_z.set_ylim(-ylim, ylim)
    for ax in (ax_p, ax_z):
        ax.axhline(0, color='k', lw=0.5)
        ax.axvline(0, color='k', lw=0.5)


def _s_label(channels: list[_Channel]) -> tuple[str, str]:
    """The unit of s when every channel's s has the same one ('' otherwise), and the axis label."""
    found = {ch.s_unit for ch in channels}
    unit = found.pop() if len(found) == 1 else ''
    return unit, f'sliding variable s {unit_text(unit) if unit or not channels else "[per channel, see legend]"}'


def run_figure(run: Run, signals: Sequence[tuple[str, str]] = (), tables: dict[str, Table] | None = None,
               title: str | None = None) -> Figure:
    """Outputs vs reference, control input, sliding variable, and the phase portrait (s, s')
    with a panel near the origin."""
    extra = bool(signals)
    u = units(run)
    channels = _channels(run, u)
    with plt.rc_context(STYLE):
        fig = plt.figure(figsize=(11, 12.5 if extra else 10.5), layout='constrained')
        ratios = [1.0] * (4 if extra else 3) + [1.5]
        grid = fig.add_gridspec(len(ratios), 2, height_ratios=ratios)
        ax_y = fig.add_subplot(grid[0, :])
        ax_u = fig.add_subplot(grid[1, :], sharex=ax_y)
        ax_s = fig.add_subplot(grid[2, :], sharex=ax_y)
        row = 3
        time_axes = [ax_y, ax_u, ax_s]
        if extra:
            ax_x = fig.add_subplot(grid[3, :], sharex=ax_y)
            _selected(ax_x, run, signals, tables)
            time_axes.append(ax_x)
            row = 4
        ax_p = fig.add_subplot(grid[row, 0])
        ax_z = fig.add_subplot(grid[row, 1])
        for k, ch in enumerate(channels):
            c, i, color = ch.controller, ch.index, COLORS[k % 10]
            ax_y.plot(c.t, _active(c, c.error[:, i] + c.reference[:, i]), color=color,
                      label=f'{ch.tracked} ({ch.label})' if len(channels) > 1 else f'{ch.tracked} ({c.name})')
            ax_y.step(c.t, _active(c, c.reference[:, i]), where='post', color=color, ls=':', lw=1.0,
                      label=f'reference ({ch.label})' if len(channels) > 1 else 'reference')
            who = ch.label if c.algorithm == c.name else f'{ch.label}, {c.algorithm}'
            ax_s.plot(c.t, _active(c, c.s[:, i]), color=color,
                      label=f's = {ch.surface} ({who})' if ch.surface else f's ({who})')
        inputs = _inputs(ax_u, run, u, channels)
        ax_y.set_ylabel(axis_label([(ch.tracked, u.output(ch.tracked)) for ch in channels]) or 'output [?]')
        ax_u.set_ylabel(axis_label([(n, u.input(n)) for n in inputs]) or 'u [?]')
        s_unit, s_label = _s_label(channels)
        ax_s.set_ylabel(s_label)
        for ax, ttl in ((ax_y, 'Output and reference'), (ax_u, 'Control input'), (ax_s, 'Sliding variable')):
            ax.set_title(ttl)
        for ax in time_axes:
            _decorate(ax, run)
            ax.legend(**OUTSIDE)
        for ax in time_axes[:-1]:
            ax.tick_params(labelbottom=False)
        time_axes[-1].set_xlabel(f'sim time [{u.time}]')
        _phase(ax_p, ax_z, channels, run.dt)
        ax_p.set_title("Phase portrait (s, s')")
        ax_z.set_title('Near the origin: the sliding motion')
        for ax in (ax_p, ax_z):
            ax.set_xlabel(f's {unit_text(s_unit)}' if s_unit else 's [per channel]')
            ax.set_ylabel(f"s' (finite difference) {unit_text(per_time(s_unit, u.time))}" if s_unit
                          else "s' (finite difference)")
        ax_z.legend(**OUTSIDE)
        fig.suptitle(title or _title(run), fontsize=11)
        _label_events(fig, ax_y, run)
    return fig


def _inputs(ax_u: Axes, run: Run, u: Units, channels: list[_Channel]) -> list[str]:
    """Each plant input as applied (greys) and as each controller commanded it (in the colour of
    that controller's channel in the other panels); the input names drawn."""
    names: list[str] = []
    greys = ('0.15', '0.45', '0.65')
    if run.plant is not None and run.plant.applied.size:
        p = run.plant
        for j, input_name in enumerate(p.input_names):
            ax_u.step(p.t[1:], p.applied[1:, j], where='pre', color=greys[j % 3], lw=0.9, label=f'{input_name} applied')
            names.append(input_name)
    plant_inputs = run.plant.input_names if run.plant is not None else ()
    colour = {(ch.controller.name, ch.index): COLORS[k % 10] for k, ch in enumerate(channels)}
    for name, c in run.controllers.items():
        width = c.command.shape[1] if c.command.ndim == 2 else 0
        for ch in range(width):
            input_name = plant_inputs[ch] if ch < len(plant_inputs) else f'u{ch + 1}'
            ax_u.step(c.t, _active(c, c.command[:, ch]), where='post', ls='--', lw=0.7, alpha=0.9,
                      color=colour.get((name, ch), colour.get((name, 0), COLORS[ch % 10])),
                      label=f'{input_name} commanded ({name})')
            names.append(input_name)
    return names


def _selected(ax_x: Axes, run: Run, signals: Sequence[tuple[str, str]], tables: dict[str, Table] | None) -> None:
    """The ``--signal`` panel: each field against time, labelled topic:field with its unit when known."""
    u = units(run)
    shown = []
    for topic, column in signals:
        table = (tables or {}).get(topic)
        if table is None or column not in table.columns:
            available = ', '.join(c for c in (table.columns if table else {}) if c != 'time')
            msg = f'no field {column!r} on {topic} (fields: {available or "topic not in the bag"})'
            raise KeyError(msg)
        values = table.columns[column]
        if values.dtype == object:
            msg = f'field {column!r} on {topic} holds text, not numbers: it cannot be plotted'
            raise KeyError(msg)
        ax_x.plot(table.time, values, label=f'{topic}:{column}')
        group, _, name = column.partition('.')
        unit = u.output(name) if group == 'output' else u.input(name) if group == 'input' else ''
        shown.append((column, unit))
    ax_x.set_title('Selected signals')
    ax_x.set_ylabel(axis_label(shown))


def compare_figure(a: Run, b: Run, labels: tuple[str, str]) -> Figure:
    """Two runs overlaid: output and reference, control input, sliding variable; one colour per
    run and controller (run A solid, run B dashed), each axis with its signal and unit."""
    ua = units(a)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(3, 1, figsize=(11, 8), sharex=True, layout='constrained')
        k = 0
        tracked, inputs, s_units = [], [], set()
        reference_drawn = False
        for run, label, ls in ((a, labels[0], '-'), (b, labels[1], '--')):
            u = units(run)
            for ch in _channels(run, u):
                if ch.index:
                    continue          # the first channel of each controller: one curve per run and controller
                c, color = ch.controller, COLORS[k % 10]
                k += 1
                axes[0].plot(c.t, _active(c, c.error[:, 0] + c.reference[:, 0]), ls=ls, color=color,
                             label=f'{label}: {ch.tracked} ({c.name})')
                if not reference_drawn:
                    axes[0].step(c.t, c.reference[:, 0], where='post', color='k', ls=':', lw=1.0,
                                 label=f'reference ({label})')
                    reference_drawn = True
                axes[1].step(c.t, _active(c, c.command[:, 0]), where='post', ls=ls, color=color, lw=0.8,
                             label=f'{label}: {c.name}')
                axes[2].plot(c.t, _active(c, c.s[:, 0]), ls=ls, color=color, label=f'{label}: {c.name}')
                tracked.append((ch.tracked, u.output(ch.tracked)))
                first_input = run.plant.input_names[0] if run.plant is not None and run.plant.input_names else 'u'
                inputs.append((f'{first_input} commanded', u.input(first_input)))
                s_units.add(ch.s_unit)
        s_unit = s_units.pop() if len(s_units) == 1 else ''
        axes[0].set_ylabel(axis_label(tracked) or 'output [?]')
        axes[1].set_ylabel(axis_label(inputs) or 'u commanded [?]')
        axes[2].set_ylabel(f'sliding variable s {unit_text(s_unit) if s_unit else "[per run]"}')
        for ax, ttl in zip(axes, ('Output and reference', 'Control input', 'Sliding variable')):
            ax.set_title(ttl)
            ax.legend(**OUTSIDE)
        axes[-1].set_xlabel(f'sim time [{ua.time}]')
        fig.suptitle(f'{labels[0]} vs {labels[1]}', fontsize=11)
    return fig


def _title(run: Run) -> str:
    scenario = run.custom_data.get('scenario', run.path.name)
    plant = run.plant.plant if run.plant else 'plant'
    algorithms = ', '.join(sorted({c.algorithm for c in run.controllers.values()}))
    return f'{scenario}: {plant}, {algorithms}'


def save(fig: Figure, stem: Path, formats: Sequence[str] = ('png', 'svg')) -> list[Path]:
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = stem.with_suffix(f'.{fmt}')
        fig.savefig(path)
        paths.append(path)
    plt.close(fig)
    return paths
