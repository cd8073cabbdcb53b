"""``container``: several of the suite's nodes in one process, spun by one executor (composed mode).

``ros2 run hosm_ros container --node NAME=EXECUTABLE [--node ...] --ros-args --params-file FILE``
creates, for each ``--node``, the node that ``EXECUTABLE`` (one of the node executables of
setup.py) would run, named ``NAME``. Each stays a node of its own: its own name, parameters,
parameter services, topics and services, so that the ROS graph (the CLI, the recorder, a viewer)
is the one of a run with one process per node. What changes is the path between them: messages
between nodes of one process go through Fast DDS's intra-process delivery, and one
``EventsExecutor`` takes every callback, so a lockstep step costs no process switch (issue 13,
decision 1: ROS 2 composition).

Parameters: the process's ROS arguments are every node's (rcl's global arguments); a params
file holds one section per node name (``khan: {ros__parameters: ...}``), as ``ros2 launch``
gives one file to several nodes. A node-name remap without a target (``-r __node:=x``) would
give every node that name, so it is refused; ``-r khan:__node:=x`` renames one.

Lifetime (:func:`hosm_ros.nodes.common.run_members`, which the single nodes' ``main`` runs
too): a configuration error of any node is one line naming it and exit code 2; SIGINT or SIGTERM
at any instant stops every node, the recorder last; when the plant finishes the others are
stopped and the process exits with the plant's code; any other node that finishes by itself
(the recorder that cannot write, a supervisor that cannot start) is stopped and removed, said
in one line, and the others go on. ``--report FILE`` appends ``NAME CODE HOW`` for each node as it
ends, which is how ``hosm launch --composed`` learns what one process per node tells by its exit.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path

from rclpy.utilities import remove_ros_args

from hosm_ros.cli.errors import unknown
from hosm_ros.scenario import PLANT_EXECUTABLES

PROGRAM = 'container'
#: The node class of each node executable of setup.py (``module:Class``); a plant class is given the
#: model its executable serves (``hosm_ros.scenario.PLANT_EXECUTABLES``) as its default.
NODE_CLASSES = {
    **{exe: 'hosm_ros.nodes.plant:PlantNode' for exe in PLANT_EXECUTABLES},
    'controller': 'hosm_ros.nodes.controller:ControllerNode',
    'supervisor': 'hosm_ros.nodes.supervisor:SupervisorNode',
    'recorder': 'hosm_ros.nodes.recorder:RecorderNode',
}
#: The executable whose node is stopped after all the others (it drains and closes its bag).
RECORDER = 'recorder'
#: Exit code of a command line the container cannot use (argparse's, and ``common.run``'s
#: configuration errors).
USAGE_ERROR = 2


class ContainerError(ValueError):
    """A command line the container refuses; the message is one line."""


@dataclass(frozen=True)
class NodeEntry:
    """One ``--node NAME=EXECUTABLE``."""

    name: str
    executable: str

    @property
    def is_plant(self) -> bool:
        return self.executable in PLANT_EXECUTABLES


def parse_node(text: str) -> NodeEntry:
    """``NAME=EXECUTABLE`` of one ``--node``, checked: a valid node name, a known executable."""
    name, sep, exe = text.partition('=')
    name, exe = name.strip(), exe.strip()
    if not sep or not name or not exe:
        msg = f'--node {text!r}: give NAME=EXECUTABLE, e.g. --node khan=controller'
        raise ContainerError(msg)
    if not (name[0].isalpha() or name[0] == '_') or not all(c.isalnum() or c == '_' for c in name):
        msg = f'--node {text!r}: {name!r} is not a node name (letters, digits and _, not first a digit)'
        raise ContainerError(msg)
    if exe not in NODE_CLASSES:
        msg = f'--node {text!r}: ' + unknown('node executable', exe, NODE_CLASSES, ' in hosm_ros')
        raise ContainerError(msg)
    return NodeEntry(name, exe)


def check_ros_arguments(args: Sequence[str]) -> None:
    """Refuse what would apply to every node alike where each needs its own: a node-name remap
    without a node before it (``__node:=x``, ``__name:=x``)."""
    items = list(args)
    for flag, value in zip(items, items[1:]):
        if flag in ('-r', '--remap') and value.split(':=', 1)[0] in ('__node', '__name'):
            msg = (f'-r {value}: in a container it would rename every node; name each with --node NAME=EXECUTABLE '
                   f'(or remap one: -r NAME:__node:=NEW)')
            raise ContainerError(msg)


@dataclass(frozen=True)
class Command:
    """What the container was asked to run."""

    nodes: tuple[NodeEntry, ...]
    report: Path | None


def parse(argv: Sequence[str]) -> Command:
    """The container's own arguments (``argv`` without the program, ROS arguments included)."""
    parser = argparse.ArgumentParser(
        prog=PROGRAM, description='Several hosm_ros nodes in one process and one executor (composed mode).',
        epilog='ROS arguments (--ros-args ...) are every node\'s: one params file with a section per node name.')
    parser.add_argument('--node', action='append', default=[], metavar='NAME=EXECUTABLE', required=True,
                        help=f'a node to run (repeatable); EXECUTABLE: {", ".join(sorted(NODE_CLASSES))}')
    parser.add_argument('--report', type=Path, metavar='FILE',
                        help='append "NAME CODE HOW" to FILE when a node ends, HOW: configuration (refused), finished '
                             '(by itself) or stopped (for hosm launch --composed)')
    try:
        own = remove_ros_args(list(argv))
    except RuntimeError as exc:   # rcl's (RCLError): an unreadable params file, a bad remap; one line
        parser.error(' '.join(str(exc).split(', at ')[0].split()))
    options = parser.parse_args(own)
    try:
        nodes = tuple(parse_node(text) for text in options.node)
        seen: set[str] = set()
        for entry in nodes:
            if entry.name in seen:
                msg = f'two nodes named {entry.name!r}: every node of a container needs a name of its own'
                raise ContainerError(msg)
            seen.add(entry.name)
        check_ros_arguments(argv)
    except ContainerError as exc:
        parser.error(str(exc))
    return Command(nodes, options.report)


