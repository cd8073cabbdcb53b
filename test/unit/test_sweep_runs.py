"""hosm sweep's runs: the table against the runs done one by one, a row alone, the seed, Dask."""

from __future__ import annotations


import numpy as np
import pytest

from hosm_ros import offline
from hosm_ros.bag.metrics import settling_time
from hosm_ros.sweep import figures_of_merit, runner, spec, table

#: Long enough for lam = 0.6 to settle the first step (about 0.52 s), too short for lam = 0.25 (0.74 s).
DURATION = 0.65


@pytest.fixture(scope='module')
def grid():
    scn = offline.load('motor_position')
    plan = spec.plan(scn, ['controller:lam=0.25,0.6', 'controller:k=0.3,0.8'], duration=DURATION)
    rows = runner.run(plan, 'motor_position', chunk=3, workers=1)
    return plan, rows


def test_a_small_sweeps_table_equals_its_runs_done_one_by_one(grid):
    plan, rows = grid
    assert [r['run'] for r in rows] == [0, 1, 2, 3]
    flags = []
    for row, run_spec in zip(rows, plan.runs):
        run = offline.simulate('motor_position', overrides=run_spec.overrides)
        dt = float(run.t[1] - run.t[0])
        e = run.output('theta') - run.reference[:, 0]
        assert len(run.t) == row['steps'] == round(DURATION / dt)
        # a batch equals the single runs to 1e-9 (the batch contract)
        assert row['theta.iae'] == pytest.approx(float(np.sum(np.abs(e)) * dt), rel=1e-9)
        assert row['theta.ise'] == pytest.approx(float(np.sum(e * e) * dt), rel=1e-9)
        r = float(run.reference[0, 0])
        settle = settling_time(run.t, run.output('theta'), float(run.output('theta')[0]), r)
        assert row['theta.settling_time'] == pytest.approx(settle, abs=1.01 * dt, nan_ok=True)
        settled = np.abs(e) <= 0.02 * abs(r - run.output('theta')[0])
        # converged, independently: every sample from some k on within the band, and |s| there small
        k = next((i for i in range(len(e)) if settled[i:].all()), None)
        expected = k is not None and float(np.max(np.abs(run.s[k:, 0]))) <= 0.1 * float(np.max(np.abs(run.s[:, 0])))
        assert row['converged'] is row['theta.converged'] is expected
        assert row['end_reason'] == 'duration'
        flags.append(expected)
    assert flags == [False, False, True, True]   # lam = 0.25 has not settled by 0.65 s, lam = 0.6 has


def test_a_row_alone_from_its_set_gives_the_rows_figures(grid):
    plan, rows = grid
    row = rows[2]
    overrides = spec.parse_set_arguments(row['set'])
    assert overrides == {'motor_plant': {'duration': DURATION}, 'controller': {'lam': 0.6, 'k': 0.3}}
    run = offline.simulate('motor_position', overrides=overrides)
    base = spec.Baseline(offline.load('motor_position', overrides=plan.fixed))
    again = figures_of_merit.run_figures(run, base.tracked, base.dt, base.input_limits(overrides), base.state_names,
                                         round(DURATION / base.dt))
    assert again.keys() == row.keys() - {'run', 'set'}
    for key, value in again.items():   # the row came from a batch: equal to the run alone to 1e-9
        if isinstance(value, float):
            assert row[key] == pytest.approx(value, rel=1e-9, abs=1e-12, nan_ok=True), key
        else:
            assert row[key] == value, key


