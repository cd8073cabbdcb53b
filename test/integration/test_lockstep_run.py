"""A whole scenario over real DDS, lockstep, recorded, read back: once as separate processes, once
composed (every node in one process), the two records identical."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
import yaml
from rosbags.highlevel import AnyReader

from conftest import executable, hosm

pytestmark = pytest.mark.ros

DURATION = 1.0      # s of sim time
STEPS = 1000        # at dt = 1 ms
RECORDED = {
    '/plant/state': 'hosm_msgs/msg/PlantState',
    '/plant/signals': 'hosm_msgs/msg/MotorSignals',
    '/plant/command': 'hosm_msgs/msg/ControlCommand',
    '/controller/status': 'hosm_msgs/msg/ControllerStatus',
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/parameter_events': 'rcl_interfaces/msg/ParameterEvent',
}
DETERMINISTIC = ('/plant/state', '/plant/signals', '/plant/command', '/controller/status', '/clock')
PROGRESS = 0.01     # s (wall) between the plant's progress lines: several even on a fast machine


MODES = ('separate', 'composed')


def launch(bag: Path, env: dict[str, str], *options: str) -> subprocess.CompletedProcess[str]:
    result = hosm('launch', 'motor_position', '--duration', str(DURATION), '--bag', str(bag),
                  '--timeout', '120', '--set', f'motor_plant:progress_period={PROGRESS}', *options, env=env,
                  timeout=180)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert 'Traceback' not in result.stdout + result.stderr
    return result


def raw_messages(bag: Path) -> dict[str, list[bytes]]:
    """The CDR of every message, with its run id blanked: each run has its own, the rest must repeat."""
    from dataclasses import replace
    out: dict[str, list[bytes]] = {}
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if hasattr(msg, 'run_id'):
                raw = reader.typestore.serialize_cdr(replace(msg, run_id=''), conn.msgtype)
            out.setdefault(conn.topic, []).append(bytes(raw))
    return out


@pytest.fixture(scope='module')
def two_runs(tmp_path_factory, request):
    """Two runs of the same scenario, each on its own domain: one process per node, then every
    node in one process (``--composed``); the tests of one bag read each."""
    from conftest import _DOMAINS  # noqa: PLC0415
    import os
    bags = []
    for name in MODES:
        env = dict(os.environ, ROS_DOMAIN_ID=str(1 + next(_DOMAINS) % 200),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
        bag = tmp_path_factory.mktemp('runs') / name
        result = launch(bag, env, *(['--composed'] if name == 'composed' else []))
        bags.append((bag, result))
    return bags


def test_bag_has_every_topic_with_its_type(two_runs):
    bag, result = two_runs[0]
    with AnyReader([bag]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for topic, msgtype in RECORDED.items():
            assert types.get(topic) == msgtype, types
        decoded = 0
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            decoded += 1
        assert decoded == sum(c.msgcount for c in reader.connections) > 4 * STEPS
    assert f'bag: {bag}' in result.stdout


@pytest.mark.parametrize('mode', MODES)
def test_counts_match_the_steps(two_runs, mode):
    bag, _ = two_runs[MODES.index(mode)]
    steps: dict[str, list[int]] = {}
    finals = []
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages([c for c in reader.connections if c.topic in DETERMINISTIC]):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == '/plant/state':
                finals.append(msg.final)
            if hasattr(msg, 'step'):
                steps.setdefault(conn.topic, []).append(int(msg.step))
    assert steps['/plant/state'] == list(range(STEPS + 1))
    assert steps['/plant/signals'] == list(range(STEPS + 1)), 'every state by name too, from step 0'
    assert finals == [False] * STEPS + [True]
    assert steps['/plant/command'] == list(range(STEPS))
    assert steps['/controller/status'] == list(range(STEPS))


def test_two_lockstep_runs_record_identical_contents(two_runs):
    """The separate and the composed run: the same bytes of every deterministic message."""
    (a, _), (b, _) = two_runs
    ra, rb = raw_messages(a), raw_messages(b)
    for topic in DETERMINISTIC:
        assert len(ra[topic]) == len(rb[topic]) > STEPS - 1, topic
        assert ra[topic] == rb[topic], topic


@pytest.mark.parametrize('mode', MODES)
def test_metadata_is_version_9_mcap_with_offered_qos(two_runs, mode):
    bag, _ = two_runs[MODES.index(mode)]
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9
    assert meta['storage_identifier'] == 'mcap'
    assert meta['custom_data']['scenario'] == 'motor_position'
    plant = json.loads(meta['custom_data']['parameters.motor_plant'])   # the run's configuration, in the bag
    controller = json.loads(meta['custom_data']['parameters.controller'])
    assert plant['duration'] == pytest.approx(meta['duration']['nanoseconds'] * 1e-9)
    assert controller['algorithm'] == 'khan' and controller['run_id'] == meta['custom_data']['run_id']
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    qos = topics['/plant/state']['topic_metadata']['offered_qos_profiles']
    assert qos and qos[0]['reliability'] == 'reliable' and qos[0]['durability'] == 'volatile'
    assert topics['/plant/state']['topic_metadata']['type_description_hash'].startswith('RIHS01_')


def test_an_independent_mcap_reader_decodes_from_the_embedded_schemas(two_runs):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    bag, _ = two_runs[0]
    (mcap_file,) = bag.glob('*.mcap')
    with mcap_file.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes, 'the file is indexed'
        assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
        assert reader.get_header().profile == 'ros2'
        outputs, named = {}, {}
        for _schema, channel, _message, decoded in reader.iter_decoded_messages(
                topics=['/plant/state', '/plant/signals']):
            if channel.topic == '/plant/state':
                outputs[decoded.step] = list(decoded.output)
            else:
                named[decoded.step] = [decoded.output_theta, decoded.output_omega, decoded.output_theta_deg,
                                       decoded.output_speed_rpm]
    assert len(outputs) == STEPS + 1
    assert len(outputs[STEPS]) == 4
    assert named == outputs, 'the signals by name, decoded from the embedded schema alone'


@pytest.mark.parametrize('mode', MODES)
def test_the_plant_says_how_far_the_run_is(two_runs, mode):
    import re
    _, result = two_runs[MODES.index(mode)]
    lines = re.findall(r'progress: t = ([0-9.e+-]+) s of 1 s \(([0-9]+) %\), step ([0-9]+), ([0-9]+) steps/s',
                       result.stdout + result.stderr)
    assert lines, (result.stdout + result.stderr)[-3000:]
    steps = [int(step) for _, _, step, _ in lines]
    assert steps == sorted(steps) and all(0 < k < STEPS for k in steps)
    assert all(float(t) == pytest.approx(int(k) * 1e-3) and abs(int(pct) - 100 * float(t)) <= 0.5 + 1e-9
               for t, pct, k, _ in lines)


def test_hosm_bag_info_reports_topics_and_counts(two_runs, ros_env):
    bag, _ = two_runs[0]
    result = hosm('bag', 'info', str(bag), env=ros_env)
    assert result.returncode == 0, result.stderr
    assert 'Storage id:        mcap' in result.stdout
    assert 'Topic: /plant/state' in result.stdout and f'Count: {STEPS + 1}' in result.stdout
    assert 'scenario:          motor_position' in result.stdout
    from hosm_ros.bag.writer import ros_distro
    assert f'ROS Distro:        {ros_distro()}' in result.stdout and ros_distro() not in ('rosbags', 'unknown')
    assert executable('hosm')


def test_the_mcap_file_holds_the_run_metadata_and_checks_its_crcs(two_runs):
    """The rosbag2 record inside the file: final name, distro, the run's custom data; every CRC verified."""
    from mcap.reader import make_reader
    from mcap.records import Chunk, DataEnd
    from mcap.stream_reader import StreamReader
    bag, _ = two_runs[0]
    folder = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    (mcap_file,) = bag.glob('*.mcap')
    assert folder['relative_file_paths'] == [mcap_file.name] and not mcap_file.name.startswith('.')
    with mcap_file.open('rb') as f:
        reader = make_reader(f, validate_crcs=True)
        (record,) = [m.metadata for m in reader.iter_metadata() if m.name == 'rosbag2']
        count = sum(1 for _ in reader.iter_messages())          # every chunk checked against its CRC
        f.seek(0)
        records = list(StreamReader(f, emit_chunks=True, validate_crcs=True).records)
    meta = yaml.safe_load(record['serialized_metadata'])
    assert meta['relative_file_paths'] == [mcap_file.name]
    assert meta['ros_distro'] == record['ROS_DISTRO'] == folder['ros_distro'] not in ('rosbags', 'unknown', '')
    assert meta['custom_data'] == folder['custom_data']
    assert meta['custom_data']['scenario'] == 'motor_position' and meta['custom_data']['mode'] == 'lockstep'
    from hosm_ros.bag.reader import messages
    first_state = next(m for _, _, m in messages(bag, ['/plant/state']))
    assert meta['custom_data']['run_id'] == first_state.run_id != ''
    assert count == meta['message_count'] == folder['message_count'] > 4 * STEPS
    chunks = [r for r in records if isinstance(r, Chunk)]
    (end,) = [r for r in records if isinstance(r, DataEnd)]
    assert chunks and all(c.uncompressed_crc for c in chunks) and end.data_section_crc


