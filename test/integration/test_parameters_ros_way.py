"""Parameters the ROS way: dump, load, set, scalars and atomic changes on every node type.

The ROS 2 side is exercised through rclpy clients of the six standard parameter services,
called exactly as ros2cli calls them: ``ros2 param dump`` is ``ListParameters`` (no
prefixes, recursive) then one ``GetParameters`` of every name, written with ``yaml.dump``
and nested at the dots; ``ros2 param load`` is one ``SetParameters`` of the whole file as
``rclpy.parameter.parameter_dict_from_yaml_file`` reads it (each value typed by
``get_parameter_value(str(value))``); ``ros2 param set`` is ``SetParameters`` of one value
typed by ``get_parameter_value``. The hosm side is the ``hosm param`` command.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import yaml

from conftest import ROOT, assert_clean_exit, assert_clean_stop, executable, hosm
from hosm_ros.cli.param import RESEND

pytestmark = pytest.mark.ros

ANSWER = 30.0   # s for a parameter service to answer on a loaded machine
READ_ONLY = 'Trying to set a read-only parameter'


class Ros2Param:
    """The parameter services of remote nodes, called as ros2cli calls them."""

    def __init__(self, probe):
        self.probe = probe
        self._clients: dict[tuple[str, str], object] = {}

    def _call(self, node: str, service: str, request):
        from rcl_interfaces import srv
        key = (node, service)
        if key not in self._clients:
            kind = ''.join(w.capitalize() for w in service.split('_'))
            self._clients[key] = self.probe.node.create_client(getattr(srv, kind), f'{node}/{service}')
        client = self._clients[key]
        self.probe.spin_until(client.service_is_ready, ANSWER, f'{node}/{service}')
        return self.probe.call(client, request, ANSWER, f'an answer of {node}/{service}', RESEND)

    def names(self, node: str) -> list[str]:
        from rcl_interfaces.srv import ListParameters
        return sorted(self._call(node, 'list_parameters', ListParameters.Request()).result.names)

    def values(self, node: str, names: list[str]) -> list:
        from rcl_interfaces.srv import GetParameters
        return list(self._call(node, 'get_parameters', GetParameters.Request(names=names)).values)

    def get(self, node: str, name: str):
        from rclpy.parameter import parameter_value_to_python
        (value,) = self.values(node, [name])
        return parameter_value_to_python(value)

    def describe(self, node: str, names: list[str]) -> list:
        from rcl_interfaces.srv import DescribeParameters
        return list(self._call(node, 'describe_parameters', DescribeParameters.Request(names=names)).descriptors)

    def dump(self, node: str) -> str:
        """``ros2 param dump node``."""
        from rclpy.parameter import parameter_value_to_python
        names = self.names(node)
        values = [parameter_value_to_python(v) for v in self.values(node, names)]
        tree: dict = {}
        for name, value in zip(names, values):
            *path, leaf = name.split('.')
            branch = tree
            for part in path:
                branch = branch.setdefault(part, {})
            branch[leaf] = value
        return yaml.dump({node: {'ros__parameters': tree}}, default_flow_style=False)

    def load(self, node: str, path: Path) -> dict[str, tuple[bool, str]]:
        """``ros2 param load node path``: one SetParameters request; each name's result."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import parameter_dict_from_yaml_file
        params = list(parameter_dict_from_yaml_file(str(path), True, target_nodes=[node]).values())
        results = self._call(node, 'set_parameters', SetParameters.Request(parameters=params)).results
        assert len(results) == len(params)
        return {p.name: (r.successful, r.reason) for p, r in zip(params, results)}

    def set(self, node: str, name: str, text: str) -> tuple[bool, str]:
        """``ros2 param set node name text``."""
        from rcl_interfaces.msg import Parameter
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import get_parameter_value
        request = SetParameters.Request(parameters=[Parameter(name=name, value=get_parameter_value(text))])
        (result,) = self._call(node, 'set_parameters', request).results
        return result.successful, result.reason

    def set_atomically(self, node: str, texts: dict[str, str]) -> tuple[bool, str]:
        from rcl_interfaces.msg import Parameter
        from rcl_interfaces.srv import SetParametersAtomically
        from rclpy.parameter import get_parameter_value
        request = SetParametersAtomically.Request(
            parameters=[Parameter(name=n, value=get_parameter_value(t)) for n, t in texts.items()])
        result = self._call(node, 'set_parameters_atomically', request).result
        return result.successful, result.reason


