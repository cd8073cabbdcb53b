"""The real ``hosm`` executable behaves like ros2cli: one error line and exit 1 for a user error,
argparse's exit 2 for a usage error, ``--help`` everywhere, ``--version``, the scenario list and
shell completion through argcomplete (the protocol its own tests use: ``_ARGCOMPLETE``,
``COMP_LINE``, ``COMP_POINT``, the answer on file descriptor 8)."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from importlib import metadata
from pathlib import Path

import pytest

from conftest import executable, hosm

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted(p.stem for p in (ROOT / 'params' / 'scenarios').glob('*.yaml'))


def assert_user_error(result: subprocess.CompletedProcess[str], verb: str, *says: str) -> str:
    """Exit 1, nothing on stdout, one line ``hosm <verb>: error: ...`` on stderr holding ``says``."""
    assert result.returncode == 1, (result.returncode, result.stdout, result.stderr)
    assert result.stdout == '', result.stdout
    assert result.stderr.startswith(f'hosm {verb}: error: ') and result.stderr.count('\n') == 1, result.stderr
    for text in says:
        assert text in result.stderr, (text, result.stderr)
    return result.stderr


def assert_usage_error(result: subprocess.CompletedProcess[str], verb: str, says: str) -> None:
    """argparse's: exit 2, the verb's usage, then ``hosm <verb>: error: ...``."""
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = result.stderr.strip().splitlines()
    prog = f'hosm {verb}'.strip()
    assert lines[0].startswith(f'usage: {prog} ') and lines[-1].startswith(f'{prog}: error: '), lines
    assert says in lines[-1], lines


def test_run_errors_and_usage(ros_env):
    assert_usage_error(hosm('run', env=ros_env), 'run', 'the following arguments are required: executable_name')
    helped = hosm('run', '--help', env=ros_env)
    assert helped.returncode == 0 and helped.stdout.startswith(
        'usage: hosm run [-h] [--prefix PREFIX] [package_name] executable_name ...'), helped.stdout
    line = assert_user_error(hosm('run', 'motr_plant', env=ros_env), 'run',
                             "no executable 'motr_plant' in package hosm_ros (did you mean 'motor_plant'",
                             'available: abs_plant, ')
    available = line.split('available: ')[1].rstrip().split(', ')
    assert available == sorted(available) and {'controller', 'motor_plant', 'supervisor'} <= set(available), line
    assert 'hosm' not in available                                      # the command is no node executable
    assert_user_error(hosm('run', 'no_such_package', 'talker', env=ros_env), 'run',
                      "package 'no_such_package' not found")


def test_run_passes_the_prefix_and_every_argument_through(ros_env):
    """``--prefix echo``: the executable's path and its arguments, ``-h`` included, reach the prefix command."""
    result = hosm('run', '--prefix', 'echo prefixed', 'hosm_ros', 'motor_plant', '-h', '--ros-args', env=ros_env)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ['prefixed', executable('motor_plant'), '-h', '--ros-args']


def together(env: dict[str, str], *commands: list[str]) -> list[subprocess.CompletedProcess[str]]:
    """Independent hosm commands, two at a time (each is mostly Python start-up, on 2 cores)."""
    with ThreadPoolExecutor(max_workers=2) as pool:
        return list(pool.map(lambda words: hosm(*words, env=env, timeout=120.0), commands))


def test_launch_refuses_bad_arguments_before_the_banner(ros_env, tmp_path):
    bags = tmp_path / 'bags'
    tail = ['--bag-dir', str(bags), '--timeout', '30']
    (typo, missing, no_value, no_node, no_name, duration, domain, bare, mode) = together(
        ros_env, ['launch', 'motor_postion', *tail], ['launch', str(tmp_path / 'missing.yaml'), *tail],
        ['launch', 'motor_position', '--set', 'controller', *tail],
        ['launch', 'motor_position', '--set', 'contoller:u0=0.3', *tail],
        ['launch', 'motor_position', '--set', 'controller:uo=0.3', *tail],
        ['launch', 'motor_position', '--duration', '-1', *tail],
        ['launch', 'motor_position', '--domain', 'somewhere', *tail], ['launch'],
        ['launch', 'motor_position', '--mode', 'fast', *tail])
    line = assert_user_error(typo, 'launch', "no scenario 'motor_postion' (did you mean "
                             "'motor_position'", 'hosm launch --list lists them')
    assert sum(name in line for name in SCENARIOS) <= 3, line                # close matches, not all the names
    assert_user_error(missing, 'launch', 'no scenario file')
    assert_user_error(no_value, 'launch', "--set takes NODE:NAME=VALUE")
    assert_user_error(no_node, 'launch',
                      "names no node of scenario motor_position: 'contoller' (did you mean 'controller'")
    assert_user_error(no_name, 'launch', "node controller has no parameter 'uo' (did you mean 'u0'?)")
    assert_user_error(duration, 'launch', '--duration must be > 0')
    assert_user_error(domain, 'launch', '--domain takes auto, env')
    assert_usage_error(bare, 'launch', 'the following arguments are required: scenario')
    assert_usage_error(mode, 'launch', "invalid choice: 'fast'")
    assert not bags.exists()


