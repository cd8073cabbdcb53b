"""Scenario files: which nodes a run starts, with which parameter files, for how long.

A scenario is a YAML file in ``params/scenarios/``::

    scenario:
      name: motor_position
      description: DC motor position steps with Khan's law
      mode: lockstep              # or realtime
      duration: 6.0               # s of sim time
      record: {storage: mcap, compression: zstd, topics: []}
      nodes:
        - executable: motor_plant
          params_files: [motor_plant.yaml]        # relative to params/
          parameters: {load_torque: 0.0}          # overrides, as in a params file
        - executable: controller
          params_files: [khan_motor_position.yaml]

Parameter files are ordinary ROS 2 files (``node: ros__parameters: ...``); the launcher
adds the run's own settings (mode, duration, how many subscribers to wait for) on top.
This module only reads and checks; ``hosm launch`` starts the processes.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from typing import Any

import yaml

ROLES = ('plant', 'controller', 'supervisor', 'other')
#: The model each plant executable serves unless its ``model`` parameter says otherwise.
PLANT_EXECUTABLES = {'plant': 'motor', 'motor_plant': 'motor', 'tanks_plant': 'tanks_rig',
                     'engine_plant': 'genset', 'abs_plant': 'abs'}


class ScenarioError(ValueError):
    """A scenario file is missing, malformed or inconsistent."""


@dataclass(frozen=True)
class NodeSpec:
    executable: str
    name: str
    role: str
    params_files: tuple[Path, ...] = ()
    parameters: dict[str, Any] = field(default_factory=dict)

    def file_parameters(self) -> dict[str, Any]:
        """What the parameter files give this node, in order: ``/**``, then its own name."""
        out: dict[str, Any] = {}
        for path in self.params_files:
            data = yaml.safe_load(path.read_text(encoding='utf-8')) or {}
            for key in ('/**', self.executable, self.name, f'/{self.name}'):
                section = data.get(key) if isinstance(data, dict) else None
                if isinstance(section, dict) and isinstance(section.get('ros__parameters'), dict):
                    out.update(section['ros__parameters'])
        return out


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    mode: str
    duration: float
    nodes: tuple[NodeSpec, ...]
    record: dict[str, Any]
    path: Path

    @property
    def plant(self) -> NodeSpec:
        return next(n for n in self.nodes if n.role == 'plant')

    @property
    def controllers(self) -> tuple[NodeSpec, ...]:
        return tuple(n for n in self.nodes if n.role == 'controller')

    @property
    def supervisor(self) -> NodeSpec | None:
        return next((n for n in self.nodes if n.role == 'supervisor'), None)

    def node_parameters(self, node: NodeSpec, recorded: Callable[[str], bool] = lambda topic: False,
                        recorder_clock: bool = False) -> dict[str, Any]:
        """The run's own parameters for ``node``, on top of its files and overrides.

        Each node waits until everyone who listens to its topics does, so that no step is
        lost: ``recorded(topic)`` tells whether the recorder takes a topic, and
        ``recorder_clock`` whether it listens to /clock (for its timestamps).

        The suite's nodes run without ``use_sim_time``: a controller's law reads the time of
        each state from its stamp (sim time), every timer of the suite runs on the steady clock,
        and the recorder takes /clock itself; a node with ``use_sim_time`` subscribes to /clock,
        one delivery per node per step that none of them used (issue 13: about a tenth of a
        supervised step's deliveries). So ``ros2 param get`` of a controller's ``use_sim_time``
        says ``False``: its ROS clock is the system's, which is what it runs on. Other
        executables (a user's own node) keep ``use_sim_time: true``, as before.
        """
        n = len(self.controllers)
        supervisor = self.supervisor

        def readers(names: list[str], topic: str) -> list[str]:
            """Who must listen on ``topic`` before it starts, by name: ``names``, and the recorder."""
            return names + [RECORDER] * recorded(topic)

        if node.role == 'plant':
            return {'mode': self.mode, 'duration': self.duration,
                    'required_subscribers': n + (supervisor is not None) + recorded('/plant/state'),
                    'required_readers': readers([c.name for c in self.controllers]
                                                + ([supervisor.name] if supervisor else []), '/plant/state'),
                    'required_signal_readers': readers([], '/plant/signals'),
                    'required_clock_subscribers': int(recorder_clock)}
        if node.role == 'supervisor':
            plant = {**self.plant.file_parameters(), **self.plant.parameters}
            return {'mode': self.mode, 'dt': float(plant.get('dt', 1e-3)),
                    'controllers': [c.name for c in self.controllers],
                    'required_subscribers': 1 + recorded('/plant/command'),
                    'required_readers': readers([self.plant.name], '/plant/command'),
                    'required_event_subscribers': int(recorded(f'/{node.name}/events'))}
        run: dict[str, Any] = {}
        if node.role == 'other':
            run['use_sim_time'] = True
        if node.role == 'controller':
            if supervisor is not None:
                run['supervised'] = True
                run['required_subscribers'] = 1 + recorded(f'/{node.name}/command')
                run['required_readers'] = readers([supervisor.name], f'/{node.name}/command')
                run['required_status_subscribers'] = 1 + recorded(f'/{node.name}/status')
            else:
                run['required_subscribers'] = 1 + recorded('/plant/command')
                run['required_readers'] = readers([self.plant.name], '/plant/command')
                run['required_status_subscribers'] = int(recorded(f'/{node.name}/status'))
        return run

    def plant_mirror(self, plant_parameters: dict[str, Any]) -> dict[str, Any]:
        """What a controller is told of the plant: its model and ``plant.<name>`` values.

        Only the parameters the plant node was given (files and overrides) are copied; the
        rest are the model's defaults on both sides.
        """
        from plant_sim import MODELS
        from plant_sim.disturbance import disturbance_parameters
        from plant_sim.schema import Schema

        model = str(plant_parameters.get('model') or PLANT_EXECUTABLES.get(self.plant.executable, ''))
        if model not in MODELS:
            return {}
        model_type, params_type = MODELS[model]
        names = set(Schema.from_dataclass(params_type).specs) | set(disturbance_parameters(model_type).specs)
        return {'plant_model': model,
                **{f'plant.{k}': v for k, v in plant_parameters.items() if k in names}}


def default_name(executable: str) -> str:
    return executable


def role_of(executable: str) -> str:
    if executable == 'plant' or executable.endswith('_plant'):
        return 'plant'
    if executable == 'controller':
        return 'controller'
    if executable == 'supervisor':
        return 'supervisor'
    return 'other'


def find(name_or_path: str, params_dir: Path) -> Path:
    """A scenario by path, or by name in ``params_dir/scenarios``."""
    candidate = Path(name_or_path)
    if candidate.suffix in ('.yaml', '.yml') and candidate.is_file():
        return candidate
    named = params_dir / 'scenarios' / f'{name_or_path}.yaml'
    if named.is_file():
        return named
    available = sorted(p.stem for p in (params_dir / 'scenarios').glob('*.yaml'))
    msg = f'no scenario {name_or_path!r} (available: {", ".join(available) or "none"})'
    raise ScenarioError(msg)


#: The keys a scenario file may have, at each level; anything else is a typo or a setting
#: that would be silently ignored, so it is refused with the closest key.
FILE_KEYS = ('scenario',)
SCENARIO_KEYS = ('name', 'description', 'mode', 'duration', 'record', 'nodes')
NODE_KEYS = ('executable', 'name', 'role', 'params_files', 'parameters')
RECORD_KEYS = ('storage', 'compression', 'topics', 'enabled')
MODES = ('lockstep', 'realtime')
#: rcl's rule for a node name (rmw_validate_node_name): letters, digits, underscores, no
#: leading digit, at most 255 characters.
NODE_NAME = re.compile(r'[A-Za-z_][A-Za-z0-9_]{0,254}')
#: A scenario name becomes a bag folder name (``<bag-dir>/<name>_<time>``): one plain path
#: component, never hidden, never ``..``.
SCENARIO_NAME = re.compile(r'[A-Za-z0-9_][A-Za-z0-9_.-]{0,199}')
RECORDER = 'recorder'   # the name hosm launch gives its recorder


def _fail(path: Path, key: str, problem: str) -> ScenarioError:
    """The one-line refusal: ``scenario <file>: <key>: <problem>``."""
    return ScenarioError(f'scenario {path}: {key}: {problem}')


def _check_keys(path: Path, where: str, data: dict, allowed: tuple[str, ...]) -> None:
    for key in data:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f'did you mean {close[0]}?' if close else f'the keys are {", ".join(allowed)}'
            raise _fail(path, f'{where}{key}', f'unknown key ({hint})')


def _one_line(exc: Exception) -> str:
    return ' '.join(str(exc).split())


def package_params_roots(params_dir: Path) -> tuple[Path, ...]:
    """Where the package's parameter files may really live, after symbolic links.

    The params folder itself, and the source tree's params/ this package runs from: an
    editable install links the whole folder there, ``colcon build --symlink-install`` links
    each installed file to its source.
    """
    roots = [params_dir.resolve()]
    source = Path(__file__).resolve().parent.parent / 'params'
    if source.is_dir() and source.resolve() not in roots:
        roots.append(source.resolve())
    return tuple(roots)


def _params_file(path: Path, key: str, name: object, params_dir: Path) -> Path:
    """A parameter file named relative to params/, checked to be one of the package's own."""
    if not isinstance(name, str) or not name.strip():
        raise _fail(path, key, f'a parameter file is named relative to {params_dir}, not {name!r}')
    relative = PurePath(name)
    if relative.is_absolute() or '..' in relative.parts:
        raise _fail(path, key, f'{name} is outside the package\'s params folder {params_dir} '
                               '(name a file relative to it, without ..)')
    file = params_dir / relative
    if not file.is_file():
        raise _fail(path, key, f'parameter file {name} not found in {params_dir}')
    real = file.resolve()
    if not any(real.is_relative_to(root) for root in package_params_roots(params_dir)):
        raise _fail(path, key, f'{name} is a link to {real}, outside the package\'s params folder')
    return file


def _node(path: Path, i: int, entry: object, params_dir: Path) -> NodeSpec:
    """One entry of ``nodes``, every key checked; errors name ``nodes[i].<key>``."""
    where = f'nodes[{i}]'
    if not isinstance(entry, dict) or 'executable' not in entry:
        raise _fail(path, where, 'a node entry is a mapping with an "executable"')
    _check_keys(path, f'{where}.', entry, NODE_KEYS)
    exe = entry['executable']
    if not isinstance(exe, str) or not exe.strip():
        raise _fail(path, f'{where}.executable', f'must name a hosm_ros executable, not {exe!r}')
    name_key = f'{where}.name' if 'name' in entry else f'{where}.executable'
    name = entry.get('name', default_name(exe))
    if not isinstance(name, str) or not NODE_NAME.fullmatch(name):
        also = '' if 'name' in entry else '; give the node a valid name:'
        raise _fail(path, name_key, f'{name!r} is not a valid ROS node name (letters, digits and underscores, '
                                    f'not starting with a digit){also}')
    if name == RECORDER:
        raise _fail(path, name_key, f'{RECORDER!r} is the name of the recorder hosm launch starts; '
                                    'give this node another name')
    files = entry.get('params_files') or []
    if not isinstance(files, list):
        raise _fail(path, f'{where}.params_files', f'must be a list of files relative to {params_dir}')
    paths = tuple(_params_file(path, f'{where}.params_files[{j}]', f, params_dir) for j, f in enumerate(files))
    role = entry.get('role', role_of(exe))
    if role not in ROLES:
        raise _fail(path, f'{where}.role', f'must be one of {", ".join(ROLES)}, not {role!r}')
    parameters = entry.get('parameters') or {}
    if not isinstance(parameters, dict) or not all(isinstance(k, str) for k in parameters):
        raise _fail(path, f'{where}.parameters', 'must be a mapping of parameter names to values')
    return NodeSpec(exe, name, role, paths, parameters)


def _record(path: Path, record: object) -> dict[str, Any]:
    """The ``record`` mapping: which storage and compression, which topics, recorded or not."""
    from hosm_ros.bag.writer import COMPRESSIONS, STORAGES
    record = {} if record is None else record
    if not isinstance(record, dict):
        raise _fail(path, 'record', 'must be a mapping (storage, compression, topics, enabled)')
    _check_keys(path, 'record.', record, RECORD_KEYS)
    choices = {'storage': tuple(STORAGES), 'compression': COMPRESSIONS}
    for key, allowed in choices.items():
        if key in record and record[key] not in allowed:
            raise _fail(path, f'record.{key}', f'must be one of {", ".join(allowed)}, not {record[key]!r}')
    topics = record.get('topics') or []
    if not isinstance(topics, list) or not all(isinstance(x, str) and x for x in topics):
        raise _fail(path, 'record.topics', 'must be a list of topic names (empty: every topic)')
    if not isinstance(record.get('enabled', True), bool):
        raise _fail(path, 'record.enabled', f'must be true or false, not {record["enabled"]!r}')
    return record


def _duration(path: Path, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise _fail(path, 'duration', f'must be a finite number of seconds > 0, not {value!r}')
    return float(value)


def _scenario_name(path: Path, value: object, given: bool) -> str:
    """The scenario's name (given, or the file's stem), safe as a bag folder name inside ``--bag-dir``."""
    if not isinstance(value, str) or not SCENARIO_NAME.fullmatch(value) or '..' in value:
        whose = '' if given else ' (the file\'s name, as the scenario has no name:)'
        raise _fail(path, 'name', f'{value!r}{whose} cannot name a bag folder: use letters, digits, _ . and - '
                                  '(no path separator, no .., not starting with .)')
    return value


def _check_roles(path: Path, nodes: list[NodeSpec]) -> None:
    """One plant, unique names, at most one supervisor, and one that chooses among several controllers."""
    if sum(n.role == 'plant' for n in nodes) != 1:
        raise _fail(path, 'nodes', 'a scenario needs exactly one plant node')
    names = [n.name for n in nodes]
    if len(set(names)) != len(names):
        raise _fail(path, 'nodes', f'node names must be unique, got {names}')
    if sum(n.role == 'supervisor' for n in nodes) > 1:
        raise _fail(path, 'nodes', 'a scenario has at most one supervisor')
    if sum(n.role == 'controller' for n in nodes) > 1 and not any(n.role == 'supervisor' for n in nodes):
        raise _fail(path, 'nodes', 'several controllers need a supervisor (only one may command the plant)')


def load(path: Path, params_dir: Path) -> Scenario:
    """Read and check a scenario file; any problem is a one-line :class:`ScenarioError` naming its key."""
    try:
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        msg = f'scenario {path}: cannot read it: {_one_line(exc)}'
        raise ScenarioError(msg) from exc
    if not isinstance(data, dict) or not isinstance(data.get('scenario'), dict):
        msg = f'scenario {path}: a scenario file has a top-level "scenario:" mapping'
        raise ScenarioError(msg)
    _check_keys(path, '', data, FILE_KEYS)
    s = data['scenario']
    _check_keys(path, '', s, SCENARIO_KEYS)
    mode = s.get('mode', 'lockstep')
    if mode not in MODES:
        raise _fail(path, 'mode', f'must be lockstep or realtime, not {mode!r}')
    duration = _duration(path, s.get('duration'))
    name = _scenario_name(path, s.get('name', path.stem), 'name' in s)
    description = s.get('description', '')
    if not isinstance(description, str):
        raise _fail(path, 'description', 'must be text')
    entries = s.get('nodes') or []
    if not isinstance(entries, list):
        raise _fail(path, 'nodes', 'must be a list of node entries')
    nodes = [_node(path, i, entry, params_dir) for i, entry in enumerate(entries)]
    _check_roles(path, nodes)
    record = _record(path, s.get('record'))
    return Scenario(name, description.strip(), mode, duration, tuple(nodes), record, path)
