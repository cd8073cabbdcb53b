"""The supervisor over real DDS: scheduled, service and parameter switches, bumpless transfer,
refusals, fallback when the active controller dies or sends NaN."""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from conftest import SHORT_SWITCHING, executable, hosm

pytestmark = pytest.mark.ros

PARAMS = Path(__file__).resolve().parents[2] / 'params'
SWITCH = 'hosm_msgs/msg/SupervisorEvent'


def read(bag: Path, topic: str) -> list:
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [reader.deserialize(raw, conn.msgtype) for conn, _, raw in reader.messages(conns)]


def switches(bag: Path) -> list:
    return [e for e in read(bag, '/supervisor/events') if e.kind == 2]


def launch_args(bag: Path, *options: str) -> list[str]:
    return ['launch', 'motor_switching', '--bag', str(bag), '--timeout', '150', '--no-summary', *options]


def assert_ran(result) -> None:
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert 'Traceback' not in result.stdout + result.stderr


def launch(env, bag: Path, *options: str):
    result = hosm(*launch_args(bag, *options), env=env, timeout=200)
    assert_ran(result)
    return result


SHORT = SHORT_SWITCHING


#: The process layouts of a run: one process per node, or every node in one (``--composed``).
MODES = ('separate', 'composed')


@pytest.fixture(scope='module')
def two_runs(short_switching_bags):
    """The same short schedule (:data:`SHORT`) in each mode of :data:`MODES`, run at the same
    time on domains of their own (shared with test_composed)."""
    return [short_switching_bags[mode] for mode in MODES]


@pytest.mark.parametrize('mode', MODES)
def test_a_scheduled_switch_happens_at_the_exact_step(two_runs, mode):
    bag = two_runs[MODES.index(mode)]
    commands = read(bag, '/plant/command')
    assert [c.step for c in commands] == list(range(1500)), 'one command per step, none twice'
    owners = [c.controller for c in commands]
    assert set(owners[:500]) == {'khan'} and set(owners[500:1000]) == {'pid'} and set(owners[1000:]) == {'khan'}
    events = switches(bag)
    assert [(e.from_controller, e.to_controller, e.effective_step, e.source) for e in events] == [
        ('', 'khan', 0, 'start'), ('khan', 'pid', 500, 'schedule'), ('pid', 'khan', 1000, 'schedule')]
    assert all(math.isfinite(u) for c in commands for u in c.input)
    statuses = read(bag, '/supervisor/status')
    assert statuses[-1].active_controller == 'khan' and list(statuses[-1].controllers) == ['khan', 'pid']
    assert list(statuses[-1].controller_states) == [2, 1]      # STATE_ACTIVE, STATE_STANDBY


def test_two_runs_with_the_same_schedule_record_identical_bags(two_runs):
    """A separate and a composed run: the same messages, field by field (strings' CDR alignment padding is not zeroed by the
    serializer, so raw bytes may differ where the contents do not), but for the run id: each
    run has its own, the same on every message of the run."""
    def contents(bag):
        out, run_ids = {}, set()
        with AnyReader([bag]) as reader:
            for conn, _, raw in reader.messages():
                if conn.topic in ('/plant/state', '/plant/command', '/supervisor/events', '/khan/status',
                                  '/pid/status'):
                    msg = reader.deserialize(raw, conn.msgtype)
                    if hasattr(msg, 'run_id'):
                        run_ids.add(msg.run_id)
                        msg = dataclasses.replace(msg, run_id='')
                    out.setdefault(conn.topic, []).append(repr(msg))
        assert len(run_ids) == 1 and '' not in run_ids, run_ids
        return out, run_ids
    (a, id_a), (b, id_b) = (contents(bag) for bag in two_runs)
    assert id_a != id_b, 'two runs, two run ids'
    assert set(a) == set(b)
    for topic in a:
        assert a[topic] == b[topic], topic
    assert len(a['/plant/command']) == 1500 and len(a['/supervisor/events']) >= 3



