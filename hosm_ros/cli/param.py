"""``hosm param``: the standard parameter services of any ROS 2 node, like ``ros2 param``."""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from typing import Any

import yaml

from hosm_ros.teardown import DEFAULT_BOUND, exit_within
from plant_sim.schema import coerce

#: An unanswered parameter request is sent again after this long (s).
RESEND = 2.0
#: Exit codes: 1 refused, failed or not found; USAGE for words that do not make a command.
USAGE = 2

TYPE_NAMES = {1: 'Boolean', 2: 'Integer', 3: 'Double', 4: 'String', 5: 'Byte array',
              6: 'Boolean array', 7: 'Integer array', 8: 'Double array', 9: 'String array'}


def add_parser(verbs: argparse._SubParsersAction) -> None:
    p = verbs.add_parser('param', help='list, get, set, describe, dump and load node parameters')
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument('--timeout', type=float, default=5.0, help='seconds to wait for the node (default 5)')
    common.add_argument('node', help='node name, e.g. /controller')
    sub = p.add_subparsers(dest='action', required=True, metavar='ACTION')
    actions = {'list': ('list parameter names', []),
               'dump': ('print parameters as a params file', []),
               'get': ('print a parameter value', ['name']),
               'describe': ('print a parameter descriptor', ['name']),
               'set': ('set parameters: NAME VALUE [NAME VALUE ...] (values in YAML); several are set '
                       'as one change, all or none', ['name', 'value']),
               'load': ('set parameters from a ROS 2 parameter file, as one change: all or none', ['file'])}
    for action, (helptext, positionals) in actions.items():
        a = sub.add_parser(action, help=helptext, parents=[common])
        for positional in positionals:
            a.add_argument(positional)
        if action == 'set':
            a.add_argument('more', nargs='*', metavar='NAME VALUE', help='further parameters, set together')
    p.set_defaults(func=main)


def _absolute(node: str) -> str:
    return node if node.startswith('/') else f'/{node}'


def typed(name: str, value: Any, type_id: int, dynamic: bool) -> Any:
    """A YAML value as a parameter of ROS type ``type_id`` where that loses nothing (the
    schema's one conversion, :func:`plant_sim.schema.coerce`): ``1`` for a double is 1.0,
    ``0.2`` for a double array ``[0.2]``. A dynamically typed parameter keeps the form given
    (a number or a list; a per-channel gain), numbers as floats. None if it cannot be had."""
    from rclpy.parameter import Parameter
    from hosm_ros.nodes.params import KINDS_BY_TYPE
    kind = KINDS_BY_TYPE.get(type_id)
    try:
        if dynamic and kind in ('double', 'double_array'):
            numbers = coerce('double_array', value)
            if isinstance(value, list) and isinstance(numbers, tuple):
                value = list(numbers)
            elif not isinstance(value, (list, str)) and isinstance(numbers, tuple):
                value = numbers[0]
        if dynamic or kind is None:
            return Parameter(name, value=value)
        converted = coerce(kind, value)
        return Parameter(name, Parameter.Type(type_id), list(converted) if isinstance(converted, tuple) else converted)
    except (TypeError, ValueError):
        return None


