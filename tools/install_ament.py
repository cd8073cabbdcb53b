"""Make the editable hosm_ros install visible to ROS tools, as colcon would.

``pip install -e .`` puts the code on the path and console scripts in ``bin/``, but skips
``data_files``. This writes what colcon's ament_python build installs, as symbolic links into
the source tree (like ``colcon build --symlink-install``), so nothing goes stale:

- ``share/ament_index/resource_index/packages/hosm_ros`` (the package marker),
- ``share/hosm_ros/package.xml`` and ``share/hosm_ros/params``,
- ``lib/hosm_ros/<executable>`` for every console script, where ``ros2 run`` looks.

Usage: python tools/install_ament.py   (with the virtual environment's python)
"""

from __future__ import annotations

import sys
from importlib.metadata import distribution
from pathlib import Path

PACKAGE = 'hosm_ros'


def link(target: Path, name: Path) -> None:
    name.parent.mkdir(parents=True, exist_ok=True)
    if name.is_symlink() or name.exists():
        if name.is_symlink() and name.resolve() == target.resolve():
            return
        name.unlink()
    name.symlink_to(target)


def main() -> int:
    root = Path(__file__).resolve().parent.parent
    prefix = Path(sys.prefix)
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.write_text('')
    share = prefix / 'share' / PACKAGE
    link(root / 'package.xml', share / 'package.xml')
    link(root / 'params', share / 'params')
    scripts = [ep.name for ep in distribution(PACKAGE).entry_points if ep.group == 'console_scripts']
    lib = prefix / 'lib' / PACKAGE
    for name in scripts:
        script = prefix / 'bin' / name
        if not script.is_file():
            print(f'error: {script} missing; is {PACKAGE} installed?', file=sys.stderr)
            return 1
        link(script, lib / name)
    print(f'{PACKAGE}: ament index, share/{PACKAGE} and lib/{PACKAGE} ({len(scripts)} executables) in {prefix}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
