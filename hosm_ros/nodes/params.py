"""Turn a :class:`plant_sim.schema.Schema` into declared, validated ROS 2 parameters.

Each parameter gets a descriptor with its type, unit, meaning and range. A value is taken in
any form that converts to the schema's without loss (``lam 1`` for 1.0, ``[]`` for an empty
array, a number for a one-entry array): a pre-set callback converts it (:func:`canonical`,
on :func:`plant_sim.schema.coerce`), before rclpy checks the type. A per-channel parameter
(``ParamSpec.per_channel``: a gain, a reference, a limit) is dynamically typed: a number for
every channel or a list of one per channel, kept in the form given, so that a dump reloads.

Validation runs in an on-set callback (the whole candidate set, so cross-parameter
constraints like ``lam > u0`` hold); a refused set answers with the reason and keeps the old
values. The change is applied afterwards, in a post-set callback. :class:`AtomicParameterService`
serves the standard services with ``set_parameters`` applied as one change (``ros2 param
load`` of a file is all or nothing).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import copy
import difflib
import weakref

from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ListParametersResult, ParameterDescriptor,
                                ParameterValue, SetParametersResult)
from rcl_interfaces.srv import (DescribeParameters, GetParameters, GetParameterTypes, ListParameters, SetParameters,
                                SetParametersAtomically)
from rclpy.exceptions import ParameterException, ParameterNotDeclaredException, ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_parameters

from plant_sim.schema import ParamSpec, Schema

_TYPES = {
    'double': Parameter.Type.DOUBLE,
    'integer': Parameter.Type.INTEGER,
    'bool': Parameter.Type.BOOL,
    'string': Parameter.Type.STRING,
    'double_array': Parameter.Type.DOUBLE_ARRAY,
    'string_array': Parameter.Type.STRING_ARRAY,
}
#: ROS parameter type id -> schema kind.
KINDS_BY_TYPE = {t.value: kind for kind, t in _TYPES.items()}
_INT64 = 2**63 - 1


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ROS parameter descriptor of one parameter."""
    unit = f' [{spec.unit}]' if spec.unit else ''
    choices = f' (one of: {", ".join(spec.choices)})' if spec.choices else ''
    form = ' (a number for every channel, or a list of one per channel)' if spec.per_channel else ''
    desc = ParameterDescriptor(
        name=spec.name, type=_TYPES[spec.kind].value, description=f'{spec.doc}{unit}{choices}{form}',
        read_only=spec.read_only, dynamic_typing=spec.per_channel)
    if spec.min is not None or spec.max is not None:
        lo = float('-inf') if spec.min is None else spec.min
        hi = float('inf') if spec.max is None else spec.max
        if spec.kind == 'integer':
            desc.integer_range = [IntegerRange(
                from_value=-_INT64 if spec.min is None else int(spec.min),
                to_value=_INT64 if spec.max is None else int(spec.max), step=0)]
        elif spec.kind in ('double', 'double_array'):
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    constraints = [f'> {spec.min:g}'] if spec.min_exclusive else []
    if spec.per_channel:
        constraints.append('a double for every channel, or a double array of one per channel')
    desc.additional_constraints = '; '.join(constraints)
    return desc


def _empty(kind: str) -> ParameterValue:
    """The typed empty array of ``kind`` (an empty list alone has no type in ROS)."""
    return Parameter(kind, _TYPES[kind], []).get_parameter_value()


def ros_parameter(spec: ParamSpec, value: Any) -> Parameter:
    """The ROS parameter holding schema value ``value`` (a per-channel one as its array)."""
    if spec.kind.endswith('_array'):
        return Parameter(spec.name, _TYPES[spec.kind], list(value))
    return Parameter(spec.name, _TYPES[spec.kind], value)


def schema_value(spec: ParamSpec, value: Any) -> Any:
    """The schema value of a ROS parameter's Python value (None, not set, stays None)."""
    return None if value is None else spec.coerce(value)


