"""Scenario files are checked before anything starts."""

import re
from pathlib import Path

import pytest

from hosm_ros import scenario

ROOT = Path(__file__).resolve().parents[2]
PARAMS = ROOT / 'params'


def test_the_default_scenario_loads():
    scn = scenario.load(scenario.find('motor_position', PARAMS), PARAMS)
    assert scn.mode == 'lockstep' and scn.duration > 0
    assert scn.plant.executable == 'motor_plant'
    assert [c.name for c in scn.controllers] == ['controller']
    everything = lambda topic: True  # noqa: E731
    run = scn.node_parameters(scn.plant, everything, True)
    assert run['required_subscribers'] == 2          # the controller and the recorder
    assert run['required_readers'] == ['controller', 'recorder']
    assert run['required_signal_readers'] == ['recorder']
    assert run['required_clock_subscribers'] == 1    # the recorder (no node of the suite uses sim time)
    assert scn.node_parameters(scn.controllers[0], everything, True) == {
        'required_subscribers': 2, 'required_readers': ['motor_plant', 'recorder'],
        'required_status_subscribers': 1}
    only_plant = lambda topic: topic.startswith('/plant/')  # noqa: E731
    assert scn.node_parameters(scn.controllers[0], only_plant, True)['required_status_subscribers'] == 0
    unrecorded = scn.node_parameters(scn.plant)
    assert unrecorded['required_subscribers'] == 1 and unrecorded['required_readers'] == ['controller']


def test_a_supervised_run_names_every_reader_of_each_start():
    scn = scenario.load(scenario.find('motor_switching', PARAMS), PARAMS)
    everything = lambda topic: True  # noqa: E731
    names = [c.name for c in scn.controllers]
    assert scn.node_parameters(scn.plant, everything)['required_readers'] == [*names, 'supervisor', 'recorder']
    assert scn.node_parameters(scn.supervisor, everything)['required_readers'] == [scn.plant.name, 'recorder']
    for c in scn.controllers:
        run = scn.node_parameters(c, everything)
        assert run['required_readers'] == ['supervisor', 'recorder'] and run['supervised']
        assert len(run['required_readers']) == run['required_subscribers']


def test_parameter_files_are_merged_for_the_node():
    scn = scenario.load(scenario.find('motor_position', PARAMS), PARAMS)
    gains = scn.controllers[0].file_parameters()
    assert gains['u0'] == [0.21] and gains['lam'] == [0.294] and gains['algorithm'] == 'khan'
    assert scn.plant.file_parameters()['mode'] == 'lockstep'


def test_every_parameter_file_is_a_ros2_parameter_file():
    import yaml
    for path in PARAMS.glob('*.yaml'):
        data = yaml.safe_load(path.read_text())
        assert len(data) == 1, path
        (node,) = data
        assert isinstance(data[node]['ros__parameters'], dict), path


PLANT = '{executable: motor_plant, params_files: [motor_plant.yaml]}'