@pytest.fixture
def ros2(probe):
    return Ros2Param(probe)


def read_only_names(ros2: Ros2Param, node: str) -> set[str]:
    names = ros2.names(node)
    return {n for n, d in zip(names, ros2.describe(node, names)) if d.read_only}


def hosm_all(commands: list[list[str]], env: dict[str, str], timeout: float = 120.0, running: int = 4) -> list:
    """Run hosm commands, ``running`` at a time (each mostly waits for discovery; the next starts
    as soon as one ends); their results in order."""
    with ThreadPoolExecutor(max_workers=running) as pool:
        return list(pool.map(lambda command: hosm(*command, env=env, timeout=timeout), commands))


def assert_round_trips(ros2: Ros2Param, nodes: list[str], workdir: Path, env: dict[str, str]) -> dict[str, str]:
    """On each node: dump, load back with each CLI's calls, dump again: nothing changes. The dumps."""
    dumps = {}
    for node in nodes:
        first = ros2.dump(node)
        values = yaml.safe_load(first)[node]['ros__parameters']
        assert values and None not in values.values(), first
        path = workdir / f'{node.strip("/")}.yaml'
        path.write_text(first, encoding='utf-8')
        read_only = read_only_names(ros2, node)
        results = ros2.load(node, path)
        refused = {n: reason for n, (ok, reason) in results.items() if not ok}
        assert set(refused) == read_only and all(READ_ONLY in r for r in refused.values()), refused
        assert set(results) - read_only, f'{node} has no writable parameters to load'
        assert ros2.dump(node) == first
        dumps[node] = first
    wait = ['--timeout', str(ANSWER)]
    mine = dict(zip(nodes, hosm_all([['param', 'dump', node, *wait] for node in nodes], env)))
    for node, result in mine.items():
        assert result.returncode == 0, result.stderr
        assert yaml.safe_load(result.stdout) == yaml.safe_load(dumps[node])
        (workdir / f'{node.strip("/")}_hosm.yaml').write_text(result.stdout, encoding='utf-8')
    loads = hosm_all([['param', 'load', node, str(workdir / f'{node.strip("/")}_hosm.yaml'), *wait]
                      for node in nodes], env)
    for node, loaded in zip(nodes, loads):
        assert loaded.returncode == 0 and 'Loaded' in loaded.stdout, loaded.stderr
        assert ros2.dump(node) == dumps[node]
    return dumps


def assert_starts_from_dump(ros2: Ros2Param, spawn, dump: str, node: str, exe: str, workdir: Path) -> None:
    """A node started with ``--ros-args --params-file`` of a dump (any node name: ``/**``)
    dumps the same values."""
    values = yaml.safe_load(dump)[node]['ros__parameters']
    again = f'{node.strip("/")}_again'
    path = workdir / f'{again}.yaml'
    path.write_text(yaml.dump({'/**': {'ros__parameters': values}}), encoding='utf-8')
    proc = spawn([executable(exe), '--ros-args', '-r', f'__node:={again}', '--params-file', str(path)], again)
    got = yaml.safe_load(ros2.dump(f'/{again}'))[f'/{again}']['ros__parameters']
    assert got == values, proc.stderr[-2000:]


def start_nodes(spawn, nodes: dict[str, list[str]]) -> dict:
    return {name: spawn([executable(exe), '--ros-args', '-r', f'__node:={name}', *args], name)
            for name, (exe, *args) in nodes.items()}


def test_every_plant_model_round_trips(spawn, ros2, ros_env, tmp_path):
    from plant_sim import MODELS
    # start_timeout 0: no plant starts stepping (and ends, with no controller) while it is checked
    nodes = {f'plant_{m}': ['plant', '-p', f'model:={m}', '-p', 'start_timeout:=0.0'] for m in MODELS}
    procs = start_nodes(spawn, nodes)
    dumps = assert_round_trips(ros2, [f'/{name}' for name in nodes], tmp_path, ros_env)
    assert_starts_from_dump(ros2, spawn, dumps['/plant_abs'], '/plant_abs', 'plant', tmp_path)
    assert_clean_stop(list(procs.values()))


