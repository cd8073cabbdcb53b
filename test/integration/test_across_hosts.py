"""The plant on one computer, the controllers, the supervisor and the recorder on another.

Two network namespaces joined by a veth pair stand in for the two computers (see
:mod:`hosm_ros.netns`): each has its own ``lo`` and ports, so the nodes reach each other
only over the link's UDP, found through ``ROS_STATIC_PEERS`` or through multicast discovery.
A short supervised lockstep run of ``motor_switching`` (0.6 s, switches at 0.2 s and 0.4 s so
that a hand-over happens across the link) split that way must record the same plant states,
commands and switches as the same run on one host: lockstep makes a run a function of its
parameters, not of where its nodes run or how fast the network is. The three runs go at the
same time, so that their start-ups overlap.

Needs root and iproute2 (skipped with the reason otherwise). The namespaces are always
deleted at the end, also when a test fails.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from conftest import _claim_test_domain, ros_environment
from hosm_ros import netns

pytestmark = pytest.mark.ros

SCENARIO = 'motor_switching'
DURATION = 0.6
#: The supervisor's schedule shortened to the run: khan -> pid at step 200, pid -> khan at 400.
OVERRIDES = {'supervisor': {'schedule_times': [0.2, 0.4]}}
#: Wall-clock bound of the three runs together (30-100 s measured on the 2-core machine at load
#: averages of 10-40, mostly the start-up of their 15 node processes).
RUN_TIMEOUT = 150.0


@dataclass
class Recorded:
    """What a run's observers saw: each plant state as (step, state, output, input), each
    command as (step, controller, input), each switch as (from, to, effective step); the bytes
    of the recorded plant states, and those the plant's host sent over its link (split runs)."""

    states: list[tuple] = field(default_factory=list)
    commands: list[tuple] = field(default_factory=list)
    switches: list[tuple] = field(default_factory=list)
    state_bytes: int = 0
    sent: int = 0


def recorded(bag: Path) -> Recorded:
    out = Recorded()
    with AnyReader([bag]) as reader:
        wanted = [c for c in reader.connections if c.topic in ('/plant/state', '/plant/command', '/supervisor/events')]
        for conn, _, raw in reader.messages(wanted):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == '/plant/state':
                out.states.append((msg.step, msg.state.tolist(), msg.output.tolist(), msg.input.tolist()))
                out.state_bytes += len(raw)
            elif conn.topic == '/plant/command':
                out.commands.append((msg.step, msg.controller, msg.input.tolist()))
            elif msg.kind == msg.KIND_SWITCH:
                out.switches.append((msg.from_controller, msg.to_controller, msg.effective_step))
    return out


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    """The same run on one host and split over two hosts, once per way of discovery (each on
    a pair of namespaces of its own), the three at the same time; what each recorded and the
    bytes the plant's host sent over its link. Skipped where namespaces cannot be made."""
    reason = netns.unavailable()
    if reason:
        pytest.skip(f'no network namespaces: {reason}')
    folder = tmp_path_factory.mktemp('across')
    claim = _claim_test_domain()
    env = ros_environment(claim.domain)
    with contextlib.ExitStack() as stack:
        stack.callback(claim.release)
        try:
            pairs = {way: stack.enter_context(netns.namespace_pair(f'10.213.{i}.0/30'))
                     for i, way in enumerate(netns.DISCOVERY)}
        except netns.NamespaceError as exc:
            if 'not permitted' in str(exc) or 'Permission denied' in str(exc):
                pytest.skip(f'network namespaces are not permitted here: {exc}')
            raise
        started = {}
        for way, pair in {'one host': None, **pairs}.items():
            started[way] = netns.split_run(SCENARIO, folder / way.replace(' ', '_'), env, pair,
                                           'static_peers' if pair is None else way, duration=DURATION,
                                           overrides=OVERRIDES)
            stack.callback(started[way].stop)   # whatever happens next, no node outlives the test
            started[way].start()
        deadline = time.monotonic() + RUN_TIMEOUT
        for way, split in started.items():
            outcome = split.complete(max(deadline - time.monotonic(), 1.0))
            assert outcome.ok and not outcome.problems, f'{way}: {outcome.report()}'
            assert not any('Traceback' in text for text in outcome.logs.values()), f'{way}: {outcome.report()}'
        results = {way: recorded(split.bag) for way, split in started.items()}
        for way, pair in pairs.items():
            results[way].sent = pair.first.bytes_sent()
    return results


@pytest.mark.parametrize('discovery', netns.DISCOVERY)
def test_a_run_split_over_two_hosts_records_what_one_host_records(runs, discovery):
    across, one_host = runs[discovery], runs['one host']
    steps = int(round(DURATION / 1e-3))
    assert [s[0] for s in across.states] == list(range(steps + 1)), 'every state from step 0, none twice'
    assert [c[0] for c in across.commands] == list(range(steps)), 'one command per step'
    assert across.switches == [('', 'khan', 0), ('khan', 'pid', 200), ('pid', 'khan', 400)]
    for what in ('states', 'commands', 'switches'):
        assert getattr(across, what) == getattr(one_host, what), f'{what} differ between two hosts and one'
    # the states went over the link to the recorder on the other host: at least their bytes
    assert across.sent >= across.state_bytes > 0, (across.sent, across.state_bytes)


def test_the_namespaces_are_deleted_even_when_the_body_fails():
    """A pair made and left by an exception: no namespace, no link remains."""
    reason = netns.unavailable()
    if reason:
        pytest.skip(f'no network namespaces: {reason}')
    with pytest.raises(RuntimeError, match='the body failed'), netns.namespace_pair() as other:
        names = (other.first.namespace, other.second.namespace)
        listed = subprocess.run([netns.ip_command(), 'netns', 'list'], capture_output=True, text=True, timeout=10)
        assert all(name in listed.stdout for name in names)
        assert other.first.bytes_sent() >= 0 and other.first.address != other.second.address
        raise RuntimeError('the body failed')
    listed = subprocess.run([netns.ip_command(), 'netns', 'list'], capture_output=True, text=True, timeout=10)
    assert not any(name in listed.stdout for name in names), listed.stdout
    assert not any(Path('/sys/class/net', host.interface).exists() for host in (other.first, other.second))
    assert all(not Path('/run/netns', name).exists() for name in names), os.listdir('/run/netns')
