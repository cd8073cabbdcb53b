"""A supervised run's bag, as the recorder wrote it, names the supervisor's states in Foxglove.

The rule and its sources are in :mod:`unit.test_message_enums`; here it is applied to the
schemas the recorder embedded for every hosm message, and the recorded values are checked
to be the constants the names belong to.
"""

from __future__ import annotations

import pytest

from conftest import hosm
from unit.test_message_enums import check_enum_names, enum_values, parse_ros2msg

pytestmark = pytest.mark.ros

HOSM = {f'hosm_msgs/msg/{n}' for n in ('ControlCommand', 'ControllerStatus', 'PlantState', 'SupervisorEvent',
                                       'SupervisorStatus')}


@pytest.fixture(scope='module')
def switched_run(tmp_path_factory):
    """motor_switching cut to 0.4 s with one scheduled switch (khan -> pid at 0.2 s)."""
    import os
    from conftest import _DOMAINS  # noqa: PLC0415
    env = dict(os.environ, ROS_DOMAIN_ID=str(1 + next(_DOMAINS) % 200), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
    bag = tmp_path_factory.mktemp('enums') / 'run'
    result = hosm('launch', 'motor_switching', '--duration', '0.4', '--bag', str(bag), '--timeout', '120',
                  '--set', 'supervisor:schedule_times=[0.2]', '--set', 'supervisor:schedule_controllers=[pid]',
                  env=env, timeout=180)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return bag


def test_every_hosm_schema_in_the_bag_names_its_constants(switched_run):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    (mcap_file,) = switched_run.glob('*.mcap')
    with mcap_file.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        schemas = {s.name: s for s in reader.get_summary().schemas.values()}
        assert HOSM <= set(schemas), sorted(schemas)
        for name in sorted(HOSM):
            assert schemas[name].encoding == 'ros2msg'
            check_enum_names(name, schemas[name].data.decode())
        # decoded from the embedded schema alone (mcap-ros2-support knows nothing of hosm_msgs)
        decoded = {topic: [m for _, c, _, m in reader.iter_decoded_messages(topics=[topic])]
                   for topic in ('/supervisor/status', '/supervisor/events')}
    status_names = enum_values(parse_ros2msg(schemas['hosm_msgs/msg/SupervisorStatus'].data.decode())[0])
    kind_names = enum_values(parse_ros2msg(schemas['hosm_msgs/msg/SupervisorEvent'].data.decode())[0])
    shown = {status_names['active_state'][str(m.active_state)] for m in decoded['/supervisor/status']}
    assert 'STATE_ACTIVE' in shown, shown
    kinds = [kind_names['kind'][str(e.kind)] for e in decoded['/supervisor/events']]
    assert 'KIND_SWITCH' in kinds, kinds
