"""The generic `plant` executable takes any model by a read-only parameter."""

from __future__ import annotations

import pytest

from conftest import assert_clean_exit, executable, hosm

pytestmark = pytest.mark.ros


def test_physical_motor_by_parameter_under_khans_law(spawn, probe, ros_env):
    from hosm_msgs.msg import ControllerStatus, PlantState
    plant = spawn([executable('plant'), '--ros-args', '-p', 'model:=motor_physical', '-p', 'dt:=0.0005', '-p', 'substeps:=10',
                   '-p', 'required_subscribers:=2', '-p', 'required_readers:=[controller, probe]'], 'plant')
    # QUBE-Servo 2 position in rad: s = 20 (theta - 1) + omega; relay gains in volts
    controller = spawn([executable('controller'), '--ros-args', '-p', 'dt:=0.0005', '-p', 'reference:=[1.0]',
                        '-p', 'surfaces:=["20*e + omega"]', '-p', 'u0:=1.0', '-p', 'lam:=1.5',
                        '-p', 'k:=2.0', '-p', 'W:=5.0', '-p', 'required_status_subscribers:=1'], 'controller')
    states = probe.collect(PlantState, '/plant/state')
    statuses = probe.collect(ControllerStatus, '/controller/status')
    # the controller answers once the probe listens to its status too: it has the run's statuses
    probe.spin_until(lambda: len(states) > 3000 and statuses, 60, '1.5 s of sim time')
    assert states[0].plant == 'motor_physical'
    assert list(states[0].output_names) == ['theta', 'omega', 'theta_deg', 'speed_rpm']
    assert abs(statuses[-1].error[0]) < 0.02, 'theta reached 1 rad'
    read_only = hosm('param', 'set', '/plant', 'model', 'motor', env=ros_env)
    assert read_only.returncode == 1
    for proc in (controller, plant):
        assert_clean_exit(proc, proc.stop())
