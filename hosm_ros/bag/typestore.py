"""A rosbags typestore that knows the installed interface packages, hosm_msgs included.

Types of the ROS 2 Kilted core come with rosbags; any other ``pkg/msg/Name`` is read from
the ``.msg`` files the package installed (``share/pkg/msg``, found through the ament index),
so that bags embed full ``ros2msg`` definitions and any reader can decode them.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore


class TypestoreError(LookupError):
    """A message type is not known and its definition cannot be found."""


def share_dir(package: str) -> Path:
    """Where ``package`` installed its interface files (the ament index)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        return Path(get_package_share_directory(package))
    except (PackageNotFoundError, OSError, ValueError) as exc:
        msg = f'interface package {package!r} is not installed (ament index): {exc}'
        raise TypestoreError(msg) from exc


@lru_cache(maxsize=1)
def _store() -> Typestore:
    return get_typestore(Stores.ROS2_KILTED)


def typestore_with(msgtypes: list[str] | tuple[str, ...]) -> Typestore:
    """The shared typestore, with every package of ``msgtypes`` registered from its .msg files."""
    store = _store()
    for msgtype in msgtypes:
        if msgtype in store.fielddefs:
            continue
        package = msgtype.split('/')[0]
        msg_dir = share_dir(package) / 'msg'
        types = {}
        for path in sorted(msg_dir.glob('*.msg')):
            types.update(get_types_from_msg(path.read_text(encoding='utf-8'), f'{package}/msg/{path.stem}'))
        if msgtype not in types:
            msg = f'no definition of {msgtype} in {msg_dir}'
            raise TypestoreError(msg)
        store.register(types)
    return store
