"""Controllers join and leave a running supervised run, over real DDS.

``hosm launch motor_switching`` runs khan (active) and pid (the fallback) under the supervisor;
a third controller, smc, is started by hand with ``supervised: true`` and no run id, as a
ros2_control user runs a spawner with a controller's name only. It is added to the
supervisor's ``controllers`` with ``hosm param set`` (the supervisor adopts it into the run),
reported standby, switched to, commands the plant, is switched away from and removed with a
``SetParameters`` request as ros2cli sends it; removing the active controller is refused with
the reason. Joiners that never answer (one never started, one stopped with SIGSTOP) do not
hold the lockstep run. A probe watches the topics; the bag is checked at the end.
"""

from __future__ import annotations

import contextlib
import signal
import time
from pathlib import Path

import pytest
import yaml
from rosbags.highlevel import AnyReader

from conftest import executable, hosm

pytestmark = pytest.mark.ros

PARAMS = Path(__file__).resolve().parents[2] / 'params'
TARGET = 5.90256                                 # 200 deg in pot volts
REQUEST, REFUSED, SWITCH, FAULT, RECOVERED = range(5)      # SupervisorEvent kinds
UNCONFIGURED, STANDBY, ACTIVE = 0, 1, 2          # SupervisorStatus states


def hand_started(name: str, params_file: str, tmp_path: Path, **extra) -> list[str]:
    """A supervised controller ``name`` as a user starts it by hand: no run id (unless in ``extra``)."""
    params = yaml.safe_load((PARAMS / params_file).read_text())['controller']['ros__parameters']
    params.update({'supervised': True, 'use_sim_time': True, 'reference': [TARGET], **extra})
    path = tmp_path / f'{name}.yaml'
    path.write_text(yaml.safe_dump({name: {'ros__parameters': params}}))
    return [executable('controller'), '--ros-args', '-r', f'__node:={name}', '--params-file', str(path)]


class Timed:
    """Messages of one topic with their wall-clock arrival at the probe."""

    def __init__(self, probe, msg_type, topic: str, qos=None):
        from hosm_ros.nodes.common import DATA_QOS
        self.messages: list = []
        self.arrivals: list[float] = []
        probe.node.create_subscription(msg_type, topic, self._take, qos or DATA_QOS)

    def _take(self, msg) -> None:
        self.messages.append(msg)
        self.arrivals.append(time.monotonic())

    def since(self, t: float) -> list:
        return [m for m, a in zip(self.messages, self.arrivals) if a >= t]


def read(bag: Path, topic: str) -> list:
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [reader.deserialize(raw, conn.msgtype) for conn, _, raw in reader.messages(conns)]


@contextlib.contextmanager
def showing(*procs):
    """A failure inside shows the processes' output (the launcher's nodes log there)."""
    try:
        yield
    except BaseException:
        for proc in procs:
            print(f'--- {proc.name}\n', proc.stdout[-4000:], proc.stderr[-4000:])
        raise


def board(status) -> dict[str, int]:
    return dict(zip(status.controllers, status.controller_states))