def canonical(spec: ParamSpec, param: Parameter) -> Parameter:
    """``param`` with the ROS type of ``spec`` where the conversion loses nothing.

    ``lam 1`` (an integer) becomes 1.0; ``[]`` (ROS types it bool array) the typed empty
    array; ``reference_times 2.0`` a one-entry array; a number ``ros2 param load`` sends as
    text (``1e-05``) the number. A per-channel parameter keeps the form it was given, a
    number or a list. Anything else is left as it is, to be refused with the reason.
    """
    if param.type_ == Parameter.Type.NOT_SET:
        return param
    value = spec.coerce(param.value)
    scalar = param.type_ in (Parameter.Type.INTEGER, Parameter.Type.DOUBLE, Parameter.Type.STRING)
    try:
        if spec.per_channel and scalar and isinstance(value, tuple) and len(value) == 1:
            return Parameter(spec.name, Parameter.Type.DOUBLE, value[0])
        if isinstance(value, tuple):
            return Parameter(spec.name, _TYPES[spec.kind], list(value))
        return Parameter(spec.name, _TYPES[spec.kind], value)
    except (TypeError, ValueError):   # not of the kind: refused by the type check or the schema
        return param


class _NodeSchemas:
    """The schemas declared on one node, and the node's one pre-set callback.

    rclpy joins the lists that several pre-set callbacks return, so a node has one, which
    converts each parameter of any of its schemas (:func:`canonical`) and passes the others.
    """

    def __init__(self, node: Node):
        self.specs: dict[str, ParamSpec] = {}
        self.checks: list[Callable[[list[Parameter]], SetParametersResult]] = []
        node.add_pre_set_parameters_callback(self._canonical)

    def _canonical(self, params: list[Parameter]) -> list[Parameter]:
        return [canonical(self.specs[p.name], p) if p.name in self.specs else p for p in params]

    def refusal(self, params: list[Parameter]) -> SetParametersResult | None:
        """The schemas' verdict on ``params`` before rclpy's own type and range checks, so that
        a refusal gives the schema's reason (``lam must be <= 1e+06``); None if accepted."""
        converted = self._canonical(params)
        for check in self.checks:
            result = check(converted)
            if not result.successful:
                return result
        return None


_SCHEMAS: weakref.WeakKeyDictionary[Node, _NodeSchemas] = weakref.WeakKeyDictionary()


def _node_schemas(node: Node) -> _NodeSchemas:
    if node not in _SCHEMAS:
        _SCHEMAS[node] = _NodeSchemas(node)
    return _SCHEMAS[node]


def _declare(node: Node, spec: ParamSpec, default: Any) -> Parameter:
    """Declare ``spec`` with ``default``, take its override (``-p``, ``--params-file``) in
    any form :func:`canonical` converts, and install its descriptor; the typed value.

    Public rclpy API only: the parameter is first declared dynamically typed and writable,
    so that rclpy takes any override (``lam: 1``, ``u0: 0.2`` for an array, ``[]``, which a
    parameter file gives as not set); the converted value and the real descriptor (static
    type, read-only) are then installed with ``set_descriptor``.
    """
    start = ros_parameter(spec, default)
    if spec.kind.endswith('_array') and not default:
        start = Parameter(spec.name, Parameter.Type.NOT_SET)   # the empty array: typed below
    declared = node.declare_parameter(spec.name, start.value, ParameterDescriptor(dynamic_typing=True))
    if declared.type_ == Parameter.Type.NOT_SET and spec.kind.endswith('_array'):
        value = Parameter.from_parameter_msg(ParameterMsg(name=spec.name, value=_empty(spec.kind)))
    else:
        value = canonical(spec, declared)
    reason = spec.check(schema_value(spec, value.value))
    if reason:
        msg = f'invalid parameters for {node.get_name()}: {reason}'
        raise ValueError(msg)
    final = descriptor(spec)
    if final.dynamic_typing and value.type_ != declared.type_:
        fixed = descriptor(spec)
        fixed.dynamic_typing, fixed.read_only, fixed.type = False, False, value.type_.value
        node.set_descriptor(spec.name, fixed, value.get_parameter_value())
    node.set_descriptor(spec.name, final, value.get_parameter_value())
    if value.type_ != declared.type_ and not spec.read_only:
        node.set_parameters([value])   # announce the converted value on /parameter_events
    return value


