"""A ROS 2 user's path: both packages built with colcon in a workspace, then run from it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.ros

#: Every module must come from the workspace, not from the editable install of .venv.
MODULES = ('hosm_msgs.msg', 'hosm_ros', 'hosm_ros.nodes.plant', 'hosm_ros.nodes.controller',
           'hosm_ros.nodes.recorder', 'hosm_ros.control.khan', 'hosm_ros.bag.writer', 'hosm_ros.cli.main',
           'plant_sim.motor')
#: Set by ``make test``, which runs this test beside the other integration tests: the build then
#: runs at idle priority (it takes only the CPU time their nodes leave, so their timing is theirs)
#: and may take as long as they do.
BESIDE = os.environ.get('HOSM_BUILD_BESIDE_TESTS') == '1'
CHECK_IMPORTS = '; '.join(['import importlib'] + [f'print(importlib.import_module(\\"{m}\\").__file__)' for m in MODULES])


def idle_priority() -> None:
    """In the build's process, inherited by make and the compilers: Linux's SCHED_IDLE (CPU time
    only when no other process wants it), else the lowest nice value."""
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):
        os.nice(19)


def test_colcon_build_installs_where_ros_tools_look(tmp_path, ros_env):
    if shutil.which('colcon', path=str(Path(sys.prefix) / 'bin')) is None:
        pytest.fail('colcon is not installed (make test installs requirements-test.txt)')
    src = tmp_path / 'src' / 'hosm_ros'
    files = subprocess.run(['git', 'ls-files', '-co', '--exclude-standard'], cwd=ROOT, check=True,
                           capture_output=True, text=True).stdout.split()
    for name in files:
        if (ROOT / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, src / name)
    env = dict(ros_env, PATH=f'{sys.prefix}/bin:{ros_env["PATH"]}', CMAKE_PREFIX_PATH=sys.prefix)
    # colcon gives make -jN -lN (N cores) unless MAKEFLAGS says otherwise: with -l, make starts
    # one compiler at a time while the load average is above N, as it is while the other tests'
    # nodes run beside it, or just after them (measured on the 2-core machine: this whole test
    # 158 s at load 0-2.5; the message package's build alone 13 min at load 12-14, one compiler
    # at a time). The same build, without the load limit.
    env.setdefault('MAKEFLAGS', f'-j{os.cpu_count() or 1}')
    build = subprocess.run(
        ['colcon', 'build', '--paths', 'src/hosm_ros', 'src/hosm_ros/msg_defs',
         '--cmake-args', f'-DPython3_EXECUTABLE={sys.executable}', '-DBUILD_TESTING=OFF'],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=1800 if BESIDE else 600,
        preexec_fn=idle_priority if BESIDE else None)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    install = tmp_path / 'install'
    for path in ('hosm_ros/lib/hosm_ros/motor_plant', 'hosm_ros/lib/hosm_ros/controller',
                 'hosm_ros/lib/hosm_ros/recorder', 'hosm_ros/share/hosm_ros/package.xml',
                 'hosm_ros/share/ament_index/resource_index/packages/hosm_ros',
                 'hosm_ros/share/hosm_ros/params/scenarios/motor_position.yaml',
                 'hosm_msgs/share/hosm_msgs/msg/PlantState.msg'):
        assert (install / path).exists(), path
    # the hosm command in bin/ (on PATH), not among the package's executables (ros2 pkg executables)
    assert (install / 'hosm_ros/bin/hosm').is_file() and not (install / 'hosm_ros/lib/hosm_ros/hosm').exists()
    bag = tmp_path / 'bag'
    script = (f'source {install}/setup.bash && '
              f'{sys.executable} -c "{CHECK_IMPORTS}" && '
              f'test "$(command -v hosm)" = {install}/hosm_ros/bin/hosm && '   # on PATH from setup.bash
              f'hosm launch motor_position --duration 0.2 --bag {bag} --timeout 60')
    env.pop('AMENT_PREFIX_PATH', None)
    run = subprocess.run(['bash', '-c', script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    files = run.stdout.splitlines()[:len(MODULES)]
    for module, path in zip(MODULES, files):
        package = 'hosm_msgs' if module.startswith('hosm_msgs') else 'hosm_ros'
        assert path.startswith(str(install / package)), f'{module} imported from {path}, not the workspace'
    with AnyReader([bag]) as reader:
        states = [c for c in reader.connections if c.topic == '/plant/state']
        assert states and states[0].msgcount == 201