@pytest.mark.parametrize(('text', 'key', 'reason'), [
    ('scenario: {duration: 0, nodes: []}', 'duration', 'finite number of seconds > 0, not 0'),
    ('scenario: {duration: .inf, nodes: []}', 'duration', 'finite number of seconds > 0, not inf'),
    ('scenario: {duration: -.inf, nodes: []}', 'duration', 'finite'),
    ('scenario: {duration: .nan, nodes: []}', 'duration', 'finite'),
    ('scenario: {duration: true, nodes: []}', 'duration', 'not True'),
    ('scenario: {duration: "6", nodes: []}', 'duration', "not '6'"),
    ('scenario: {nodes: []}', 'duration', 'not None'),
    ('scenario: {duration: 1, mode: fast, nodes: []}', 'mode', 'must be lockstep or realtime'),
    ('scenario: {duration: 1, durration: 2, nodes: []}', 'durration', 'unknown key (did you mean duration?)'),
    ('scenario: {duration: 1, colour: red, nodes: []}', 'colour', 'unknown key (the keys are name, description'),
    ('scenario: {duration: 1}\nextra: 1', 'extra', 'unknown key'),
    ('scenario: {duration: 1, nodes: [{executable: controller}]}', 'nodes', 'exactly one plant'),
    (f'scenario: {{duration: 1, nodes: [{PLANT}, {{executable: plant, name: p2}}]}}', 'nodes', 'exactly one plant'),
    (f'scenario: {{duration: 1, nodes: [{PLANT}, {{executable: controller}}, {{executable: controller}}]}}',
     'nodes', 'unique'),
    (f'scenario: {{duration: 1, nodes: [{PLANT}, {{executable: controller, name: a}}, '
     '{executable: controller, name: b}]}', 'nodes', 'several controllers need a supervisor'),
    ('scenario: {duration: 1, nodes: [motor_plant]}', r'nodes\[0\]', 'a node entry is a mapping'),
    ('scenario: {duration: 1, nodes: {executable: motor_plant}}', 'nodes', 'must be a list'),
    ('scenario: {duration: 1, nodes: [{executable: motor_plant, param_files: [motor_plant.yaml]}]}',
     r'nodes\[0\]\.param_files', 'unknown key (did you mean params_files?)'),
    ('scenario: {duration: 1, nodes: [{executable: motor_plant, params_files: [nope.yaml]}]}',
     r'nodes\[0\]\.params_files\[0\]', 'nope.yaml not found'),
    ('scenario: {duration: 1, nodes: [{executable: motor_plant, params_files: motor_plant.yaml}]}',
     r'nodes\[0\]\.params_files', 'must be a list'),
    ('scenario: {duration: 1, nodes: [{executable: motor_plant, params_files: [../../etc/passwd]}]}',
     r'nodes\[0\]\.params_files\[0\]', "outside the package's params folder"),
    ('scenario: {duration: 1, nodes: [{executable: motor_plant, params_files: [examples/../motor_plant.yaml]}]}',
     r'nodes\[0\]\.params_files\[0\]', 'without ..'),
    ('scenario: {duration: 1, nodes: [{executable: motor_plant, params_files: [/etc/hostname]}]}',
     r'nodes\[0\]\.params_files\[0\]', 'outside'),
    ('scenario: {duration: 1, nodes: [{executable: motor_plant, params_files: [7]}]}',
     r'nodes\[0\]\.params_files\[0\]', 'relative to'),
    (f'scenario: {{duration: 1, nodes: [{PLANT}, {{executable: controller, name: 2nd}}]}}',
     r'nodes\[1\]\.name', "'2nd' is not a valid ROS node name"),
    (f'scenario: {{duration: 1, nodes: [{PLANT}, {{executable: controller, name: my-ctl}}]}}',
     r'nodes\[1\]\.name', 'not a valid ROS node name'),
    (f'scenario: {{duration: 1, nodes: [{PLANT}, {{executable: controller, name: "a/b"}}]}}',
     r'nodes\[1\]\.name', 'not a valid ROS node name'),
    (f'scenario: {{duration: 1, nodes: [{PLANT}, {{executable: controller, name: ""}}]}}',
     r'nodes\[1\]\.name', 'not a valid ROS node name'),
    ('scenario: {duration: 1, nodes: [{executable: my-plant, role: plant}]}',
     r'nodes\[0\]\.executable', 'give the node a valid name'),
    (f'scenario: {{duration: 1, nodes: [{PLANT}, {{executable: controller, name: recorder}}]}}',
     r'nodes\[1\]\.name', 'recorder hosm launch starts'),
    (f'scenario: {{duration: 1, nodes: [{PLANT}, {{executable: controller, role: boss}}]}}',
     r'nodes\[1\]\.role', 'must be one of plant, controller'),
    (f'scenario: {{duration: 1, nodes: [{PLANT}, {{executable: controller, parameters: [u0]}}]}}',
     r'nodes\[1\]\.parameters', 'must be a mapping'),
    (f'scenario: {{name: ../../escape, duration: 1, nodes: [{PLANT}]}}', 'name', 'cannot name a bag folder'),
    (f'scenario: {{name: a/b, duration: 1, nodes: [{PLANT}]}}', 'name', 'no path separator'),
    (f'scenario: {{name: .hidden, duration: 1, nodes: [{PLANT}]}}', 'name', 'cannot name a bag folder'),
    (f'scenario: {{name: "", duration: 1, nodes: [{PLANT}]}}', 'name', 'cannot name a bag folder'),
    (f'scenario: {{name: 42, duration: 1, nodes: [{PLANT}]}}', 'name', 'cannot name a bag folder'),
    (f'scenario: {{duration: 1, record: {{storage: rosbag1}}, nodes: [{PLANT}]}}', r'record\.storage',
     'must be one of mcap, sqlite3'),
    (f'scenario: {{duration: 1, record: {{compression: lz4}}, nodes: [{PLANT}]}}', r'record\.compression',
     'must be one of none, zstd'),
    (f'scenario: {{duration: 1, record: {{topic: [/a]}}, nodes: [{PLANT}]}}', r'record\.topic',
     'did you mean topics'),
    (f'scenario: {{duration: 1, record: {{topics: /plant/state}}, nodes: [{PLANT}]}}', r'record\.topics',
     'must be a list'),
    (f'scenario: {{duration: 1, record: [mcap], nodes: [{PLANT}]}}', 'record', 'must be a mapping'),
])
def test_bad_scenarios_are_refused_on_one_line_naming_the_key(tmp_path, text, key, reason):
    path = tmp_path / 's.yaml'
    path.write_text(text)
    with pytest.raises(scenario.ScenarioError) as refused:
        scenario.load(path, PARAMS)
    message = str(refused.value)
    prefix = f'scenario {path}: '
    assert '\n' not in message and message.startswith(prefix), message
    named, _, problem = message.removeprefix(prefix).partition(': ')
    assert re.fullmatch(key, named), message
    assert reason in problem, message