def test_the_offline_supervised_run_is_the_lockstep_run(two_runs):
    """hosm_ros.offline (hosm sweep's runs) steps a supervised scenario as the lockstep run over
    ROS does: the same controller commands every step, with the same command and plant state (to
    rounding: the nodes read the time from the stamp's nanoseconds), and the same switches."""
    from hosm_ros import offline
    run = offline.simulate('motor_switching', duration=1.5, overrides={'supervisor': {'schedule_times': [0.5, 1.0]}})
    bag = two_runs[MODES.index('separate')]
    commands = read(bag, '/plant/command')
    assert list(run.controller) == [c.controller for c in commands]
    assert run.u[:, 0] == pytest.approx([c.input[0] for c in commands], rel=1e-9, abs=1e-12)
    states = [s for s in read(bag, '/plant/state') if not s.final]
    assert len(states) == len(run.t) == 1500
    assert np.asarray(run.trajectory.x) == pytest.approx(np.array([s.state for s in states]), rel=1e-9, abs=1e-12)
    ros = [(e.from_controller, e.to_controller, e.effective_step, e.source, e.bumpless) for e in switches(bag)]
    assert [(w.from_controller, w.to_controller, w.step, w.source, w.bumpless) for w in run.switches] == ros
    assert [w.bump for w in run.switches] == pytest.approx([e.bump for e in switches(bag)], abs=1e-12)
    assert run.faults == () and run.stop_reason is None

@pytest.mark.parametrize('mode', MODES)
def test_the_bumpless_switch_continues_the_command(two_runs, mode):
    bag = two_runs[MODES.index(mode)]
    events = switches(bag)
    assert all(e.bumpless and e.bump < 1e-9 for e in events[1:]), [(e.to_controller, e.bump) for e in events]
    commands = {c.step: c.input[0] for c in read(bag, '/plant/command')}
    assert abs(commands[500] - commands[499]) < 1e-9


# Both modes without running every test twice: the module-scoped runs above are one of each; of the
# tests with runs of their own, some run composed and some separate (CI time, issue 13).

def test_not_bumpless_jumps_more(ros_env, tmp_path):
    bag = tmp_path / 'bumpy'
    launch(ros_env, bag, *SHORT, '--set', 'supervisor:bumpless=false', '--composed')
    bumps = [e.bump for e in switches(bag)[1:]]
    assert not any(e.bumpless for e in switches(bag))
    assert max(bumps) > 1e-3, bumps        # Khan's relay vs the PID's own command


def latched_status(probe) -> list:
    """The supervisor's status, transient local: the latest arrives even to a late subscriber."""
    from hosm_msgs.msg import SupervisorStatus
    from hosm_ros.nodes.supervisor import LATCHED
    statuses: list = []
    probe.node.create_subscription(SupervisorStatus, '/supervisor/status', statuses.append, LATCHED)
    return statuses


class Running:
    """``hosm launch`` in the background for a long run, stopped at the end of the test."""

    def __init__(self, env, bag: Path, *options: str):
        self.bag = bag
        self.proc = subprocess.Popen([executable('hosm'), 'launch', 'motor_switching', '--bag', str(bag),
                                      '--duration', '600', '--no-summary', '--domain', 'env', *options],
                                     env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     start_new_session=True)

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        out, err = self.proc.communicate(timeout=60)
        assert 'Traceback' not in out + err, err[-3000:]
        return out + err


@pytest.fixture
def running(ros_env, tmp_path):
    runs = []

    def start(*options):
        r = Running(ros_env, tmp_path / f'run{len(runs)}', *options)
        runs.append(r)
        return r
    yield start
    for r in runs:
        if r.proc.poll() is None:
            r.proc.send_signal(signal.SIGKILL)
        if r.proc.stdout is not None and not r.proc.stdout.closed:
            out, err = r.proc.communicate(timeout=60)
            print(out[-4000:], err[-4000:])       # shown by pytest when the test failed
        r.proc.wait()