def undeclared_reason(name: str, node: str, declared: list[str]) -> str:
    """Why ``name`` cannot be set on ``node``, with the closest declared names."""
    close = difflib.get_close_matches(name, declared, n=3)
    hint = f' (did you mean {" or ".join(close)}?)' if close else ''
    return f'{name} is not declared by {node}{hint}'


class AtomicParameterService:
    """The six standard parameter services, with ``set_parameters`` applied as one change.

    rclpy's own service sets the parameters of one ``SetParameters`` request one by one, so
    ``ros2 param load`` of a consistent file (``u0`` and ``lam`` raised together, a
    disturbance schedule's times and values) is half applied. Here the writable parameters of
    a request are set with ``set_parameters_atomically``: all of them, or none, each failed
    one with the reason. Read-only parameters are refused one by one, as every ROS 2 node
    refuses them on a running node, and do not hold back the rest; a name the node does not
    declare fails the whole request. The other five services answer as rclpy's do.
    """

    def __init__(self, node: Node):
        self._node = weakref.ref(node)
        name = node.get_name()
        for srv, suffix, handler in (
                (DescribeParameters, 'describe_parameters', self._describe),
                (GetParameters, 'get_parameters', self._get),
                (GetParameterTypes, 'get_parameter_types', self._get_types),
                (ListParameters, 'list_parameters', self._list),
                (SetParameters, 'set_parameters', self._set),
                (SetParametersAtomically, 'set_parameters_atomically', self._set_atomically)):
            node.create_service(srv, f'{name}/{suffix}', handler, qos_profile=qos_profile_parameters)

    @property
    def node(self) -> Node:
        node = self._node()
        if node is None:
            msg = 'the node of this parameter service is gone'
            raise ReferenceError(msg)
        return node

    def _describe(self, request: DescribeParameters.Request, response: DescribeParameters.Response) -> Any:
        node = self.node
        if not all(node.has_parameter(n) for n in request.names):   # rclpy: nothing if one is unknown
            return response
        for name in request.names:
            desc = copy.copy(node.describe_parameter(name))
            # rclpy retypes a dynamic descriptor to every value tried, refused ones too
            desc.type = int(node.get_parameter(name).type_)
            response.descriptors.append(desc)
        return response

    def _get(self, request: GetParameters.Request, response: GetParameters.Response) -> Any:
        node = self.node
        try:
            response.values = [p.get_parameter_value() for p in node.get_parameters(list(request.names))]
        except (ParameterNotDeclaredException, ParameterUninitializedException):
            response.values = []
        return response

    def _get_types(self, request: GetParameterTypes.Request, response: GetParameterTypes.Response) -> Any:
        node = self.node
        if all(node.has_parameter(n) for n in request.names):
            response.types = [int(t) for t in node.get_parameter_types(list(request.names))]
        return response

    def _list(self, request: ListParameters.Request, response: ListParameters.Response) -> Any:
        try:
            response.result = self.node.list_parameters(list(request.prefixes), request.depth)
        except (TypeError, ValueError):
            response.result = ListParametersResult()
        return response

    def _set(self, request: SetParameters.Request, response: SetParameters.Response) -> Any:
        params = [Parameter.from_parameter_msg(p) for p in request.parameters]
        response.results = self.apply(params)
        return response

    def _set_atomically(self, request: SetParametersAtomically.Request,
                        response: SetParametersAtomically.Response) -> Any:
        params = [Parameter.from_parameter_msg(p) for p in request.parameters]
        response.result = self._atomically(params)
        return response

    def apply(self, params: list[Parameter]) -> list[SetParametersResult]:
        """One result per parameter: read-only ones refused, the others set as one change."""
        node = self.node
        undeclared = self._undeclared(params)
        if undeclared:
            return [SetParametersResult(successful=False, reason=undeclared) for _ in params]
        read_only = {p.name for p in params if node.describe_parameter(p.name).read_only}
        writable = [p for p in params if p.name not in read_only]
        result = self._atomically(writable) if writable else SetParametersResult(successful=True)
        return [SetParametersResult(successful=False, reason=f'Trying to set a read-only parameter: {p.name}.')
                if p.name in read_only else result for p in params]

    def _undeclared(self, params: list[Parameter]) -> str:
        """Why ``params`` cannot be set because a name is not declared ('' if all are)."""
        node = self.node
        undeclared = [p.name for p in params if not node.has_parameter(p.name)]
        if not undeclared:
            return ''
        declared = node.list_parameters([], 0).names
        reasons = [undeclared_reason(name, node.get_fully_qualified_name(), declared) for name in undeclared]
        return f'{"; ".join(reasons)}; nothing set'

    def _atomically(self, params: list[Parameter]) -> SetParametersResult:
        undeclared = self._undeclared(params)
        if undeclared:
            return SetParametersResult(successful=False, reason=undeclared)
        schemas = _SCHEMAS.get(self.node)
        refusal = schemas.refusal(params) if schemas is not None else None
        if refusal is not None:
            return refusal
        try:
            return self.node.set_parameters_atomically(params)
        except ParameterException as exc:   # e.g. a name the node does not declare
            return SetParametersResult(successful=False, reason=str(exc))


