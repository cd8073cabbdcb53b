"""hosm_ros: an ament_python package (colcon builds it; `make setup` installs it in .venv)."""

import os
from glob import glob

from setuptools import find_packages, setup
from setuptools.command.develop import develop
from setuptools.command.install_scripts import install_scripts

PACKAGE = 'hosm_ros'

#: Node executables: entry points in hosm_ros.entry, installed in lib/hosm_ros (setup.cfg),
#: where `ros2 run`, `hosm run` and `ros2 pkg executables` look. This list and COMMANDS are
#: the only place they are named; tools/install_ament.py tells them apart by that module.
NODE_EXECUTABLES = [
    'motor_plant = hosm_ros.entry:motor_plant',
    'tanks_plant = hosm_ros.entry:tanks_plant',
    'engine_plant = hosm_ros.entry:engine_plant',
    'abs_plant = hosm_ros.entry:abs_plant',
    'plant = hosm_ros.entry:plant',
    'controller = hosm_ros.entry:controller',
    'recorder = hosm_ros.entry:recorder',
    'supervisor = hosm_ros.entry:supervisor',
    # several of the nodes above in one process (composed mode): container --node NAME=EXECUTABLE ...
    'container = hosm_ros.entry:container',
]
#: Commands a user types, installed in bin/ (on PATH), as ros2cli installs `ros2`: not in
#: lib/hosm_ros, so that `ros2 pkg executables hosm_ros` lists only the nodes.
COMMANDS = [
    'hosm = hosm_ros.cli.main:main',
]
CONSOLE_SCRIPTS = NODE_EXECUTABLES + COMMANDS
COMMAND_NAMES = {entry.split('=')[0].strip() for entry in COMMANDS}


def command_folder(script_folder: str) -> str:
    """``<base>/bin`` for a command when scripts go to ``<base>/lib/hosm_ros``; else the folder itself
    (a wheel build, whose scripts pip puts in bin/ anyway)."""
    head, package = os.path.split(os.path.normpath(script_folder))
    base, lib = os.path.split(head)
    return os.path.join(base, 'bin') if (lib, package) == ('lib', PACKAGE) else script_folder


class InstallScripts(install_scripts):
    """`setup.py install` (colcon build): the nodes in lib/hosm_ros, the commands in bin/."""

    def write_script(self, script_name, contents, mode='t', *ignored):
        if script_name not in COMMAND_NAMES:
            return super().write_script(script_name, contents, mode, *ignored)
        nodes_folder, self.install_dir = self.install_dir, command_folder(self.install_dir)
        try:
            return super().write_script(script_name, contents, mode, *ignored)
        finally:
            self.install_dir = nodes_folder


class Develop(develop):
    """`setup.py develop` (colcon build --symlink-install): the same split as :class:`InstallScripts`."""

    def write_script(self, script_name, contents, mode='t', blockers=()):
        if script_name not in COMMAND_NAMES:
            return super().write_script(script_name, contents, mode, blockers)
        nodes_folder, self.script_dir = self.script_dir, command_folder(self.script_dir)
        try:
            os.makedirs(self.script_dir, exist_ok=True)
            return super().write_script(script_name, contents, mode, blockers)
        finally:
            self.script_dir = nodes_folder

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=['hosm_ros', 'hosm_ros.*', 'plant_sim', 'plant_sim.*']),
    package_data={PACKAGE: ['fastdds.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/params', glob('params/*.yaml')),
        (f'share/{PACKAGE}/params/scenarios', glob('params/scenarios/*.yaml')),
        (f'share/{PACKAGE}/params/examples', glob('params/examples/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='hosm_ros developers',
    maintainer_email='hosm-ros@users.noreply.github.com',
    description='Higher-order sliding-mode control suite for ROS 2',
    license='Apache-2.0',
    python_requires='>=3.11',
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
    cmdclass={'install_scripts': InstallScripts, 'develop': Develop},
)
