"""Make an installed prefix (a virtual environment) usable as a ROS 2 prefix.

A sourced ROS 2 workspace sets ``AMENT_PREFIX_PATH``; a virtual environment built from the
ROS 2 wheels has the same ``share/ament_index`` layout but nothing sets the variable. The
``hosm`` command and every node call :func:`ensure_ament_prefix` at start (never at import).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path


def ensure_ament_prefix() -> None:
    """Prepend ``sys.prefix`` to ``AMENT_PREFIX_PATH`` if it is an ament prefix not listed."""
    prefix = Path(sys.prefix)
    if not (prefix / 'share' / 'ament_index').is_dir():
        return
    current = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if str(prefix) not in current:
        os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join([str(prefix), *current])
