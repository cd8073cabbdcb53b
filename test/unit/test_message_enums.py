"""The names Foxglove shows for the hosm_msgs constants, computed with Foxglove's own rule.

Foxglove's rule (foxglove/studio ``packages/studio-base/src/util/selectors.ts``,
``enumValuesByDatatypeAndField``, which the State Transitions, Plot and Raw Messages panels
use to name a value), applied to the definitions ``@foxglove/rosmsg`` parses from the
``ros2msg`` schema (``src/buildRos2Type.ts``: one entry per constant or field, in file
order; the type of ``uint8[] x`` is ``uint8``, ``byte`` is ``int8``, ``char`` ``uint8``):

- walk the entries in order, keeping a block of constants and their type;
- an entry whose type differs from the block's type empties the block;
- a constant (with a non-boolean value) joins the block: value -> name (a repeated value
  becomes ``<multiple constants match>``);
- any other field takes the block, if it is not empty, as its names; then the block is
  emptied.

So a block of constants names the next field only if no field of another type comes first:
constants above ``std_msgs/Header header`` name nothing. A panel looks a name up only for a
path that ends at a field name (``getMessagePathDataItems``: the item before the end must be
a ``name``): ``/supervisor/status.active_state`` gets names, an element
``controller_states[0]`` never does, whatever the enum map holds for the array. Hence the
layout: the STATE_* block right above ``uint8 active_state``, the KIND_* block right above
``uint8 kind``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import pytest

from hosm_ros.bag.definitions import ros2msg_definition

HOSM_MESSAGES = ('ControlCommand', 'ControllerStatus', 'PlantState', 'SupervisorEvent', 'SupervisorStatus')
#: Which field each block of constants documents (the field its comment and the README name).
DOCUMENTED = {
    'hosm_msgs/msg/SupervisorStatus': {'active_state': 'STATE_'},
    'hosm_msgs/msg/SupervisorEvent': {'kind': 'KIND_'},
}

_LINE = re.compile(r'(?P<type>[a-zA-Z0-9_/]+)(?:<=\d+)?(?P<array>\[(?:<=)?\d*\])?\s+(?P<name>[a-zA-Z0-9_]+)'
                   r'(?:\s*=\s*(?P<value>[^#]*?))?(?:\s+[^#=\s][^#]*?)?\s*(?:#.*)?$')
_NORMAL = {'char': 'uint8', 'byte': 'int8', 'builtin_interfaces/Time': 'time', 'builtin_interfaces/msg/Time': 'time',
           'builtin_interfaces/Duration': 'duration', 'builtin_interfaces/msg/Duration': 'duration'}


@dataclass(frozen=True)
class Entry:
    """A constant or a field, as @foxglove/rosmsg parses it."""

    type: str
    name: str
    constant: bool
    value: str | None = None


def parse_ros2msg(text: str) -> list[list[Entry]]:
    """The definitions of a ros2msg schema (the root first), split on ``==`` lines."""
    definitions: list[list[Entry]] = [[]]
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith('#') or line.startswith('MSG:'):
            continue
        if line.startswith('=='):
            definitions.append([])
            continue
        match = _LINE.fullmatch(line)
        assert match, f'@foxglove/rosmsg could not parse {line!r}'
        typ = _NORMAL.get(match['type'], match['type'])
        value = match['value']
        definitions[-1].append(Entry(typ, match['name'], value is not None, value.strip() if value else None))
    return definitions


def enum_values(entries: list[Entry]) -> dict[str, dict[str, str]]:
    """Foxglove's ``enumValuesByDatatypeAndField`` for one datatype: field -> value -> name."""
    result: dict[str, dict[str, str]] = {}
    block: dict[str, str] = {}
    block_type: str | None = None
    for entry in entries:
        if block_type is not None and entry.type != block_type:
            block, block_type = {}, None
        if entry.constant and entry.type != 'bool':
            block_type = entry.type
            block[entry.value] = '<multiple constants match>' if entry.value in block else entry.name
            continue
        if entry.name in result:
            continue
        if block:
            result[entry.name] = block
        block = {}
    return result


def check_enum_names(msgtype: str, schema: str) -> None:
    """Every constant of ``msgtype`` names the field it documents, by Foxglove's rule."""
    root = parse_ros2msg(schema)[0]
    names = enum_values(root)
    constants = {e.name: e.value for e in root if e.constant}
    expected = {field: {constants[c]: c for c in constants if c.startswith(prefix)}
                for field, prefix in DOCUMENTED.get(msgtype, {}).items()}
    assert names == expected, f'{msgtype}: Foxglove names {names}, the message documents {expected}'
    named = {name for block in names.values() for name in block.values()}
    assert named == set(constants), f'{msgtype}: constants that name no field: {set(constants) - named}'


def test_the_rule_reproduces_foxglove_own_cases():
    """selectors.test.ts: several blocks, each with its field; a field of another type first."""
    blocks = parse_ros2msg('uint32 OFF=0\nuint32 ON=1\nuint32 state\nuint8 RED=0\nuint8 YELLOW=1\n'
                           'uint8 GREEN=2\nuint8 color\nuint64 ONE=1\nuint64 TWO=2\nuint64 large_number\n')[0]
    assert enum_values(blocks) == {'state': {'0': 'OFF', '1': 'ON'}, 'color': {'0': 'RED', '1': 'YELLOW', '2': 'GREEN'},
                                   'large_number': {'1': 'ONE', '2': 'TWO'}}
    assert enum_values(parse_ros2msg('uint8 OFF=0\nuint8 ON=1\nuint32 state32\nuint8 state8\n')[0]) == {}
    # an array of the constants' type takes the block too (its type is the element type)
    assert enum_values(parse_ros2msg('uint8 A = 0  # a\nuint8[] many\n')[0]) == {'many': {'0': 'A'}}


def test_the_old_layout_named_nothing():
    """Constants above the header, as the messages had them: Foxglove showed bare numbers."""
    old = ('uint8 STATE_UNCONFIGURED = 0\nuint8 STATE_STANDBY = 1\n\nstd_msgs/Header header\nuint64 step\n'
           'string active_controller\nuint8 active_state\nstring[] controllers\nuint8[] controller_states\n')
    with pytest.raises(AssertionError, match='Foxglove names {}'):
        check_enum_names('hosm_msgs/msg/SupervisorStatus', old)


@pytest.mark.parametrize('name', HOSM_MESSAGES)
def test_every_constant_names_its_field_in_the_embedded_schema(name):
    """The text a bag embeds for each hosm message (the installed .msg and its dependencies)."""
    msgtype = f'hosm_msgs/msg/{name}'
    schema = ros2msg_definition(msgtype)
    assert len(parse_ros2msg(schema)) > 1, 'the dependencies (std_msgs/Header, ...) are embedded after it'
    check_enum_names(msgtype, schema)
