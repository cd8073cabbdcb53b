"""Every law in the controller node: its schema is declared, its hard constraints are refused
with a reason and the old value kept, and its advisories reach the log."""

from __future__ import annotations

import time

import pytest

from conftest import assert_clean_stop, executable, hosm

pytestmark = pytest.mark.ros

#: For each law: a value that breaks one of its hard constraints, and what the refusal says.
REFUSALS = {
    'khan': ('lam', '[0.1]', 'lam > u0'),
    'smc': ('delta', '[0.0]', 'delta'),
    'reaching': ('k1', '[-1.0]', 'k1'),
    'pid': ('kp', '[-1.0]', 'kp'),
    'twisting': ('V_m', '[3.0]', 'V_M > V_m'),
    'suboptimal': ('alpha_star', '[1.5]', 'alpha_star'),
    'prescribed': ('alpha', '[-1.0]', 'alpha'),
    'drift': ('V_m', '[3.0]', 'V_M > V_m'),
    'super_twisting': ('rho', '[0.7]', 'rho'),
    'dsm': ('m1', '[0.0]', 'm1'),
    'terminal_smc': ('a', '6', 'a < b'),
}
#: Settings some laws need before the refusal is the one under test.
SETUP = {'smc': ['-p', 'smoothing:=sat']}


@pytest.fixture(scope='module')
def controllers(tmp_path_factory):
    """One controller node per law, all started at once, each under its own name."""
    import os
    from conftest import Proc, _DOMAINS  # noqa: PLC0415
    env = dict(os.environ, ROS_DOMAIN_ID=str(1 + next(_DOMAINS) % 200),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
    logs = tmp_path_factory.mktemp('laws')
    procs = {law: Proc([executable('controller'), '--ros-args', '-r', f'__node:={law}', '-p', f'algorithm:={law}',
                        '-p', 'surface_derivatives:=["dy"]', *SETUP.get(law, [])], env, logs, law, None)
             for law in REFUSALS}
    deadline = time.monotonic() + 60
    for law, proc in procs.items():
        while 'controller, dt=' not in proc.stderr:
            assert time.monotonic() < deadline and proc.popen.poll() is None, proc.stderr
            time.sleep(0.05)
    yield env, procs
    for proc in procs.values():
        if proc.popen.poll() is None:
            proc.stop()


@pytest.mark.parametrize('law', sorted(REFUSALS))
def test_a_hard_constraint_is_refused_and_the_old_value_kept(controllers, law):
    from hosm_ros.control import controller_schema
    env, procs = controllers
    name, value, reason = REFUSALS[law]
    refused = hosm('param', 'set', f'/{law}', name, value, '--timeout', '30', env=env)
    assert refused.returncode == 1, refused.stdout
    assert reason in refused.stderr, refused.stderr
    default = controller_schema(law).specs[name].default
    got = hosm('param', 'get', f'/{law}', name, '--timeout', '30', env=env)
    expected = f'Double values are: {list(default)}' if isinstance(default, tuple) else f'Integer value is: {default}'
    assert (got.returncode, got.stdout.strip()) == (0, expected), got.stderr


def test_advisories_are_reported_not_refused(controllers):
    env, procs = controllers
    # W > Phi / Gamma_m for super-twisting: with bounds configured, a W below it is accepted and reported
    result = hosm('param', 'set', '/super_twisting', 'Phi', '[10.0]', '--timeout', '30', env=env)
    assert result.returncode == 0, result.stderr
    result = hosm('param', 'set', '/super_twisting', 'Gamma_m', '[1.0]', '--timeout', '30', env=env)
    assert result.returncode == 0, result.stderr
    deadline = time.monotonic() + 10
    while 'advisory' not in procs['super_twisting'].stderr:
        assert time.monotonic() < deadline, procs['super_twisting'].stderr[-2000:]
        time.sleep(0.05)


def test_the_nodes_stop_cleanly(controllers):
    _, procs = controllers
    assert_clean_stop(list(procs.values()))