def test_switch_by_service_and_by_parameter_and_refusals(ros_env, probe, running):
    from hosm_msgs.msg import PlantState, SupervisorEvent
    from hosm_msgs.srv import SwitchController
    events = probe.collect(SupervisorEvent, '/supervisor/events')
    states = probe.collect(PlantState, '/plant/state')
    statuses = latched_status(probe)
    # composed: the supervisor's parameters and service are reached in the container as in its own process
    run = running('--set', 'supervisor:schedule_times=[]', '--set', 'supervisor:schedule_controllers=[]',
                  '--composed')
    probe.spin_until(lambda: statuses and statuses[-1].active_controller == 'khan', 60, 'khan in charge')
    probe.spin_until(lambda: probe.node.count_publishers('/supervisor/events') > 0, 30, 'the events topic')
    # the parameter, like ros2 param set
    result = hosm('param', 'set', '/supervisor', 'active_controller', 'pid', env=ros_env)
    assert result.returncode == 0, result.stderr
    probe.spin_until(lambda: any(e.kind == 2 and e.to_controller == 'pid' for e in events), 30, 'switch to pid')
    unknown = hosm('param', 'set', '/supervisor', 'active_controller', 'nobody', env=ros_env)
    assert unknown.returncode == 1 and 'active_controller is one of controllers' in unknown.stderr
    assert hosm('param', 'get', '/supervisor', 'active_controller', env=ros_env).stdout.strip() == \
        'String value is: pid'
    # the service
    client = probe.node.create_client(SwitchController, '/supervisor/switch_controller')
    probe.spin_until(client.service_is_ready, 30, 'the switch service')
    for target, ok in (('ghost', False), ('khan', True)):
        future = client.call_async(SwitchController.Request(target=target, bumpless=True))
        probe.spin_until(future.done, 30, f'the answer for {target}')
        reply = future.result()
        assert reply.ok is ok, reply.message
        if not ok:
            assert 'unknown controller' in reply.message
    switch = None

    def switched_back():
        nonlocal switch
        switch = next((e for e in events if e.kind == 2 and e.to_controller == 'khan' and e.source == 'service'),
                      None)
        return switch is not None
    probe.spin_until(switched_back, 30, 'the switch back to khan')
    assert switch.effective_step == reply.effective_step and switch.bump < 1e-9
    assert any(e.kind == 1 and e.to_controller == 'ghost' for e in events), 'the refusal is recorded'
    # steps under khan again before the stop, so the recorder has the switch well behind it
    probe.spin_until(lambda: states and states[-1].step > switch.effective_step + 50, 30, 'steps after the switch')
    run.stop()
    commands = read(run.bag, '/plant/command')
    steps = [c.step for c in commands]
    assert steps == list(range(len(steps)))
    owner = {c.step: c.controller for c in commands}
    assert owner[switch.effective_step] == 'khan' and owner[switch.effective_step - 1] == 'pid'


REALTIME = ('--mode', 'realtime', '--set', 'motor_plant:dt=0.005', '--set', 'khan:dt=0.005', '--set', 'pid:dt=0.005')


# Separate processes only: it kills the process of one node, which a composed run does not have.
@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_killing_the_active_controller_makes_the_supervisor_fall_back(ros_env, probe, running, mode):
    from hosm_msgs.msg import PlantState, SupervisorEvent
    run = running('--set', 'supervisor:schedule_times=[]', '--set', 'supervisor:schedule_controllers=[]',
                  '--set', 'supervisor:command_timeout=0.5', *(REALTIME if mode == 'realtime' else ()))
    events = probe.collect(SupervisorEvent, '/supervisor/events')
    states = probe.collect(PlantState, '/plant/state')
    probe.spin_until(lambda: len(states) > 500, 60, 'the run to go')
    children = subprocess.run(['pgrep', '-P', str(run.proc.pid)], capture_output=True, text=True).stdout.split()
    khan = [p for p in children if '__node:=khan' in Path(f'/proc/{p}/cmdline').read_bytes().decode(errors='replace')]
    assert len(khan) == 1, 'the khan controller process of this run'
    killed_at = time.monotonic()
    os.kill(int(khan[0]), signal.SIGKILL)
    probe.spin_until(lambda: any(e.kind == 2 and e.source == 'fault' for e in events), 30, 'the fallback')
    took = time.monotonic() - killed_at
    fault = next(e for e in events if e.kind == 3)
    fallback = next(e for e in events if e.kind == 2 and e.source == 'fault')
    assert fault.from_controller == 'khan' and 'no command within 0.5 s' in fault.reason
    assert fallback.to_controller == 'pid' and fallback.bumpless
    assert took < 5.0
    n = len(states)
    probe.spin_until(lambda: len(states) > n + 200, 30, 'steps under the fallback')
    run.stop()                                   # returns once the launcher has stopped the recorder
    # the bag has the whole run the test saw: every state, and (lockstep) the command of every
    # step the plant went past, whoever published it and whenever its writer went away
    recorded = sorted({s.step for s in read(run.bag, '/plant/state')})
    assert recorded and recorded == list(range(len(recorded))), 'every step from 0 has its state in the bag'
    assert recorded[-1] >= max(s.step for s in states), (recorded[-1], max(s.step for s in states))
    commands = read(run.bag, '/plant/command')
    steps = [c.step for c in commands]
    if mode == 'lockstep':
        assert steps == list(range(len(steps))), 'no step lost or doubled by the fault'
        assert len(steps) >= recorded[-1], f'state {recorded[-1]} follows commands 0..{recorded[-1] - 1}, ' \
            f'the bag holds {len(steps)}'
        assert commands[fallback.effective_step].controller == 'pid'
    else:
        # the plant went on under the held command while nobody answered; once the fault is
        # declared the fallback takes over at the newest state it has: within a few periods, or
        # (a set_active answer late on a loaded machine) one retry, command_timeout later
        gap = fallback.effective_step - fault.effective_step
        assert 0 <= gap * 0.005 <= 0.5 + 0.1, gap
        assert steps == sorted(set(steps)), 'no step commanded twice'
        assert next(c for c in commands if c.step >= fallback.effective_step).controller == 'pid'
    assert any(e.kind == 3 for e in read(run.bag, '/supervisor/events')), 'the fault is in the bag'