class SchemaParameters:
    """A schema declared on a node: current values, validation and change notification.

    ``on_change(changes)`` is called after an accepted set with the changed names and
    values; ``extra_check(candidate)`` may add reasons (e.g. a check against the plant).
    ``values`` are schema values (arrays as tuples), whatever ROS form a value was set in.
    """

    def __init__(self, node: Node, schema: Schema,
                 on_change: Callable[[dict[str, Any]], None] | None = None,
                 extra_check: Callable[[dict[str, Any]], list[str]] | None = None,
                 defaults: Mapping[str, Any] | None = None):
        self.node = node
        self.schema = schema
        self._on_change = on_change
        self._extra_check = extra_check
        self.values: dict[str, Any] = {}
        defaults = {**schema.defaults(), **(defaults or {})}
        schemas = _node_schemas(node)
        for spec in schema:
            declared = _declare(node, spec, spec.coerce(defaults[spec.name]))
            self.values[spec.name] = schema_value(spec, declared.value)
        reasons = self.schema.validate(self.values) + (self._extra_check(self.values) if self._extra_check else [])
        if reasons:
            msg = f'invalid parameters for {node.get_name()}: {"; ".join(reasons)}'
            raise ValueError(msg)
        schemas.specs.update(schema.specs)
        schemas.checks.append(self._validate)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    def _mine(self, params: list[Parameter]) -> dict[str, Any]:
        return {p.name: schema_value(self.schema.specs[p.name], p.value) for p in params if p.name in self.schema}

    def _validate(self, params: list[Parameter]) -> SetParametersResult:
        changes = self._mine(params)
        if not changes:
            return SetParametersResult(successful=True)
        unset = [n for n, v in changes.items() if v is None]
        if unset:   # rclpy would undeclare a dynamically typed parameter set to "not set"
            reason = f'{", ".join(unset)} cannot be unset (an empty list is written [])'
            return SetParametersResult(successful=False, reason=reason)
        candidate = {**self.values, **changes}
        reasons = self.schema.validate(candidate)
        if not reasons and self._extra_check:
            reasons = self._extra_check(candidate)
        if reasons:
            reason = '; '.join(reasons)
            self.node.get_logger().warning(f'refused {", ".join(changes)}: {reason}')
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _apply(self, params: list[Parameter]) -> None:
        changes = self._mine(params)
        if not changes:
            return
        self.values.update(changes)
        if self._on_change:
            self._on_change(changes)
