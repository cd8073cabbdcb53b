"""The bag tools on real runs: plot, export, metrics, compare; a killed or failing recorder."""

from __future__ import annotations

import csv
import os
import resource
import signal
import subprocess
from pathlib import Path

import pytest

from conftest import HosmRun, executable, hosm, hosm_together, launch_env
from hosm_ros.bag.reader import messages

pytestmark = pytest.mark.ros


#: Launches that one test each checks, started beside the module's runs (each on a domain of its
#: own) so that their start-up and discovery overlap: the name, then the arguments after the bag.
BESIDE = {
    'selected': ['motor_position', '--duration', '0.6', '--no-summary', '--timeout', '60',
                 '--set', 'recorder:topic_regex=^/plant/', '--set', 'recorder:max_bag_duration=0.2',
                 '--set', 'recorder:storage=sqlite3', '--set', 'recorder:compression=zstd'],
    'no_plant': ['motor_position', '--set', 'motor_plant:dt=-1', '--timeout', '60'],
}


@pytest.fixture(scope='module')
def beside(tmp_path_factory):
    """The :data:`BESIDE` launches, started now: each one's bag path and its run."""
    folder = tmp_path_factory.mktemp('beside')
    started = {name: (folder / name, HosmRun(['launch', args[0], '--bag', str(folder / name), *args[1:]],
                                              launch_env())) for name, args in BESIDE.items()}
    yield started
    for _, run in started.values():
        run.kill()


@pytest.fixture(scope='module')
def runs(tmp_path_factory, beside):
    """The motor scenario twice for 3 s, at the same time, each run on its own domain: the thesis
    gains, and a larger lambda (with the :data:`BESIDE` launches going on)."""
    folder = tmp_path_factory.mktemp('bags')
    bags = {'thesis': [], 'lam035': ['--set', 'controller:lam=0.35']}
    results = hosm_together([['launch', 'motor_position', '--duration', '3', '--bag', str(folder / name),
                              '--timeout', '120', '--no-summary', *extra] for name, extra in bags.items()],
                            [launch_env() for _ in bags])
    for result in results:
        assert result.returncode == 0, result.stderr[-3000:]
    return {name: folder / name for name in bags}


def test_metrics_per_set_point(runs, ros_env, tmp_path):
    table = tmp_path / 'm.csv'
    result = hosm('bag', 'metrics', str(runs['thesis']), '--csv', str(table), env=ros_env)
    assert result.returncode == 0, result.stderr
    rows = list(csv.DictReader(table.open()))
    assert [float(r['reference']) for r in rows] == pytest.approx([5.90256, 2.95128])
    first = rows[0]
    assert 0.2 < float(first['rise_time']) < 0.6 and float(first['settling_time']) < 1.0
    assert float(first['overshoot_percent']) < 0.5
    assert abs(float(first['steady_state_error'])) < 0.02
    assert float(first['chattering_tv_per_s']) > 10          # Khan's direct law switches at full size
    assert int(first['saturated_samples']) == 0
    assert 'settle [s]' in result.stdout


def test_plot_draws_the_panels(runs, ros_env, tmp_path):
    stem = tmp_path / 'fig'
    result = hosm('bag', 'plot', str(runs['thesis']), '-o', str(stem), '--signal', '/plant/state:output.speed_rpm',
                  env=ros_env)
    assert result.returncode == 0, result.stderr
    for suffix in ('.png', '.svg'):
        assert stem.with_suffix(suffix).stat().st_size > 10_000
    bad = hosm('bag', 'plot', str(runs['thesis']), '-o', str(stem), '--signal', '/plant/state:nope', env=ros_env)
    assert bad.returncode == 1 and 'output.theta' in bad.stderr        # lists the fields there are


def test_export_one_column_per_field(runs, ros_env, tmp_path):
    result = hosm('bag', 'export', str(runs['thesis']), '-o', str(tmp_path), env=ros_env)
    assert result.returncode == 0, result.stderr
    with (tmp_path / 'plant__state.csv').open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3001
    assert {'time', 'step', 'output.theta', 'output.omega', 'state.current', 'input.voltage'} <= set(rows[0])
    assert float(rows[1500]['time']) == pytest.approx(1.5) and float(rows[1500]['step']) == 1500
    parquet = hosm('bag', 'export', str(runs['thesis']), '-o', str(tmp_path / 'pq'), '--format', 'parquet',
                   env=ros_env)
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        assert parquet.returncode == 1 and 'pyarrow' in parquet.stderr


def test_compare_two_runs_with_different_gains(runs, ros_env, tmp_path):
    result = hosm('bag', 'compare', str(runs['thesis']), str(runs['lam035']), '-o', str(tmp_path / 'cmp'),
                  env=ros_env)
    assert result.returncode == 0, result.stderr
    assert 'A: ' in result.stdout and 'B: ' in result.stdout and 'B - A' in result.stdout
    assert (tmp_path / 'cmp.png').is_file()
    from hosm_ros.bag import metrics
    from hosm_ros.bag.run_data import load
    a, b = (metrics.segments(load(runs[k])) for k in ('thesis', 'lam035'))
    # a larger lambda - u0 converges faster (ALGORITHMS.md §5)
    assert b[0].settling_time < a[0].settling_time


