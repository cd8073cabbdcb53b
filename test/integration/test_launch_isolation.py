"""Two launches at the same moment, in one environment: each records what it records alone.
By default each gets a ROS domain of its own; forced onto one domain (two runs with different
set points, as in the tracker's report), each plant is still driven only by its own controller
(the run ids)."""

from __future__ import annotations

import hashlib
import os
import re
import subprocess
import time
from pathlib import Path

import pytest
import yaml
from rosbags.highlevel import AnyReader

from conftest import executable

pytestmark = pytest.mark.ros

DURATION = '1'   # s of sim time: 1000 steps at 1 ms
STEPS = 1001     # states 0..1000, the last one final
#: The second run of the tracker's report: the motor driven the other way.
REVERSED = ('--set', 'controller:reference_values=[-5.0, -5.0, -5.0]')


def launch(bag: Path, env: dict[str, str], *options: str) -> subprocess.Popen[str]:
    return subprocess.Popen([executable('hosm'), 'launch', 'motor_position', '--duration', DURATION,
                             '--bag', str(bag), '--no-summary', '--timeout', '120', *options],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL)


def finish(proc: subprocess.Popen[str], timeout: float = 150.0) -> str:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f'hosm launch did not end within {timeout} s\n{out[-2000:]}\n{err[-3000:]}')
    assert proc.returncode == 0, f'{out[-2000:]}\n{err[-3000:]}'
    assert 'Traceback' not in out + err, err[-3000:]
    return out + err


def run_of(bag: Path) -> str:
    """The run id the launcher wrote into the bag's metadata."""
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return meta['custom_data']['run_id']


def states_of(bag: Path) -> list:
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/plant/state']
        return [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]


def point(msg) -> tuple:
    """What a plant state says of the trajectory: state, output and the input applied."""
    return tuple(msg.state), tuple(msg.output), tuple(msg.input)


def digest(states) -> str:
    """The trajectory at every step, in step order."""
    h = hashlib.sha256()
    for msg in sorted(states, key=lambda m: m.step):
        h.update(repr((int(msg.step), point(msg))).encode())
    return h.hexdigest()


def own_states(bag: Path, whole: bool = True) -> list:
    """The bag's states of its own run: each step once, the whole run.

    Not ``whole``: up to the final state, some steps may be missing and some twice (a plant
    sends a state again to a reader that joins late)."""
    run_id = run_of(bag)
    mine = [s for s in states_of(bag) if s.run_id == run_id]
    steps = [s.step for s in mine]
    if whole:
        assert steps == list(range(STEPS)), f'{bag}: steps of run {run_id}'
    else:
        assert STEPS - 1 in steps and any(s.final for s in mine), f'{bag}: run {run_id} has no final state'
    return mine


def domain_of(output: str) -> int:
    return int(re.search(r'hosm launch: run \S+ on ROS_DOMAIN_ID=(\d+)', output).group(1))


def alone(tmp_path_factory, *options: str) -> list:
    """The states of a run alone, on the domain hosm launch picks for it."""
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
    bag = tmp_path_factory.mktemp('solo') / 'bag'
    finish(launch(bag, env, *options))
    return own_states(bag)


@pytest.fixture(scope='module')
def solo(tmp_path_factory) -> list:
    return alone(tmp_path_factory)


@pytest.fixture(scope='module')
def solo_reversed(tmp_path_factory) -> list:
    return alone(tmp_path_factory, *REVERSED)


def test_two_launches_at_once_get_their_own_domains_and_record_what_they_record_alone(solo, ros_env, tmp_path):
    bags = [tmp_path / 'a', tmp_path / 'b']
    procs = [launch(bag, ros_env) for bag in bags]        # the same environment, the same instant
    outputs = [finish(p) for p in procs]
    domains = [domain_of(out) for out in outputs]
    assert domains[0] != domains[1], outputs
    for out, domain in zip(outputs, domains):
        if domain != int(ros_env['ROS_DOMAIN_ID']):   # one of them at least: it says where it went
            assert f'domain {ros_env["ROS_DOMAIN_ID"]} is in use on this machine' in out, out
    assert run_of(bags[0]) != run_of(bags[1])
    for bag in bags:
        states = states_of(bag)
        assert {s.run_id for s in states} == {run_of(bag)}, 'nothing of the other run in the bag'
        assert digest(own_states(bag)) == digest(solo)


def test_two_launches_forced_onto_one_domain_drive_only_their_own_plants(solo, solo_reversed, ros_env, tmp_path):
    domain = ros_env['ROS_DOMAIN_ID']
    runs = [(tmp_path / 'a', (), solo), (tmp_path / 'b', REVERSED, solo_reversed)]
    assert point(solo[-1]) != point(solo_reversed[-1]), 'the two runs end apart: a mix-up would show'
    procs = []
    for bag, options, _ in runs:
        procs.append(launch(bag, ros_env, '--domain', domain, *options))
        time.sleep(0.5)   # the second one while the first starts, as in the tracker's report
    outputs = [finish(p) for p in procs]
    assert [domain_of(out) for out in outputs] == [int(domain)] * 2
    assert f'warning: ROS_DOMAIN_ID={domain} is in use on this machine' in outputs[1]
    for bag, _, alone_states in runs:
        # On a shared domain the recorder takes both runs' states and may miss the first ones
        # of its own (a plant counts any subscriber before its start); every one it has must
        # be the run's own trajectory, up to the final state.
        expected = {s.step: point(s) for s in alone_states}
        mine = own_states(bag, whole=False)
        wrong = [s.step for s in mine if point(s) != expected[s.step]]
        assert not wrong, f'{bag}: run {run_of(bag)} left its solo trajectory at steps {wrong[:10]}'
