"""A scenario's nodes as commands to type on two computers: the plant's host and the others'.

``hosm launch`` starts every node of a scenario on one computer. To run the plant (or the
robot) on one computer and the controllers, the supervisor and the recorder on another, this
writes each node's parameter file exactly as ``hosm launch`` gives it (the scenario's files,
its parameters, the start-up handshake by name, the run id, ``--set`` overrides) into a folder
and prints the ``hosm run`` command of each node, grouped by host. Copy the folder to both
computers (the same relative path) and type the commands there; see the README's "Across
machines" for the ROS environment both need (``ROS_DOMAIN_ID``, discovery).

Usage: ``python tools/split_scenario.py SCENARIO --out FOLDER [--duration S] [--bag PATH]
[--set NODE:NAME=VALUE ...]``. Nothing starts; no ROS import.
"""

from __future__ import annotations

import argparse
import shlex
import shutil
import sys
from pathlib import Path

from hosm_ros.cli import overrides as overrides_mod
from hosm_ros.cli.errors import CliError
from hosm_ros.cli.launch import Run, params_dir
from hosm_ros.environment import prepare
from hosm_ros.runs import new_run_id


class _Written(Run):
    """A run that writes its nodes' parameter files and keeps their commands, starting nothing."""

    def __init__(self, *args: object, **kwargs: object):
        super().__init__(*args, **kwargs)
        self.commands: dict[str, list[str]] = {}

    def spawn(self, name: str, cmd: list[str]) -> None:
        self.commands[name] = cmd


def write(scenario: str, out: Path, bag: str, duration: float | None,
          overrides: dict[str, dict[str, object]]) -> dict[str, list[str]]:
    """Each node's ``hosm run`` command (by node name), its parameter file written to ``out``."""
    import dataclasses

    from hosm_ros import scenario as scenario_mod
    pdir = params_dir()
    scn = scenario_mod.load(scenario_mod.find(scenario, pdir), pdir)
    if duration is not None:
        scn = dataclasses.replace(scn, duration=duration)
    overrides_mod.check(scn, overrides, scn.record.get('enabled', True))
    run = _Written(scn, Path(bag), overrides, None, new_run_id(scn.name))
    try:
        run.start()
        out.mkdir(parents=True, exist_ok=True)
        commands = {}
        for name, (exe, *args) in run.commands.items():
            file = out / f'{name}.yaml'
            shutil.copyfile(args[-1], file)
            commands[name] = ['hosm', 'run', Path(exe).name, *args[:-1], str(file)]
    finally:
        shutil.rmtree(run.workdir, ignore_errors=True)
    plant = scn.plant.name
    return {plant: commands.pop(plant), **commands}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('scenario', help='a scenario of hosm launch --list, or a scenario file')
    parser.add_argument('--out', type=Path, required=True, help='folder for the parameter files')
    parser.add_argument('--bag', default='bags/split', help='bag the recorder writes (default: bags/split)')
    parser.add_argument('--duration', type=float, help="override the scenario's sim duration (s)")
    parser.add_argument('--set', action='append', default=[], metavar='NODE:NAME=VALUE',
                        help='override a node parameter, as hosm launch --set (repeatable)')
    args = parser.parse_args()
    if args.duration is not None and not args.duration > 0:
        parser.error(f'--duration must be > 0, not {args.duration:g}')
    prepare()
    try:
        commands = write(args.scenario, args.out, args.bag, args.duration, overrides_mod.parse(args.set))
    except (CliError, overrides_mod.OverrideError, ValueError, OSError) as exc:
        print(f'split_scenario: error: {exc}', file=sys.stderr)
        return 1
    plant, *others = commands
    print("# on the plant's computer")
    print(shlex.join(commands[plant]))
    print("# on the controllers' computer (each in a terminal of its own, or with & at the end)")
    for name in others:
        print(shlex.join(commands[name]))
    return 0


if __name__ == '__main__':
    sys.exit(main())
