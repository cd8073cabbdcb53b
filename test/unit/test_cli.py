"""The ``hosm`` command line at the parser level, without ROS: arguments, errors, close matches."""

from __future__ import annotations

import argparse
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

from hosm_ros import scenario as scenario_mod
from hosm_ros.cli import errors, launch, main, overrides
from hosm_ros.environment import ros_distro

PARAMS = Path(__file__).resolve().parents[2] / 'params'


def parse(*argv: str) -> argparse.Namespace:
    return main.build_parser().parse_args(list(argv))


def usage_error(capsys, *argv: str) -> str:
    """argparse's exit 2 for ``argv``, and the last line it printed."""
    with pytest.raises(SystemExit) as stop:
        parse(*argv)
    assert stop.value.code == errors.USAGE_ERROR
    return capsys.readouterr().err.strip().splitlines()[-1]


def test_close_matches_find_typos_and_parts_but_not_strangers():
    names = ['motor_position', 'motor_position_pid', 'motor_speed', 'tanks_rig_leak', 'abs_stop']
    assert errors.close_matches('motor_postion', names)[0] == 'motor_position'
    assert errors.close_matches('uo', ['u0', 'lam', 'k']) == ['u0']
    assert errors.close_matches('speed', names) == ['motor_speed']
    assert errors.close_matches('zzzz', names) == []
    assert len(errors.close_matches('motor', names)) == 3                 # at most n
    assert errors.did_you_mean('zzzz', names) == ''
    assert errors.did_you_mean('abs_stp', names) == " (did you mean 'abs_stop'?)"


def test_a_cli_error_is_one_line_with_the_verb():
    error = errors.CliError('bag info', 'no bag at /x\nsecond line')
    assert error.line() == 'hosm bag info: error: no bag at /x second line'
    assert error.code == errors.USER_ERROR == 1
    line = errors.unknown('executable', 'motr', ['motor_plant', 'controller'], ' in package hosm_ros')
    assert line == "no executable 'motr' in package hosm_ros (did you mean 'motor_plant'?); " \
                   'available: controller, motor_plant'


def test_run_takes_the_arguments_of_ros2_run_with_an_optional_package():
    args = parse('run', 'motor_plant', '--ros-args', '-p', 'dt:=0.001')
    assert (args.package_name, args.executable_name, args.argv) == (None, 'motor_plant', ['--ros-args', '-p', 'dt:=0.001'])
    args = parse('run', '--prefix', 'gdb --args', 'hosm_ros', 'controller', '-h', '--version')
    assert (args.prefix, args.package_name, args.executable_name) == ('gdb --args', 'hosm_ros', 'controller')
    assert args.argv == ['-h', '--version']        # the executable's, not hosm's


def test_run_and_launch_without_their_arguments_are_usage_errors(capsys):
    assert usage_error(capsys, 'run') == 'hosm run: error: the following arguments are required: executable_name'
    assert usage_error(capsys, 'bag', 'info') == 'hosm bag info: error: the following arguments are required: bag'
    assert usage_error(capsys, 'launch', 'motor_position', '--mode', 'fast').startswith(
        "hosm launch: error: argument --mode: invalid choice: 'fast'")


def every_parser(parser: argparse.ArgumentParser):
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                yield from every_parser(sub)


def test_every_verb_and_sub_verb_has_help_and_bag_paths_complete_as_bags():
    progs = {p.prog for p in every_parser(main.build_parser())}
    assert {'hosm', 'hosm run', 'hosm launch', 'hosm scenarios', 'hosm bag info', 'hosm bag compare',
            'hosm param set', 'hosm param load'} <= progs
    for parser in every_parser(main.build_parser()):
        assert any(a.option_strings == ['-h', '--help'] for a in parser._actions), parser.prog
        text = parser.format_help()
        assert text.startswith(f'usage: {parser.prog}'), parser.prog
        for action in parser._actions:
            if action.dest in ('bag', 'bag_a', 'bag_b') and not action.option_strings:
                assert action.completer.allowednames == ['mcap'] and action.completer.directories


def test_version_names_the_package_version_and_the_ros_distro():
    text = main.version_text()
    assert text.startswith(f"hosm {metadata.version('hosm_ros')} (ROS 2 ")
    assert ros_distro() in text and ros_distro() != 'unknown'


def test_the_epilog_documents_the_exit_codes():
    text = main.build_parser().format_help()
    for line in ('1    a user error', '2    a usage error', '130  stopped by SIGINT', 'register-python-argcomplete hosm'):
        assert line in text


def test_a_mistyped_scenario_gives_close_matches_not_every_name():
    with pytest.raises(errors.CliError) as error:
        launch.find_scenario('motor_postion', PARAMS)
    line = error.value.line()
    assert line.startswith("hosm launch: error: no scenario 'motor_postion' (did you mean 'motor_position'")
    assert 'tanks_rig_leak' not in line and line.endswith('hosm launch --list lists them')
    with pytest.raises(errors.CliError, match='no scenario file nowhere/x.yaml'):
        launch.find_scenario('nowhere/x.yaml', PARAMS)
    assert launch.find_scenario('motor_position', PARAMS) == PARAMS / 'scenarios' / 'motor_position.yaml'


