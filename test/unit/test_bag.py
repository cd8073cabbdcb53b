"""Bags written by BagWriter round-trip through rosbags and an independent MCAP reader."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from hosm_ros.bag.reader import format_info, info, messages
from hosm_ros.bag.summary import summarize
from hosm_ros.bag.typestore import typestore_with
from hosm_ros.bag.writer import BagError, BagWriter, QosInfo

STATE = 'hosm_msgs/msg/PlantState'
STATUS = 'hosm_msgs/msg/ControllerStatus'
RELIABLE = QosInfo(history=1, depth=1000, reliability=1, durability=2, deadline_ns=0, lifespan_ns=0,
                   liveliness=1, liveliness_lease_ns=0)


def state(store, k: int, theta: float):
    t = store.types['builtin_interfaces/msg/Time'](sec=k // 1000, nanosec=(k % 1000) * 1_000_000)
    header = store.types['std_msgs/msg/Header'](stamp=t, frame_id='')
    return store.types[STATE](
        header=header, step=k, plant='motor', mode='lockstep', run_id='unit', final=False,
        state_names=['theta'], state=np.array([theta]), output_names=['theta'], output=np.array([theta]),
        input_names=['voltage'], input=np.array([0.0]), disturbance_names=[], disturbance=np.array([]),
        commands_missed=0, commands_late=0, commands_rejected=0, lateness=0.0)


def status(store, k: int, ref: float, err: float):
    t = store.types['builtin_interfaces/msg/Time'](sec=k // 1000, nanosec=(k % 1000) * 1_000_000)
    header = store.types['std_msgs/msg/Header'](stamp=t, frame_id='')
    return store.types[STATUS](
        header=header, step=k, controller='controller', algorithm='khan', run_id='unit', active=True,
        channels=["theta"], reference=np.array([ref]), error=np.array([err]), sliding_variable=np.array([0.0]),
        command=np.array([0.1 * (-1) ** k]), internal_names=['u2'], internal=np.array([0.0]), advisories=[])


@pytest.mark.parametrize(('storage', 'compression'), [('mcap', 'none'), ('mcap', 'zstd'),
                                                     ('sqlite3', 'none'), ('sqlite3', 'zstd')])
def test_round_trip(tmp_path, storage, compression):
    store = typestore_with([STATE, STATUS])
    path = tmp_path / 'bag'
    writer = BagWriter(path, storage, compression, {'scenario': 'unit'})
    writer.add_topic('/plant/state', STATE, [RELIABLE])
    writer.add_topic('/controller/status', STATUS, [RELIABLE])
    for k in range(200):
        writer.write('/plant/state', k * 1_000_000, bytes(store.serialize_cdr(state(store, k, 0.01 * k), STATE)))
        ref = 1.0 if k < 100 else 2.0
        writer.write('/controller/status', k * 1_000_000,
                     bytes(store.serialize_cdr(status(store, k, ref, 0.5 - k / 1000), STATUS)))
    writer.close()
    got = [(t, m.step) for t, _, m in messages(path, ['/plant/state'])]
    assert got == [('/plant/state', k) for k in range(200)]
    summary = info(path)
    assert summary.storage == storage and summary.message_count == 400
    assert summary.custom_data == {'scenario': 'unit'}
    assert 'Topic: /plant/state' in format_info(summary)
    # the definitions travel in the bag: a reader with only the core types decodes it
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_KILTED)) as reader:
        assert {c.msgtype for c in reader.connections} == {STATE, STATUS}
        decoded = [reader.deserialize(raw, c.msgtype).step for c, _, raw in reader.messages()]
    assert sorted(decoded) == sorted([*range(200), *range(200)])
    run = summarize(path)
    assert run.steps == 199
    ends = [(s.reference, round(s.final_error, 6)) for s in run.segments['controller']]
    assert ends == [(1.0, round(0.5 - 99 / 1000, 6)), (2.0, round(0.5 - 199 / 1000, 6))]


def test_mcap_is_readable_without_this_project(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    store = typestore_with([STATE])
    path = tmp_path / 'bag'
    writer = BagWriter(path, 'mcap', 'zstd')
    writer.add_topic('/plant/state', STATE, [RELIABLE])
    for k in range(50):
        writer.write('/plant/state', k, bytes(store.serialize_cdr(state(store, k, k), STATE)))
    writer.close()
    (mcap_file,) = path.glob('*.mcap')
    with mcap_file.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        steps = [d.step for _, _, _, d in reader.iter_decoded_messages()]
        chunks = reader.get_summary().chunk_indexes
    assert steps == list(range(50))
    assert chunks and {c.compression for c in chunks} == {'zstd'}


def test_refuses_to_overwrite_or_write_where_it_cannot(tmp_path):
    with pytest.raises(BagError, match='exists already'):
        BagWriter(tmp_path)
    with pytest.raises(BagError, match='cannot create bag'):
        BagWriter('/proc/no/such/bag')
    with pytest.raises(BagError, match='storage must be one of'):
        BagWriter(tmp_path / 'x', storage='rosbag1')


def test_unknown_message_package_is_a_clear_error(tmp_path):
    writer = BagWriter(tmp_path / 'bag')
    with pytest.raises(BagError, match='not installed'):
        writer.add_topic('/x', 'no_such_pkg/msg/Thing')
    writer.close()


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_an_abandoned_bag_is_recovered_up_to_the_last_flush(tmp_path, storage):
    from hosm_ros.bag.repair import reindex
    store = typestore_with([STATE])
    path = tmp_path / 'killed'
    writer = BagWriter(path, storage, 'zstd')
    writer.add_topic('/plant/state', STATE, [RELIABLE])
    for k in range(3000):
        writer.write('/plant/state', k * 1_000_000, bytes(store.serialize_cdr(state(store, k, k), STATE)))
        if k == 1999:
            writer.flush()
    # the process dies here: no close, no metadata.yaml, the last 1000 messages never flushed
    with pytest.raises(BagError, match='hosm bag reindex'):
        info(path)
    report = reindex(path)
    steps = [m.step for _, _, m in messages(report.output, ['/plant/state'])]
    assert steps[:2000] == list(range(2000))
    assert len(steps) <= 3000 and steps == sorted(steps)
    assert 'recovered' in report.describe()
    with pytest.raises(BagError, match='exists already'):
        reindex(path)


def test_splits_by_duration_and_size_make_one_bag(tmp_path):
    store = typestore_with([STATE])
    for name, kwargs in (('by_time', {'max_duration_ns': 100_000_000}), ('by_size', {'max_bytes': 20_000})):
        path = tmp_path / name
        writer = BagWriter(path, 'mcap', 'none', **kwargs)
        writer.add_topic('/plant/state', STATE, [RELIABLE])
        for k in range(500):
            writer.write('/plant/state', k * 1_000_000, bytes(store.serialize_cdr(state(store, k, k), STATE)))
        writer.close()
        bag = info(path)
        assert len(bag.files) > 3 and all((path / f).is_file() for f in bag.files)
        assert [m.step for _, _, m in messages(path, ['/plant/state'])] == list(range(500))
        assert not [p for p in path.iterdir() if p.name.startswith('.')], 'no split left in progress'


def _embedded(mcap_file):
    """The rosbag2 metadata record of an MCAP file, its header, and its summary; CRCs checked."""
    from mcap.reader import make_reader
    with mcap_file.open('rb') as f:
        reader = make_reader(f, validate_crcs=True)
        records = [m.metadata for m in reader.iter_metadata() if m.name == 'rosbag2']
        for _ in reader.iter_messages():
            pass                                  # every chunk read, its CRC checked
        return records, reader.get_header(), reader.get_summary()


def test_each_mcap_file_holds_the_bag_metadata_under_its_final_name_with_crcs(tmp_path):
    import yaml
    from mcap.records import DataEnd
    from mcap.stream_reader import StreamReader
    from hosm_ros.bag.writer import ros_distro
    store = typestore_with([STATE])
    path = tmp_path / 'run'
    writer = BagWriter(path, 'mcap', 'zstd', {'scenario': 'unit', 'run_id': 'r1'}, max_bytes=60_000)
    writer.add_topic('/plant/state', STATE, [RELIABLE])
    for k in range(600):
        writer.write('/plant/state', k * 1_000_000, bytes(store.serialize_cdr(state(store, k, k), STATE)))
    writer.close()
    folder = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert ros_distro() not in ('', 'rosbags', 'unknown') and folder['ros_distro'] == ros_distro()
    names = folder['relative_file_paths']
    assert len(names) > 1 and all(not n.startswith('.') for n in names)
    for i, name in enumerate(names):
        (record,), header, summary = _embedded(path / name)
        assert record['ROS_DISTRO'] == ros_distro()
        meta = yaml.safe_load(record['serialized_metadata'])
        assert meta['relative_file_paths'] == names[:i + 1], 'the files so far, under their final names'
        assert meta['ros_distro'] == ros_distro() and meta['custom_data'] == {'scenario': 'unit', 'run_id': 'r1'}
        assert meta['files'][-1]['message_count'] == folder['files'][i]['message_count'] > 0
        assert header.profile == 'ros2' and header.library.startswith('hosm_ros ')
        assert summary.chunk_indexes
        with (path / name).open('rb') as f:
            chunks = [r for r in StreamReader(f, emit_chunks=True).records if hasattr(r, 'uncompressed_crc')]
            f.seek(0)
            (end,) = [r for r in StreamReader(f).records if isinstance(r, DataEnd)]
        assert chunks and all(c.uncompressed_crc != 0 for c in chunks), 'every chunk has its CRC'
        assert end.data_section_crc != 0, 'the data section has its CRC'
        channel = next(iter(summary.channels.values()))
        assert channel.metadata['topic_type_hash'] == folder['topics_with_message_count'][0]['topic_metadata'][
            'type_description_hash']
        assert 'reliability: reliable' in channel.metadata['offered_qos_profiles']
    assert f'ROS Distro:        {ros_distro()}' in format_info(info(path))
    assert f'ROS Distro:        {ros_distro()}' in format_info(info(path / names[0]))


def test_a_damaged_chunk_fails_its_crc(tmp_path):
    """The CRCs are real: one flipped byte inside a chunk is caught by a reader that checks."""
    from mcap.stream_reader import CRCValidationError
    store = typestore_with([STATE])
    path = tmp_path / 'bag'
    writer = BagWriter(path, 'mcap', 'none')
    writer.add_topic('/plant/state', STATE, [RELIABLE])
    for k in range(200):
        writer.write('/plant/state', k, bytes(store.serialize_cdr(state(store, k, k), STATE)))
    writer.close()
    file = path / info(path).files[0]
    _, _, summary = _embedded(file)
    chunk = summary.chunk_indexes[0]
    data = bytearray(file.read_bytes())
    data[chunk.chunk_start_offset + chunk.chunk_length - 100] ^= 0xFF    # a byte of the last message's data
    file.write_bytes(bytes(data))
    with pytest.raises(CRCValidationError, match='crc validation failed in Chunk'):
        _embedded(file)


def test_sqlite3_bags_name_the_distro_and_hold_their_metadata(tmp_path):
    import sqlite3
    import yaml
    from hosm_ros.bag.writer import ros_distro
    store = typestore_with([STATE])
    path = tmp_path / 'db'
    writer = BagWriter(path, 'sqlite3', 'zstd', {'scenario': 'unit'})
    writer.add_topic('/plant/state', STATE, [RELIABLE])
    for k in range(20):
        writer.write('/plant/state', k, bytes(store.serialize_cdr(state(store, k, k), STATE)))
    writer.close()
    db = sqlite3.connect(path / 'db_0.db3')
    try:
        assert db.execute('SELECT schema_version, ros_distro FROM schema').fetchall() == [(4, ros_distro())]
        (version, text), = db.execute('SELECT metadata_version, metadata FROM metadata').fetchall()
        (encoding, definition), = db.execute('SELECT encoding, encoded_message_definition FROM message_definitions')
    finally:
        db.close()
    meta = yaml.safe_load(text)
    assert version == 9 and meta['relative_file_paths'] == ['db_0.db3'] and meta['custom_data'] == {'scenario': 'unit'}
    assert meta['compression_mode'] == 'message' and encoding == 'ros2msg' and 'MSG: std_msgs/Header' in definition
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_KILTED)) as reader:
        steps = [reader.deserialize(raw, c.msgtype).step for c, _, raw in reader.messages()]
    assert steps == list(range(20))
    assert f'ROS Distro:        {ros_distro()}' in format_info(info(path))