@pytest.mark.parametrize(('text', 'reason'), [
    ('nodes: []', 'top-level "scenario:"'),
    ('scenario: [1, 2]', 'top-level "scenario:"'),
    ('scenario: {duration: 1\n  nodes: [', 'cannot read it'),
])
def test_malformed_files_are_refused_on_one_line(tmp_path, text, reason):
    path = tmp_path / 's.yaml'
    path.write_text(text)
    with pytest.raises(scenario.ScenarioError, match=reason) as refused:
        scenario.load(path, PARAMS)
    assert '\n' not in str(refused.value) and str(refused.value).startswith(f'scenario {path}: ')


def test_a_file_name_that_escapes_the_bag_folder_is_refused(tmp_path):
    """With no name:, the file's stem names the bags; one with a space or a leading dot is refused."""
    path = tmp_path / '.hidden.yaml'
    path.write_text(f'scenario: {{duration: 1, nodes: [{PLANT}]}}')
    with pytest.raises(scenario.ScenarioError, match=r": name: '.hidden' \(the file's name"):
        scenario.load(path, PARAMS)
    fine = tmp_path / 'my-run.v2.yaml'
    fine.write_text(f'scenario: {{duration: 1, nodes: [{PLANT}]}}')
    assert scenario.load(fine, PARAMS).name == 'my-run.v2'


def _params_copy(tmp_path: Path) -> Path:
    folder = tmp_path / 'params'
    folder.mkdir()
    (folder / 'motor_plant.yaml').write_text((PARAMS / 'motor_plant.yaml').read_text())
    return folder


