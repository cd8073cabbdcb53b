"""Real-time mode, and stopping at any moment: clean exits and a bag that is always readable."""

from __future__ import annotations

import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from conftest import assert_clean_exit, catches, executable

pytestmark = pytest.mark.ros


def read_states(bag: Path) -> list:
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/plant/state']
        return [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]


def test_realtime_run_keeps_the_wall_clock_and_counts_missing_commands(spawn, tmp_path):
    # 200 Hz: the plant-controller round trip over DDS fits in a period on this machine even
    # without a real-time priority (see README for 1 kHz)
    bag = tmp_path / 'rt'
    run = spawn([executable('hosm'), 'launch', 'motor_position', '--duration', '2.0', '--bag', str(bag),
                 '--set', 'motor_plant:mode=realtime', '--set', 'motor_plant:dt=0.005',
                 '--set', 'controller:dt=0.005', '--timeout', '60'], 'launch')
    assert_clean_exit(run, run.wait(90))
    match = re.search(r'400 steps, t = 2 s in ([0-9.]+) s wall clock', run.stdout + run.stderr)
    assert match, run.stdout[-2000:]
    assert 1.95 < float(match.group(1)) < 2.1     # real time: 2 s of sim time take 2 s
    states = read_states(bag)
    assert [s.step for s in states] == list(range(401))
    assert {s.mode for s in states} == {'realtime'}
    last = states[-1]
    # under 10 % of the periods go without a fresh command on an idle machine; with a load
    # average of 15 on the 2 cores 361 of 400 were seen (the controller's process waits for a
    # core): only a loop whose commands never arrive in time misses them all
    assert last.commands_missed < last.step, 'some periods have a fresh command'
    assert last.commands_late <= last.commands_missed and last.commands_rejected == 0
    assert abs(last.output[0] - 5.90256) < 0.1, 'still tracks the 200 deg step'
    check_timing(bag, states, 0.005)