def test_launch_list_and_scenarios_give_one_line_per_scenario(ros_env):
    listed = hosm('launch', '--list', env=ros_env)
    assert listed.returncode == 0 and listed.stderr == '', listed.stderr
    lines = listed.stdout.splitlines()
    assert [line.split()[0] for line in lines] == SCENARIOS
    rows = dict((line.split()[0], line.split()[1]) for line in lines)
    assert rows['motor_position'] == 'motor' and rows['tanks_rig_leak'] == 'tanks_rig'
    assert rows['example_jet_aircraft'] == 'jet_aircraft'
    assert all(len(line.split(maxsplit=2)) == 3 for line in lines)             # a description on each
    assert hosm('scenarios', env=ros_env).stdout == listed.stdout


def test_bag_and_param_errors_keep_the_convention(ros_env, tmp_path):
    nothing, info, verb, get, lunch = together(ros_env, ['bag', 'info', str(tmp_path / 'nothing')], ['bag', 'info'],
                                               ['bag', 'frobnicate'], ['param', 'get'], ['lunch'])
    assert_user_error(nothing, 'bag info', str(tmp_path / 'nothing'))
    assert_usage_error(info, 'bag info', 'the following arguments are required: bag')
    assert_usage_error(verb, 'bag', "invalid choice: 'frobnicate'")
    assert_usage_error(get, 'param get', 'the following arguments are required')
    assert_usage_error(lunch, '', "invalid choice: 'lunch'")


def test_version_and_the_top_level_help(ros_env):
    version = hosm('--version', env=ros_env)
    assert version.returncode == 0
    assert version.stdout.startswith(f"hosm {metadata.version('hosm_ros')} (ROS 2 kilted"), version.stdout
    alone = hosm(env=ros_env)
    assert alone.returncode == 0 and alone.stdout.startswith('usage: hosm [-h] [--version] VERB ...')
    assert 'errors and exit codes (as ros2cli):' in alone.stdout and 'register-python-argcomplete hosm' in alone.stdout


def _verbs() -> list[list[str]]:
    """Every verb and sub-verb of the parser, as argument lists (``['bag', 'info']``)."""
    from hosm_ros.cli.main import build_parser

    def walk(parser: argparse.ArgumentParser, path: list[str]):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    yield [*path, name]
                    yield from walk(sub, [*path, name])
    return list(walk(build_parser(), []))


def test_every_verb_answers_help(ros_env):
    """Each verb, and one sub-verb of each verb that has them, through the executable (every
    sub-verb's help is built in test_cli's unit test, without a process each)."""
    every = _verbs()
    assert ['run'] in every and ['bag', 'reindex'] in every and ['param', 'load'] in every and ['scenarios'] in every
    verbs = [words for words in every if len(words) == 1] + [['bag', 'info'], ['param', 'set']]
    results = together(ros_env, *([*words, '--help'] for words in verbs))
    for words, result in zip(verbs, results):
        assert result.returncode == 0, (words, result.stderr)
        assert result.stdout.startswith(f'usage: hosm {" ".join(words)} '), (words, result.stdout[:200])
        assert result.stderr == '', (words, result.stderr)


def complete(line: str, env: dict[str, str], cwd: Path | None = None) -> list[str]:
    """What bash's completion gets from ``hosm`` for ``line`` with the cursor at its end."""
    read, write = os.pipe()
    env = dict(env, _ARGCOMPLETE='1', _ARGCOMPLETE_SHELL='bash', _ARGCOMPLETE_IFS='\n',
               COMP_LINE=line, COMP_POINT=str(len(line)), COMP_TYPE='9')
    try:
        result = subprocess.run([executable('hosm')], env=env, cwd=cwd, capture_output=True, text=True, timeout=60,
                                stdin=subprocess.DEVNULL, close_fds=False, preexec_fn=lambda: os.dup2(write, 8))
    finally:
        os.close(write)
    with os.fdopen(read) as answer:
        words = answer.read()
    assert result.returncode == 0, result.stderr
    return sorted(w.strip() for w in words.split('\n') if w.strip())


@pytest.mark.skipif(sys.platform != 'linux', reason='the completion protocol is that of bash on a POSIX system')
def test_completion_of_verbs_scenarios_executables_and_bags(ros_env, tmp_path):
    assert complete('hosm ', ros_env) == ['--version', 'bag', 'design', 'launch', 'param', 'run', 'scenarios', 'sweep']
    assert complete('hosm launch motor_pos', ros_env) == ['motor_position', 'motor_position_pid',
                                                          'motor_position_smc']
    assert complete('hosm design mvem', ros_env) == ['mvem_dsm_load_noise', 'mvem_dsm_tracking']
    assert complete('hosm run hosm_ros mot', ros_env) == ['motor_plant']
    assert 'supervisor' in complete('hosm run ', ros_env)
    (tmp_path / 'run_1').mkdir()
    (tmp_path / 'cut.mcap').write_bytes(b'')
    (tmp_path / 'notes.txt').write_text('')
    assert complete('hosm bag info ', ros_env, cwd=tmp_path) == ['cut.mcap', 'run_1/']
    second = complete('hosm bag compare run_1 ', ros_env, cwd=tmp_path)    # bag_b, or one of the options
    assert {'cut.mcap', 'run_1/', '--format'} <= set(second) and 'notes.txt' not in second
