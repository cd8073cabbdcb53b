"""``hosm run [package] <executable> [args]``: what ``ros2 run`` does, through the ament index."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

PACKAGE = 'hosm_ros'


def add_parser(verbs: argparse._SubParsersAction) -> None:
    p = verbs.add_parser('run', help='run an executable of a package (like ros2 run)')
    p.add_argument('executable', nargs=argparse.REMAINDER, help='[package] executable [args ...]')


def executables(package: str = PACKAGE) -> dict[str, Path]:
    """Executables of ``package`` in ``<prefix>/lib/<package>``, as ``ros2 run`` finds them."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        prefix = Path(get_package_prefix(package))
    except (PackageNotFoundError, ValueError, OSError) as exc:
        msg = f'package {package!r} not found in the ament index ({exc}); run `make setup` first'
        raise SystemExit(msg) from exc
    folder = prefix / 'lib' / package
    if not folder.is_dir():
        return {}
    return {p.name: p for p in sorted(folder.iterdir()) if p.is_file() and os.access(p, os.X_OK)}


def resolve(words: list[str]) -> tuple[Path, list[str]]:
    """Split ``[package] executable args...`` and find the executable."""
    if not words:
        raise SystemExit('usage: hosm run [package] <executable> [args ...]')
    package, rest = PACKAGE, words
    if len(words) >= 2 and words[0] not in executables(PACKAGE) and not words[0].startswith('-'):
        package, rest = words[0], words[1:]
    found = executables(package)
    if rest[0] not in found:
        names = ', '.join(found) or 'none'
        raise SystemExit(f'no executable {rest[0]!r} in package {package} (available: {names})')
    return found[rest[0]], rest[1:]


def run_executable(words: list[str]) -> int:
    path, args = resolve(words)
    sys.stdout.flush()
    os.execv(str(path), [str(path), *args])
    return 0  # not reached
