"""The supervisor over real DDS when the run is not whole: a controller missing at step 0 (never
started, or stopped with SIGSTOP so that its endpoints live on), a recorder killed mid-run, and
traffic of another run on the supervised topics. Nodes are started by hand (or by ``hosm
launch``) as separate processes; a probe node watches the topics."""

from __future__ import annotations

import contextlib
import math
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml

from conftest import executable

pytestmark = pytest.mark.ros

PARAMS = Path(__file__).resolve().parents[2] / 'params'
STEPS = 1000                       # 1 s of sim time at 1 ms
TARGET = 5.90256                   # 200 deg in pot volts
FAULT, SWITCH = 3, 2               # SupervisorEvent kinds
UNCONFIGURED, ACTIVE = 0, 2        # SupervisorStatus states


def controller(name: str, params_file: str, tmp_path: Path) -> list[str]:
    """A supervised controller named ``name`` with the gains of ``params_file``."""
    params = yaml.safe_load((PARAMS / params_file).read_text())['controller']['ros__parameters']
    params.update({'supervised': True, 'use_sim_time': True, 'reference': [TARGET]})
    path = tmp_path / f'{name}.yaml'
    path.write_text(yaml.safe_dump({name: {'ros__parameters': params}}))
    return [executable('controller'), '--ros-args', '-r', f'__node:={name}', '--params-file', str(path)]


def plant(required_subscribers: int) -> list[str]:
    return [executable('motor_plant'), '--ros-args', '--params-file', str(PARAMS / 'motor_plant.yaml'),
            '-p', f'duration:={STEPS * 1e-3:g}', '-p', f'required_subscribers:={required_subscribers}']


def supervisor(*extra: str, start_timeout: float = 15.0, command_timeout: float = 1.0) -> list[str]:
    return [executable('supervisor'), '--ros-args', '-p', 'controllers:=[khan, pid]',
            '-p', 'active_controller:=khan', '-p', 'fallback_controller:=pid',
            '-p', f'command_timeout:={command_timeout}', '-p', f'start_timeout:={start_timeout}', *extra]


class Timed:
    """Messages of one topic with their wall-clock arrival at the probe."""

    def __init__(self, probe, msg_type, topic: str):
        from hosm_ros.nodes.common import DATA_QOS
        self.messages: list = []
        self.arrivals: list[float] = []
        probe.node.create_subscription(msg_type, topic, self._take, DATA_QOS)

    def _take(self, msg) -> None:
        self.messages.append(msg)
        self.arrivals.append(time.monotonic())


def final(states) -> bool:
    return any(m.final for m in states)


def stop_all(*procs) -> None:
    for proc in procs:
        proc.stop(signal.SIGINT)


def test_a_standby_controller_never_started_delays_the_start_by_command_timeout_and_the_run_completes(
        spawn, probe, tmp_path):
    from hosm_msgs.msg import ControlCommand, PlantState, SupervisorEvent
    states = Timed(probe, PlantState, '/plant/state')
    commands = Timed(probe, ControlCommand, '/plant/command')
    events = probe.collect(SupervisorEvent, '/supervisor/events')
    # pid is named in controllers (and is the fallback) but never started
    procs = [spawn(plant(3), 'plant'),                                  # khan, supervisor, probe
             spawn(controller('khan', 'khan_motor_position.yaml', tmp_path), 'khan'),
             spawn(supervisor('-p', 'required_subscribers:=2'), 'supervisor')]   # plant, probe
    probe.spin_until(lambda: final(states.messages), 90, 'the run to end')
    probe.spin_until(lambda: any(m.step == STEPS - 1 for m in commands.messages), 10, 'the last command')
    started = commands.arrivals[0] - states.arrivals[0]
    assert started < 10.0, f'started {started:.2f} s after state 0: pid has no endpoints, so it is given ' \
                           'command_timeout (1 s), not start_timeout (15 s)'
    assert [c.step for c in commands.messages] == list(range(STEPS)), 'one command per step, none twice'
    assert {c.controller for c in commands.messages} == {'khan'}
    assert abs(states.messages[-1].output[0] - TARGET) < 0.05, 'khan brought the motor to its set point'
    # in lockstep pid is waited for until it is declared missing; only then does khan start
    assert [(e.kind, e.from_controller, e.to_controller, e.effective_step, e.source) for e in events] == [
        (FAULT, 'pid', '', 0, 'fault'), (SWITCH, '', 'khan', 0, 'start')]
    assert "missing: no command for the plant's first state within 1 s (wall) and no endpoints" in events[0].reason
    stop_all(*procs)
    assert 'Traceback' not in procs[2].stderr