def test_a_controller_started_by_hand_joins_commands_the_plant_and_leaves(spawn, probe, ros_env, tmp_path):
    from hosm_msgs.msg import ControlCommand, PlantState, SupervisorEvent, SupervisorStatus
    from hosm_ros.nodes.supervisor import LATCHED
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    states = Timed(probe, PlantState, '/plant/state')
    commands = probe.collect(ControlCommand, '/plant/command')
    events = probe.collect(SupervisorEvent, '/supervisor/events')
    statuses = Timed(probe, SupervisorStatus, '/supervisor/status', LATCHED)
    bag = tmp_path / 'bag'
    launch = spawn([executable('hosm'), 'launch', 'motor_switching', '--bag', str(bag), '--no-summary',
                    '--domain', 'env', '--duration', '600', '--timeout', '600',
                    '--set', 'supervisor:schedule_times=[]', '--set', 'supervisor:schedule_controllers=[]'], 'launch')

    def param_set(*args: str):
        return probe.run([executable('hosm'), 'param', 'set', '/supervisor', *args], ros_env)

    def status() -> dict[str, int]:
        return board(statuses.messages[-1]) if statuses.messages else {}

    def supervisor_reads(prefix: str) -> list[str]:
        """The supervisor's subscriptions under ``prefix`` (the recorder reads every topic too)."""
        topics = probe.node.get_subscriber_names_and_types_by_node('supervisor', '/')
        return [name for name, _ in topics if name.startswith(prefix)]

    def steps_go_on(n: int, what: str) -> None:
        k = states.messages[-1].step
        probe.spin_until(lambda: states.messages[-1].step >= k + n, 60, f'{n} steps {what}')

    with showing(launch):
        probe.spin_until(lambda: status().get('khan') == ACTIVE and len(states.messages) > 300, 90,
                         'khan in charge of the run')
    # started once the plant is past step 0 (one that sees state 0 follows that run by itself)
    smc = spawn(hand_started('smc', 'smc_motor_position.yaml', tmp_path), 'smc')
    with showing(launch, smc):
        probe.spin_until(lambda: probe.node.count_publishers('/smc/command') == 1
                         and 'ignored until a supervisor adopts this controller' in smc.stderr + smc.stdout, 60,
                         'smc up, waiting to be adopted')

        # -- join: the name is all the user gives ------------------------------------------
        result = param_set('controllers', '[khan, pid, smc]')
        assert result.returncode == 0, result.stdout + result.stderr
        probe.spin_until(lambda: status().get('smc') == STANDBY, 60, 'smc standby')
        join = next(e for e in events if e.kind == REQUEST and e.to_controller == 'smc')
        assert 'smc joins the run' in join.reason
        joined = next(e for e in events if e.kind == RECOVERED and e.from_controller == 'smc')
        assert 'smc joined' in joined.reason and joined.effective_step >= join.effective_step
        assert list(statuses.messages[-1].controllers) == ['khan', 'pid', 'smc']
        # unconfigured until it answered: the join is announced before its first answer (the
        # latched status keeps only its last message, so a reader may never see the short state)
        assert events.index(join) < events.index(joined), 'joined only once it answered'
        assert 'joined run motor_switching-' in smc.stderr + smc.stdout, 'the supervisor handed its run id over'
        steps_go_on(100, 'with smc standby')

        # -- switch to it: its commands reach the plant -------------------------------------
        result = param_set('active_controller', 'smc')
        assert result.returncode == 0, result.stdout + result.stderr
        probe.spin_until(lambda: any(e.kind == SWITCH and e.to_controller == 'smc' for e in events), 30,
                         'the switch to smc')
        to_smc = next(e for e in events if e.kind == SWITCH and e.to_controller == 'smc')
        assert to_smc.bumpless and to_smc.source == 'parameter'    # SMC's law has no state: u may jump
        probe.spin_until(lambda: sum(c.controller == 'smc' for c in commands) > 200, 60, 'smc commanding')

        # -- removing the active one is refused, with the reason; nothing changes -----------
        refused = param_set('controllers', '[khan, pid]')
        assert refused.returncode == 1, refused.stdout + refused.stderr
        assert 'the one in charge cannot leave before a switch to another' in refused.stderr \
            and 'active_controller=smc' in refused.stderr, refused.stderr
        kept = probe.run([executable('hosm'), 'param', 'get', '/supervisor', 'controllers'], ros_env)
        assert "['khan', 'pid', 'smc']" in kept.stdout, kept.stdout
        assert status() == {'khan': STANDBY, 'pid': STANDBY, 'smc': ACTIVE}
        fallback = param_set('controllers', '[khan, smc]')
        assert fallback.returncode == 1 and 'the fallback cannot leave' in fallback.stderr \
            and 'fallback_controller=pid' in fallback.stderr, fallback.stderr

        # -- switch away, then remove it as ros2cli does (SetParameters) --------------------
        result = param_set('active_controller', 'khan')
        assert result.returncode == 0, result.stdout + result.stderr
        probe.spin_until(lambda: any(e.kind == SWITCH and e.from_controller == 'smc' for e in events), 30,
                         'the switch back to khan')
        from_smc = next(e for e in events if e.kind == SWITCH and e.from_controller == 'smc')
        client = probe.node.create_client(SetParameters, '/supervisor/set_parameters')
        probe.spin_until(client.service_is_ready, 30, 'the parameter service')
        future = client.call_async(SetParameters.Request(parameters=[
            Parameter('controllers', Parameter.Type.STRING_ARRAY, ['khan', 'pid']).to_parameter_msg()]))
        probe.spin_until(future.done, 30, 'the answer to set_parameters')
        assert future.result().results[0].successful, future.result().results[0].reason
        probe.spin_until(lambda: 'smc' not in status(), 30, 'smc dropped from the status')
        leave = next(e for e in events if e.kind == REQUEST and 'leaves' in e.reason)
        assert leave.from_controller == 'smc' and 'it was standby' in leave.reason
        probe.spin_until(lambda: not supervisor_reads('/smc/'), 30, 'the supervisor to drop its subscriptions')
        assert supervisor_reads('/khan/') and supervisor_reads('/pid/')
        steps_go_on(200, 'after smc left')

    assert not [e for e in events if e.kind == FAULT], [e.reason for e in events if e.kind == FAULT]
    smc.stop(signal.SIGINT)
    launch.stop(signal.SIGINT, timeout=60)
    assert 'Traceback' not in launch.stderr + smc.stderr
    # the bag: one command per step from the start, smc's from its switch in to its switch out
    recorded = read(bag, '/plant/command')
    assert [c.step for c in recorded] == list(range(len(recorded))), 'one command per step, none twice'
    owner = {c.step: c.controller for c in recorded}
    assert {owner[k] for k in range(to_smc.effective_step, from_smc.effective_step)} == {'smc'}
    assert owner[to_smc.effective_step - 1] == 'khan' and owner[from_smc.effective_step] == 'khan'
    reasons = [e.reason for e in read(bag, '/supervisor/events')]
    assert any('smc joins' in r for r in reasons) and any('smc leaves' in r for r in reasons)


