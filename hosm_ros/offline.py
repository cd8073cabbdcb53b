"""Run a scenario offline: the same plant and controller parameters, no ROS, no processes.

``hosm launch`` starts the plant and controller nodes of a scenario over DDS; this module
builds the same :class:`plant_sim.Simulation` and :class:`hosm_ros.control.Controller` from
the same parameter files and steps them in one loop. It is what the scenario tests use to
check that each scenario does what its description says, and what a user can call to try
gains in a notebook::

    from hosm_ros.offline import simulate
    run = simulate('tanks_benchmark_equal')
    run.output('h1')[-1]
    run = simulate('motor_position', overrides={'controller': {'u0': 0.3}})

``overrides`` (``{node name: {parameter: value}}``) are checked and applied as
``hosm launch --set node:parameter=value`` checks and applies them (:mod:`hosm_ros.cli.overrides`):
an unknown node or parameter is refused, a value given replaces the files' value.

Only scenarios with one controller can run offline.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hosm_ros import scenario as scenario_mod
from hosm_ros.cli import overrides as overrides_mod
from hosm_ros.control import Controller
from plant_sim import MODELS, Simulation, SimulationSettings
from plant_sim.closed_loop import Trajectory
from plant_sim.disturbance import DisturbanceSchedule, disturbance_parameters
from plant_sim.schema import Schema


#: Overrides, as ``hosm launch --set`` takes them: ``{node name: {parameter: value}}``.
Overrides = Mapping[str, Mapping[str, Any]]


def params_dir() -> Path:
    """The source tree's params/ when run from it, else the installed share/hosm_ros/params."""
    source = Path(__file__).resolve().parent.parent / 'params'
    if source.is_dir():
        return source
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory('hosm_ros')) / 'params'


@dataclass(frozen=True)
class OfflineRun:
    """A scenario's trajectory with the controller's view of each step."""

    trajectory: Trajectory
    reference: np.ndarray   # row k: the references of step k, one per channel
    stop_reason: str | None

    def output(self, name: str) -> np.ndarray:
        return self.trajectory.output(name)

    def state(self, name: str) -> np.ndarray:
        return self.trajectory.state(name)

    @property
    def t(self) -> np.ndarray:
        return self.trajectory.t

    @property
    def u(self) -> np.ndarray:
        return self.trajectory.u

    @property
    def s(self) -> np.ndarray:
        return self.trajectory.s


def _pick(values: Mapping[str, Any], schema: Schema) -> dict[str, Any]:
    return {k: (tuple(v) if isinstance(v, list) else v) for k, v in values.items() if k in schema.specs}


def build_plant(scn: scenario_mod.Scenario) -> tuple[Simulation, DisturbanceSchedule]:
    """The simulation and disturbance schedule a scenario's plant files describe."""
    plant_values = {**scn.plant.file_parameters(), **scn.plant.parameters}
    model_name = plant_values.get('model') or scenario_mod.PLANT_EXECUTABLES[scn.plant.executable]
    model_type, params_type = MODELS[model_name]
    model_schema = Schema.from_dataclass(params_type)
    model = model_type(model_schema.build(params_type, _pick(plant_values, model_schema)))
    sim_schema = Schema.from_dataclass(SimulationSettings)
    settings = sim_schema.build(SimulationSettings, _pick(plant_values, sim_schema))
    x0 = plant_values.get('initial_state') or None
    sim = Simulation(model, settings, x0)
    d_schema = disturbance_parameters(model_type)
    d_values = {**d_schema.defaults(), **_pick(plant_values, d_schema)}
    return sim, DisturbanceSchedule(model_type, d_values)


def build(scn: scenario_mod.Scenario) -> tuple[Simulation, Controller, DisturbanceSchedule]:
    """The simulation, controller and disturbance schedule a scenario's files describe."""
    if len(scn.controllers) != 1:
        msg = f'scenario {scn.name}: offline runs take exactly one controller, not {len(scn.controllers)}'
        raise scenario_mod.ScenarioError(msg)
    sim, schedule = build_plant(scn)
    model = sim.model
    ctrl_node = scn.controllers[0]
    ctrl_values = {**ctrl_node.file_parameters(), **ctrl_node.parameters}
    algorithm = ctrl_values.get('algorithm', 'khan')
    controller = Controller(algorithm, dt=float(ctrl_values.get('dt', sim.settings.dt)))
    controller.plant_outputs = tuple(model.output_names)   # names checked as the node checks them
    d0 = schedule.at(0.0)
    controller.setpoint_problems = lambda sp: model.setpoint_problems(sp, d0)
    gains = {k: v for k, v in ctrl_values.items() if k in controller.schema}
    controller.configure(gains)
    controller.reset()
    return sim, controller, schedule


def with_overrides(scn: scenario_mod.Scenario, overrides: Overrides | None) -> scenario_mod.Scenario:
    """``scn`` with ``overrides`` on top of its nodes' parameters, as ``hosm launch --set`` gives
    them (checked by :func:`hosm_ros.cli.overrides.check`: an unknown node or name is refused
    with :class:`~hosm_ros.cli.overrides.OverrideError`). A plant's ``duration`` override sets
    the run's duration, as it does for the plant node."""
    if not overrides:
        return scn
    overrides_mod.check(scn, overrides, recording=False)
    nodes = tuple(dataclasses.replace(n, parameters={**n.parameters, **overrides.get(n.name, {})})
                  if overrides.get(n.name) else n for n in scn.nodes)
    duration = overrides.get(scn.plant.name, {}).get('duration')
    return dataclasses.replace(scn, nodes=nodes, duration=float(duration) if duration else scn.duration)


def load(name_or_path: str, params: Path | None = None, overrides: Overrides | None = None) -> scenario_mod.Scenario:
    """The scenario (by name or path, in ``params`` or the suite's params/) with ``overrides``."""
    folder = params or params_dir()
    return with_overrides(scenario_mod.load(scenario_mod.find(name_or_path, folder), folder), overrides)


def simulate(name_or_path: str, duration: float | None = None, params: Path | None = None,
             overrides: Overrides | None = None) -> OfflineRun:
    """Run a scenario (by name or path) for its duration (or ``duration``) of sim time, with
    ``overrides`` (``{node: {parameter: value}}``) applied as ``hosm launch --set`` applies them."""
    scn = load(name_or_path, params, overrides)
    sim, controller, schedule = build(scn)
    model = sim.model
    steps = round((duration or scn.duration) / sim.settings.dt)
    t, x, y, u, s, r = [], [], [], [], [], []
    reason = None
    for _ in range(steps):
        yk = sim.measure()
        step = controller.step(sim.t, yk, model.output_names)
        if not all(np.isfinite(step.u)):
            reason = f'step {sim.k}: non-finite command {list(step.u)}'
            break
        t.append(sim.t)
        x.append(sim.x.copy())
        y.append(yk.copy())
        r.append(step.reference)
        s.append(step.s)
        sim.step(step.u, schedule.at(sim.t))
        u.append(sim.u.copy())
        reason = model.stop_reason(sim.x)
        if reason:
            break
    traj = Trajectory(np.array(t), np.array(x), np.array(y), np.array(u), np.array(s),
                      model.output_names, model.state_names)
    return OfflineRun(traj, np.array(r), reason)
