"""The composed mode (issue 13): the nodes of a run in one ``container`` process.

The same scenario run in both modes records the same plant states, commands and switch events
(lockstep: every message of a run is a function of its parameters, whatever the process layout);
a container started by hand as ``ros2 run`` starts it shows each node under its own name with
its own parameters, stops cleanly on a signal, and names the node whose configuration it refused.
"""

from __future__ import annotations

import signal
from pathlib import Path

import pytest
import yaml
from rosbags.highlevel import AnyReader

from conftest import assert_clean_exit, executable, hosm
from hosm_ros.nodes import container

PARAMS = Path(__file__).resolve().parents[2] / 'params'
#: The steps of the short motor_switching (conftest.SHORT_SWITCHING).
STEPS = 1500


def read(bag: Path, topic: str) -> list:
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [reader.deserialize(raw, conn.msgtype) for conn, _, raw in reader.messages(conns)]


@pytest.fixture(scope='module')
def both_modes(short_switching_bags):
    """motor_switching (short) in each mode, the runs test_supervisor reads too."""
    return short_switching_bags


@pytest.mark.ros
def test_both_modes_record_the_same_states_commands_and_switches(both_modes):
    def states(bag):
        return [(s.step, s.final, s.header.stamp.sec, s.header.stamp.nanosec, list(s.state), list(s.output),
                 list(s.input), list(s.disturbance)) for s in read(bag, '/plant/state')]

    def commands(bag):
        return [(c.step, c.controller, list(c.input)) for c in read(bag, '/plant/command')]

    def switches(bag):
        return [(e.kind, e.source, e.from_controller, e.to_controller, e.effective_step, e.bumpless, e.bump)
                for e in read(bag, '/supervisor/events')]
    separate, composed = both_modes['separate'], both_modes['composed']
    a, b = states(separate), states(composed)
    assert [s[0] for s in a] == list(range(STEPS + 1)) and a[-1][1], 'every step once, the last final'
    assert a == b, next((x, y) for x, y in zip(a, b) if x != y) if len(a) == len(b) else (len(a), len(b))
    assert commands(separate) == commands(composed)
    assert len(commands(composed)) == STEPS
    events = switches(composed)
    assert events == switches(separate)
    assert [(e[2], e[3], e[4]) for e in events if e[0] == 2] == [('', 'khan', 0), ('khan', 'pid', 500),
                                                                   ('pid', 'khan', 1000)]


@pytest.mark.ros
def test_a_composed_run_records_every_node_of_the_graph(both_modes):
    """The recorder in the container sees the topics of the nodes beside it, as from outside."""
    with AnyReader([both_modes['separate']]) as reader:
        separate = {c.topic for c in reader.connections}
    with AnyReader([both_modes['composed']]) as reader:
        composed = {c.topic for c in reader.connections}
    expected = {'/plant/state', '/plant/command', '/plant/signals', '/clock', '/khan/status', '/pid/status',
                '/khan/command', '/pid/command', '/supervisor/status', '/supervisor/events'}
    assert expected <= composed and separate == composed, separate ^ composed


def by_hand(tmp_path: Path, controller_params: dict[str, object] | None = None) -> list[str]:
    """``hosm run hosm_ros container`` of a motor plant and a controller, one params file with a
    section per node (the package's files for each), as a user would write it; the plant waits
    for the controller and the test's probe."""
    plant = yaml.safe_load((PARAMS / 'motor_plant.yaml').read_text())['motor_plant']['ros__parameters']
    plant['required_subscribers'] = 2
    ctrl = yaml.safe_load((PARAMS / 'khan_motor_position.yaml').read_text())['controller']['ros__parameters']
    ctrl.update({'reference': [1.0], **(controller_params or {})})
    path = tmp_path / 'nodes.yaml'
    path.write_text(yaml.safe_dump({'motor': {'ros__parameters': plant}, 'khan': {'ros__parameters': ctrl}}))
    return [executable('hosm'), 'run', 'hosm_ros', 'container', '--node', 'motor=motor_plant',
            '--node', 'khan=controller', '--ros-args', '--params-file', str(path)]