def test_the_table_has_the_parameters_of_every_run_and_reads_back(grid, tmp_path):
    plan, rows = grid
    for suffix in ('.parquet', '.csv'):
        path = table.write(table.to_arrow(plan, rows), tmp_path / f'sweep{suffix}')
        back = table.read(path).to_pydict()
        assert back['controller:lam'] == [0.25, 0.25, 0.6, 0.6] and back['controller:k'] == [0.3, 0.8, 0.3, 0.8]
        assert back['converged'] == [r['converged'] for r in rows]
        assert back['theta.iae'] == pytest.approx([r['theta.iae'] for r in rows], rel=1e-15)
        assert back['set'] == [r['set'] for r in rows]
    with pytest.raises(table.TableError, match=r'the table is \.parquet or \.csv'):
        table.check_path(tmp_path / 'sweep.xlsx')
    text = table.format_worst(rows, plan.tracked)
    assert 'converged: 2 of 4 runs' in text and 'theta.settling_time' in text


def _bits(rows):
    return [{k: repr(v) for k, v in row.items()} for row in rows]


def test_a_monte_carlo_with_a_seed_reproduces_exactly():
    scn = offline.load('motor_position')
    varies = ['plant:b3=uniform:-20%:+20%', 'plant:load_torque=normal:0:5']
    a = spec.plan(scn, [], varies, n=5, seed=7, duration=0.2)
    b = spec.plan(scn, [], varies, n=5, seed=7, duration=0.2)
    rows_a = runner.run(a, 'motor_position', chunk=2, workers=1)
    rows_b = runner.run(b, 'motor_position', chunk=2, workers=2)
    assert _bits(rows_a) == _bits(rows_b)
    assert len({r['theta.iae'] for r in rows_a}) == 5   # five different draws
    # another chunking: the same draws; batches of another width agree to the batch contract's 1e-9
    rows_c = runner.run(b, 'motor_position', chunk=5, workers=1)
    assert [r['set'] for r in rows_c] == [r['set'] for r in rows_a]
    assert [r['converged'] for r in rows_c] == [r['converged'] for r in rows_a]
    assert [r['theta.iae'] for r in rows_c] == pytest.approx([r['theta.iae'] for r in rows_a], rel=1e-9)


def test_a_dask_local_cluster_gives_the_local_table_bit_for_bit(grid):
    distributed = pytest.importorskip('distributed')
    plan, rows = grid
    transfer = runner.Transfer()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=':0') as cluster:
        on_dask = runner.run(plan, 'motor_position', chunk=3, scheduler=cluster.scheduler_address, transfer=transfer)
    assert _bits(on_dask) == _bits(rows)
    assert transfer.chunks == 2 and 0 < transfer.sent < 10_000 and 0 < transfer.returned < 10_000


def test_the_figure_of_a_one_axis_grid_is_a_curve_of_the_metric(tmp_path):
    from hosm_ros.sweep import figures
    scn = offline.load('motor_position')
    plan = spec.plan(scn, ['controller:k=0.2,0.6,1.0'], duration=0.1)
    rows = runner.run(plan, 'motor_position', workers=1)
    path = figures.sweep_figure(plan, rows, plan.tracked, 'theta.iae', tmp_path / 'curve.png')
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    with pytest.raises(figures.FigureError, match="--metric 'iea' is no figure of merit"):
        figures.metric_column('iea', plan.tracked, ['theta.iae'])
    assert figures.metric_column('iae', ('h1', 'h2'), ['h1.iae', 'h2.iae']) == 'h1.iae'
    assert figures.metric_column('h2.iae', ('h1', 'h2'), ['h1.iae', 'h2.iae']) == 'h2.iae'