def test_joiners_that_never_answer_never_hold_a_lockstep_run(spawn, probe, ros_env, tmp_path):
    """ghost is never started; frozen is started and stopped with SIGSTOP, so its endpoints and
    its set_active service stay matched and it never answers; stranger follows another run and
    refuses to be adopted. All stay unconfigured while the run goes on; all can be removed."""
    from hosm_msgs.msg import PlantState, SupervisorEvent, SupervisorStatus
    from hosm_ros.nodes.supervisor import LATCHED
    states = Timed(probe, PlantState, '/plant/state')
    events = probe.collect(SupervisorEvent, '/supervisor/events')
    statuses = Timed(probe, SupervisorStatus, '/supervisor/status', LATCHED)
    # composed (the other test of this module runs separate processes): the joiners, processes of
    # their own, meet a supervisor that shares its process with the plant and the other controllers
    launch = spawn([executable('hosm'), 'launch', 'motor_switching', '--bag', str(tmp_path / 'bag'), '--no-summary',
                    '--domain', 'env', '--duration', '600', '--timeout', '600', '--composed',
                    '--set', 'supervisor:schedule_times=[]', '--set', 'supervisor:schedule_controllers=[]'], 'launch')

    def status() -> dict[str, int]:
        return board(statuses.messages[-1]) if statuses.messages else {}

    with showing(launch):
        probe.spin_until(lambda: status().get('khan') == ACTIVE and len(states.messages) > 300, 90,
                         'khan in charge of the run')
    frozen = spawn(hand_started('frozen', 'smc_motor_position.yaml', tmp_path), 'frozen')
    stranger = spawn(hand_started('stranger', 'pid_motor_position.yaml', tmp_path, run_id='another-run'), 'stranger')
    with showing(launch, frozen, stranger):
        probe.spin_until(lambda: probe.node.count_publishers('/frozen/command') == 1
                         and 'controller' in frozen.stderr + frozen.stdout
                         and probe.node.count_publishers('/stranger/command') == 1, 60, 'frozen and stranger up')
        frozen.send(signal.SIGSTOP)
        try:
            result = probe.run([executable('hosm'), 'param', 'set', '/supervisor', 'controllers',
                                '[khan, pid, ghost, frozen, stranger]'], ros_env)
            assert result.returncode == 0, result.stdout + result.stderr
            probe.spin_until(lambda: 'frozen' in status(), 30, 'the joiners in the status')
            added_at, k = time.monotonic(), states.messages[-1].step
            # lockstep: were a joiner waited for before it answered, the plant would stop here
            probe.spin_until(lambda: states.messages[-1].step >= k + 1000, 90, '1000 steps with the joiners')
            window = [a for a in states.arrivals if a >= added_at]
            gap = max(b - a for a, b in zip(window, window[1:]))
            print(f'1000 steps with two silent joiners in {window[-1] - added_at:.2f} s (wall), '
                  f'longest gap between states {gap * 1e3:.0f} ms')
            assert {status()[c] for c in ('ghost', 'frozen', 'stranger')} == {UNCONFIGURED}
            probe.spin_until(lambda: any(e.kind == REFUSED and e.to_controller == 'stranger' for e in events), 30,
                             'stranger refusing to join')
            refused = probe.run([executable('hosm'), 'param', 'set', '/supervisor', 'active_controller', 'ghost'],
                                ros_env)
            assert refused.returncode == 1 and 'ghost is not ready' in refused.stderr, refused.stderr
            result = probe.run([executable('hosm'), 'param', 'set', '/supervisor', 'controllers', '[khan, pid]'],
                               ros_env)
            assert result.returncode == 0, result.stdout + result.stderr
            probe.spin_until(lambda: set(status()) == {'khan', 'pid'}, 30, 'the joiners dropped')
            k = states.messages[-1].step
            probe.spin_until(lambda: states.messages[-1].step >= k + 200, 60, 'steps after they left')
        finally:
            frozen.send(signal.SIGKILL)
    assert not [e for e in events if e.kind == FAULT], [e.reason for e in events if e.kind == FAULT]
    assert {e.to_controller for e in events if e.kind == REQUEST and 'leaves' in e.reason} == \
        {'ghost', 'frozen', 'stranger'}
    (refusal,) = [e for e in events if e.kind == REFUSED and e.to_controller == 'stranger']    # said once
    assert refusal.reason.startswith('stranger does not join: this controller follows run another-run, not '
                                     'motor_switching-'), refusal.reason
    launch.stop(signal.SIGINT, timeout=60)
    assert 'Traceback' not in launch.stderr
