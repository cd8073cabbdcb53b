"""Each plant node over real DDS: scenarios recorded and read back, both modes, refusals."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from conftest import assert_clean_exit, executable, hosm

pytestmark = pytest.mark.ros

PARAMS = Path(__file__).resolve().parents[2] / 'params'


def launch(env, scenario: str, bag: Path, *options: str, timeout: float = 120.0):
    result = hosm('launch', scenario, '--bag', str(bag), '--timeout', str(timeout), '--no-summary', *options,
                  env=env, timeout=timeout + 60)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert 'Traceback' not in result.stdout + result.stderr
    return result


def read(bag: Path, topic: str) -> list:
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [reader.deserialize(raw, conn.msgtype) for conn, _, raw in reader.messages(conns)]


def column(states, name: str, field: str = 'output') -> list[float]:
    names = list(getattr(states[0], f'{field}_names'))
    return [getattr(s, field)[names.index(name)] for s in states]


def check_lockstep(states, commands, plant: str, steps: int, inputs: int) -> None:
    """Every step in order; a state the controller has not answered yet (discovery under load)
    may have been published again, and its answer repeated: same step, same contents."""
    assert states[0].plant == plant
    for msgs, count in ((states, steps + 1), (commands, steps)):
        numbers = [m.step for m in msgs]
        assert numbers == sorted(numbers) and sorted(set(numbers)) == list(range(count)), 'every step, in order'
    assert states[-1].final and not any(s.final for s in states[:-1])
    assert all(len(c.input) == inputs and all(math.isfinite(u) for u in c.input) for c in commands)
    assert states[-1].commands_missed == states[-1].commands_rejected == 0
    assert {s.lateness for s in states} == {0.0}, 'lockstep: no state is late'


def test_tanks_plant_with_a_scheduled_leak(ros_env, tmp_path):
    bag = tmp_path / 'tanks'
    launch(ros_env, 'tanks_rig_leak', bag, '--duration', '2', '--set', 'tanks_plant:leak1_times=[1.0]')
    states, commands = read(bag, '/plant/state'), read(bag, '/plant/command')
    check_lockstep(states, commands, 'tanks_rig', 200, 2)        # dt = 0.01 s
    leak = {s.step: column([s], 'leak1', 'disturbance')[0] for s in states}
    # state k carries the disturbance of period k-1 -> k: the leak is open from the period at t = 1 s
    assert {leak[k] for k in range(1, 101)} == {0.0} and {leak[k] for k in range(101, 201)} == {1.0}
    flows = [u for c in commands for u in c.input]
    assert min(flows) >= 0.0 and max(flows) <= 230.57
    assert list(states[0].output_names) == ['h1', 'h2', 'h1_digits', 'h2_digits']
    assert column(states, 'h2')[-1] > column(states, 'h2')[0], 'the tanks fill'


@pytest.mark.parametrize(('scenario', 'model', 'options', 'steps'), [
    ('genset_load_step', 'genset', ['--duration', '1', '--set', 'engine_plant:load_times=[0.5]',
                                    '--set', 'engine_plant:load_values=[60.0]'], 400),
    ('ic_engine_speed_steps', 'ic_engine', ['--duration', '1.5'], 1500),
])
def test_engine_plant_serves_both_engines(ros_env, tmp_path, scenario, model, options, steps):
    bag = tmp_path / model
    launch(ros_env, scenario, bag, *options)
    states, commands = read(bag, '/plant/state'), read(bag, '/plant/command')
    check_lockstep(states, commands, model, steps, 1)
    if model == 'genset':
        load = {s.step: column([s], 'load', 'disturbance')[0] for s in states}
        assert {load[k] for k in range(201)} == {0.0} and {load[k] for k in range(201, 401)} == {60.0}  # 0.5 s
        assert all(-0.5 <= c.input[0] <= 0.5 for c in commands)
    else:
        assert commands[0].input[0] == pytest.approx(16.0)                 # initial_command
        assert column(states, 'N')[-1] > 310.0, 'accelerating towards 450 rad/s from 1 s'


def test_abs_plant_ends_the_run_when_the_vehicle_stops(ros_env, tmp_path):
    bag = tmp_path / 'abs'
    # the scenario's 5 s are never reached: the plant ends the run below 1 m/s (0.5 ms steps here)
    result = launch(ros_env, 'abs_stop', bag, '--set', 'abs_plant:dt=0.0005', '--set', 'abs_plant:substeps=5',
                    '--set', 'controller:dt=0.0005')
    assert 'plant finished' in result.stdout
    states = read(bag, '/plant/state')
    assert states[-1].final and len(states) < 5.0 / 0.0005
    speed, distance = column(states, 'speed'), column(states, 'distance')
    assert speed[-1] < 1.0 <= speed[-2]
    assert distance[-1] == pytest.approx(19.5, abs=0.3)                    # MODELS.md §4: 19.5 m
    slip = column(states, 'slip')
    late = slip[len(slip) // 2:]
    assert max(abs(s + 0.12) for s in late) < 0.02, 'slip held near -0.12'


@pytest.mark.parametrize(('scenario', 'options', 'dt'), [
    ('tanks_rig_12cm', [], 0.01),
    ('genset_load_step', [], 0.0025),
    ('abs_stop', ['--set', 'abs_plant:dt=0.002', '--set', 'abs_plant:substeps=20', '--set', 'controller:dt=0.002'],
     0.002),
])
def test_every_plant_node_runs_in_realtime(ros_env, tmp_path, scenario, options, dt):
    bag = tmp_path / 'rt'
    start = time.monotonic()
    launch(ros_env, scenario, bag, '--mode', 'realtime', '--duration', '1.0', *options)
    states = read(bag, '/plant/state')
    assert states[0].mode == 'realtime'
    final = states[-1]
    # the plant keeps the wall clock: every period is integrated, with or without a fresh command
    if final.final and final.step * dt >= 1.0 - 1e-9:
        assert final.step == round(1.0 / dt)
    assert len(read(bag, '/plant/command')) > 0.5 * final.step
    assert time.monotonic() - start > 1.0
    # each state's lateness is a wall-clock delay; the loop starts with state 0, never late
    assert states[0].lateness == 0.0 and all(math.isfinite(s.lateness) and s.lateness >= 0.0 for s in states)


def test_infeasible_tank_levels_are_refused_at_start_and_live(ros_env, tmp_path, spawn, probe):
    refused = hosm('launch', 'tanks_rig_12cm', '--no-record', '--duration', '0.5', '--timeout', '60',
                   '--set', 'controller:reference=[12.0, 13.5]', env=ros_env, timeout=90)
    assert refused.returncode == 1
    assert 'infeasible' in refused.stderr and 'h2' in refused.stderr, refused.stderr[-2000:]
    assert 'Traceback' not in refused.stdout + refused.stderr

    from hosm_msgs.msg import PlantState
    plant = spawn([executable('tanks_plant'), '--ros-args', '--params-file', str(PARAMS / 'tanks_rig.yaml'),
                   '-p', 'required_subscribers:=2'], 'tanks_plant')
    controller = spawn([executable('controller'), '--ros-args', '--params-file', str(PARAMS / 'khan_tanks_rig.yaml'),
                        '-p', 'use_sim_time:=true'], 'controller')
    states = probe.collect(PlantState, '/plant/state')
    probe.spin_until(lambda: len(states) > 20, 60, 'the tanks to run')
    # h2 = 5 < 0.639 h1: pump 2 would have to suck (eq. 7.27); the old reference stays
    low = hosm('param', 'set', '/controller', 'reference', '[12.0, 5.0]', env=ros_env)
    assert low.returncode == 1 and 'infeasible' in low.stderr and 'negative' in low.stderr, low.stderr
    got = hosm('param', 'get', '/controller', 'reference', env=ros_env)
    assert got.stdout.strip() == 'Double values are: [12.0, 12.0]'
    ok = hosm('param', 'set', '/controller', 'reference', '[10.0, 8.0]', env=ros_env)
    assert ok.returncode == 0, ok.stderr
    # a disturbance set live takes effect at the next step
    opened = hosm('param', 'set', '/tanks_plant', 'leak2', '1.0', env=ros_env)
    assert opened.returncode == 0, opened.stderr
    n = len(states)
    probe.spin_until(lambda: len(states) > n and column(states[-1:], 'leak2', 'disturbance') == [1.0], 30,
                     'a state with the leak open')
    leak = column(states[n:], 'leak2', 'disturbance')
    opened_at = leak.index(1.0)
    probe.spin_until(lambda: len(states) > n + opened_at + 50, 30, 'steps after opening the leak')
    assert set(column(states[n + opened_at:], 'leak2', 'disturbance')) == {1.0}, 'open from one step on'
    bad = hosm('param', 'set', '/tanks_plant', 'leak2_values', '[1.0]', env=ros_env)
    assert bad.returncode == 1 and 'one entry per leak2_times entry' in bad.stderr
    for proc in (controller, plant):
        assert_clean_exit(proc, proc.stop())


def test_bag_tools_report_every_channel_and_ramps(ros_env, tmp_path):
    bag = tmp_path / 'ramps'
    launch(ros_env, 'tanks_benchmark_ramps', bag, '--duration', '4')
    summary = hosm('bag', 'summary', str(bag), env=ros_env)
    assert summary.returncode == 0, summary.stderr
    lines = summary.stdout.splitlines()
    # one set point of both channels: the ramps (h1 to 3 s, h2 to 3.5 s) are one segment, not one per
    # step; then the levels hold at 1
    segments = [line for line in lines if ' .. ' in line]
    assert len(segments) == 4, summary.stdout
    assert ' h1 ramp to ' in segments[0] and ' h2 ramp to ' in segments[1] and '3.499 s' in segments[0]
    assert ' h2 reference          1 ' in segments[3], summary.stdout
    metrics = hosm('bag', 'metrics', str(bag), env=ros_env)
    assert metrics.returncode == 0, metrics.stderr
    assert 'controller[h1]' in metrics.stdout and 'controller[h2]' in metrics.stdout
    plot = hosm('bag', 'plot', str(bag), env=ros_env)
    assert plot.returncode == 0 and (bag / 'plots' / 'run.png').is_file(), plot.stderr