def factory(entry: NodeEntry) -> Callable[[], object]:
    """What creates the node of ``entry`` (its module imported only now: a container of a plant
    and a controller does not import the supervisor)."""
    module, _, name = NODE_CLASSES[entry.executable].partition(':')
    cls = getattr(importlib.import_module(module), name)
    if entry.is_plant:
        return partial(cls, PLANT_EXECUTABLES[entry.executable], entry.name)
    return partial(cls, entry.name)


class Reports:
    """Each node's end: one line on stderr for a node that finished by itself while the others go
    on, and ``NAME CODE HOW`` appended (and flushed) to the report file if one was asked for."""

    def __init__(self, command: Command):
        self._entries = {e.name: e for e in command.nodes}
        self._file = command.report

    def __call__(self, name: str, code: int, how: str) -> None:
        from hosm_ros.nodes.common import FINISHED
        entry = self._entries.get(name)
        if how == FINISHED and entry is not None and not entry.is_plant:
            what = 'unrecorded' if entry.executable == RECORDER else f'without {name}'
            print(f'[{PROGRAM}] {name} stopped (code {code}); the other nodes go on {what}', file=sys.stderr,
                  flush=True)
        if self._file is not None:
            with self._file.open('a', encoding='utf-8') as out:
                out.write(f'{name} {code} {how}\n')


@dataclass(frozen=True)
class End:
    """A node's end as the report file says it: its exit code and how (``common.FINISHED``, ...)."""

    code: int
    how: str


def read_report(path: Path) -> dict[str, End]:
    """The ends a container's ``--report`` file holds so far (a line still being written is skipped)."""
    try:
        text = path.read_text(encoding='utf-8')
    except OSError:
        return {}
    ends = {}
    for line in text.splitlines(keepends=True):
        name, code, how = (line.split() + ['', '', ''])[:3]
        if line.endswith('\n') and code.lstrip('-').isdigit() and how:
            ends.setdefault(name, End(int(code), how))
    return ends


def main(args: list[str] | None = None) -> int:
    from hosm_ros.nodes.common import Member, run_members
    argv = list(sys.argv if args is None else args)
    command = parse(argv[1:])
    members = [Member(factory(e), e.name, ends_run=e.is_plant, stops_last=e.executable == RECORDER)
               for e in command.nodes]
    return run_members(members, argv, on_end=Reports(command))