def test_parameters_that_shape_a_batch_vary_and_each_row_equals_its_run_alone(tmp_path):
    """The sampling period (the plant's and the law's, one axis), the integrator (a choice) and
    the noise seed (drawn as integers, with noise on): the runs that share dt and integrator
    are batched together, and every row has the figures of its run done alone."""
    scn = offline.load('motor_position')
    plan = spec.plan(scn, ['motor_plant:dt,controller:dt=1e-3,5e-4', 'plant:integrator=rk4,euler'],
                     ['plant:seed=integers:0:99', 'controller:lam=uniform:0.5:0.6'], n=3, seed=2,
                     sets=['motor_plant:noise_std=[0.001, 0.0, 0.0, 0.0]'], duration=0.3)
    assert plan.columns == ('motor_plant:dt', 'controller:dt', 'motor_plant:integrator', 'motor_plant:seed',
                            'controller:lam')
    assert plan.shaping == (0, 1, 2)    # the seed and lam are carried per run
    work = runner.chunks(plan, 'motor_position', None, size=2)
    # 4 groups of (dt, integrator), 3 runs each, in chunks of at most 2: no chunk mixes two groups
    assert len(work) == 8 and all(len({plan.shape_of(plan.runs[i]) for i, _ in c.runs}) == 1 for c in work)
    rows = runner.run_local(work, workers=1)
    alone = runner.run_local(runner.chunks(plan, 'motor_position', None, batched=False), workers=1)
    assert [r['run'] for r in rows] == [r['run'] for r in alone] == list(range(12))
    assert [r['steps'] for r in rows] == [300] * 6 + [600] * 6
    for row, one in zip(rows, alone):
        assert row.keys() == one.keys() and row['set'] == one['set']
        for key, value in one.items():
            if isinstance(value, float):
                assert row[key] == pytest.approx(value, rel=1e-9, abs=1e-12, nan_ok=True), key
            else:
                assert row[key] == value, key
    seeds = {r.values[3] for r in plan.runs}
    assert all(isinstance(s, int) and 0 <= s <= 99 for s in seeds) and len(seeds) == 3
    assert len({r['theta.iae'] for r in rows}) == 12, 'every dt, integrator and draw gives its own run'
    out = table.write(table.to_arrow(plan, rows), tmp_path / 'shaped.parquet')
    back = table.read(out).to_pydict()
    assert back['motor_plant:integrator'] == ['rk4'] * 3 + ['euler'] * 3 + ['rk4'] * 3 + ['euler'] * 3
    assert back['motor_plant:seed'] == [r.values[3] for r in plan.runs]
    assert spec.parse_set_arguments(back['set'][4])['motor_plant']['integrator'] == 'euler'


def test_an_axis_of_evenly_spread_decades_is_drawn_on_a_log_scale():
    from hosm_ros.sweep import figures
    assert figures.geometric([2.5e-4, 5e-4, 1e-3, 2e-3, 4e-3])           # a grid of sampling periods
    assert not figures.geometric([0.25, 0.5, 0.75, 1.0, 2.5])            # even steps
    assert not figures.geometric([1e-3, 2e-3, 4e-3])                     # less than a decade
    assert not figures.geometric([-1.0, -10.0, -100.0])
    edges = figures._edges(np.array([1e-3, 1e-2, 1e-1]), log=True)
    assert np.allclose(np.log10(edges), [-3.5, -2.5, -1.5, -0.5])      # each cell a decade wide
    assert np.allclose(figures._edges(np.array([0.0, 1.0, 3.0]), log=False), [-0.5, 0.5, 2.0, 4.0])


def test_numbers_a_batch_shares_are_batched_apart():
    """The reference schedule's times and the equivalent control's time constant are numbers,
    but every run of a batch shares them (one schedule, one output stage): runs that differ
    there are batched apart, each row its run alone."""
    scn = offline.load('motor_position')
    plan = spec.plan(scn, ['controller:reference_times[1]=1.5,2.5', 'controller:equivalent_control_time=0,0.01'],
                     duration=2.0)
    assert plan.shaping == (0, 1) and plan.runs[2].overrides['controller']['reference_times'][1] == 2.5
    work = runner.chunks(plan, 'motor_position', None)
    assert len(work) == 4
    rows = runner.run_local(work, workers=1)
    alone = runner.run_local(runner.chunks(plan, 'motor_position', None, batched=False), workers=1)
    for row, one in zip(rows, alone):
        assert row['set'] == one['set']
        assert row['theta.iae'] == pytest.approx(one['theta.iae'], rel=1e-9)
    assert len({r['theta.iae'] for r in rows}) == 4
