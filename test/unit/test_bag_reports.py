"""Every ``hosm bag`` verb, and the launcher's summary, answer clearly on bags that hold no run.

Real bag files, no ROS: bags written with the project's writer (empty, only /rosout, topics
with no message as a Ctrl-C before step 0 leaves them, never closed as a SIGKILL leaves
them), bags written with plain ``rosbags.rosbag2.Writer`` (std_msgs only, as another tool
writes them), and MCAP files cut short at several points. The verbs are called through the
``hosm bag`` argument parser, in this process: what a user types, minus the process start.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from hosm_ros.bag.reader import info, messages
from hosm_ros.bag.typestore import typestore_with
from hosm_ros.bag.writer import BagWriter, QosInfo

STATE = 'hosm_msgs/msg/PlantState'
STATUS = 'hosm_msgs/msg/ControllerStatus'
COMMAND = 'hosm_msgs/msg/ControlCommand'
LOG = 'rcl_interfaces/msg/Log'
RELIABLE = QosInfo(history=1, depth=1000, reliability=1, durability=2, deadline_ns=0, lifespan_ns=0,
                   liveliness=1, liveliness_lease_ns=0)
STEPS = 1200
VERBS = ('summary', 'plot', 'export', 'metrics', 'compare')
#: What each verb says when the bag holds no run.
NOTHING = {'summary': 'nothing to summarise', 'plot': 'nothing to plot', 'metrics': 'nothing to measure',
           'compare': 'nothing to compare'}


def hosm_bag(*argv: str) -> tuple[int, str, str]:
    """``hosm bag <argv>``: exit code, stdout, stderr. A traceback fails the test."""
    from hosm_ros.cli import bag
    parser = argparse.ArgumentParser(prog='hosm')
    bag.add_parser(parser.add_subparsers(dest='verb', required=True))
    args = parser.parse_args(['bag', *argv])
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = args.func(args)
    return code, out.getvalue(), err.getvalue()


def _header(store, ns: int):
    stamp = store.types['builtin_interfaces/msg/Time'](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
    return store.types['std_msgs/msg/Header'](stamp=stamp, frame_id='')


def _state(store, k: int, theta: float):
    return store.types[STATE](
        header=_header(store, k * 1_000_000), step=k, plant='motor', mode='lockstep', run_id='r', final=False,
        state_names=['theta'], state=np.array([theta]), output_names=['theta'], output=np.array([theta]),
        input_names=['voltage'], input=np.array([0.1]), disturbance_names=[], disturbance=np.array([]),
        commands_missed=0, commands_late=0, commands_rejected=0, lateness=0.0)


def _status(store, k: int, theta: float):
    ref = 1.0 if k < STEPS // 2 else 0.5
    return store.types[STATUS](
        header=_header(store, k * 1_000_000), step=k, controller='controller', algorithm='khan', run_id='r',
        active=True, channels=['theta'], reference=np.array([ref]), error=np.array([theta - ref]),
        sliding_variable=np.array([theta - ref]), command=np.array([0.1]), internal_names=[],
        internal=np.array([]), advisories=[])


def _command(store, k: int):
    return store.types[COMMAND](header=_header(store, k * 1_000_000), step=k, controller='controller', run_id='r',
                                input_names=['voltage'], input=np.array([0.1]))


def _log(store, k: int):
    return store.types[LOG](stamp=_header(store, k * 1_000_000_000).stamp, level=20, name='motor_plant',
                            msg=f'line {k}', file='plant.py', function='start', line=1)


def write_run(path: Path, steps: int = STEPS, flush_every: int = 0) -> BagWriter:
    """A small run as the recorder writes it: plant state, controller status, commands."""
    store = typestore_with([STATE, STATUS, COMMAND])
    writer = BagWriter(path, 'mcap', 'zstd', {'scenario': 'reports'})
    for topic, msgtype in (('/plant/state', STATE), ('/controller/status', STATUS), ('/plant/command', COMMAND)):
        writer.add_topic(topic, msgtype, [RELIABLE])
    for k in range(steps):
        theta = 1.0 - 0.5 ** (k / 50)
        ns = k * 1_000_000
        writer.write('/plant/state', ns, bytes(store.serialize_cdr(_state(store, k, theta), STATE)))
        writer.write('/controller/status', ns, bytes(store.serialize_cdr(_status(store, k, theta), STATUS)))
        writer.write('/plant/command', ns, bytes(store.serialize_cdr(_command(store, k), COMMAND)))
        if flush_every and k % flush_every == flush_every - 1:
            writer.flush()
    return writer


def write_foreign(path: Path, plugin: StoragePlugin) -> None:
    """What another tool writes: plain rosbags, std_msgs only, no custom data."""
    store = get_typestore(Stores.ROS2_KILTED)
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        chatter = writer.add_connection('/chatter', 'std_msgs/msg/String', typestore=store)
        value = writer.add_connection('/value', 'std_msgs/msg/Float64', typestore=store)
        for k in range(10):
            writer.write(chatter, k * 100_000_000,
                         store.serialize_cdr(store.types['std_msgs/msg/String'](data=f'x{k}'), 'std_msgs/msg/String'))
            writer.write(value, k * 100_000_000,
                         store.serialize_cdr(store.types['std_msgs/msg/Float64'](data=0.5 * k), 'std_msgs/msg/Float64'))


@pytest.fixture(scope='module')
def bags(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp('reports')
    out = {name: folder / name for name in ('run', 'empty', 'rosout', 'before_step_0', 'foreign', 'foreign_db3')}
    write_run(out['run']).close()
    BagWriter(out['empty']).close()
    store = typestore_with([LOG, STATE, STATUS])
    for name in ('rosout', 'before_step_0'):
        writer = BagWriter(out[name])
        writer.add_topic('/rosout', LOG, [RELIABLE])
        if name == 'before_step_0':      # the recorder saw the topics; the run stopped before step 0
            writer.add_topic('/plant/state', STATE, [RELIABLE])
            writer.add_topic('/controller/status', STATUS, [RELIABLE])
        for k in range(5):
            writer.write('/rosout', k * 1_000_000_000, bytes(store.serialize_cdr(_log(store, k), LOG)))
        writer.close()
    write_foreign(out['foreign'], StoragePlugin.MCAP)
    write_foreign(out['foreign_db3'], StoragePlugin.SQLITE3)
    return out


def test_a_whole_run_gets_every_report(bags, tmp_path):
    """The reference: the same verbs succeed on a bag that holds a run."""
    run = str(bags['run'])
    code, out, err = hosm_bag('summary', run)
    assert code == 0, err
    assert f'motor: {STEPS - 1} steps' in out and 'reference          1' in out
    code, out, err = hosm_bag('metrics', run)
    assert code == 0 and 'controller 0.000-0.599s r=1' in out, err
    assert hosm_bag('plot', run, '-o', str(tmp_path / 'fig'), '--format', 'png')[0] == 0
    assert hosm_bag('export', run, '-o', str(tmp_path / 'csv'))[0] == 0
    assert hosm_bag('compare', run, run, '-o', str(tmp_path / 'cmp'), '--format', 'png')[0] == 0


@pytest.mark.parametrize('name', ['empty', 'rosout', 'before_step_0', 'foreign', 'foreign_db3'])
def test_info_lists_what_a_bag_without_a_run_holds(bags, name):
    code, out, err = hosm_bag('info', str(bags[name]))
    assert code == 0, err
    bag = info(bags[name])
    assert f'Messages:          {bag.message_count}' in out
    for topic in bag.topics:
        assert f'Topic: {topic.name}' in out and f'Count: {topic.count}' in out
    expected = {'empty': {}, 'rosout': {'/rosout': 5}, 'before_step_0': {'/rosout': 5, '/plant/state': 0,
                                                                           '/controller/status': 0},
                'foreign': {'/chatter': 10, '/value': 10}, 'foreign_db3': {'/chatter': 10, '/value': 10}}[name]
    assert {t.name: t.count for t in bag.topics} == expected
    if name.startswith('foreign'):
        assert 'Type: std_msgs/msg/String' in out and 'Type: std_msgs/msg/Float64' in out


@pytest.mark.parametrize('name', ['empty', 'rosout', 'before_step_0', 'foreign', 'foreign_db3'])
@pytest.mark.parametrize('verb', VERBS)
def test_every_verb_says_why_a_bag_without_a_run_gives_nothing(bags, tmp_path, name, verb):
    bag = str(bags[name])
    argv = [bag, str(bags['run'])] if verb == 'compare' else [bag]
    if verb in ('plot', 'export', 'compare'):
        argv += ['-o', str(tmp_path / 'out')]
    code, out, err = hosm_bag(verb, *argv)
    assert code == 1 and not out, out
    assert err.startswith(f'hosm bag {verb}: error: ') and err.count('\n') == 1, err
    if verb == 'export':
        reasons = {'empty': 'holds no topic: nothing to export',
                   'before_step_0': 'no message on /controller/status, /plant/state'}
        reason = reasons.get(name, 'name the topics with --topics')
        assert reason in err
    else:
        assert NOTHING[verb] in err and bag in err
        if name == 'before_step_0':
            assert 'stopped before step 0' in err
    assert not (tmp_path / 'out').exists() and not list(Path(bag).glob('plots')), 'nothing written'


def test_compare_names_the_bag_without_a_run_either_way(bags, tmp_path):
    for a, b in ((bags['run'], bags['rosout']), (bags['rosout'], bags['run'])):
        code, _, err = hosm_bag('compare', str(a), str(b), '-o', str(tmp_path / 'cmp'))
        assert code == 1 and f'in {bags["rosout"]}: nothing to compare' in err


@pytest.mark.parametrize('name', ['foreign', 'foreign_db3'])
def test_a_foreign_bag_exports_the_topics_asked_for(bags, tmp_path, name):
    code, out, err = hosm_bag('export', str(bags[name]), '--topics', '/value', '/chatter', '-o', str(tmp_path))
    assert code == 0, err
    with (tmp_path / 'value.csv').open() as f:
        rows = list(csv.DictReader(f))
    assert [float(r['data']) for r in rows] == [0.5 * k for k in range(10)]
    assert [float(r['time']) for r in rows] == pytest.approx([0.1 * k for k in range(10)])
    assert (tmp_path / 'chatter.csv').is_file() and 'wrote' in out
    code, _, err = hosm_bag('export', str(bags[name]), '--topics', '/nope')
    assert code == 1 and 'no topic /nope' in err and '/chatter' in err


@pytest.mark.parametrize('name', ['empty', 'rosout', 'foreign', 'foreign_db3'])
def test_reindex_copies_a_bag_without_a_run(bags, tmp_path, name):
    output = tmp_path / 'copy'
    code, out, err = hosm_bag('reindex', str(bags[name]), '-o', str(output))
    assert code == 0, err
    assert {t.name: t.count for t in info(output).topics if t.count} == \
        {t.name: t.count for t in info(bags[name]).topics if t.count}


@pytest.mark.parametrize('name', ['rosout', 'foreign'])
def test_reading_no_topic_reads_nothing(bags, name):
    """Asking for no topic (or only absent ones) reads nothing: rosbags alone would read every topic."""
    assert list(messages(bags[name], [])) == []
    assert list(messages(bags[name], ['/not/there'])) == []
    assert len(list(messages(bags[name]))) == info(bags[name]).message_count


@pytest.fixture(scope='module')
def cut(tmp_path_factory) -> tuple[Path, list[Path]]:
    """One run in many chunks, and copies of it with the MCAP file cut at several points."""
    folder = tmp_path_factory.mktemp('cut')
    whole = folder / 'whole'
    write_run(whole, flush_every=100).close()
    (mcap,) = whole.glob('*.mcap')
    data = mcap.read_bytes()
    copies = []
    for size in (0, 5, 8, 100, len(data) // 4, len(data) // 2, len(data) - 200, len(data) - 1):
        copy = folder / f'cut_{size}'
        shutil.copytree(whole, copy)
        (copy / mcap.name).write_bytes(data[:size])
        copies.append(copy)
    return whole, copies


def test_a_cut_mcap_file_is_sent_to_reindex_by_every_verb(cut, tmp_path):
    whole, copies = cut
    for copy in copies:
        for verb in ('info', *VERBS):
            argv = [str(copy), str(whole)] if verb == 'compare' else [str(copy)]
            code, out, err = hosm_bag(verb, *argv)
            assert code == 1 and not out, (copy.name, verb, out)
            assert f'hosm bag reindex {copy}' in err and err.count('\n') == 1, (copy.name, verb, err)


def test_reindex_recovers_the_complete_chunks_of_a_cut_file(cut, tmp_path):
    whole, copies = cut
    recovered = []
    for copy in copies:
        output = tmp_path / copy.name
        code, out, err = hosm_bag('reindex', str(copy), '-o', str(output))
        assert code == 0, (copy.name, err)
        steps = [m.step for _, _, m in messages(output, ['/plant/state'])]
        assert steps == list(range(len(steps))), copy.name      # a prefix of the run, no gap
        recovered.append(len(steps))
        code, out, err = hosm_bag('summary', str(output))
        if steps:
            assert code == 0 and f'motor: {steps[-1]} steps' in out, err
        else:
            assert code == 1 and 'nothing to summarise' in err
    assert recovered == sorted(recovered)                       # the more is kept, the more is recovered
    assert recovered[0] == 0 and recovered[-1] == STEPS         # the last cut only lost the footer
    assert 0 < recovered[len(recovered) // 2] < STEPS           # a cut in the middle keeps whole chunks


def test_a_bag_whose_recorder_was_killed_is_sent_to_reindex(tmp_path):
    """No close, so no metadata.yaml; what the OS had of the open file stays, as after a SIGKILL."""
    killed = tmp_path / 'killed'
    write_run(killed, steps=500, flush_every=100)
    for verb in ('info', *VERBS):
        code, out, err = hosm_bag(verb, *([str(killed)] * (2 if verb == 'compare' else 1)))
        assert code == 1 and f'hosm bag reindex {killed}' in err, (verb, err)
    code, out, err = hosm_bag('reindex', str(killed))
    assert code == 0 and 'recovered' in out, err
    assert [m.step for _, _, m in messages(Path(f'{killed}_reindexed'), ['/plant/state'])] == list(range(500))


def test_not_a_bag_is_said_so(tmp_path):
    (tmp_path / 'file.mcap').write_bytes(b'')
    for path, reason in ((tmp_path / 'none', 'no bag at'), (tmp_path / 'file.mcap', 'is not a bag')):
        for verb in ('info', *VERBS):
            code, _, err = hosm_bag(verb, *([str(path)] * (2 if verb == 'compare' else 1)))
            assert code == 1 and reason in err, (verb, err)


def test_the_launcher_summary_never_fails(bags, cut, tmp_path):
    from hosm_ros.cli.launch import _bag_report
    report = _bag_report(bags['run'], summary=True)
    assert f'motor: {STEPS - 1} steps' in report and report.endswith(f'bag: {bags["run"]}')
    for name in ('empty', 'rosout', 'before_step_0', 'foreign', 'foreign_db3'):
        report = _bag_report(bags[name], summary=True)
        assert report.startswith('no summary: ') and 'nothing to summarise' in report, report
        assert report.endswith(f'\nbag: {bags[name]}') and report.count('\n') == 1, report
    _, copies = cut
    report = _bag_report(copies[3], summary=True)
    assert f'hosm bag reindex {copies[3]}' in report and '\n' not in report
    assert _bag_report(tmp_path / 'never', summary=True) == f'bag: none was written at {tmp_path / "never"}'
    assert _bag_report(bags['rosout'], summary=False) == f'bag: {bags["rosout"]}'