def test_a_parameter_file_linked_outside_the_params_folder_is_refused(tmp_path):
    params = _params_copy(tmp_path)
    secret = tmp_path / 'elsewhere' / 'secret.yaml'
    secret.parent.mkdir()
    secret.write_text('motor_plant: {ros__parameters: {dt: 0.5}}')
    (params / 'linked.yaml').symlink_to(secret)
    (params / 'elsewhere').symlink_to(secret.parent, target_is_directory=True)
    for name in ('linked.yaml', 'elsewhere/secret.yaml'):
        path = tmp_path / f'{name.replace("/", "_")}.yaml'
        path.write_text(f'scenario: {{duration: 1, nodes: [{{executable: motor_plant, params_files: [{name}]}}]}}')
        with pytest.raises(scenario.ScenarioError, match=rf'params_files\[0\]: {name} is a link to .*secret.yaml, '
                                                         'outside the package'):
            scenario.load(path, params)


def test_a_parameter_file_linked_inside_the_params_folder_is_taken(tmp_path):
    """Links within the folder, and into the source tree's params/ (colcon --symlink-install), are fine."""
    params = _params_copy(tmp_path)
    (params / 'alias.yaml').symlink_to(params / 'motor_plant.yaml')
    (params / 'source.yaml').symlink_to(PARAMS / 'khan_motor_position.yaml')
    path = tmp_path / 'ok.yaml'
    path.write_text('scenario: {duration: 1, nodes: [{executable: motor_plant, params_files: [alias.yaml]},'
                    ' {executable: controller, params_files: [source.yaml]}]}')
    scn = scenario.load(path, params)
    assert scn.plant.file_parameters()['mode'] == 'lockstep'
    assert scn.controllers[0].file_parameters()['algorithm'] == 'khan'


def test_every_shipped_scenario_passes_the_checks():
    """The keys the checks allow cover what the shipped files use (each is loaded, none refused)."""
    import yaml
    for path in sorted((PARAMS / 'scenarios').glob('*.yaml')):
        scn = scenario.load(path, PARAMS)
        raw = yaml.safe_load(path.read_text())['scenario']
        assert scn.name == raw['name'] and scn.duration == float(raw['duration']), path
        assert len(scn.nodes) == len(raw['nodes']), path


def test_unknown_scenario_lists_the_available_ones():
    with pytest.raises(scenario.ScenarioError, match='motor_position'):
        scenario.find('nope', PARAMS)


@pytest.mark.parametrize(('entries', 'line'), [
    ('name: ../../escape\n  duration: 1', ": name: '../../escape' cannot name a bag folder"),
    ('duration: .inf', ': duration: must be a finite number of seconds > 0, not inf'),
    ('duration: 1\n  nodes: [{executable: motor_plant, params_files: [../../../etc/passwd]}]',
     ": nodes[0].params_files[0]: ../../../etc/passwd is outside the package's params folder"),
    ('duration: 1\n  nodes: [{executable: motor_plant}, {executable: controller, name: 2nd}]',
     ": nodes[1].name: '2nd' is not a valid ROS node name"),
])
def test_hosm_launch_refuses_a_bad_scenario_with_one_line_and_exit_1(tmp_path, entries, line):
    """Through the real command: nothing starts, no bag folder is made, no traceback; a user
    error exits 1 with ``hosm launch: error: ...`` (ros2cli's convention, see hosm --help)."""
    import os

    from conftest import hosm
    path = tmp_path / 'bad.yaml'
    nodes = '' if 'nodes:' in entries else '\n  nodes: [{executable: motor_plant}]'
    path.write_text(f'scenario:\n  {entries}{nodes}\n')
    result = hosm('launch', str(path), '--bag-dir', str(tmp_path / 'bags'), env=dict(os.environ))
    assert result.returncode == 1, result.stdout + result.stderr
    assert result.stderr.startswith(f'hosm launch: error: scenario {path}{line}'), result.stderr
    assert result.stderr.count('\n') == 1 and not result.stdout, result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bad.yaml']      # no bags/ folder
    assert not list(tmp_path.parent.glob('escape_*'))                      # nor one where ../../ leads
