"""Shared test fixtures: each test's own DDS domain, node processes, a ROS probe node."""

from __future__ import annotations

import itertools
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from hosm_ros.environment import prepare

ROOT = Path(__file__).resolve().parent.parent
prepare()   # the probe node too: the same DDS defaults as the nodes

# A random base per test session, one domain per test: other DDS users on the machine and
# earlier test runs stay out of the way. Domain ids 1..200 are valid for Fast DDS over UDP.
_DOMAINS = itertools.count(random.Random(os.getpid() ^ time.time_ns()).randrange(0, 200))


def pytest_configure(config):
    config.addinivalue_line('markers', 'ros: starts real ROS 2 nodes over DDS')


def _claim_test_domain():
    """The next domain of this session's sequence that no one on this machine uses, held (as
    ``hosm launch`` holds its own) for the test: two test sessions, or a test and a launch,
    never meet on one domain."""
    from hosm_ros.domain import claim_forced
    for _ in range(200):
        claim = claim_forced(1 + next(_DOMAINS) % 200)
        if claim.locked and not claim.conflict:
            return claim
        claim.release()
    pytest.fail('no free ROS domain in 1..200 on this machine')


def ros_environment(domain: int) -> dict[str, str]:
    """This process's environment on ROS domain ``domain``, discovery on localhost."""
    env = dict(os.environ)
    env.update({
        'ROS_DOMAIN_ID': str(domain),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4',
        'PYTHONUNBUFFERED': '1',
        'RCUTILS_COLORIZED_OUTPUT': '0',
    })
    return env


def launch_env() -> dict[str, str]:
    """Environment for a ``hosm launch`` of a module-scoped fixture: the next domain of this
    session's sequence, unclaimed (the launcher's ``--domain auto`` moves on from it to a free
    one, so launches started together each get a domain of their own)."""
    return ros_environment(1 + next(_DOMAINS) % 200)


@pytest.fixture
def ros_env():
    """Environment for processes of one test: own ROS_DOMAIN_ID, discovery on localhost."""
    claim = _claim_test_domain()
    yield ros_environment(claim.domain)
    claim.release()


def executable(name: str) -> str:
    """A node executable where `ros2 run` finds it (lib/hosm_ros), or the hosm command (bin/, on PATH)."""
    if name == 'hosm':
        return str(Path(sys.prefix) / 'bin' / 'hosm')
    from hosm_ros.cli.run import executables
    return str(executables()[name])


class Proc:
    """A node or command in its own process, output kept in files for the test to read."""

    def __init__(self, args: list[str], env: dict[str, str], log_dir: Path, name: str,
                 preexec: Callable[[], None] | None = None):
        self.name = name
        self.out_path = log_dir / f'{name}.out'
        self.err_path = log_dir / f'{name}.err'
        self._out = self.out_path.open('wb')
        self._err = self.err_path.open('wb')
        self.popen = subprocess.Popen(args, env=env, stdout=self._out, stderr=self._err,
                                      stdin=subprocess.DEVNULL, start_new_session=True, preexec_fn=preexec)

    @property
    def stdout(self) -> str:
        if not self._out.closed:
            self._out.flush()
        return self.out_path.read_text(errors='replace')

    @property
    def stderr(self) -> str:
        if not self._err.closed:
            self._err.flush()
        return self.err_path.read_text(errors='replace')

    def send(self, sig: int = signal.SIGINT) -> None:
        if self.popen.poll() is None:
            self.popen.send_signal(sig)

    def wait(self, timeout: float = 30.0) -> int:
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            self.popen.wait()
            pytest.fail(f'{self.name} did not exit within {timeout} s\n{self.stderr[-3000:]}')

    def stop(self, sig: int = signal.SIGINT, timeout: float = 20.0) -> int:
        self.send(sig)
        code = self.wait(timeout)
        self._out.close()
        self._err.close()
        return code


@pytest.fixture
def spawn(ros_env, tmp_path):
    """Start processes; every one still running at the end of the test is stopped."""
    procs: list[Proc] = []
    counter = itertools.count()

    def start(args: list[str], name: str | None = None, env: dict[str, str] | None = None,
              preexec: Callable[[], None] | None = None) -> Proc:
        proc = Proc(args, env or ros_env, tmp_path, name or f'proc{next(counter)}', preexec)
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        if proc.popen.poll() is None:
            proc.stop(signal.SIGKILL)


