"""hosm_ros: an ament_python package (colcon builds it; `make setup` installs it in .venv)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'hosm_ros'

#: Node executables (installed in lib/hosm_ros, where `ros2 run` and `hosm run` look) and
#: the `hosm` command. This list is the only place they are named.
CONSOLE_SCRIPTS = [
    'motor_plant = hosm_ros.entry:motor_plant',
    'tanks_plant = hosm_ros.entry:tanks_plant',
    'engine_plant = hosm_ros.entry:engine_plant',
    'abs_plant = hosm_ros.entry:abs_plant',
    'plant = hosm_ros.entry:plant',
    'controller = hosm_ros.entry:controller',
    'recorder = hosm_ros.entry:recorder',
    'supervisor = hosm_ros.entry:supervisor',
    'hosm = hosm_ros.cli.main:main',
]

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
)