def test_a_killed_recorder_loses_at_most_its_last_flush(spawn, probe, tmp_path):
    from hosm_msgs.msg import PlantState
    bag = tmp_path / 'killed'
    # the probe listens too: the plant waits for it, the controller and the recorder
    run = spawn([executable('hosm'), 'launch', 'motor_position', '--duration', '6', '--bag', str(bag),
                 '--set', 'recorder:flush_period=0.2', '--set', 'motor_plant:required_subscribers=3',
                 '--timeout', '120', '--domain', 'env'], 'launch')
    states = probe.collect(PlantState, '/plant/state')
    probe.spin_until(lambda: states and states[-1].step >= 2000, 60, 'two seconds of the run')
    recorder = [int(p) for p in subprocess.run(['pgrep', '-P', str(run.popen.pid), '-f', 'lib/hosm_ros/recorder'],
                                               capture_output=True, text=True).stdout.split()]
    assert len(recorder) == 1, recorder
    os.kill(recorder[0], signal.SIGKILL)
    killed_at = states[-1].step
    assert run.wait(120) != 0                             # the launcher reports the dead recorder
    assert 'the run goes on unrecorded' in run.stderr and 'plant finished' in run.stdout
    info = hosm('bag', 'info', str(bag), env=dict(os.environ))
    assert info.returncode == 1 and 'hosm bag reindex' in info.stderr
    assert f'hosm bag reindex {bag}' in run.stdout                     # the launcher's own summary says so
    for verb in ('summary', 'plot', 'export', 'metrics'):               # and so does every report
        report = hosm('bag', verb, str(bag), env=dict(os.environ))
        assert report.returncode == 1 and f'hosm bag reindex {bag}' in report.stderr, (verb, report.stderr)
        assert 'Traceback' not in report.stderr
    fixed = hosm('bag', 'reindex', str(bag), env=dict(os.environ))
    assert fixed.returncode == 0, fixed.stderr
    steps = [m.step for _, _, m in messages(Path(f'{bag}_reindexed'), ['/plant/state'])]
    assert steps == list(range(len(steps)))
    # at most one flush period (0.2 s wall, well under 500 steps here) is lost
    assert steps[-1] >= killed_at - 500


def test_a_recorder_that_cannot_write_stops_alone(spawn, probe, tmp_path):
    from hosm_msgs.msg import PlantState

    def small_files():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)            # EFBIG instead of a kill, like a full disk
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))

    bag = tmp_path / 'full'
    plant = spawn([executable('motor_plant'), '--ros-args', '-p', 'duration:=0.0', '-p', 'required_subscribers:=2'],
                  'plant')
    controller = spawn([executable('controller'), '--ros-args', '-p', 'use_sim_time:=true'], 'controller')
    recorder = spawn([executable('recorder'), '--ros-args', '-p', f'output:={bag}', '-p', 'flush_period:=0.1'],
                     'recorder', preexec=small_files)
    states = probe.collect(PlantState, '/plant/state')
    code = recorder.wait(60)
    assert code == 3
    assert 'recording stopped: cannot write' in recorder.stderr and 'File too large' in recorder.stderr
    assert 'Traceback' not in recorder.stderr
    n = len(states)
    probe.spin_until(lambda: len(states) > n + 200, 30, 'the loop to go on without the recorder')
    assert plant.popen.poll() is None and controller.popen.poll() is None


def test_recorder_topic_selection_and_splits(beside):
    bag, run = beside['selected']
    result = run.result(120)
    assert result.returncode == 0, result.stderr[-2000:]
    from hosm_ros.bag.reader import info as bag_info
    bag_meta = bag_info(bag)
    assert {t.name for t in bag_meta.topics} == {'/plant/state', '/plant/signals', '/plant/command'}
    assert bag_meta.storage == 'sqlite3' and len(bag_meta.files) >= 3
    stamps = [(t, m.step) for _, t, m in messages(bag, ['/plant/state'])]
    assert [k for _, k in stamps] == list(range(601))
    # /clock is not recorded, but still gives the bag its sim-time stamps
    assert stamps[-1][0] == 600_000_000


def test_a_run_whose_plant_fails_at_start_reports_its_bag_without_a_traceback(beside, ros_env):
    """The plant refuses its dt at start: the bag holds no plant state, and the launcher says so."""
    bag, run = beside['no_plant']
    result = run.result(120)
    assert result.returncode == 1, result.stdout + result.stderr
    assert 'Traceback' not in result.stdout + result.stderr
    assert 'dt' in result.stderr and 'plant exited with code' in result.stdout
    lines = result.stdout.strip().splitlines()
    if not bag.exists():                          # the recorder was stopped before it opened its bag
        assert lines[-1] == f'bag: none was written at {bag}'
        return
    assert lines[-1] == f'bag: {bag}' and lines[-2].startswith('no summary: '), lines[-3:]
    assert 'nothing to summarise' in lines[-2]
    info = hosm('bag', 'info', str(bag), env=ros_env)
    assert info.returncode == 0 and 'scenario:          motor_position' in info.stdout, info.stderr
    for verb, says in (('summary', 'nothing to summarise'), ('metrics', 'nothing to measure'),
                       ('plot', 'nothing to plot')):
        report = hosm('bag', verb, str(bag), env=ros_env)
        assert report.returncode == 1 and says in report.stderr and report.stderr.count('\n') == 1, report.stderr
