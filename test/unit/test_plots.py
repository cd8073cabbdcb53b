"""Figures: the expected panels and curves (axes, not pixels)."""

import numpy as np

from hosm_ros.bag import plots
from hosm_ros.bag.fields import flatten, tables
from hosm_ros.bag.run_data import load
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


def test_run_figure_has_the_four_panels(tmp_path):
    run = load(make_run(tmp_path / 'bag'))
    fig = plots.run_figure(run)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ['Output and reference', 'Control input', 'Sliding variable', "Phase portrait (s, s')"]
    y_ax = fig.axes[0]
    labels = [line.get_label() for line in y_ax.get_lines()]
    assert labels == ['output (controller)', 'reference']
    t, y = y_ax.get_lines()[0].get_data()
    assert len(t) == 400 and np.nanmax(y) < 1.0
    assert fig.axes[-2].get_xlabel() == 'sim time [s]'
    assert fig.get_suptitle().startswith('synthetic')
    paths = plots.save(fig, tmp_path / 'out' / 'run', ('png', 'svg'))
    assert [p.suffix for p in paths] == ['.png', '.svg'] and all(p.stat().st_size > 5000 for p in paths)


def test_selected_signals_panel(tmp_path):
    path = make_run(tmp_path / 'bag')
    extra = tables(path, ['/plant/state'])
    fig = plots.run_figure(load(path), [('/plant/state', 'output.theta')], extra)
    assert fig.axes[-1].get_title() == 'Selected signals'
    assert fig.axes[-1].get_lines()[0].get_label() == '/plant/state:output.theta'


def test_compare_figure_overlays_both_runs(tmp_path):
    a = load(make_run(tmp_path / 'a'))
    b = load(make_run(tmp_path / 'b', steps=300))
    fig = plots.compare_figure(a, b, ('a', 'b'))
    assert [ax.get_title() for ax in fig.axes] == ['Output and reference', 'Control input', 'Sliding variable']
    assert {line.get_label() for line in fig.axes[1].get_lines()} == {'a', 'b'}


def test_flatten_names_columns_by_their_names():
    store = typestore_with([STATE])
    row = flatten(state(store, 1500, 0.25))
    assert row['header.stamp'] == 1.5 and row['step'] == 1500 and row['output.theta'] == 0.25
    assert 'plant' not in row and 'output_names' not in row