def test_every_control_law_round_trips(spawn, ros2, ros_env, tmp_path):
    from hosm_ros.control.controller import LAWS
    nodes = {law: ['controller', '-p', f'algorithm:={law}'] for law in LAWS}
    procs = start_nodes(spawn, nodes)
    dumps = assert_round_trips(ros2, [f'/{law}' for law in nodes], tmp_path, ros_env)
    assert_starts_from_dump(ros2, spawn, dumps['/super_twisting'], '/super_twisting', 'controller', tmp_path)
    assert_clean_stop(list(procs.values()))


def test_scenario_nodes_supervisor_and_recorder_round_trip(spawn, ros2, ros_env, tmp_path):
    """MIMO gains, a mirrored plant (nested ``plant.*`` in a dump), named road levels with a
    schedule, a supervisor with a switch schedule and a recorder (read-only but for nothing)."""
    params = ROOT / 'params'
    schedule = tmp_path / 'schedule.yaml'
    schedule.write_text(yaml.dump({'abs_plant': {'ros__parameters': {
        'road_times': [0.5, 1.0], 'road_values': ['wet_asphalt', 'snow'], 'initial_state': [64.0, 64.0, 0.0, 0.0],
        'start_timeout': 0.0, 'required_subscribers': 99}}}))   # it never starts: dumps stay the same
    nodes = {
        'controller': ['controller', '--params-file', str(params / 'khan_tanks_benchmark.yaml')],
        'abs_plant': ['abs_plant', '--params-file', str(params / 'abs_plant.yaml'), '--params-file', str(schedule)],
        'supervisor': ['supervisor', '-p', 'controllers:=[khan, pid]', '-p', 'schedule_times:=[1.5]',
                       '-p', 'schedule_controllers:=[pid]', '-p', 'start_timeout:=0.0'],
        'recorder': ['recorder', '-p', f'output:={tmp_path / "bag"}', '-p', 'topics:=[/no_such_topic]'],
    }
    procs = start_nodes(spawn, nodes)
    dumps = {name.strip('/'): dump for name, dump in
             assert_round_trips(ros2, [f'/{name}' for name in nodes], tmp_path, ros_env).items()}
    controller = yaml.safe_load(dumps['controller'])['/controller']['ros__parameters']
    assert controller['lam'] == [35.0, 25.0] and isinstance(controller['plant'], dict), controller
    plant = yaml.safe_load(dumps['abs_plant'])['/abs_plant']['ros__parameters']
    assert plant['road_values'] == ['wet_asphalt', 'snow'] and plant['initial_state'] == [64.0, 64.0, 0.0, 0.0]
    assert plant['dt'] == 0.0001
    for name, exe in (('controller', 'controller'), ('supervisor', 'supervisor')):
        assert_starts_from_dump(ros2, spawn, dumps[name], f'/{name}', exe, tmp_path)
    assert_clean_stop(list(procs.values()))


# -- a running loop -------------------------------------------------------------------------

@pytest.fixture
def loop(spawn, probe):
    """A motor plant and a Khan controller in lockstep, running until stopped."""
    from hosm_msgs.msg import ControllerStatus, PlantState
    plant = spawn([executable('motor_plant')], 'plant')
    controller = spawn([executable('controller'), '--ros-args', '-p', 'use_sim_time:=true'], 'controller')
    states = probe.collect(PlantState, '/plant/state')
    statuses = probe.collect(ControllerStatus, '/controller/status')
    probe.spin_until(lambda: len(statuses) > 50, 60, 'the loop to run')
    return plant, controller, states, statuses


@pytest.fixture
def realtime_loop(spawn, probe):
    """The loop with the plant in real time: sim time never runs ahead of the wall clock, so a
    change scheduled some wall seconds ahead is surely set before it is due."""
    from hosm_msgs.msg import ControllerStatus, PlantState
    plant = spawn([executable('motor_plant'), '--ros-args', '-p', 'mode:=realtime'], 'plant')
    controller = spawn([executable('controller'), '--ros-args', '-p', 'use_sim_time:=true'], 'controller')
    states = probe.collect(PlantState, '/plant/state')
    statuses = probe.collect(ControllerStatus, '/controller/status')
    probe.spin_until(lambda: len(statuses) > 50, 60, 'the loop to run')
    return plant, controller, states, statuses


def stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_scalars_and_arrays_on_a_single_channel_controller(loop, probe, ros2):
    plant, controller, states, statuses = loop
    assert ros2.set('/controller', 'reference', '2.95') == (True, '')
    assert ros2.get('/controller', 'reference') == 2.95
    probe.spin_until(lambda: statuses[-1].reference[0] == 2.95, 30, 'the new reference in a status')
    assert ros2.set('/controller', 'lam', '1') == (True, '')          # an integer, as users type it
    assert ros2.get('/controller', 'lam') == 1.0
    (d,) = ros2.describe('/controller', ['lam'])
    assert d.dynamic_typing and d.type == 3 and 'one per channel' in d.additional_constraints
    assert ros2.set('/controller', 'lam', '[0.35]') == (True, '')
    assert ros2.get('/controller', 'lam') == [0.35]
    ok, reason = ros2.set('/controller', 'lam', '[0.35, 0.4]')
    assert not ok and 'one value or one per channel (1)' in reason
    ok, reason = ros2.set('/controller', 'lam', 'strong')
    assert not ok and 'lam must be a number or a list of numbers' in reason
    (d,) = ros2.describe('/controller', ['lam'])
    assert d.type == 8, 'the described type is the value\'s, not the refused one\'s'
    assert ros2.get('/controller', 'lam') == [0.35]
    # an optional limit: set, then cleared with an ordinary set of []. Each goes with a new
    # reference in one atomic set, so that the statuses show from which step it is in force.
    assert ros2.set_atomically('/controller', {'u_max': '0.05', 'reference': '3.0'}) == (True, '')
    probe.spin_until(lambda: sum(s.reference[0] == 3.0 for s in statuses) > 200, 30, 'steps under the limit')
    limited = [s for s in statuses if s.reference[0] == 3.0]
    assert max(s.command[0] for s in limited) <= 0.05 + 1e-12
    assert ros2.set('/controller', 'u_max', '[]') == (True, '')
    assert ros2.get('/controller', 'u_max') == []
    assert ros2.set('/controller', 'reference', '5.0') == (True, '')   # up: u = +lam = 0.35 on the way
    probe.spin_until(lambda: any(s.reference[0] == 5.0 and s.command[0] > 0.05 for s in statuses),
                     30, 'a command above the cleared limit')
    # a statically typed double takes an integer; a wrong type or range is refused with the schema's reason
    assert ros2.set('/motor_plant', 'duration', '0') == (True, '')
    ok, reason = ros2.set('/motor_plant', 'duration', 'soon')
    assert not ok and "duration must be a number, not 'soon'" in reason
    ok, reason = ros2.set('/controller', 'lam', '1e308')
    assert not ok and 'lam must be <= 1e+06' in reason
    for proc in (controller, plant):
        assert_clean_exit(proc, proc.stop())


def test_a_mimo_controller_takes_arrays_and_one_value_for_every_channel(spawn, ros2):
    spawn([executable('controller'), '--ros-args', '--params-file',
           str(ROOT / 'params' / 'khan_tanks_benchmark.yaml')], 'controller')
    assert ros2.get('/controller', 'lam') == [35.0, 25.0]
    assert ros2.set('/controller', 'lam', '[36, 26]') == (True, '')
    assert ros2.get('/controller', 'lam') == [36.0, 26.0]
    assert ros2.set('/controller', 'k', '21') == (True, '')            # one value for both channels
    assert ros2.get('/controller', 'k') == 21.0
    ok, reason = ros2.set('/controller', 'lam', '3.0')                  # below u0 = [4, 5] on both
    assert not ok and 'channel h1: lam > u0' in reason
    ok, reason = ros2.set('/controller', 'reference', '[1.0, 1.0, 1.0]')
    assert not ok and 'reference has one entry per tracked_outputs entry' in reason
    assert ros2.get('/controller', 'reference') == [1.0, 1.0]