def fake_controller(node, value_of, takeover: float) -> None:
    """The test's own ``node`` stands in as a controller 'fake' of the run: it answers each
    plant state with ``value_of(state)`` (stamped with the state's run id) and ``set_active``
    with the command ``takeover``."""
    from hosm_msgs.msg import ControlCommand, PlantState
    from hosm_msgs.srv import SetActive
    from hosm_ros.nodes.common import DATA_QOS
    pub = node.create_publisher(ControlCommand, '/fake/command', DATA_QOS)

    def answer(state):
        if not state.final:
            pub.publish(ControlCommand(header=state.header, step=state.step, controller='fake', run_id=state.run_id,
                                       input_names=list(state.input_names), input=[value_of(state)]))

    def set_active(request, response):
        response.ok, response.message, response.command = True, 'fake', [takeover]
        return response
    node.create_subscription(PlantState, '/plant/state', answer, DATA_QOS)
    node.create_service(SetActive, '/fake/set_active', set_active)


def test_a_controller_publishing_nan_is_never_passed_to_the_plant(ros_env, probe, running):
    """The test's own node stands in as a controller 'fake' of the run (it stamps the run id of
    the states it answers) that answers with NaN from step 200 to 399; once it answers again it
    is re-activated by a request."""
    from hosm_msgs.msg import SupervisorEvent
    fake_controller(probe.node, lambda state: float('nan') if 200 <= state.step < 400 else 0.0, 0.0)
    events = probe.collect(SupervisorEvent, '/supervisor/events')
    run = running('--set', 'supervisor:controllers=[fake, pid]', '--set', 'supervisor:active_controller=fake',
                  '--set', 'supervisor:schedule_times=[]', '--set', 'supervisor:schedule_controllers=[]',
                  '--set', 'motor_plant:required_subscribers=5', '--composed')
    probe.spin_until(lambda: any(e.kind == 2 and e.source == 'fault' for e in events), 90, 'the fallback')
    fault = next(e for e in events if e.kind == 3)
    assert fault.from_controller == 'fake' and 'non-finite command' in fault.reason
    fallback = next(e for e in events if e.kind == 2 and e.source == 'fault')
    assert fallback.to_controller == 'pid' and fallback.effective_step == 200
    probe.spin_until(lambda: any(e.kind == 4 for e in events), 60, 'fake to answer again')
    recovered = next(e for e in events if e.kind == 4)
    assert recovered.from_controller == 'fake' and recovered.effective_step >= 400, 'a NaN is no answer'
    # the probe answers as 'fake' while the command runs (in lockstep the plant waits for it too)
    result = probe.run([executable('hosm'), 'param', 'set', '/supervisor', 'active_controller', 'fake'], ros_env)
    assert result.returncode == 0, result.stderr
    probe.spin_until(lambda: any(e.kind == 2 and e.to_controller == 'fake' and e.source == 'parameter'
                                 for e in events), 30, 'fake re-activated')
    back = next(e for e in events if e.kind == 2 and e.source == 'parameter')
    run.stop()
    commands = read(run.bag, '/plant/command')
    assert all(math.isfinite(u) for c in commands for u in c.input), 'no NaN reached the plant'
    assert [c.step for c in commands] == list(range(len(commands)))
    assert {c.controller for c in commands[:200]} == {'fake'}
    assert {c.controller for c in commands[200:back.effective_step]} == {'pid'}
    assert {c.controller for c in commands[back.effective_step:]} <= {'fake'}



