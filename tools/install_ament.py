"""Make the editable hosm_ros install visible to ROS tools, as colcon would.

``pip install -e .`` puts the code on the path and console scripts in ``bin/``, but skips
``data_files``. This writes what colcon's ament_python build installs, as symbolic links into
the source tree (like ``colcon build --symlink-install``), so nothing goes stale:

- ``share/ament_index/resource_index/packages/hosm_ros`` (the package marker),
- ``share/hosm_ros/package.xml`` and ``share/hosm_ros/params``,
- ``lib/hosm_ros/<executable>`` for every node executable (console scripts of ``hosm_ros.entry``),
  where ``ros2 run`` and ``ros2 pkg executables`` look. Commands such as ``hosm`` stay in ``bin/``
  only (as colcon installs them, see setup.py); a link left in lib/hosm_ros by an older install
  to a script that is no node executable is removed.

Usage: python tools/install_ament.py   (with the virtual environment's python)
"""

from __future__ import annotations

import os
import sys
from importlib.metadata import distribution
from pathlib import Path

PACKAGE = 'hosm_ros'
#: The module of the node executables' entry points; every other console script is a command.
NODE_MODULE = 'hosm_ros.entry'


def link(target: Path, name: Path) -> None:
    name.parent.mkdir(parents=True, exist_ok=True)
    if name.is_symlink() or name.exists():
        if name.is_symlink() and name.resolve() == target.resolve():
            return
        name.unlink()
    name.symlink_to(target)


def remove_stale(lib: Path, bin_folder: Path, nodes: set[str]) -> None:
    """Remove links in ``lib`` to scripts of ``bin_folder`` that are not node executables (the
    ``hosm`` command an older install linked there), so ``ros2 pkg executables`` lists nodes only."""
    if not lib.is_dir():
        return
    for entry in lib.iterdir():
        if entry.is_symlink() and entry.name not in nodes and Path(os.readlink(entry)).parent == bin_folder:
            entry.unlink()


def main() -> int:
    root = Path(__file__).resolve().parent.parent
    prefix = Path(sys.prefix)
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.write_text('')
    share = prefix / 'share' / PACKAGE
    link(root / 'package.xml', share / 'package.xml')
    link(root / 'params', share / 'params')
    scripts = [ep.name for ep in distribution(PACKAGE).entry_points
               if ep.group == 'console_scripts' and ep.module == NODE_MODULE]
    lib = prefix / 'lib' / PACKAGE
    remove_stale(lib, prefix / 'bin', set(scripts))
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
