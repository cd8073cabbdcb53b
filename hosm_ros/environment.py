"""The process environment every hosm_ros process sets up before ROS starts.

A sourced ROS 2 workspace sets ``AMENT_PREFIX_PATH``; a virtual environment built from the
ROS 2 wheels has the same ``share/ament_index`` layout but nothing sets the variable. Fast
DDS reads its default profiles (``fastdds.xml`` here: prompt reliable repairs) when the first
participant is made. The ``hosm`` command and every node call :func:`prepare` at start, before
``rclpy.init`` (never at import).
"""

from __future__ import annotations

import os
import re
import sys
from importlib import metadata
from pathlib import Path


def ensure_ament_prefix() -> None:
    """Prepend ``sys.prefix`` to ``AMENT_PREFIX_PATH`` if it is an ament prefix not listed."""
    prefix = Path(sys.prefix)
    if not (prefix / 'share' / 'ament_index').is_dir():
        return
    current = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if str(prefix) not in current:
        os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join([str(prefix), *current])


#: Fast DDS defaults of this package (see the file's comment); a user's own file wins.
FASTDDS_PROFILE = Path(__file__).with_name('fastdds.xml')


def ensure_dds_profile() -> None:
    """Point Fast DDS at this package's default profiles unless the user chose a file."""
    if FASTDDS_PROFILE.is_file():
        os.environ.setdefault('FASTDDS_DEFAULT_PROFILES_FILE', str(FASTDDS_PROFILE))


def prepare() -> None:
    """Everything a process needs before ``rclpy.init``: the ament prefix and the DDS defaults."""
    ensure_ament_prefix()
    ensure_dds_profile()


def ros_distro() -> str:
    """The ROS 2 distribution: ``$ROS_DISTRO`` of a sourced install, else the one the
    installed rclpy wheel names (``ros-kilted-rclpy``), else ``unknown``."""
    if os.environ.get('ROS_DISTRO'):
        return os.environ['ROS_DISTRO']
    for dist in metadata.distributions():
        found = re.fullmatch(r'ros[-_]([a-z]+)[-_]rclpy', (dist.metadata['Name'] or '').lower())
        if found:
            return found.group(1)
    return 'unknown'