# Separate processes only: it stops one node's process (SIGSTOP), which a composed run does not have.
def test_an_active_controller_stopped_before_step_0_is_replaced_by_the_fallback(spawn, probe, tmp_path):
    from hosm_msgs.msg import ControlCommand, PlantState, SupervisorEvent
    from hosm_ros.nodes.common import DATA_QOS
    commands = probe.collect(ControlCommand, '/plant/command')
    events = probe.collect(SupervisorEvent, '/supervisor/events')
    # The plant waits for khan, pid, the supervisor and the probe's state subscription, which
    # the probe makes only once khan is stopped. khan starts last, so that the plant and the
    # supervisor, up already, discover it as the probe does (a stopped process is discovered by
    # nobody): its endpoints are matched, and it never answers.
    plant_proc = spawn(plant(4), 'plant')
    others = [spawn(controller('pid', 'pid_motor_position.yaml', tmp_path), 'pid'),
              spawn(supervisor('-p', 'required_subscribers:=2', start_timeout=5.0), 'supervisor')]
    probe.spin_until(lambda: probe.node.count_publishers('/plant/state') == 1
                     and probe.node.count_publishers('/plant/command') == 1
                     and probe.node.count_subscribers('/pid/command') == 1, 60, 'the plant, pid and the supervisor')
    khan = spawn(controller('khan', 'khan_motor_position.yaml', tmp_path), 'khan')
    probe.spin_until(lambda: probe.node.count_publishers('/khan/command') == 1
                     and 'khan controller' in khan.stderr + khan.stdout
                     and probe.node.count_subscribers('/plant/state') == 3, 60, 'khan up')
    probe.spin_for(2.0)     # the others match khan as the probe did (not an assertion: see below)
    khan.send(signal.SIGSTOP)
    try:
        states: list = []
        probe.node.create_subscription(PlantState, '/plant/state', states.append, DATA_QOS)
        probe.spin_until(lambda: final(states), 90, 'the run to end under the fallback')
        probe.spin_until(lambda: any(c.step == STEPS - 1 for c in commands), 10, 'the last command')
    finally:
        khan.send(signal.SIGKILL)
    fault = next(e for e in events if e.kind == FAULT)
    # khan's endpoints live on: it might be waiting for its observers, so it is given start_timeout
    # (5 s); should the supervisor not have matched them before the stop (discovery under load),
    # khan has no endpoints for it and is given command_timeout (1 s). The fallback is the same.
    assert fault.from_controller == 'khan' and fault.to_controller == 'pid'
    assert "missing: no command for the plant's first state within 5 s (wall); the run starts with pid" \
        == fault.reason or 'within 1 s (wall) and no endpoints' in fault.reason, fault.reason
    switch = [(e.from_controller, e.to_controller, e.effective_step, e.source) for e in events if e.kind == SWITCH]
    assert switch == [('', 'pid', 0, 'fault')]
    assert [c.step for c in commands] == list(range(STEPS)), 'one command per step, none twice'
    assert {c.controller for c in commands} == {'pid'}
    assert abs(states[-1].output[0] - TARGET) < 0.1, 'pid brought the motor towards its set point'
    stop_all(plant_proc, *others)
    assert 'Traceback' not in others[1].stderr


def composed(tmp_path: Path, sections: dict[str, tuple[str, dict[str, object]]]) -> list[str]:
    """A container of the nodes ``sections`` names (name -> executable, parameters), one params file."""
    path = tmp_path / 'container.yaml'
    path.write_text(yaml.safe_dump({name: {'ros__parameters': params} for name, (_, params) in sections.items()}))
    nodes = [arg for name, (exe, _) in sections.items() for arg in ('--node', f'{name}={exe}')]
    return [executable('container'), *nodes, '--ros-args', '--params-file', str(path)]