def test_launch_refuses_a_bad_override_and_promotes_integers(ros_env, tmp_path):
    bad = hosm('launch', 'motor_position', '--duration', '0.1', '--no-record', '--timeout', '60',
               '--set', 'controller:k=abc', env=ros_env, timeout=90)
    assert bad.returncode == 1
    assert "[controller] error: invalid parameters for controller: k must be a number" in bad.stderr, bad.stderr
    assert 'Traceback' not in bad.stdout + bad.stderr
    refused = hosm('launch', 'motor_position', '--duration', '0.1', '--no-record', '--timeout', '60',
                   '--set', 'controller:lam=0.1', env=ros_env, timeout=90)
    assert refused.returncode == 1 and 'lam > u0' in refused.stderr
    ok = hosm('launch', 'motor_position', '--duration', '0.1', '--bag', str(tmp_path / 'b'), '--timeout', '60',
              '--set', 'controller:k=1', '--set', 'controller:surfaces=[4*e + omega]', env=ros_env, timeout=90)
    assert ok.returncode == 0, ok.stderr[-2000:]


def test_a_composed_launch_names_the_node_it_refuses(ros_env):
    bad = hosm('launch', 'motor_position', '--duration', '0.1', '--no-record', '--timeout', '60', '--composed',
               '--set', 'controller:k=abc', env=ros_env, timeout=90)
    assert bad.returncode == 1
    assert '[container] error: controller: invalid parameters for controller: k must be a number' in bad.stderr, \
        bad.stderr
    assert 'hosm launch: controller exited early with code 2' in bad.stdout, bad.stdout
    assert 'Traceback' not in bad.stdout + bad.stderr
