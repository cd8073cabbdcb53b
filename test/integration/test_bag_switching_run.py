"""The bag tools on a real supervised run (motor_switching: khan -> pid at 3 s, pid -> khan at 5 s).

What the tracker reported on this very run: the pid segment that starts when pid takes over
the settled output had step-response figures (an overshoot of thousands of percent), the
events export had no from / to / reason, and ``hosm bag info`` did not take the .mcap file.
"""

from __future__ import annotations

import csv
import math
import os
import subprocess

import pytest

from conftest import _DOMAINS, executable, hosm

pytestmark = pytest.mark.ros


@pytest.fixture(scope='module')
def switching(tmp_path_factory):
    bag = tmp_path_factory.mktemp('bags') / 'switching'
    env = dict(os.environ, ROS_DOMAIN_ID=str(1 + next(_DOMAINS) % 200), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
    # composed (a choice, for CI time): the bag tools read what either mode records alike (test_composed
    # shows the two records equal), and test_supervisor_join runs motor_switching as separate processes
    result = subprocess.run([executable('hosm'), 'launch', 'motor_switching', '--bag', str(bag), '--timeout', '240',
                             '--no-summary', '--domain', 'env', '--composed'], env=env, capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    return bag


def test_segments_that_start_at_a_switch_have_no_step_figures(switching, ros_env, tmp_path):
    table = tmp_path / 'm.csv'
    result = hosm('bag', 'metrics', str(switching), '--csv', str(table), env=ros_env)
    assert result.returncode == 0, result.stderr
    rows = list(csv.DictReader(table.open()))
    kinds = [(r['controller'], r['kind'], round(float(r['start']), 3)) for r in rows]
    assert kinds == [('khan', 'set point', 0.0), ('khan', 'set point', 2.0), ('pid', 'switch', 3.0),
                     ('pid', 'set point', 4.0), ('khan', 'switch', 5.0)]
    for row in rows:
        if row['kind'] == 'switch':
            assert all(math.isnan(float(row[k])) for k in ('rise_time', 'settling_time', 'overshoot_percent'))
            assert float(row['bump']) < 1e-6, 'the supervisor hands over bumplessly'
            assert float(row['iae']) >= 0 and float(row['sup_s_after_convergence']) >= 0
        else:
            assert float(row['overshoot_percent']) < 50.0, row


def test_info_on_the_file_and_on_the_folder_and_the_events_export(switching, ros_env, tmp_path):
    folder = hosm('bag', 'info', str(switching), env=ros_env)
    file = hosm('bag', 'info', str(next(switching.glob('*.mcap'))), env=ros_env)
    assert folder.returncode == 0 and file.returncode == 0, (folder.stderr, file.stderr)
    events = [line for line in folder.stdout.splitlines() if ' -> ' in line]
    assert len(events) == 3 and events == [line for line in file.stdout.splitlines() if ' -> ' in line]
    assert 'Switch events:     3' in file.stdout and 'scenario:          motor_switching' in file.stdout
    result = hosm('bag', 'export', str(switching), '-o', str(tmp_path), '--topics', '/supervisor/events', env=ros_env)
    assert result.returncode == 0, result.stderr
    rows = list(csv.DictReader((tmp_path / 'supervisor__events.csv').open()))
    assert [(r['from_controller'], r['to_controller'], r['source']) for r in rows] == [
        ('', 'khan', 'start'), ('khan', 'pid', 'schedule'), ('pid', 'khan', 'schedule')]
    assert 'reason' in rows[0] and [int(r['effective_step']) for r in rows] == [0, 3000, 5000]


def test_the_figure_of_the_run_names_signals_and_units(switching, tmp_path):
    from hosm_ros.bag import plots
    from hosm_ros.bag.run_data import load
    fig = plots.run_figure(load(switching))
    assert [ax.get_ylabel() for ax in fig.axes[:3]] == ['theta [V]', 'voltage [V]', 'sliding variable s [V]']
    labels = {line.get_label() for line in fig.axes[2].get_lines()}
    assert {'s = 5*e + omega (khan)', 's = e (pid)'} <= labels
    events = [t.get_text() for t in fig.axes[0].texts]
    assert events == ['start \u2192 khan', 'khan \u2192 pid', 'pid \u2192 khan']
    paths = plots.save(fig, tmp_path / 'run', ('png',))
    assert paths[0].stat().st_size > 20_000