def test_a_scenario_row_is_its_name_model_and_first_sentence():
    path = PARAMS / 'scenarios' / 'example_jet_aircraft.yaml'
    name, model, description = launch.scenario_row(path, PARAMS)
    assert (name, model) == ('example_jet_aircraft', 'jet_aircraft')
    assert description.startswith('The jet aircraft (eq. 5.41)') and '\n' not in description
    assert launch.scenario_row(PARAMS / 'scenarios' / 'tanks_rig_leak.yaml', PARAMS)[1] == 'tanks_rig'
    long = launch._first_sentence('word ' * 100)
    assert len(long) <= 110 and long.endswith('...')


@pytest.mark.parametrize(('item', 'says'), [
    ('controller', 'takes NODE:NAME=VALUE'),
    ('controller:u0', 'takes NODE:NAME=VALUE'),
    (':u0=1', 'takes NODE:NAME=VALUE'),
    ('controller:run_id=x', 'cannot give run_id'),
    ('controller:u0=[1, 2', 'the value is not YAML'),
])
def test_a_malformed_set_is_refused(item, says):
    with pytest.raises(overrides.OverrideError, match=says):
        overrides.parse([item])


def test_set_values_are_yaml():
    assert overrides.parse(['controller:u0=0.3', 'controller:reference_values=[1, 2]', 'recorder:topics=[/a]']) == {
        'controller': {'u0': 0.3, 'reference_values': [1, 2]}, 'recorder': {'topics': ['/a']}}


def test_nothing_after_the_equals_sign_is_the_empty_string():
    assert overrides.parse(['supervisor:fallback_controller=', "khan:form=''", 'recorder:output= ']) == {
        'supervisor': {'fallback_controller': ''}, 'khan': {'form': ''}, 'recorder': {'output': ''}}
    assert overrides.parse(['supervisor:fallback_controller=null']) == {'supervisor': {'fallback_controller': None}}


def load(name: str) -> scenario_mod.Scenario:
    return scenario_mod.load(PARAMS / 'scenarios' / f'{name}.yaml', PARAMS)


def test_set_names_are_checked_against_the_nodes_schemas():
    scn = load('motor_position')
    known = overrides.parse(['controller:u0=0.3', 'controller:plant.a12=1.9', 'controller:use_sim_time=true',
                             'motor_plant:dt=0.002', 'motor_plant:load_torque=1', 'motor_plant:deg_offset=0',
                             'recorder:topics=[/plant/state]', 'motor_plant:qos_overrides./clock.publisher.depth=5'])
    overrides.check(scn, known, recording=True)
    with pytest.raises(overrides.OverrideError, match=r"no parameter 'uo' \(did you mean 'u0'\?\)"):
        overrides.check(scn, {'controller': {'uo': 1}}, recording=True)
    with pytest.raises(overrides.OverrideError, match=r"no parameter 'a12'"):
        overrides.check(scn, {'controller': {'a12': 1}}, recording=True)     # the plant's; the controller has plant.a12
    with pytest.raises(overrides.OverrideError, match=r"names no node of scenario motor_position: 'controler' "
                                                      r"\(did you mean 'controller'"):
        overrides.check(scn, {'controler': {'u0': 1}}, recording=True)
    with pytest.raises(overrides.OverrideError, match="'recorder'"):
        overrides.check(scn, {'recorder': {'topics': []}}, recording=False)     # --no-record: no recorder


def test_set_names_follow_the_model_and_law_of_the_run():
    tanks = load('tanks_rig_12cm')
    plant = tanks.plant.name
    overrides.check(tanks, {plant: {'k3': 1.0}}, recording=True)                 # the tanks' leak valve
    with pytest.raises(overrides.OverrideError, match="no parameter 'deg_offset'"):
        overrides.check(tanks, {plant: {'deg_offset': 1.0}}, recording=True)    # the motor's, not the tanks'
    switching = load('motor_switching')
    sup = switching.supervisor.name
    overrides.check(switching, {sup: {'active_controller': 'khan'}}, recording=True)
    with pytest.raises(overrides.OverrideError, match=f"node {sup} has no parameter 'u0'"):
        overrides.check(switching, {sup: {'u0': 1}}, recording=True)


def test_launch_checks_every_argument_before_anything_starts(tmp_path):
    def check(*argv: str):
        return launch.check_arguments(parse('launch', *argv, '--bag-dir', str(tmp_path / 'bags')))
    scn, bag, given = check('motor_position', '--set', 'controller:u0=0.3')
    assert scn.name == 'motor_position' and given == {'controller': {'u0': 0.3}} and bag.parent == tmp_path / 'bags'
    for argv, says in ((['motor_position', '--set', 'controller:uo=1'], "no parameter 'uo'"),
                       (['motor_position', '--set', 'recorder:topic_regex=('], 'recorder: '),
                       (['motor_position', '--duration', '-1'], '--duration must be > 0'),
                       (['motor_position', '--timeout', '-1'], '--timeout must be >= 0'),
                       (['motor_posit'], "no scenario 'motor_posit'")):
        with pytest.raises(errors.CliError, match=says):
            check(*argv)
    assert not (tmp_path / 'bags').exists()


def test_the_parser_of_every_verb_is_built_without_the_optimisers():
    # every hosm command builds the whole parser first: scipy's optimisers (hosm design's bounds)
    # cost over a second of start-up, so they are imported only when a design runs
    code = ('import sys; from hosm_ros.cli.main import build_parser; build_parser(); '
            'print(sorted(m for m in ("scipy.optimize", "scipy.stats") if m in sys.modules))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == '[]'