class ParamSession:
    """A short-lived node talking to one remote node's parameter services."""

    def __init__(self, remote: str, timeout: float):
        import rclpy
        from rclpy.parameter_client import AsyncParameterClient
        self._rclpy = rclpy
        rclpy.init(args=[])
        self.node = rclpy.create_node(f'hosm_param_{os.getpid()}', start_parameter_services=False)
        self.remote = _absolute(remote)
        self.client = AsyncParameterClient(self.node, self.remote)
        self.timeout = timeout
        deadline = timeout
        while not self.client.services_are_ready() and deadline > 0:
            rclpy.spin_once(self.node, timeout_sec=0.05)
            deadline -= 0.05
        if not self.client.services_are_ready():
            print(f'node {self.remote} not found (no parameter services within {timeout:g} s)', file=sys.stderr)
            self.close(1)
            raise SystemExit(1)

    def call(self, send: Callable[[], Any]) -> Any:
        """``send()`` a request and wait for its answer. A reply can be lost while the server
        has not yet matched this client's reply reader (DDS discovery is not symmetric; rmw
        then drops it after a wait), so an unanswered request is sent again every
        ``RESEND`` s until ``timeout``; every request here is idempotent."""
        deadline = time.monotonic() + self.timeout
        while True:
            future = send()
            wait = min(RESEND, deadline - time.monotonic())
            self._rclpy.spin_until_future_complete(self.node, future, timeout_sec=max(wait, 0.0))
            if future.done():
                return future.result()
            if time.monotonic() >= deadline:
                raise SystemExit(f'node {self.remote} did not answer within {self.timeout:g} s')

    def names(self) -> list[str]:
        return sorted(self.call(self.client.list_parameters).result.names)

    def values(self, names: list[str]) -> dict[str, Any]:
        from rclpy.parameter import parameter_value_to_python
        result = self.call(lambda: self.client.get_parameters(names))
        if len(result.values) != len(names):   # rclpy answers nothing when a name is not declared
            return {n: (0, None) for n in names}
        return {n: (v.type, parameter_value_to_python(v)) for n, v in zip(names, result.values)}

    def descriptors(self, names: list[str]) -> dict[str, Any]:
        """Each name's descriptor; one clear line (exit 1) if a name is not declared."""
        self.require(names)
        answer = self.call(lambda: self.client.describe_parameters(names)).descriptors
        return dict(zip(names, answer))

    def require(self, names: list[str]) -> None:
        """Stop with the reason (and the closest names) unless the node declares every name."""
        from hosm_ros.nodes.params import undeclared_reason
        declared = self.names()
        missing = [n for n in names if n not in declared]
        if missing:
            raise SystemExit('; '.join(undeclared_reason(n, self.remote, declared) for n in missing))

    def parameters(self, items: dict[str, Any]) -> list[Any]:
        """``items`` (YAML values) as parameters of the types the node declares."""
        descriptors = self.descriptors(list(items))
        params = []
        for name, value in items.items():
            d = descriptors[name]
            param = typed(name, value, d.type, d.dynamic_typing)
            if param is None:
                kind = TYPE_NAMES.get(d.type, 'unknown').lower()
                raise SystemExit(f'Setting parameter {name} failed: {value!r} is not a {kind} value')
            params.append(param)
        return params

    def set(self, items: dict[str, Any]) -> list[tuple[str, bool, str]]:
        """Set each parameter; the node's result for each."""
        params = self.parameters(items)
        results = self.call(lambda: self.client.set_parameters(params)).results
        return [(p.name, r.successful, r.reason) for p, r in zip(params, results)]

    def set_atomically(self, items: dict[str, Any]) -> tuple[bool, str]:
        """Set the parameters as one change (rclpy's set_parameters_atomically): all or none."""
        params = self.parameters(items)
        result = self.call(lambda: self.client.set_parameters_atomically(params)).result
        return result.successful, result.reason

    def close(self, code: int = 0) -> None:
        """Leave the domain; ``code`` is the exit code should the DDS teardown hang (see teardown.py)."""
        exit_within(DEFAULT_BOUND, code)
        self.node.destroy_node()
        self._rclpy.try_shutdown()


def _format_value(type_id: int, value: Any) -> str:
    if type_id == 0:
        return 'Parameter not set.'
    kind = TYPE_NAMES.get(type_id, 'Unknown')
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
        return f'{kind.replace(" array", "")} values are: {list(value)}'
    return f'{kind} value is: {value}'


def _plain(value: Any) -> Any:
    return list(value) if hasattr(value, 'tolist') or isinstance(value, tuple) else value