@pytest.mark.ros
def test_a_container_by_hand_shows_each_node_and_stops_on_a_signal(spawn, probe, ros_env, tmp_path):
    from hosm_msgs.msg import PlantState
    states = probe.collect(PlantState, '/plant/state')
    proc = spawn(by_hand(tmp_path), 'container')
    probe.spin_until(lambda: len(states) > 200, 60, 'the loop of the container\'s nodes')
    # the node names come with the graph's own messages, which may follow the first states: wait for them
    probe.spin_until(lambda: {'motor', 'khan'} <= set(probe.node.get_node_names()), 30,
                     'the container\'s nodes motor and khan in the graph')
    got = hosm('param', 'get', '/khan', 'reference', env=ros_env)
    assert got.returncode == 0 and '1.0' in got.stdout, got.stdout + got.stderr
    got = hosm('param', 'get', '/motor', 'dt', env=ros_env)
    assert got.returncode == 0 and '0.001' in got.stdout, got.stdout + got.stderr
    assert [s.step for s in states[:200]] == list(range(200)), 'lockstep: one state per step'
    assert_clean_exit(proc, proc.stop(signal.SIGTERM))


@pytest.mark.ros
def test_a_configuration_error_names_the_node_and_exits_2(spawn, tmp_path):
    proc = spawn(by_hand(tmp_path, {'lam': -1.0}), 'container')
    code = proc.wait(60)
    err = proc.stderr
    assert code == 2, err[-3000:]
    assert '[container] error: khan: ' in err and 'lam must be > 0' in err, err[-3000:]
    assert 'Traceback' not in err + proc.stdout


@pytest.mark.parametrize(('argv', 'problem'), [
    (['--node', 'a=foo'], "no node executable 'foo' in hosm_ros"),
    (['--node', 'a'], 'give NAME=EXECUTABLE'),
    (['--node', '9a=controller'], 'is not a node name'),
    (['--node', 'a=controller', '--node', 'a=motor_plant'], "two nodes named 'a'"),
    (['--node', 'a=controller', '--ros-args', '-r', '__node:=b'], 'it would rename every node'),
    ([], 'the following arguments are required: --node'),
])
def test_the_container_refuses_a_command_line_it_cannot_run(argv, problem, capsys):
    with pytest.raises(SystemExit) as stop:
        container.parse(argv)
    assert stop.value.code == container.USAGE_ERROR
    assert problem in capsys.readouterr().err


def test_the_container_takes_targeted_remaps_and_its_report(tmp_path, capsys):
    params = tmp_path / 'f.yaml'
    params.write_text('k: {ros__parameters: {dt: 0.001}}\n')
    command = container.parse(['--node', 'p=motor_plant', '--node', 'k=controller', '--report', 'r.txt',
                               '--ros-args', '-r', 'k:__node:=khan', '--params-file', str(params)])
    assert [(e.name, e.executable, e.is_plant) for e in command.nodes] == [('p', 'motor_plant', True),
                                                                           ('k', 'controller', False)]
    assert command.report == Path('r.txt')
    with pytest.raises(SystemExit):
        container.parse(['--node', 'k=controller', '--ros-args', '--params-file', str(tmp_path / 'none.yaml')])
    err = capsys.readouterr().err.strip().splitlines()
    assert 'none.yaml' in err[-1] and 'Traceback' not in '\n'.join(err), err


def test_the_report_file_is_read_line_by_line(tmp_path):
    report = tmp_path / 'ends.txt'
    assert container.read_report(report) == {}
    report.write_text('khan 2 configuration\nmotor 0 stopped\nrecorder 3 fin')   # the last line unfinished
    assert container.read_report(report) == {'khan': container.End(2, 'configuration'),
                                             'motor': container.End(0, 'stopped')}


def test_the_container_runs_every_node_executable_of_setup_py():
    import re
    text = (PARAMS.parent / 'setup.py').read_text()
    block = text[text.index('NODE_EXECUTABLES = ['):text.index(']', text.index('NODE_EXECUTABLES = ['))]
    names = set(re.findall(r"'(\w+) = hosm_ros\.entry:", block))
    assert names - {'container'} == set(container.NODE_CLASSES)