@pytest.mark.parametrize('mode', ['separate', 'composed'])
def test_a_run_whose_controllers_never_answer_ends_with_the_reason(spawn, probe, tmp_path, mode):
    """Composed, the supervisor that gives up is removed from the container and said so; the
    plant goes on waiting until it is stopped, as its own process would."""
    from hosm_msgs.msg import SupervisorEvent
    events = probe.collect(SupervisorEvent, '/supervisor/events')
    # controllers without endpoints are missing after DISCOVERY_GRACE (5 s); the run gives up after
    # start_timeout, later
    if mode == 'separate':
        plant_proc = spawn(plant(1), 'plant')                               # the supervisor only
        sup = spawn(supervisor('-p', 'required_subscribers:=1', '-p', 'required_event_subscribers:=1',   # the probe
                               start_timeout=7.0, command_timeout=0.5), 'supervisor')
        probe.spin_until(lambda: sup.popen.poll() is not None, 60, 'the supervisor to give up')
        assert sup.wait() == 3, sup.stderr[-3000:]
    else:
        motor = yaml.safe_load((PARAMS / 'motor_plant.yaml').read_text())['motor_plant']['ros__parameters']
        motor.update({'duration': STEPS * 1e-3, 'required_subscribers': 1})
        sup_params = {'controllers': ['khan', 'pid'], 'active_controller': 'khan', 'fallback_controller': 'pid',
                      'command_timeout': 0.5, 'start_timeout': 7.0, 'required_subscribers': 1,
                      'required_event_subscribers': 1}
        plant_proc = sup = spawn(composed(tmp_path, {'motor_plant': ('motor_plant', motor),
                                                     'supervisor': ('supervisor', sup_params)}), 'container')
        probe.spin_until(lambda: '[container] supervisor stopped (code 3)' in sup.stderr
                         or sup.popen.poll() is not None, 60, 'the supervisor to give up')
        assert sup.popen.poll() is None, 'the plant goes on: the container runs until it ends or is stopped'
    assert "no controller answered the plant's first state within 7 s (wall) (khan: missing, pid: missing): " \
           'the run cannot start' in sup.stderr
    assert 'Traceback' not in sup.stderr
    probe.spin_until(lambda: any('cannot start' in e.reason for e in events), 10, 'the event')
    assert [e.from_controller for e in events if e.kind == FAULT] == ['khan', 'pid', '']
    assert plant_proc.stop(signal.SIGINT) == 0
    assert 'Traceback' not in plant_proc.stderr


def launcher(spawn, bag: Path, *options: str):
    return spawn([executable('hosm'), 'launch', 'motor_switching', '--bag', str(bag), '--no-summary',
                  '--domain', 'env', '--timeout', '300', '--set', 'supervisor:schedule_times=[]',
                  '--set', 'supervisor:schedule_controllers=[]', *options], 'launch')


@contextlib.contextmanager
def showing(launch):
    """A failure inside shows the launcher's output (its nodes log there)."""
    try:
        yield
    except BaseException:
        print(launch.stdout[-4000:], launch.stderr[-4000:])
        raise


def child(launch, name: str) -> int:
    """The pid of the launcher's node ``name``."""
    children = subprocess.run(['pgrep', '-P', str(launch.popen.pid)], capture_output=True, text=True).stdout.split()
    found = [int(p) for p in children
             if f'__node:={name}' in Path(f'/proc/{p}/cmdline').read_bytes().decode(errors='replace')]
    assert len(found) == 1, f'the {name} process of this run'
    return found[0]


# Separate processes only: it kills the recorder's process, which a composed run does not have.
def test_a_recorder_killed_mid_run_never_holds_the_supervised_run(spawn, probe, ros_env, tmp_path):
    from hosm_msgs.msg import ControlCommand, PlantState
    commands = probe.collect(ControlCommand, '/plant/command')
    states = probe.collect(PlantState, '/plant/state')
    launch = launcher(spawn, tmp_path / 'bag', '--duration', '600')
    with showing(launch):
        probe.spin_until(lambda: len(commands) > 300, 90, 'the recorded run to be under way')
    def recorder_listens() -> bool:
        return any(i.node_name == 'recorder' for i in probe.node.get_subscriptions_info_by_topic('/plant/command'))
    probe.spin_until(recorder_listens, 30, "the probe to see the recorder's subscription")
    os.kill(child(launch, 'recorder'), signal.SIGKILL)
    # DDS drops the dead reader once its lease ends (10-20 s): from then on nobody may wait for it
    probe.spin_until(lambda: not recorder_listens(), 60, 'DDS to drop the dead recorder')
    n = len(commands)
    probe.spin_until(lambda: len(commands) > n + 500, 60, 'the supervisor to go on forwarding')
    # end the run a little later: the plant's duration is live
    end = (states[-1].step + 200) * 1e-3
    result = probe.run([executable('hosm'), 'param', 'set', '/motor_plant', 'duration', f'{end:.3f}'], ros_env)
    assert result.returncode == 0, result.stderr
    probe.spin_until(lambda: final(states), 60, 'the run to reach its end')
    last = max(m.step for m in states)
    probe.spin_until(lambda: any(c.step == last - 1 for c in commands), 30, 'the last command')
    code = launch.wait(60)
    out = launch.stdout + launch.stderr
    assert 'plant finished' in out, out[-3000:]
    assert 'recorder stopped' in out, 'the launcher says the run went on unrecorded'
    assert 'an observer left' in out, 'the supervisor reported the lost subscriber'
    assert 'Traceback' not in out
    assert code in (0, 1), out[-3000:]        # 1: the recorder did not exit cleanly (it was killed)
    # In lockstep the plant reached step `last` only through a command for every step before it;
    # the probe itself may miss some (it may match after the start, and lags under load)
    steps = [c.step for c in commands]
    assert steps == sorted(set(steps)) and steps[-1] == last - 1, 'forwarded to the end, never twice'


