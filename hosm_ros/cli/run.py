"""``hosm run [package_name] executable_name [argv ...]``: what ``ros2 run`` does, through the ament index.

The arguments are ``ros2 run``'s (``--prefix``, package, executable, the executable's own
arguments), except that the package may be left out: ``hosm run motor_plant`` runs hosm_ros's.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

from hosm_ros.cli.errors import did_you_mean, fail, unknown

PACKAGE = 'hosm_ros'
VERB = 'run'


class PackageNotFound(LookupError):
    """A package the ament index does not know; the message says so in one line."""


def add_parser(verbs: argparse._SubParsersAction) -> None:
    p = verbs.add_parser(VERB, help='run an executable of a package (like ros2 run)',
                         description='Run a package specific executable, as ros2 run does; the package '
                                     f'defaults to {PACKAGE}.')
    arg = p.add_argument('--prefix', help='prefix command, which goes before the executable; in quotes if it '
                                          "contains spaces (e.g. --prefix 'gdb -ex run --args')")
    arg.completer = _suppress_completer()
    arg = p.add_argument('package_name', nargs='?', help=f'name of the ROS package (default: {PACKAGE})')
    arg.completer = package_or_executable_completer
    arg = p.add_argument('executable_name', help='name of the executable')
    arg.completer = executable_completer
    rest = p.add_argument('argv', nargs=argparse.REMAINDER, help='arguments passed to the executable as they are')
    rest.required = False   # may be empty: a usage error names only the executable missing
    p.set_defaults(func=main)


def _suppress_completer():
    """argcomplete's "offer nothing" (a prefix command is free text), or None without argcomplete."""
    try:
        from argcomplete.completers import SuppressCompleter
    except ImportError:
        return None
    return SuppressCompleter()


def executables(package: str = PACKAGE) -> dict[str, Path]:
    """Executables of ``package`` in ``<prefix>/lib/<package>``, as ``ros2 run`` finds them."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        prefix = Path(get_package_prefix(package))
    except (PackageNotFoundError, ValueError, OSError) as exc:
        hint = '; run `make setup` first' if package == PACKAGE else ''
        msg = f'package {package!r} not found in the ament index{hint}'
        raise PackageNotFound(msg) from exc
    folder = prefix / 'lib' / package
    if not folder.is_dir():
        return {}
    return {p.name: p for p in sorted(folder.iterdir()) if p.is_file() and os.access(p, os.X_OK)}


def packages() -> list[str]:
    """Names of the packages the ament index knows (for completion and close matches)."""
    from ament_index_python.packages import get_packages_with_prefixes
    return sorted(get_packages_with_prefixes())


def resolve(package_name: str | None, executable_name: str, argv: list[str]) -> tuple[Path, list[str]]:
    """The executable's path and its arguments; one-line :class:`CliError` when either name is unknown.

    A first word that is one of hosm_ros's executables (and not a package) is the executable,
    the second then its first argument: ``hosm run controller --ros-args ...``.
    """
    try:
        own = executables(PACKAGE)
    except PackageNotFound as exc:
        fail(VERB, str(exc))
    if package_name is not None and package_name in own and package_name != PACKAGE:
        package_name, executable_name, argv = None, package_name, [executable_name, *argv]
    package = package_name or PACKAGE
    try:
        found = own if package == PACKAGE else executables(package)
    except PackageNotFound as exc:
        fail(VERB, f'{exc}{_close_packages(package)}')
    if executable_name not in found:
        fail(VERB, unknown('executable', executable_name, found, f' in package {package}'))
    return found[executable_name], argv


def _close_packages(package: str) -> str:
    """The packages of the ament index close to ``package`` (a typo), for the error line."""
    try:
        return did_you_mean(package, packages())
    except (OSError, LookupError):
        return ''


def main(args: argparse.Namespace) -> int:
    path, argv = resolve(args.package_name, args.executable_name, list(args.argv))
    prefix = shlex.split(args.prefix) if args.prefix else []
    command = [*prefix, str(path), *argv]
    sys.stdout.flush()
    try:
        os.execvp(command[0], command)
    except OSError as exc:
        fail(VERB, f'cannot run {command[0]}: {exc.strerror}')
    return 0  # not reached


def package_or_executable_completer(prefix: str, parsed_args: argparse.Namespace, **kwargs) -> list[str]:
    """The first word: a package name, or directly one of hosm_ros's executables."""
    try:
        return sorted({*executables(PACKAGE), *packages()})
    except (PackageNotFound, OSError):
        return []


def executable_completer(prefix: str, parsed_args: argparse.Namespace, **kwargs) -> list[str]:
    """Executables of the package given before, or of hosm_ros."""
    package = getattr(parsed_args, 'package_name', None) or PACKAGE
    try:
        return list(executables(package))
    except (PackageNotFound, OSError):
        return []