def check_timing(bag: Path, states: list, dt: float) -> None:
    """The lateness of every state is a wall-clock delay (finite, >= 0; 0 for state 0, published
    before the clock starts), the counters only grow, and ``hosm bag metrics`` reports the
    percentiles of what the states say."""
    from hosm_ros.bag.metrics import LATENESS_PERCENTILES, timing
    from hosm_ros.bag.run_data import load
    lateness = np.array([s.lateness for s in states])
    assert np.all(np.isfinite(lateness)) and np.all(lateness >= 0.0) and states[0].lateness == 0.0
    counters = np.array([(s.commands_missed, s.commands_late) for s in states])
    assert np.all(np.diff(counters, axis=0) >= 0), 'the counters count since the start'
    t = timing(load(bag))
    after_start = lateness[1:]
    assert t.states == len(after_start) and t.dt == pytest.approx(dt, rel=1e-6)
    assert (t.lateness_p50, t.lateness_p90, t.lateness_p99) == pytest.approx(
        tuple(np.percentile(after_start, LATENESS_PERCENTILES)), rel=1e-12)
    assert t.lateness_max == after_start.max() and t.overruns == int(np.sum(after_start > t.dt))
    assert (t.commands_missed, t.commands_late) == tuple(counters[-1])
    out = subprocess.run([executable('hosm'), 'bag', 'metrics', str(bag)], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert f'p99 {t.lateness_p99 * 1e3:.3f}, max {t.lateness_max * 1e3:.3f}' in out.stdout


def test_realtime_at_1khz_under_a_real_time_priority_keeps_its_books(spawn, tmp_path):
    """1 kHz with ``--rt-priority`` (SCHED_FIFO where permitted): on a loaded machine periods may
    go without a fresh command, so only invariants are asserted: every period integrated, every
    state's lateness a finite delay, the counters consistent with the commands in the bag."""
    bag = tmp_path / 'rt1k'
    run = spawn([executable('hosm'), 'launch', 'motor_position', '--duration', '2.0', '--bag', str(bag),
                 '--mode', 'realtime', '--rt-priority', '10', '--timeout', '60'], 'launch')
    assert_clean_exit(run, run.wait(90))
    states = read_states(bag)
    assert [s.step for s in states] == list(range(2001)), 'the wall clock integrates every period'
    last = states[-1]
    with AnyReader([bag]) as reader:
        commands = sum(1 for c in reader.connections if c.topic == '/plant/command' for _ in reader.messages([c]))
    # a period with its command on time consumed one; a late command also came
    assert commands >= last.step - last.commands_missed
    assert last.commands_late <= last.commands_missed <= last.step and last.commands_rejected == 0
    check_timing(bag, states, 0.001)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_stopping_the_launcher_mid_run_leaves_a_finalised_bag(spawn, tmp_path, sig):
    bag = tmp_path / 'stopped'
    run = spawn([executable('hosm'), 'launch', 'motor_position', '--duration', '60', '--bag', str(bag)],
                'launch')
    deadline = time.monotonic() + 30
    while not list(bag.rglob('*.mcap')) or list(bag.rglob('*.mcap'))[0].stat().st_size < 2**20:
        assert time.monotonic() < deadline, run.stderr[-2000:]
        assert run.popen.poll() is None, run.stderr[-2000:]
        time.sleep(0.1)
    code = run.stop(sig, timeout=30)
    assert code == 128 + sig, run.stderr[-2000:]
    assert 'Traceback' not in run.stdout + run.stderr
    assert (bag / 'metadata.yaml').is_file()
    states = read_states(bag)
    assert len(states) > 100
    assert [s.step for s in states] == list(range(len(states)))


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_node_stopped_by_a_signal_exits_cleanly(spawn, sig):
    for name, ready in (('motor_plant', 'waiting for'), ('controller', 'controller, dt=')):
        proc = spawn([executable(name)], name)
        deadline = time.monotonic() + 30
        while ready not in proc.stderr:                      # up: its start-up line is logged
            assert time.monotonic() < deadline and proc.popen.poll() is None, proc.stderr
            time.sleep(0.05)
        assert_clean_exit(proc, proc.stop(sig))


def _maps(pid: int, library: str) -> bool:
    """Whether process ``pid`` has loaded a shared object whose path contains ``library``."""
    try:
        return library in Path(f'/proc/{pid}/maps').read_text()
    except OSError:
        return False


#: Milestones of a node's start-up, in order, each observable from outside the process.
START_UP = {
    # the entry point's quiet handlers (Python itself catches SIGINT, never SIGTERM)
    'handlers': lambda proc: catches(proc.popen.pid, signal.SIGTERM),
    # importing rclpy: its C extension is mapped, the node does not exist yet
    'rclpy': lambda proc: _maps(proc.popen.pid, '_rclpy_pybind11'),
    # up: its start-up line is logged
    'up': lambda proc: 'controller, dt=' in proc.stderr,
}


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize('milestone', list(START_UP))
def test_a_signal_during_start_up_ends_the_node_without_a_traceback(spawn, milestone, sig):
    """The signal is sent as soon as the milestone is seen (polled every ms): on a fast machine
    that may be later in the start-up than aimed at, never earlier, and the exit must be clean."""
    proc = spawn([executable('controller')], f'early-{milestone}')
    reached = START_UP[milestone]
    deadline = time.monotonic() + 30
    while not reached(proc):
        assert proc.popen.poll() is None, f'the node ended before {milestone}\n{proc.stderr[-3000:]}'
        assert time.monotonic() < deadline, f'no {milestone} within 30 s\n{proc.stderr[-3000:]}'
        time.sleep(0.001)
    sent = time.monotonic()
    assert_clean_exit(proc, proc.stop(sig, timeout=15))
    assert time.monotonic() - sent < 15


def test_recorder_alone_finalises_its_bag_on_sigterm(spawn, probe, tmp_path):
    """Known messages from the test's node, acknowledged by the recorder's reader, then SIGTERM:
    the bag is finalised and holds exactly those messages, for rosbags and for the mcap library."""
    from mcap.reader import make_reader
    from rclpy.duration import Duration
    from std_msgs.msg import String

    from hosm_ros.nodes.common import DATA_QOS
    topic, words = '/hosm_test/words', [f'word {i}' for i in range(50)]
    pub = probe.node.create_publisher(String, topic, DATA_QOS)
    bag = tmp_path / 'alone'
    rec = spawn([executable('recorder'), '--ros-args', '-p', f'output:={bag}', '-p', f'topics:=[{topic}]'],
                'recorder')
    probe.spin_until(lambda: pub.get_subscription_count() > 0 or rec.popen.poll() is not None, 30,
                     f'the recorder to subscribe to {topic}')
    assert rec.popen.poll() is None, rec.stderr[-3000:]
    for word in words:
        pub.publish(String(data=word))
    assert pub.wait_for_all_acked(Duration(seconds=20)), 'the recorder acknowledged every message'
    assert_clean_exit(rec, rec.stop(signal.SIGTERM))
    assert (bag / 'metadata.yaml').is_file() and not list(bag.glob('.*')), 'finalised: no split in progress'
    assert f'closed: {len(words)} messages on 1 topics' in rec.stderr
    with AnyReader([bag]) as reader:
        assert reader.message_count == len(words) and [c.topic for c in reader.connections] == [topic]
        assert [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages()] == words
    files = list(bag.glob('*.mcap'))
    assert len(files) == 1
    with files[0].open('rb') as f:
        seen = [(channel.topic, schema.name) for schema, channel, _ in make_reader(f).iter_messages()]
    assert seen == [(topic, 'std_msgs/msg/String')] * len(words)


@pytest.mark.parametrize(('output', 'reason'), [
    ('/proc/hosm_cannot_write_here/bag', 'cannot create bag /proc/hosm_cannot_write_here/bag'),
    ('EXISTING', 'exists already'),
])
def test_recorder_refuses_a_bad_output_at_once(spawn, tmp_path, output, reason):
    if output == 'EXISTING':
        output = str(tmp_path)
    rec = spawn([executable('recorder'), '--ros-args', '-p', f'output:={output}'], 'recorder')
    code = rec.wait(15)
    assert code == 2
    assert '[recorder] error: ' in rec.stderr and reason in rec.stderr
    assert 'Traceback' not in rec.stderr


def test_nodes_do_not_outlive_a_killed_launcher(spawn, tmp_path):
    bag = tmp_path / 'orphan'
    run = spawn([executable('hosm'), 'launch', 'motor_position', '--duration', '60', '--bag', str(bag)], 'launch')
    deadline = time.monotonic() + 30
    while not list(bag.rglob('*.mcap')):
        assert time.monotonic() < deadline, run.stderr[-2000:]
        time.sleep(0.1)
    children = [int(p) for p in subprocess.run(['pgrep', '-P', str(run.popen.pid)], capture_output=True,
                                               text=True).stdout.split()]
    assert len(children) == 3, children                    # plant, controller, recorder
    run.stop(signal.SIGKILL)
    deadline = time.monotonic() + 20
    while any(Path(f'/proc/{pid}').exists() and 'zombie' not in _state(pid) for pid in children):
        assert time.monotonic() < deadline, 'nodes still running after their launcher was killed'
        time.sleep(0.1)
    assert (bag / 'metadata.yaml').is_file(), 'the recorder finalised the bag on its SIGTERM'


def _state(pid: int) -> str:
    try:
        return Path(f'/proc/{pid}/status').read_text().split('State:')[1].split('\n')[0].lower()
    except (OSError, IndexError):
        return 'zombie'