def hosm(*args: str, env: dict[str, str], timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    """Run the hosm command to completion."""
    return subprocess.run([executable('hosm'), *args], env=env, capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


class HosmRun:
    """A hosm command started now, in the background; :meth:`result` waits for it. Output goes to
    files: a pipe left unread while other runs are waited for could stall it."""

    def __init__(self, args: list[str], env: dict[str, str]):
        self.args = args
        self._out, self._err = tempfile.TemporaryFile('w+'), tempfile.TemporaryFile('w+')
        self.popen = subprocess.Popen([executable('hosm'), *args], env=env, stdout=self._out, stderr=self._err,
                                      stdin=subprocess.DEVNULL, text=True)

    def result(self, timeout: float) -> subprocess.CompletedProcess[str]:
        try:
            self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            pytest.fail(f'hosm {" ".join(self.args)} did not end within {timeout:g} s')
        self._out.seek(0)
        self._err.seek(0)
        done = subprocess.CompletedProcess(self.args, self.popen.returncode, self._out.read(), self._err.read())
        self.kill()
        return done

    def kill(self) -> None:
        """End it if it still runs (a test that failed early: SIGTERM, on which a launcher stops
        its nodes, then SIGKILL) and close its files."""
        if self.popen.poll() is None:
            self.popen.terminate()
            try:
                self.popen.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()
        self._out.close()
        self._err.close()


def hosm_together(commands: list[list[str]], envs: list[dict[str, str]],
                  timeout: float = 180.0) -> list[subprocess.CompletedProcess[str]]:
    """Run hosm commands at the same time, each in its own environment, to completion; their
    results in order. Independent runs (each ``hosm launch`` on a domain of its own) overlap their
    nodes' start-up and discovery waits."""
    runs = [HosmRun(command, env) for command, env in zip(commands, envs, strict=True)]
    deadline = time.monotonic() + timeout
    try:
        return [run.result(max(deadline - time.monotonic(), 0.1)) for run in runs]
    finally:
        for run in runs:
            run.kill()


class Probe:
    """A node of the test's own, in a private rclpy context on the test's domain."""

    def __init__(self, domain: int):
        import rclpy
        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('probe', context=self.context)
        from rclpy.executors import SingleThreadedExecutor
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def collect(self, msg_type, topic: str) -> list:
        """Every message on ``topic`` from now on; on the supervisor's events (transient-local)
        also those published before the probe matched the supervisor."""
        from hosm_ros.nodes.common import DATA_QOS, EVENTS_QOS
        messages: list = []
        qos = EVENTS_QOS if topic.endswith('/events') else DATA_QOS
        self.node.create_subscription(msg_type, topic, messages.append, qos)
        return messages

    def spin_until(self, condition: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                pytest.fail(f'timed out after {timeout} s waiting for {what}')
            self.executor.spin_once(timeout_sec=0.05)

    def call(self, client, request, timeout: float, what: str, resend: float = 2.0):
        """The answer of an idempotent service request. A reply is lost while the server has not
        yet matched the client's reply reader (its request reader can be matched first), so an
        unanswered request is sent again every ``resend`` s, as ``hosm param`` does."""
        deadline = time.monotonic() + timeout
        while True:
            future = client.call_async(request)
            resend_at = min(time.monotonic() + resend, deadline)
            while not future.done() and time.monotonic() < resend_at:
                self.executor.spin_once(timeout_sec=0.05)
            if future.done():
                return future.result()
            client.remove_pending_request(future)
            if time.monotonic() >= deadline:
                pytest.fail(f'timed out after {timeout:g} s waiting for {what}')

    def run(self, args: list[str], env: dict[str, str], timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
        """Run a command to completion while this node keeps taking its messages."""
        with subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              stdin=subprocess.DEVNULL) as proc:
            self.spin_until(lambda: proc.poll() is not None, timeout, ' '.join(args))
            out, err = proc.communicate()
        return subprocess.CompletedProcess(args, proc.returncode, out, err)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        # Fast DDS can livelock deleting a participant while remote endpoints come or go (see
        # hosm_ros/teardown.py); in this process nothing may end it, so first let the nodes of
        # the test that stopped leave the graph (at most 2 s: a killed one lingers until its lease ends).
        deadline = time.monotonic() + 2.0
        while self.node.get_node_names() != ['probe'] and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


@pytest.fixture
def probe(ros_env):
    p = Probe(int(ros_env['ROS_DOMAIN_ID']))
    yield p
    p.close()


class RosSession:
    """One ROS domain, held, with a probe and processes, shared by the tests of a module (nodes
    started once serve several tests). :meth:`close` stops what still runs and frees the domain."""

    def __init__(self, log_dir: Path):
        self.claim = _claim_test_domain()
        self.env = ros_environment(self.claim.domain)
        self.log_dir = log_dir
        self.probe = Probe(self.claim.domain)
        self.procs: list[Proc] = []

    def spawn(self, args: list[str], name: str, preexec: Callable[[], None] | None = None) -> Proc:
        proc = Proc(args, self.env, self.log_dir, name, preexec)
        self.procs.append(proc)
        return proc

    def close(self) -> None:
        try:
            for proc in self.procs:
                if proc.popen.poll() is None:
                    proc.stop(signal.SIGKILL)
            self.probe.close()
        finally:
            self.claim.release()


@pytest.fixture(scope='module')
def module_ros(tmp_path_factory):
    """A :class:`RosSession` for the tests of one module."""
    session = RosSession(tmp_path_factory.mktemp('ros'))
    yield session
    session.close()


def assert_clean_exit(proc: Proc, code: int) -> None:
    assert code == 0, f'{proc.name} exited with {code}\n{proc.stderr[-3000:]}'
    assert 'Traceback' not in proc.stderr + proc.stdout, proc.stderr[-3000:]


def assert_clean_stop(procs: list[Proc], timeout: float = 30.0) -> None:
    """SIGINT to every process at once, then each must end cleanly within ``timeout``: a node
    gives its readers up to a second to acknowledge its last messages, so stopping many one
    after the other costs about a second each."""
    for proc in procs:
        proc.send(signal.SIGINT)
    for proc in procs:
        assert_clean_exit(proc, proc.wait(timeout))



def catches(pid: int, sig: int) -> bool:
    """Whether process ``pid`` has a handler of its own for ``sig`` (its SigCgt mask in /proc):
    the moment a process is ready to stop cleanly on that signal."""
    try:
        status = Path(f'/proc/{pid}/status').read_text()
    except OSError:
        return False
    mask = next((line.split()[1] for line in status.splitlines() if line.startswith('SigCgt:')), '0')
    return bool(int(mask, 16) >> (sig - 1) & 1)


#: A short motor_switching: khan, pid at 0.5 s, khan again at 1.0 s, 1500 lockstep steps.
SHORT_SWITCHING = ('--duration', '1.5', '--set', 'supervisor:schedule_times=[0.5, 1.0]')


@pytest.fixture(scope='session')
def short_switching_bags(tmp_path_factory) -> dict[str, Path]:
    """The short motor_switching of :data:`SHORT_SWITCHING` once in each process layout (one
    process per node, and every node in one ``--composed`` container), both at the same time,
    each on a domain of its own (in lockstep neither's messages depend on the other's load):
    the bags, by layout, that the supervisor's and the composed mode's tests read."""
    folder = tmp_path_factory.mktemp('short_switching')
    bags = {mode: folder / mode for mode in ('separate', 'composed')}
    commands = [['launch', 'motor_switching', '--bag', str(bag), '--timeout', '150', '--no-summary',
                 *SHORT_SWITCHING, *(['--composed'] if mode == 'composed' else [])] for mode, bag in bags.items()]
    results = hosm_together(commands, [launch_env() for _ in bags], timeout=200)
    for result in results:
        assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
        assert 'Traceback' not in result.stdout + result.stderr
    assert '(lockstep, composed,' in results[1].stdout
    return bags
