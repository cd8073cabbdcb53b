"""``hosm launch --set NODE:NAME=VALUE``: parsed and checked before anything starts.

A node ignores a parameter it does not declare (rclpy drops undeclared overrides without a
word), so a misspelt ``--set controller:uo=0.3`` would run with the file's ``u0``. The names a
node of a scenario declares are known offline from the schemas the node declares (the plant:
its node settings, the simulation, its model and the model's disturbances; a controller: its
node settings, its law's controller schema and the ``plant.*`` mirror; the supervisor and the
recorder: their settings), so an unknown node or name is refused with the close matches
before the launch prints its banner. Nodes of another kind (role ``other``) are not checked.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import yaml

from hosm_ros import scenario as scenario_mod
from hosm_ros.cli.errors import did_you_mean

#: Parameters every rclpy node declares itself, beside its schemas.
ROS_PARAMETERS = ('use_sim_time', 'start_type_description_service')
#: Prefix of the QoS override parameters rclpy reads for publishers and subscriptions.
QOS_PREFIX = 'qos_overrides.'


class OverrideError(ValueError):
    """A ``--set`` that is malformed, or names a node or parameter the run does not have."""


def parse(items: Iterable[str]) -> dict[str, dict[str, object]]:
    """``['controller:u0=0.3']`` -> ``{'controller': {'u0': 0.3}}``; the value is read as YAML,
    and nothing after the ``=`` is the empty string (``supervisor:fallback_controller=``: none),
    not YAML's null, which no string parameter takes (write ``null`` for that)."""
    result: dict[str, dict[str, object]] = {}
    for item in items:
        node, sep, rest = item.partition(':')
        name, eq, value = rest.partition('=')
        if not sep or not eq or not node or not name.strip():
            msg = f'--set takes NODE:NAME=VALUE, not {item!r}'
            raise OverrideError(msg)
        if name == 'run_id':
            msg = '--set cannot give run_id: hosm launch names each run itself'
            raise OverrideError(msg)
        try:
            parsed = yaml.safe_load(value) if value.strip() else ''
        except yaml.YAMLError as exc:
            msg = f'--set {item!r}: the value is not YAML: {" ".join(str(exc).split())}'
            raise OverrideError(msg) from None
        result.setdefault(node, {})[name] = parsed
    return result


def check(scn: scenario_mod.Scenario, overrides: Mapping[str, Mapping[str, object]], recording: bool) -> None:
    """Refuse an override of a node the run does not start, or of a name that node does not declare."""
    nodes = {n.name: n for n in scn.nodes}
    known = [*nodes, *([scenario_mod.RECORDER] if recording else [])]
    for node_name, values in overrides.items():
        if node_name not in known:
            hint = did_you_mean(node_name, known)
            msg = f'--set names no node of scenario {scn.name}: {node_name!r}{hint}; its nodes: {", ".join(known)}'
            raise OverrideError(msg)
        names = declared(scn, nodes.get(node_name), overrides)
        if names is None:
            continue
        for name in values:
            if name not in names and name not in ROS_PARAMETERS and not name.startswith(QOS_PREFIX):
                msg = (f'--set {node_name}:{name}: node {node_name} has no parameter {name!r}'
                       f'{did_you_mean(name, names)}; hosm param list /{node_name} lists them on a running node')
                raise OverrideError(msg)


def declared(scn: scenario_mod.Scenario, node: scenario_mod.NodeSpec | None,
             overrides: Mapping[str, Mapping[str, object]]) -> set[str] | None:
    """The parameter names ``node`` declares in this run (``None``: the recorder), or None
    when they cannot be known offline (a node of another kind, a model or law that does not exist,
    which the node itself then refuses)."""
    if node is None:
        from hosm_ros.nodes.recorder import SCHEMA
        return set(SCHEMA.specs)
    values = {**node.file_parameters(), **node.parameters, **overrides.get(node.name, {})}
    if node.role == 'plant':
        return _plant_parameters(str(values.get('model') or scenario_mod.PLANT_EXECUTABLES.get(node.executable, '')))
    if node.role == 'controller':
        return _controller_parameters(scn, values, overrides)
    if node.role == 'supervisor':
        from hosm_ros.supervision import SUPERVISOR_SCHEMA
        return set(SUPERVISOR_SCHEMA.specs)
    return None


def _model_parameters(model: str) -> set[str] | None:
    """The names of a plant model's parameters and disturbances, or None for an unknown model."""
    from plant_sim import MODELS
    from plant_sim.disturbance import disturbance_parameters
    from plant_sim.schema import Schema
    if model not in MODELS:
        return None
    model_type, params_type = MODELS[model]
    return set(Schema.from_dataclass(params_type).specs) | set(disturbance_parameters(model_type).specs)


def _plant_parameters(model: str) -> set[str] | None:
    from hosm_ros.nodes.plant import NODE_SCHEMA, SIM_SCHEMA
    names = _model_parameters(model)
    return None if names is None else names | set(NODE_SCHEMA.specs) | set(SIM_SCHEMA.specs)


def _controller_parameters(scn: scenario_mod.Scenario, values: Mapping[str, Any],
                           overrides: Mapping[str, Mapping[str, object]]) -> set[str] | None:
    from hosm_ros.control.controller import controller_schema
    from hosm_ros.nodes.controller import NODE_SCHEMA
    from plant_sim.schema import SchemaError
    algorithm = str(values.get('algorithm', NODE_SCHEMA.specs['algorithm'].default))
    try:
        law = set(controller_schema(algorithm).specs)
    except SchemaError:
        return None
    plant = scn.plant
    plant_values = {**plant.file_parameters(), **plant.parameters, **overrides.get(plant.name, {})}
    model = str(plant_values.get('model') or scenario_mod.PLANT_EXECUTABLES.get(plant.executable, ''))
    mirror = {f'plant.{name}' for name in _model_parameters(model) or ()}
    return law | set(NODE_SCHEMA.specs) | mirror
