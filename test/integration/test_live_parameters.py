"""Gains set live through the standard parameter services take effect; bad ones are refused.

One plant and one controller, started once, serve every test of the module in file order
(each leaves them running; the last stops them and checks they end cleanly)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from conftest import Proc, Probe, assert_clean_exit, executable, hosm

pytestmark = pytest.mark.ros


@dataclass(frozen=True)
class Loop:
    probe: Probe
    env: dict[str, str]
    plant: Proc
    controller: Proc
    statuses: list


@pytest.fixture(scope='module')
def running_loop(module_ros) -> Loop:
    """A motor plant and a Khan controller in lockstep, running until the last test stops them."""
    from hosm_msgs.msg import ControllerStatus
    plant = module_ros.spawn([executable('motor_plant'), '--ros-args', '-p', 'duration:=0.0'], 'plant')
    controller = module_ros.spawn([executable('controller'), '--ros-args', '-p', 'use_sim_time:=true'], 'controller')
    statuses = module_ros.probe.collect(ControllerStatus, '/controller/status')
    module_ros.probe.spin_until(lambda: len(statuses) > 50, 30, 'the loop to run (discovery, first steps)')
    return Loop(module_ros.probe, module_ros.env, plant, controller, statuses)


def largest_jump(statuses) -> float:
    """Largest change of u between consecutive steps: 2 lambda when sign(s) flips."""
    return max(abs(b.command[0] - a.command[0]) for a, b in zip(statuses, statuses[1:]) if b.step == a.step + 1)


def hosm_set(probe, env, *words):
    return probe.run([executable('hosm'), 'param', *words], env)


def current(probe, node: str, name: str):
    """The node's value of ``name`` as its GetParameters service gives it (the exact message)."""
    from rcl_interfaces.srv import GetParameters
    client = probe.node.create_client(GetParameters, f'{node}/get_parameters')
    try:
        probe.spin_until(client.service_is_ready, 30, f'{node}/get_parameters')
        (value,) = probe.call(client, GetParameters.Request(names=[name]), 30, f'{name} of {node}').values
        return value
    finally:
        probe.node.destroy_client(client)


def test_a_gain_set_live_takes_effect_from_the_next_steps(running_loop):
    probe, ros_env, statuses = running_loop.probe, running_loop.env, running_loop.statuses
    result = hosm_set(probe, ros_env, 'set', '/controller', 'reference', '2.5')
    assert result.returncode == 0 and 'successful' in result.stdout, result.stderr
    probe.spin_until(lambda: statuses[-1].reference[0] == 2.5 and abs(statuses[-1].error[0]) < 0.05,
                     30, 'the motor to reach the new reference')
    refs = [s.reference[0] for s in statuses]
    switch = refs.index(2.5)
    assert set(refs[:switch]) == {0.0} and set(refs[switch:]) == {2.5}, 'switched once, at one step'
    steps = [s.step for s in statuses]
    assert steps == sorted(steps) and len(set(steps)) == len(steps)
    settled = len(statuses)
    probe.spin_until(lambda: len(statuses) > settled + 300, 20, 'steps at the set point')
    assert largest_jump(statuses[settled:]) <= 2 * 0.294 + 0.01       # lambda = 0.294
    result = hosm_set(probe, ros_env, 'set', '/controller', 'lam', '2')   # an integer, coerced
    assert result.returncode == 0, result.stderr
    changed = len(statuses)
    probe.spin_until(lambda: len(statuses) > changed + 300, 20, 'steps after the gain change')
    assert largest_jump(statuses[changed:]) > 3.0                      # 2 lambda = 4 at a sign flip
    got = hosm('param', 'get', '/controller', 'lam', env=ros_env)
    assert got.stdout.strip() == 'Double value is: 2.0'   # a single-channel gain is a scalar


@pytest.mark.parametrize(('name', 'value', 'reason'), [
    ('lam', '0.1', 'lam > u0'),
    ('u0', 'nan', 'u0'),
    ('k', '-1.0', 'k'),
    ('surfaces', '[e, e]', 'one entry per tracked_outputs entry'),
    ('algorithm', 'pid', 'read-only'),
])
def test_a_refused_value_keeps_the_old_one(running_loop, name, value, reason):
    probe, statuses = running_loop.probe, running_loop.statuses
    before = current(probe, '/controller', name)
    result = hosm_set(probe, running_loop.env, 'set', '/controller', name, value)
    assert result.returncode == 1
    assert reason in result.stderr, result.stderr
    assert current(probe, '/controller', name) == before
    # and the loop goes on
    n = len(statuses)
    probe.spin_until(lambda: len(statuses) > n + 20, 20, 'further steps')


def test_plant_refuses_bad_parameters_too(running_loop):
    ros_env = running_loop.env
    result = hosm('param', 'set', '/motor_plant', 'voltage_limit', '0.0', env=ros_env)
    assert result.returncode == 1 and 'voltage_limit must be > 0' in result.stderr
    result = hosm('param', 'set', '/motor_plant', 'dt', '0.01', env=ros_env)
    assert result.returncode == 1
    ok = hosm('param', 'set', '/motor_plant', 'load_torque', '30', env=ros_env)
    assert ok.returncode == 0, ok.stderr
    noise = hosm('param', 'set', '/motor_plant', 'noise_std', '[0.01]', env=ros_env)
    assert noise.returncode == 1 and 'one entry per output' in noise.stderr
    noise = hosm('param', 'set', '/motor_plant', 'noise_std', '[0.001, 0.001, 0, 0]', env=ros_env)
    assert noise.returncode == 0, noise.stderr
    listed = hosm('param', 'list', '/motor_plant', env=ros_env).stdout.split()
    assert {'a12', 'voltage_limit', 'load_torque', 'substeps', 'mode', 'duration'} <= set(listed)
    missing = hosm('param', 'get', '/motor_plant', 'no_such_parameter', env=ros_env)
    assert missing.returncode == 1 and 'no_such_parameter is not declared by /motor_plant' in missing.stderr
    assert 'Traceback' not in missing.stderr


def test_stopping_the_nodes_is_clean(running_loop):
    for proc in (running_loop.controller, running_loop.plant):
        assert_clean_exit(proc, proc.stop())
