"""The package is installed where ROS tools look: the ament index, share/ and lib/."""

import sys
from pathlib import Path

from ament_index_python.packages import get_package_prefix, get_package_share_directory, get_resource

from conftest import hosm

NODES = ('motor_plant', 'plant', 'controller', 'recorder')


def test_ament_index_knows_both_packages():
    prefix = Path(get_package_prefix('hosm_ros'))
    assert prefix == Path(sys.prefix)
    assert (prefix / 'share/ament_index/resource_index/packages/hosm_ros').is_file()
    share = Path(get_package_share_directory('hosm_ros'))
    assert '<name>hosm_ros</name>' in (share / 'package.xml').read_text()
    assert (share / 'params/scenarios/motor_position.yaml').is_file()
    assert (share / 'params/motor_plant.yaml').is_file()
    msgs = Path(get_package_share_directory('hosm_msgs'))
    assert (msgs / 'msg/PlantState.msg').is_file() and (msgs / 'srv/SwitchController.srv').is_file()
    content, _ = get_resource('rosidl_interfaces', 'hosm_msgs')
    assert 'msg/ControllerStatus.msg' in content


def test_executables_are_in_lib_hosm_ros(ros_env):
    lib = Path(sys.prefix) / 'lib' / 'hosm_ros'
    for name in NODES:
        assert (lib / name).is_file(), name
    # the hosm command is on PATH (bin/), not one of the package's executables (ros2 pkg executables)
    assert not (lib / 'hosm').exists() and (Path(sys.prefix) / 'bin' / 'hosm').is_file()
    result = hosm('run', 'no_such_node', env=ros_env)
    assert result.returncode == 1
    assert 'no executable' in result.stderr and 'motor_plant' in result.stderr


def test_generated_messages_import_and_carry_the_state_constants():
    from hosm_msgs.msg import PlantState, SupervisorStatus
    from hosm_msgs.srv import SwitchController
    assert [SupervisorStatus.STATE_UNCONFIGURED, SupervisorStatus.STATE_STANDBY,
            SupervisorStatus.STATE_ACTIVE, SupervisorStatus.STATE_FAILED] == [0, 1, 2, 3]
    assert hasattr(PlantState(), 'header') and SwitchController.Request().bumpless is True
