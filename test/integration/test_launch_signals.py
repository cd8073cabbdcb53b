"""``hosm launch`` stopped by SIGINT or SIGTERM at random instants, from its first line to its last.

Each case aims at one phase of a launch by waiting for an observable event of that phase (the
launcher's SIGTERM handler showing in /proc, a line of its output, a plant state on the run's
domain), then waits a random part of the phase (seeded) and sends the signal. Whatever the
instant: the launcher exits within a bound with 128 + the signal's number, nothing prints a
traceback, none of its processes is left, and its last line says either that no bag was written
(and there is none) or where the bag is and that it reads (and it does, with rosbags). Half of the
cases, spread over the phases and both signals, launch composed (every node in one process).
"""

from __future__ import annotations

import os
import random
import re
import secrets
import signal
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from conftest import Probe, catches, executable

pytestmark = pytest.mark.ros

#: Another seed draws other instants: HOSM_SIGNAL_SEED=7 pytest test/integration/test_launch_signals.py
SEED = int(os.environ.get('HOSM_SIGNAL_SEED', '20261215'))
#: The phases aimed at, in the order of a launch; 'first second' counts from the handlers.
PHASES = ('first line', 'first second', 'first second', 'first second', 'start-up', 'start-up', 'recording',
          'mid-run', 'mid-run', 'shutdown', 'summary', 'summary')
_rng = random.Random(SEED)
CASES = [(phase, signal.SIGINT if i % 2 == 0 else signal.SIGTERM, round(_rng.random(), 3), i % 4 in (1, 2))
         for i, phase in enumerate(PHASES)]
#: From the signal to the launcher's exit: stopping the nodes (each bounded) and the last line.
EXIT_BOUND = 40.0


def processes_marked(marker: str) -> list[int]:
    """Live processes whose environment carries ``marker``: the launcher and its nodes."""
    found = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                environ = (entry / 'environ').read_bytes()
            except OSError:
                continue   # gone, or not ours
            if f'HOSM_TEST_MARK={marker}'.encode() in environ.split(b'\0'):
                found.append(int(entry.name))
    return found


def wait_for(condition, proc, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if proc.popen.poll() is not None:
            pytest.fail(f'the launcher ended before {what}\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}')
        if time.monotonic() > deadline:
            pytest.fail(f'no {what} within {timeout} s\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}')
        time.sleep(0.005)


def aim(phase: str, fraction: float, launch, *, rng_timeout: float = 60.0) -> None:
    """Return at the instant of ``phase`` that ``fraction`` (0..1) picks."""
    pid = launch.popen.pid
    if phase in ('first line', 'first second'):
        wait_for(lambda: catches(pid, signal.SIGTERM), launch, rng_timeout, 'SIGTERM handler')
        time.sleep(fraction * (phase == 'first second'))
    elif phase == 'start-up':
        wait_for(lambda: 'hosm launch: run ' in launch.stdout, launch, rng_timeout, 'banner')
        time.sleep(0.5 * fraction)
    elif phase == 'recording':   # the recorder has its bag, the plant may not have started
        wait_for(lambda: 'recording to' in launch.stderr, launch, rng_timeout, 'the recorder')
        time.sleep(0.3 * fraction)
    elif phase == 'mid-run':
        wait_for(lambda: 'hosm launch: run ' in launch.stdout, launch, rng_timeout, 'banner')
        domain = int(re.search(r'ROS_DOMAIN_ID=(\d+)', launch.stdout).group(1))
        step = int(100 + 900 * fraction)
        from hosm_msgs.msg import PlantState
        probe = Probe(domain)
        try:
            states = probe.collect(PlantState, '/plant/state')
            probe.spin_until(lambda: any(s.step >= step for s in states) or launch.popen.poll() is not None,
                             rng_timeout, f'step {step}')
            assert launch.popen.poll() is None, f'the launcher ended before step {step}\n{launch.stderr[-3000:]}'
        finally:
            launch.probe = probe   # closed once the run's nodes are gone (see Probe.close)
    elif phase == 'shutdown':
        wait_for(lambda: 'run complete:' in launch.stderr, launch, rng_timeout, 'the end of the plant')
    elif phase == 'summary':
        wait_for(lambda: 'hosm launch: plant finished after' in launch.stdout, launch, rng_timeout, 'summary')
    else:
        raise AssertionError(phase)


def check_bag(bag: Path, messages: int | None) -> None:
    """The bag reads with rosbags; its plant states cover consecutive steps (a state the plant
    sent again to a late reader, such as the mid-run probe, may be there twice)."""
    with AnyReader([bag]) as reader:
        if messages is not None:
            assert reader.message_count == messages
        conns = [c for c in reader.connections if c.topic == '/plant/state']
        # (no connection: none read; messages([]) would read every topic)
        steps = [reader.deserialize(raw, c.msgtype).step for c, _, raw in reader.messages(conns)] if conns else []
    assert steps == sorted(steps) and sorted(set(steps)) == list(range(steps[0], steps[-1] + 1)) if steps else True


@pytest.mark.parametrize(('phase', 'sig', 'fraction', 'composed'), CASES,
                         ids=[f'{p.replace(" ", "_")}-{s.name}-{f}{"-composed" * c}' for p, s, f, c in CASES])
def test_a_signal_at_any_instant_ends_the_launch_cleanly(spawn, ros_env, tmp_path, phase, sig, fraction, composed):
    marker = secrets.token_hex(8)
    bag = tmp_path / 'bag'
    duration = '20' if phase == 'mid-run' else '1'
    launch = spawn([executable('hosm'), 'launch', 'motor_position', '--duration', duration, '--bag', str(bag),
                    '--timeout', '90', *(['--composed'] if composed else [])], 'launch',
                   env={**ros_env, 'HOSM_TEST_MARK': marker})
    launch.probe = None
    try:
        aim(phase, fraction, launch)
        sent = time.monotonic()
        launch.send(sig)
        code = launch.wait(EXIT_BOUND)
        took = time.monotonic() - sent
    finally:
        if launch.probe is not None:
            launch.probe.close()
    out, err = launch.stdout, launch.stderr
    context = f'{phase} {sig.name} +{fraction}: code {code} after {took:.1f} s\n{out[-2500:]}\n{err[-3000:]}'
    assert 'Traceback' not in out + err, context
    assert processes_marked(marker) == [], f'processes left behind\n{context}'
    last = out.strip().splitlines()[-1] if out.strip() else ''
    if phase == 'summary' and code == 0:
        # the signal came after the last line: a finished launch, its summary complete
        assert last == f'bag: {bag}' and 'motor: 1000 steps' in out, context
        check_bag(bag, None)
        return
    assert code == 128 + sig, context
    if last.endswith('no bag was written'):
        assert not bag.exists(), context
    else:
        match = re.fullmatch(rf'hosm launch: the bag {re.escape(str(bag))} is complete and readable '
                             r'\((\d+) messages\)', last)
        assert match, context
        check_bag(bag, int(match.group(1)))
    if phase in ('recording', 'mid-run', 'shutdown', 'summary'):
        assert bag.exists(), f'a bag was being recorded\n{context}'