def _flatten(params: dict[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested mappings as dotted names (``plant: {J: 1}`` is ``plant.J``), as ROS reads them."""
    flat: dict[str, Any] = {}
    for name, value in params.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f'{prefix}{name}.'))
        else:
            flat[f'{prefix}{name}'] = value
    return flat


def _nest(values: dict[str, Any]) -> dict[str, Any]:
    """Dotted names as nested mappings, as ``ros2 param dump`` writes them."""
    tree: dict[str, Any] = {}
    for name, value in values.items():
        *path, leaf = name.split('.')
        branch = tree
        for part in path:
            branch = branch.setdefault(part, {})
        branch[leaf] = value
    return tree


def _load_file(path: str, node: str) -> dict[str, Any]:
    """The parameters ``path`` gives ``node`` (its own section, its base name, ``/**``)."""
    try:
        with open(path, encoding='utf-8') as f:
            data = yaml.safe_load(f) or {}
    except OSError as exc:
        raise SystemExit(f'cannot read {path}: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' (line {mark.line + 1})' if mark is not None else ''
        raise SystemExit(f'{path} is not YAML{where}: {getattr(exc, "problem", None) or exc}') from None
    if not isinstance(data, dict):
        raise SystemExit(f'{path} is not a ROS 2 parameter file (node: ros__parameters: ...)')
    base = node.rsplit('/', 1)[-1]
    params: dict[str, Any] = {}
    for key in ('/**', base, node, node.lstrip('/')):
        section = data.get(key)
        if isinstance(section, dict) and isinstance(section.get('ros__parameters'), dict):
            params.update(_flatten(section['ros__parameters']))
    if not params:
        raise SystemExit(f'{path} has no ros__parameters for {node} (nor /**)')
    return params


def _pairs(args: argparse.Namespace) -> dict[str, Any]:
    """``NAME VALUE [NAME VALUE ...]`` with each value read as YAML."""
    words = [args.name, args.value, *args.more]
    if len(words) % 2:
        raise SystemExit(f'hosm param set: {words[-1]!r} has no value (NAME VALUE [NAME VALUE ...])')
    names = words[0::2]
    if len(set(names)) != len(names):
        raise SystemExit(f'hosm param set: a name is given twice ({", ".join(names)})')
    return {name: _yaml_value(text) for name, text in zip(names, words[1::2])}


def _yaml_value(text: str) -> Any:
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    return text if value is None else value


def main(args: argparse.Namespace) -> int:
    actions: dict[str, Callable[[ParamSession, argparse.Namespace], int]] = {
        'list': _list, 'get': _get, 'set': _set, 'describe': _describe, 'dump': _dump, 'load': _load}
    try:   # what can be checked without the node first: a missing file needs no discovery
        if args.action == 'set':
            args.items = _pairs(args)
        elif args.action == 'load':
            args.params = _load_file(args.file, _absolute(args.node))
    except SystemExit as exc:
        _said(exc)
        return USAGE if args.action == 'set' else 1
    session = ParamSession(args.node, args.timeout)
    code = 130   # interrupted
    try:
        code = actions[args.action](session, args)
    except SystemExit as exc:
        code = _said(exc)
    finally:
        session.close(code)
    return code


def _said(exc: SystemExit) -> int:
    """Print a SystemExit's message now (before a teardown that may be cut short); its code."""
    if isinstance(exc.code, str):
        print(exc.code, file=sys.stderr)
        return 1
    return int(exc.code or 0)


def _list(s: ParamSession, args: argparse.Namespace) -> int:
    for name in s.names():
        print(f'  {name}')
    return 0


def _get(s: ParamSession, args: argparse.Namespace) -> int:
    type_id, value = s.values([args.name])[args.name]
    if type_id == 0 and args.name not in s.names():
        print(f'Parameter not set: {args.name} is not declared by {s.remote}', file=sys.stderr)
        return 1
    print(_format_value(type_id, value))
    return 0


def _report(results: list[tuple[str, bool, str]]) -> int:
    failed = 0
    for name, ok, reason in results:
        if ok:
            print(f'Set parameter {name} successful')
        else:
            failed += 1
            print(f'Setting parameter {name} failed: {reason}', file=sys.stderr)
    return 1 if failed else 0


def _set(s: ParamSession, args: argparse.Namespace) -> int:
    """One parameter as ``ros2 param set`` sets it; several as one change, all or none."""
    items = args.items
    if len(items) == 1:
        return _report(s.set(items))
    ok, reason = s.set_atomically(items)
    names = ', '.join(items)
    if not ok:
        print(f'Setting parameters {names} failed, none set: {reason}', file=sys.stderr)
        return 1
    print(f'Set parameters {names} successful')
    return 0


def _describe(s: ParamSession, args: argparse.Namespace) -> int:
    d = s.descriptors([args.name])[args.name]
    print(f'Parameter name: {args.name}')
    print(f'  Type: {TYPE_NAMES.get(d.type, "not set")}' + (' (dynamic typing)' if d.dynamic_typing else ''))
    if d.description:
        print(f'  Description: {d.description}')
    print(f'  Read only: {d.read_only}')
    if d.additional_constraints:
        print(f'  Additional constraints: {d.additional_constraints}')
    for r in d.floating_point_range:
        # '> 0' among the constraints makes the lower end open: (0, 1e+06], not [0, ...] beside it
        low = '(' if d.additional_constraints.startswith(f'> {r.from_value:g}') else '['
        print(f'  Range: {low}{r.from_value:g}, {r.to_value:g}]')
    for r in d.integer_range:
        print(f'  Range: [{r.from_value}, {r.to_value}]')
    return 0


def _dump(s: ParamSession, args: argparse.Namespace) -> int:
    values = {n: _plain(v) for n, (_, v) in s.values(s.names()).items()}
    yaml.safe_dump({s.remote: {'ros__parameters': _nest(values)}}, sys.stdout, sort_keys=True,
                   default_flow_style=None)
    return 0


def _same(type_id: int, given: Any, current: Any) -> bool:
    """A file's value equals the node's, compared as schema values of the node's type."""
    from hosm_ros.nodes.params import KINDS_BY_TYPE
    kind = KINDS_BY_TYPE.get(type_id, '')
    return coerce(kind, given) == coerce(kind, _plain(current))


def _load(s: ParamSession, args: argparse.Namespace) -> int:
    """The file as one change: every writable parameter, or none (with the reason).

    A read-only parameter cannot change on a running node: one with the node's value is
    passed over, one with another value refuses the whole file.
    """
    wanted = args.params
    descriptors = s.descriptors(list(wanted))
    read_only = [n for n, d in descriptors.items() if d.read_only]
    current = s.values(read_only) if read_only else {}
    differ = [n for n in read_only if not _same(current[n][0], wanted[n], current[n][1])]
    if differ:
        shown = '; '.join(f'{n} is read-only ({current[n][1]!r} on the node, {wanted[n]!r} in the file)'
                          for n in differ)
        print(f'Loading {args.file} onto {s.remote} failed, nothing set: {shown}; a read-only parameter is '
              'given at start (--ros-args --params-file)', file=sys.stderr)
        return 1
    writable = {n: v for n, v in wanted.items() if n not in read_only}
    if not writable:
        print(f'Nothing to load: every parameter of {args.file} is read-only and unchanged')
        return 0
    ok, reason = s.set_atomically(writable)
    if not ok:
        print(f'Loading {args.file} onto {s.remote} failed, nothing set: {reason}', file=sys.stderr)
        return 1
    unchanged = f' ({len(read_only)} read-only unchanged)' if read_only else ''
    print(f'Loaded {len(writable)} parameters onto {s.remote}{unchanged}')
    return 0
