"""The ``ros2msg`` text a bag embeds for a message type, as ``ros2 bag record`` writes it.

rosbag2 (``LocalMessageDefinitionSource``) embeds the installed ``.msg`` file as it is, then
each dependency once, depth first, after a line of 80 ``=`` and ``MSG: <type>``. The file's
own text matters: Foxglove attaches a block of constants to the next field of the same type,
so the order of constants and fields in the ``.msg`` file is what viewers see. (rosbags'
``generate_msgdef`` rebuilds the text from its typestore with every constant first, which
loses that order.)
"""

from __future__ import annotations

import re
from functools import lru_cache

from hosm_ros.bag.typestore import TypestoreError, share_dir

#: What separates a type's definition from those of its dependencies (rosbag2's delimiter).
SEPARATOR = '=' * 80 + '\n'
#: The type of each field line of a .msg file (``pkg/Name`` in ``pkg/Name[] name``), as rosbag2 reads them.
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset({'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
                         'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'})
_TYPE_NAME = re.compile(r'([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)')


@lru_cache(maxsize=None)
def _msg_text(msgtype: str) -> str:
    """The installed ``.msg`` file of ``pkg/Name`` or ``pkg/msg/Name``."""
    match = _TYPE_NAME.fullmatch(msgtype)
    if not match:
        msg = f'{msgtype!r} is not a message type name (pkg/msg/Name)'
        raise TypestoreError(msg)
    package, name = match.groups()
    path = share_dir(package) / 'msg' / f'{name}.msg'
    try:
        return path.read_text(encoding='utf-8')
    except OSError as exc:
        msg = f'no definition of {msgtype} in {path.parent}: {exc}'
        raise TypestoreError(msg) from exc


def _dependencies(text: str, package: str) -> list[str]:
    """Message types the fields of ``text`` use, sorted as rosbag2's std::set orders them."""
    without_comments = '\n'.join(line.split('#', 1)[0] for line in text.splitlines())
    found = set()
    for typ in _FIELD_TYPE.findall(without_comments):
        if typ in _PRIMITIVES:
            continue
        found.add(typ if '/' in typ else f'{package}/{typ}')
    return sorted(found)


def ros2msg_definition(msgtype: str) -> str:
    """The full ``ros2msg`` text of ``msgtype``: its .msg file, then each dependency once."""
    seen: set[str] = set()

    def append(typ: str, depth: int) -> str:
        if depth <= 0:
            msg = f'the definition of {msgtype} nests too deep (at {typ})'
            raise TypestoreError(msg)
        text = _msg_text(typ)
        out = text
        for dep in _dependencies(text, typ.split('/')[0]):
            key = _TYPE_NAME.sub(r'\1/\2', dep)
            if key not in seen:
                seen.add(key)
                out += '\n' + SEPARATOR + f'MSG: {dep}\n' + append(dep, depth - 1)
        return out

    return append(msgtype, 50)

