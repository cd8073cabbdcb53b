"""``hosm bag export`` keeps every field of every message (CSV and Parquet), and every verb
takes an .mcap file as well as a bag folder; ``info`` reads only the summary section.

The bag is written with the project's writer from the installed hosm_msgs definitions; what
the export must hold is derived from those definitions (the typestore's field list), not
from the export code.
"""

from __future__ import annotations

import csv
import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from hosm_ros.bag.fields import file_name
from hosm_ros.bag.reader import info, messages
from hosm_ros.bag.typestore import typestore_with
from unit.test_bag import RELIABLE
from unit.test_bag_reports import hosm_bag

STATE = 'hosm_msgs/msg/PlantState'
STATUS = 'hosm_msgs/msg/ControllerStatus'
EVENT = 'hosm_msgs/msg/SupervisorEvent'
SUPERVISOR = 'hosm_msgs/msg/SupervisorStatus'
TYPES = {'/plant/state': STATE, '/khan/status': STATUS, '/supervisor/events': EVENT, '/supervisor/status': SUPERVISOR}
STEPS = 60


def _header(store, k: int):
    stamp = store.types['builtin_interfaces/msg/Time'](sec=k // 1000, nanosec=(k % 1000) * 1_000_000 + 7)
    return store.types['std_msgs/msg/Header'](stamp=stamp, frame_id=f'frame {k}')


def _messages(store, k: int) -> dict[str, object]:
    """One message per topic for step ``k``, with text, commas and quotes in the strings."""
    t = store.types
    return {
        '/plant/state': t[STATE](
            header=_header(store, k), step=k, plant='motor', mode='lockstep', run_id='run, "1"', final=k == STEPS - 1,
            state_names=['theta', 'omega'], state=np.array([0.1 * k, -0.5]), output_names=['theta', 'omega'],
            output=np.array([0.1 * k, 1e-300]), input_names=['voltage'], input=np.array([np.pi * k]),
            disturbance_names=['load_torque'], disturbance=np.array([0.0]), commands_missed=k, commands_late=2 * k,
            commands_rejected=2**40 + k, lateness=1e-4 * k),
        '/khan/status': t[STATUS](
            header=_header(store, k), step=k, controller='khan', algorithm='khan', run_id='r', active=k % 2 == 0,
            channels=['theta'], reference=np.array([1.0]), error=np.array([0.1 * k - 1.0]),
            sliding_variable=np.array([-0.25 * k]), command=np.array([0.21 * (-1) ** k]), internal_names=['u2'],
            internal=np.array([0.003 * k]), advisories=['u0 <= sup F/G', f'lam, at step {k}'] if k % 3 == 0 else []),
        '/supervisor/events': t[EVENT](
            header=_header(store, k), step=k, kind=2, source='schedule', from_controller='khan', to_controller='pid',
            bumpless=True, effective_step=k + 1, bump=1.5e-18, reason=f'scheduled\nat {k}'),
        '/supervisor/status': t[SUPERVISOR](
            header=_header(store, k), step=k, active_controller='pid', active_state=2, controllers=['khan', 'pid'],
            controller_states=np.array([1, 2], dtype=np.uint8), last_event='khan -> pid'),
    }


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    from hosm_ros.bag.writer import BagWriter
    store = typestore_with(list(TYPES.values()))
    path = tmp_path_factory.mktemp('export') / 'bag'
    writer = BagWriter(path, 'mcap', 'zstd', {'scenario': 'export'})
    for topic, msgtype in TYPES.items():
        writer.add_topic(topic, msgtype, [RELIABLE])
    sent: dict[str, list] = {topic: [] for topic in TYPES}
    for k in range(STEPS):
        for topic, msg in _messages(store, k).items():
            writer.write(topic, k * 1_000_000, bytes(store.serialize_cdr(msg, TYPES[topic])))
            sent[topic].append(msg)
    writer.close()
    return path, store, sent


def expected_columns(store, msgtype: str, msg) -> dict[str, object]:
    """What a row must hold for ``msg``, from the type's definition: every field."""
    _, fields = store.fielddefs[msgtype]
    names = [name for name, _ in fields]
    out: dict[str, object] = {}
    for name, _ in fields:
        value = getattr(msg, name)
        if name == 'header':
            out['time'] = value.stamp.sec + value.stamp.nanosec * 1e-9
            out['header.frame_id'] = value.frame_id
        elif name.endswith('_names') and name[:-6] in names:
            for label, number in zip(value, getattr(msg, name[:-6])):
                out[f'{name[:-6]}.{label}'] = float(number)   # names live on in the column names
        elif isinstance(value, (list, np.ndarray)):
            if f'{name}_names' in names:
                continue                                        # done with its names
            for i, item in enumerate(value):
                out[f'{name}[{i}]'] = item.item() if hasattr(item, 'item') else item
        else:
            out[name] = value
    return out


def _same(got: object, want: object) -> bool:
    if isinstance(want, (bool, np.bool_)):
        return got in (bool(want), 'true' if want else 'false')
    if isinstance(want, (int, np.integer)):
        return int(got) == int(want)
    if isinstance(want, float):
        return math.isclose(float(got), want, rel_tol=1e-15, abs_tol=0.0)
    return got == want


@pytest.mark.parametrize('fmt', ['csv', 'parquet'])
def test_export_keeps_every_field_of_every_message(bag, tmp_path, fmt):
    path, store, sent = bag
    code, out, err = hosm_bag('export', str(path), '-o', str(tmp_path), '--format', fmt)
    assert code == 0, err
    for topic, msgs in sent.items():
        file = tmp_path / f'{file_name(topic)}.{fmt}'
        if fmt == 'csv':
            with file.open(newline='', encoding='utf-8') as f:
                rows = list(csv.DictReader(f))
        else:
            rows = pq.read_table(file).to_pylist()
        assert len(rows) == len(msgs), topic
        for row, msg in zip(rows, msgs):
            for column, want in expected_columns(store, TYPES[topic], msg).items():
                assert column in row, f'{topic}: no column {column} ({sorted(row)})'
                assert _same(row[column], want), f'{topic} step {msg.step}: {column} = {row[column]!r}, sent {want!r}'


def test_parquet_keeps_the_types_of_the_fields(bag, tmp_path):
    path, _, _ = bag
    assert hosm_bag('export', str(path), '-o', str(tmp_path), '--format', 'parquet')[0] == 0
    schema = pq.read_table(tmp_path / 'supervisor__events.parquet').schema
    types = {name: str(schema.field(name).type) for name in schema.names}
    assert types['reason'] == 'string' and types['bumpless'] == 'bool' and types['effective_step'] == 'int64'
    assert types['bump'] == 'double' and types['time'] == 'double'
    state = pq.read_table(tmp_path / 'plant__state.parquet')
    assert state.column('commands_rejected').to_pylist()[-1] == 2**40 + STEPS - 1


def test_every_verb_takes_an_mcap_file_as_well_as_the_bag_folder(bag, tmp_path):
    path, _, _ = bag
    file = path / info(path).files[0]
    folder_info, file_info = info(path), info(file)
    assert file_info.message_count == folder_info.message_count == 4 * STEPS
    assert file_info.topics == folder_info.topics
    assert (file_info.start_ns, file_info.end_ns) == (folder_info.start_ns, folder_info.end_ns)
    assert file_info.custom_data == {'scenario': 'export'}, 'the folder the file belongs to tells the run'
    assert [m.step for _, _, m in messages(file, ['/plant/state'])] == list(range(STEPS))
    code, out, err = hosm_bag('info', str(file))
    assert code == 0 and 'Topic: /supervisor/events' in out and f'Switch events:     {STEPS}' in out, err
    assert out.count('khan -> pid (schedule, bumpless') == STEPS
    code, out, err = hosm_bag('info', str(path))
    assert code == 0 and f'Switch events:     {STEPS}' in out, err
    code, out, err = hosm_bag('export', str(file), '-o', str(tmp_path / 'from_file'))
    assert code == 0 and (tmp_path / 'from_file' / 'supervisor__events.csv').is_file(), err


def test_info_of_a_cut_or_foreign_file_says_what_to_do(tmp_path, bag):
    path, _, _ = bag
    data = (path / info(path).files[0]).read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) // 2])
    code, _, err = hosm_bag('info', str(cut))
    assert code == 1 and 'cut short' in err and f'hosm bag reindex {cut}' in err
    other = tmp_path / 'notes.mcap'
    other.write_text('not a bag\n')
    code, _, err = hosm_bag('info', str(other))
    assert code == 1 and 'is not a bag' in err and 'Traceback' not in err