def test_a_disturbance_schedule_set_in_one_request_takes_effect_at_one_step(realtime_loop, probe, ros2, tmp_path):
    plant, controller, states, statuses = realtime_loop
    # one name alone is checked against the others in force: refused, with the reason
    ok, reason = ros2.set('/motor_plant', 'load_torque_times', '[1.0]')
    assert not ok and 'load_torque_values has one entry per load_torque_times entry' in reason
    at = math.ceil(stamp(states[-1])) + 5.0                            # at least 5 s of wall time ahead
    schedule = tmp_path / 'schedule.yaml'
    schedule.write_text(yaml.dump({'motor_plant': {'ros__parameters': {
        'load_torque_times': [at], 'load_torque_values': [30.0]}}}))
    results = ros2.load('/motor_plant', schedule)                       # one SetParameters request
    assert results == {'load_torque_times': (True, ''), 'load_torque_values': (True, '')}
    probe.spin_until(lambda: stamp(states[-1]) > at + 0.1, 60, 'the run past the scheduled time')
    index = list(states[-1].disturbance_names).index('load_torque')
    change = round(at / ros2.get('/motor_plant', 'dt'))
    # a state's disturbance is the one held over the period that ended at it
    before = {s.disturbance[index] for s in states if s.step <= change}
    after = {s.disturbance[index] for s in states if s.step > change}
    assert before == {0.0} and after == {30.0}, 'from the scheduled step on, not before'
    for proc in (controller, plant):
        assert_clean_exit(proc, proc.stop())


def test_a_reference_schedule_with_one_hosm_command(realtime_loop, probe, ros_env):
    plant, controller, states, statuses = realtime_loop
    at = math.ceil(stamp(statuses[-1])) + 10.0                         # at least 10 s of wall time ahead
    result = probe.run([executable('hosm'), 'param', 'set', '/controller', 'reference_times', f'[{at}]',
                        'reference_values', '[1.5]'], ros_env)
    assert result.returncode == 0 and 'Set parameters reference_times, reference_values successful' \
        in result.stdout, result.stderr
    probe.spin_until(lambda: stamp(statuses[-1]) > at + 0.1, 60, 'the run past the scheduled time')
    refs = {round(stamp(s) * 1000) >= round(at * 1000): set() for s in statuses}
    for s in statuses:
        refs[round(stamp(s) * 1000) >= round(at * 1000)].add(s.reference[0])
    assert refs == {False: {0.0}, True: {1.5}}
    # several names refused as one: nothing changes
    result = probe.run([executable('hosm'), 'param', 'set', '/controller', 'reference_times', '[1.0, 2.0]',
                        'reference_values', '[1.5]'], ros_env)
    assert result.returncode == 1 and 'none set' in result.stderr and 'Traceback' not in result.stderr
    assert hosm('param', 'get', '/controller', 'reference_times', env=ros_env).stdout.strip() == \
        f'Double values are: [{at}]'
    for proc in (controller, plant):
        assert_clean_exit(proc, proc.stop())


def test_a_file_is_applied_whole_or_not_at_all(loop, probe, ros2, ros_env, tmp_path):
    plant, controller, states, statuses = loop
    consistent = tmp_path / 'consistent.yaml'
    consistent.write_text('controller:\n  ros__parameters:\n    u0: [0.5]\n    lam: [0.7]\n')
    assert ros2.load('/controller', consistent) == {'u0': (True, ''), 'lam': (True, '')}
    assert (ros2.get('/controller', 'u0'), ros2.get('/controller', 'lam')) == ([0.5], [0.7])
    half = tmp_path / 'half.yaml'
    half.write_text('controller:\n  ros__parameters:\n    k: 0.5\n    lam: 0.1\n    algorithm: khan\n')
    results = ros2.load('/controller', half)
    assert not any(ok for ok, _ in results.values()), results
    assert 'lam > u0' in results['lam'][1] and 'lam > u0' in results['k'][1]
    assert READ_ONLY in results['algorithm'][1]
    assert (ros2.get('/controller', 'k'), ros2.get('/controller', 'lam')) == ([0.41], [0.7])
    mine = probe.run([executable('hosm'), 'param', 'load', '/controller', str(half)], ros_env)
    assert mine.returncode == 1 and 'nothing set' in mine.stderr and 'lam > u0' in mine.stderr, mine.stderr
    assert ros2.get('/controller', 'k') == [0.41]
    typo = tmp_path / 'typo.yaml'
    typo.write_text('controller:\n  ros__parameters:\n    k: 0.5\n    lamda: 0.8\n')
    results = ros2.load('/controller', typo)
    assert results['k'][0] is False and 'lamda is not declared by /controller (did you mean lam?)' in results['k'][1]
    assert ros2.get('/controller', 'k') == [0.41]
    ok, reason = ros2.set_atomically('/controller', {'u0': '0.9', 'lam': '1.2'})
    assert ok, reason
    for proc in (controller, plant):
        assert_clean_exit(proc, proc.stop())