def test_a_halted_run_goes_on_once_its_controller_answers_again(ros_env, probe, running):
    """No fallback: the only controller, the test's own 'fake', answers state 200 with NaN. The
    run is halted (in lockstep the plant waits); the plant publishes the unanswered state again
    after resend_period, fake answers it with a finite command and takes over again at step 200,
    bumpless: the run goes on without anyone switching by hand."""
    from hosm_msgs.msg import PlantState, SupervisorEvent
    answers: dict[int, int] = {}

    def value_of(state) -> float:
        answers[state.step] = answers.get(state.step, 0) + 1
        return float('nan') if state.step == 200 and answers[200] == 1 else 0.1
    fake_controller(probe.node, value_of, 0.1)
    events = probe.collect(SupervisorEvent, '/supervisor/events')
    states = probe.collect(PlantState, '/plant/state')
    run = running('--set', 'supervisor:controllers=[fake]', '--set', 'supervisor:active_controller=fake',
                  '--set', "supervisor:fallback_controller=''", '--set', 'supervisor:schedule_times=[]',
                  '--set', 'supervisor:schedule_controllers=[]', '--set', 'motor_plant:resend_period=0.5',
                  '--set', 'motor_plant:required_subscribers=5')
    probe.spin_until(lambda: any(e.kind == 2 and e.source == 'fault' for e in events), 90, 'fake to take over again')
    probe.spin_until(lambda: states and states[-1].step > 300, 60, 'steps after the halt')
    run.stop()
    fault = next(e for e in events if e.kind == 3)
    assert fault.from_controller == 'fake' and fault.to_controller == '' and 'non-finite command' in fault.reason
    recovered = next(e for e in events if e.kind == 4)
    assert recovered.from_controller == 'fake' and recovered.effective_step == 200
    resumed = next(e for e in events if e.kind == 2 and e.source == 'fault')
    assert resumed.to_controller == 'fake' and resumed.effective_step == 200 and resumed.bumpless
    assert answers[200] >= 2, 'state 200 was published again while the run was halted'
    commands = read(run.bag, '/plant/command')
    assert [c.step for c in commands] == list(range(len(commands))), 'no step lost or doubled by the halt'
    assert len(commands) > 300 and all(math.isfinite(u) for c in commands for u in c.input)
    assert {c.controller for c in commands} == {'fake'}

def test_a_sliding_variable_outside_the_envelope_is_a_fault(ros_env, tmp_path):
    # Khan's s is far from 0 during the 200 deg step: with a tight envelope it is a fault at step 50
    bag = tmp_path / 'envelope'
    launch(ros_env, bag, '--duration', '0.5', '--set', 'supervisor:schedule_times=[]',
           '--set', 'supervisor:schedule_controllers=[]', '--set', 'supervisor:envelope=0.01',
           '--set', 'supervisor:envelope_steps=50', '--set', 'supervisor:envelope_fraction=1.0')
    events = read(bag, '/supervisor/events')
    fault = next(e for e in events if e.kind == 3)
    assert fault.from_controller == 'khan' and 'above the envelope 0.01 in 50 of the last 50 steps' in fault.reason
    fallback = next(e for e in events if e.kind == 2 and e.source == 'fault')
    assert fallback.to_controller == 'pid' and fault.effective_step <= fallback.effective_step <= 52
    commands = read(bag, '/plant/command')
    assert [c.step for c in commands] == list(range(500))


def test_realtime_switch_within_one_period(ros_env, tmp_path):
    bag = tmp_path / 'rt'
    launch(ros_env, bag, '--mode', 'realtime', '--duration', '1.0', '--set', 'motor_plant:dt=0.005',
           '--set', 'khan:dt=0.005', '--set', 'pid:dt=0.005', '--set', 'supervisor:schedule_times=[0.5]',
           '--set', 'supervisor:schedule_controllers=[pid]')
    events = read(bag, '/supervisor/events')
    switch = next((e for e in events if e.kind == 2 and e.to_controller == 'pid'), None)
    assert switch is not None, [(e.kind, e.to_controller, e.effective_step, e.reason) for e in events]
    # 0.5 s at 5 ms is step 100. The switch takes two service round trips while the plant goes
    # on: a period or two here, a few more on a loaded machine; one that waited for a time-out
    # (command_timeout, 1 s) or for discovery would come after the run's last step, 200
    assert 100 <= switch.effective_step <= 120, switch.effective_step
    commands = read(bag, '/plant/command')
    assert all(c.controller == 'khan' for c in commands if c.step < switch.effective_step)
    assert all(c.controller == 'pid' for c in commands if c.step >= switch.effective_step)
    states = read(bag, '/plant/state')
    assert states[0].mode == 'realtime' and states[-1].final and states[-1].step == 200