def test_commands_and_states_of_another_run_are_ignored_and_reported_once(spawn, probe, tmp_path):
    from hosm_msgs.msg import ControlCommand, PlantState, SupervisorEvent
    from hosm_ros.nodes.common import DATA_QOS
    node = probe.node
    forwarded = probe.collect(ControlCommand, '/plant/command')
    own = probe.collect(ControlCommand, '/khan/command')
    events = probe.collect(SupervisorEvent, '/supervisor/events')
    intruder = node.create_publisher(ControlCommand, '/khan/command', DATA_QOS)
    foreign_plant = node.create_publisher(PlantState, '/plant/state', DATA_QOS)
    states: list = []

    def interloper(state):
        """A controller of another run named khan: answers every state with its own command."""
        if state.run_id == 'intruder':
            return                  # the probe's own foreign plant state
        states.append(state)
        if not state.final:
            intruder.publish(ControlCommand(header=state.header, step=state.step, controller='khan', run_id='intruder',
                                            input_names=list(state.input_names), input=[9.9]))
        if state.step == 300:
            # ... and a plant of that run that has ended: a supervisor taking it would stop forwarding
            foreign_plant.publish(PlantState(header=state.header, step=99999, final=True, run_id='intruder',
                                             plant='motor'))
    node.create_subscription(PlantState, '/plant/state', interloper, DATA_QOS)
    launch = launcher(spawn, tmp_path / 'bag', '--duration', f'{STEPS * 1e-3:g}',
                      '--set', f'motor_plant:required_subscribers={2 + 1 + 1 + 1}',   # + recorder, probe
                      # the probe reads the forwarded and khan's commands too: wait for it there as well
                      '--set', 'supervisor:required_subscribers=3', '--set', 'khan:required_subscribers=3')
    probe.spin_until(lambda: final(states) or launch.popen.poll() is not None, 120, 'the run to end')
    ours: dict[int, list[float]] = {}

    def every_command_taken() -> bool:
        # the probe's subscriptions may match after the run started: from the first it got, to the last
        ours.update({c.step: list(c.input) for c in own if c.run_id != 'intruder'})
        return any(c.step == STEPS - 1 for c in forwarded) and STEPS - 1 in ours
    with showing(launch):
        probe.spin_until(every_command_taken, 30, 'the last commands')
    code = launch.wait(60)
    out = launch.stdout + launch.stderr
    assert code == 0 and 'plant finished' in out, out[-3000:]
    steps = [c.step for c in forwarded]
    assert steps[0] < STEPS // 2 and steps == list(range(steps[0], STEPS)), \
        'one command per step: the run was unaffected'
    compared = [c for c in forwarded if c.step in ours]
    assert len(compared) > STEPS // 2, f'{len(compared)} commands compared'
    assert all(list(c.input) == ours[c.step] for c in compared), 'every forwarded command is khan\'s own'
    assert all(math.isfinite(u) and u != 9.9 for c in forwarded for u in c.input)
    assert not [e for e in events if e.kind == FAULT], [e.reason for e in events]
    assert out.count('a controller of another run (id intruder) publishes on /khan/command: ignored') == 1, \
        'said once per foreign run'
    assert 'ROS_DOMAIN_ID' in out
