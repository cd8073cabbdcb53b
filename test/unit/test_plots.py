"""Figures: the expected panels and curves (axes, not pixels)."""

import numpy as np
from matplotlib.text import Text

from hosm_ros.bag import plots
from hosm_ros.bag.fields import flatten, tables
from hosm_ros.bag.run_data import Event, load
from hosm_ros.bag.typestore import typestore_with
from hosm_ros.bag.writer import BagWriter
from unit.test_bag import RELIABLE, STATE, STATUS, state, status


def make_run(path, steps=400):
    store = typestore_with([STATE, STATUS])
    writer = BagWriter(path, custom_data={'scenario': 'synthetic'})
    writer.add_topic('/plant/state', STATE, [RELIABLE])
    writer.add_topic('/controller/status', STATUS, [RELIABLE])
    for k in range(steps):
        ref = 1.0 if k < steps // 2 else 0.0
        y = ref * (1 - np.exp(-(k % (steps // 2)) / 30.0))
        writer.write('/plant/state', k * 1_000_000, bytes(store.serialize_cdr(state(store, k, y), STATE)))
        writer.write('/controller/status', k * 1_000_000,
                     bytes(store.serialize_cdr(status(store, k, ref, y - ref), STATUS)))
    writer.close()
    return path


def _drawn(fig):
    fig.canvas.draw()
    return fig.canvas.get_renderer()


def _texts(fig, renderer):
    """Every text drawn on the figure with its box on the canvas: tick labels inside the view
    limits (matplotlib keeps, and does not draw, those outside), titles, axis labels, event
    labels, legend entries."""
    ticks = set()
    drawn = []
    for ax in fig.axes:
        for axis, (lo, hi) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            labels = axis.get_majorticklabels()
            ticks.update(labels)
            lo, hi = min(lo, hi), max(lo, hi)
            span = hi - lo
            drawn += [label for label, at in zip(labels, axis.get_majorticklocs())
                      if lo - 1e-9 * span <= at <= hi + 1e-9 * span]
    drawn += [t for t in fig.findobj(Text) if t not in ticks]
    out = []
    for text in drawn:
        if text.get_visible() and text.get_text().strip():
            box = text.get_window_extent(renderer)
            if box.width > 0 and box.height > 0:
                out.append((text, box))
    return out


def test_run_figure_panels_name_their_signals_and_units(tmp_path):
    run = load(make_run(tmp_path / 'bag'))
    fig = plots.run_figure(run)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ['Output and reference', 'Control input', 'Sliding variable', "Phase portrait (s, s')",
                      'Near the origin: the sliding motion']
    ax_y, ax_u, ax_s, ax_p, ax_z = fig.axes
    # the motor's own units (plant_sim DCMotor.output_units / input_units)
    assert ax_y.get_ylabel() == 'theta [V]' and ax_u.get_ylabel() == 'voltage [V]'
    assert ax_s.get_ylabel().startswith('sliding variable s [')
    assert ax_s.get_xlabel() == 'sim time [s]' and ax_p.get_xlabel().startswith('s [')
    labels = [line.get_label() for line in ax_y.get_lines()]
    assert labels == ['theta (controller)', 'reference']
    t, y = ax_y.get_lines()[0].get_data()
    assert len(t) == 400 and np.nanmax(y) < 1.0
    assert fig.get_suptitle().startswith('synthetic')
    paths = plots.save(fig, tmp_path / 'out' / 'run', ('png', 'svg'))
    assert [p.suffix for p in paths] == ['.png', '.svg'] and all(p.stat().st_size > 5000 for p in paths)


def test_run_figure_texts_never_overlap_and_legends_stay_off_the_data(tmp_path):
    run = load(make_run(tmp_path / 'bag'))
    # three switches close together: their labels must go into rows, not on top of each other
    run.events = [Event(t, f'{a} -> {b}', 'switch', int(t * 1000), 'schedule', a, b, True, 0.0)
                  for t, a, b in ((0.10, 'khan', 'pid'), (0.11, 'pid', 'super_twisting'),
                                  (0.12, 'super_twisting', 'khan'))]
    fig = plots.run_figure(run)
    renderer = _drawn(fig)
    texts = _texts(fig, renderer)
    for n, (a, box_a) in enumerate(texts):
        for b, box_b in texts[n + 1:]:
            assert not box_a.overlaps(box_b), f'{a.get_text()!r} overlaps {b.get_text()!r}'
    events = [t for t, _ in texts if '\u2192' in t.get_text()]
    assert len(events) == 3
    axes_boxes = [ax.get_window_extent(renderer) for ax in fig.axes]
    for ax in fig.axes:
        legend = ax.get_legend()
        if legend is not None:
            box = legend.get_window_extent(renderer)
            assert not any(box.overlaps(a) for a in axes_boxes), f'the legend of {ax.get_title()!r} covers a panel'
    for text, box in texts:                       # nothing cut at the edge of the figure
        assert box.x0 >= 0 and box.y0 >= 0 and box.x1 <= fig.bbox.width + 0.5 and box.y1 <= fig.bbox.height + 0.5, \
            text.get_text()


def test_phase_portrait_has_a_panel_near_the_origin(tmp_path):
    run = load(make_run(tmp_path / 'bag'))
    run.controllers['controller'].s[:, 0] = run.controllers['controller'].error[:, 0]
    fig = plots.run_figure(run)
    ax_p, ax_z = fig.axes[3], fig.axes[4]
    (x0, x1), (z0, z1) = ax_p.get_xlim(), ax_z.get_xlim()
    assert z0 < 0 < z1 and (z1 - z0) < 0.2 * (x1 - x0), 'the zoom shows a small part around s = 0'
    s, _ = ax_z.get_lines()[0].get_data()
    assert np.nanmin(np.abs(s)) < z1, 'the sliding motion is inside the zoom'


def test_selected_signals_panel(tmp_path):
    path = make_run(tmp_path / 'bag')
    extra = tables(path, ['/plant/state'])
    fig = plots.run_figure(load(path), [('/plant/state', 'output.theta')], extra)
    ax = next(ax for ax in fig.axes if ax.get_title() == 'Selected signals')
    assert ax.get_lines()[0].get_label() == '/plant/state:output.theta'
    assert ax.get_ylabel() == 'output.theta [V]' and ax.get_xlabel() == 'sim time [s]'


def test_compare_figure_overlays_both_runs_in_distinct_colours(tmp_path):
    a = load(make_run(tmp_path / 'a'))
    b = load(make_run(tmp_path / 'b', steps=300))
    fig = plots.compare_figure(a, b, ('a', 'b'))
    assert [ax.get_title() for ax in fig.axes] == ['Output and reference', 'Control input', 'Sliding variable']
    assert [ax.get_ylabel() for ax in fig.axes][:2] == ['theta [V]', 'voltage commanded [V]']
    assert fig.axes[2].get_ylabel().startswith('sliding variable s [') and fig.axes[2].get_xlabel() == 'sim time [s]'
    for ax in fig.axes:
        labels = [line.get_label() for line in ax.get_lines()]
        assert len(labels) == len(set(labels)), f'duplicated legend entries in {ax.get_title()}: {labels}'
    runs = [line for line in fig.axes[1].get_lines()]
    assert {line.get_label() for line in runs} == {'a: controller', 'b: controller'}
    assert runs[0].get_color() != runs[1].get_color()
    renderer = _drawn(fig)
    boxes = [ax.get_window_extent(renderer) for ax in fig.axes]
    assert all(not ax.get_legend().get_window_extent(renderer).overlaps(box) for ax in fig.axes for box in boxes)


def test_axis_labels_group_signals_by_unit():
    assert plots.axis_label([('h1', 'cm'), ('h2', 'cm')]) == 'h1, h2 [cm]'
    assert plots.axis_label([('x', 'm'), ('dx', 'm/s')]) == 'x [m], dx [m/s]'
    assert plots.axis_label([('slip', '1'), ('q', '')]) == 'slip [-], q [?]'
    assert plots.per_time('V', 's') == 'V/s' and plots.per_time('N m', 's') == '(N m)/s'
    assert plots.per_time('1', 'ns') == '1/ns'


def test_flatten_names_columns_by_their_names():
    store = typestore_with([STATE])
    row = flatten(state(store, 1500, 0.25))
    assert row['header.stamp'] == 1.5 and row['step'] == 1500 and row['output.theta'] == 0.25
    assert row['plant'] == 'motor' and row['mode'] == 'lockstep' and row['final'] is False
    assert 'output_names' not in row, 'the names of a value array are its column names'