def test_the_standard_services_answer_as_rclpy_does(spawn, ros2):
    from rcl_interfaces.srv import GetParameters
    spawn([executable('controller')], 'controller')
    names = ros2.names('/controller')
    assert {'lam', 'u0', 'algorithm', 'use_sim_time'} <= set(names)
    empty = ros2._call('/controller', 'get_parameters', GetParameters.Request(names=[]))
    assert list(empty.values) == []
    assert ros2.values('/controller', ['lam', 'no_such']) == []      # rclpy: nothing for an unknown name
    assert ros2.describe('/controller', ['lam', 'no_such']) == []
    assert len(ros2.values('/controller', names)) == len(names)      # every parameter has a value
    ok, reason = ros2.set_atomically('/controller', {'u0': '0.5', 'lamda': '0.7'})
    assert not ok and 'lamda' in reason
    assert ros2.get('/controller', 'u0') == [0.21]


def test_hosm_param_errors_are_one_line_with_an_exit_code(spawn, ros_env, tmp_path):
    missing = hosm('param', 'load', '/controller', str(tmp_path / 'none.yaml'), '--timeout', '1', env=ros_env)
    assert missing.returncode == 1 and missing.stderr.strip() == f'cannot read {tmp_path / "none.yaml"}: ' \
        'No such file or directory'
    broken = tmp_path / 'broken.yaml'
    broken.write_text('controller:\n  ros__parameters:\n    u0: [0.5\n')
    bad = hosm('param', 'load', '/controller', str(broken), '--timeout', '1', env=ros_env)
    assert bad.returncode == 1 and 'is not YAML' in bad.stderr
    odd = hosm('param', 'set', '/controller', 'u0', '0.5', 'lam', '--timeout', '1', env=ros_env)
    assert odd.returncode == 2 and "'lam' has no value" in odd.stderr
    absent = hosm('param', 'get', '/nobody', 'x', '--timeout', '1', env=ros_env)
    assert absent.returncode == 1 and 'node /nobody not found' in absent.stderr
    spawn([executable('controller')], 'controller')
    typo = hosm('param', 'set', '/controller', 'lamda', '0.5', '--timeout', str(ANSWER), env=ros_env)
    assert typo.returncode == 1 and 'lamda is not declared by /controller (did you mean lam?)' in typo.stderr
    unknown = hosm('param', 'describe', '/controller', 'lamda', '--timeout', str(ANSWER), env=ros_env)
    assert unknown.returncode == 1 and 'lamda is not declared' in unknown.stderr
    wrong = hosm('param', 'set', '/controller', 'start_timeout', 'later', '--timeout', str(ANSWER), env=ros_env)
    assert wrong.returncode == 1 and "'later' is not a double value" in wrong.stderr
    other = tmp_path / 'other.yaml'
    other.write_text('controller:\n  ros__parameters:\n    algorithm: pid\n    k: 0.5\n')
    refused = hosm('param', 'load', '/controller', str(other), '--timeout', str(ANSWER), env=ros_env)
    assert refused.returncode == 1 and "algorithm is read-only ('khan' on the node, 'pid' in the file)" \
        in refused.stderr
    for result in (missing, bad, odd, absent, typo, unknown, wrong, refused):
        said = [line for line in result.stderr.splitlines() if line.strip() and 'RTPS_' not in line]  # DDS's own
        assert 'Traceback' not in result.stderr and len(said) == 1, result.stderr
    got = hosm('param', 'get', '/controller', 'k', '--timeout', str(ANSWER), env=ros_env)
    assert got.stdout.strip() == 'Double values are: [0.41]'
