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

A scenario with a supervisor runs offline as its lockstep run does over ROS
(:func:`simulate_supervised`): every controller answers every state, the supervisor's rules
(:class:`hosm_ros.supervision.Board`) decide who commands each step, and a switch hands over as
the controller node's ``set_active`` does.

:func:`simulate_batch` runs many variants of one scenario together (``hosm sweep``): one set of
overrides per run, one :class:`plant_sim.Simulation` with ``runs = B``, one controller
configured per run (:meth:`Controller.configure_runs`), stepped once per step for every run
with numpy. Each run ends where :func:`simulate` would end it (its first non-finite command,
the model's stop, its own duration); what the batch computes for a run after its end is not
kept (NaN in :class:`BatchRun`). Run ``j`` of a batch gives what ``simulate`` gives with run
``j``'s overrides, to rounding (``test_batch_offline``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hosm_ros import scenario as scenario_mod
from hosm_ros.cli import overrides as overrides_mod
from hosm_ros.control import Controller
from plant_sim import MODELS, Simulation, SimulationSettings
from plant_sim.batch import stack_params
from plant_sim.closed_loop import Trajectory
from plant_sim.model import ModelError
from plant_sim.disturbance import DisturbanceSchedule, disturbance_parameters
from plant_sim.schema import Schema, SchemaError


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
class Switch:
    """A switch of a supervised run: at ``step`` ``to`` took over from ``source`` (schedule,
    fault, start), with the jump ``bump`` of the command (0 at the start)."""

    step: int
    from_controller: str
    to_controller: str
    source: str
    bumpless: bool
    bump: float


@dataclass(frozen=True)
class OfflineRun:
    """A scenario's trajectory with the controller's view of each step (a supervised run: the
    commanding controller's), who commanded each step and the switches (supervised runs)."""

    trajectory: Trajectory
    reference: np.ndarray   # row k: the references of step k, one per channel
    stop_reason: str | None
    controller: tuple[str, ...] = ()     # supervised: the controller whose command step k took
    switches: tuple[Switch, ...] = ()
    faults: tuple[str, ...] = ()         # supervised: each fault, with its step and reason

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


@dataclass(frozen=True)
class PlantParts:
    """What a scenario's plant files say, before anything is built."""

    model_name: str
    model_type: type
    params: Any              # the model's parameter dataclass
    settings: SimulationSettings
    x0: Any                  # initial_state, or None: the model's own
    disturbances: dict[str, Any]


def plant_parts(scn: scenario_mod.Scenario) -> PlantParts:
    """The model, its parameters, the simulation settings, the initial state and the
    disturbance parameters of a scenario's plant node."""
    plant_values = {**scn.plant.file_parameters(), **scn.plant.parameters}
    model_name = plant_values.get('model') or scenario_mod.PLANT_EXECUTABLES[scn.plant.executable]
    model_type, params_type = MODELS[model_name]
    model_schema = Schema.from_dataclass(params_type)
    params = model_schema.build(params_type, _pick(plant_values, model_schema))
    sim_schema = Schema.from_dataclass(SimulationSettings)
    settings = sim_schema.build(SimulationSettings, _pick(plant_values, sim_schema))
    d_schema = disturbance_parameters(model_type)
    d_values = {**d_schema.defaults(), **_pick(plant_values, d_schema)}
    return PlantParts(model_name, model_type, params, settings, plant_values.get('initial_state') or None, d_values)


def build_plant(scn: scenario_mod.Scenario) -> tuple[Simulation, DisturbanceSchedule]:
    """The simulation and disturbance schedule a scenario's plant files describe."""
    parts = plant_parts(scn)
    sim = Simulation(parts.model_type(parts.params), parts.settings, parts.x0)
    return sim, DisturbanceSchedule(parts.model_type, parts.disturbances)


def _controller_values(scn: scenario_mod.Scenario) -> dict[str, Any]:
    """The parameters the scenario's one controller is given (files, then the scenario's)."""
    node = scn.controllers[0]
    return {**node.file_parameters(), **node.parameters}


def _controller(values: Mapping[str, Any], sim_dt: float, outputs: tuple[str, ...]) -> tuple[Controller, dict]:
    """The controller for ``values`` (not yet configured) and the values of its schema."""
    controller = Controller(values.get('algorithm', 'khan'), dt=float(values.get('dt', sim_dt)))
    controller.plant_outputs = outputs   # names checked as the node checks them
    return controller, {k: v for k, v in values.items() if k in controller.schema}


def build(scn: scenario_mod.Scenario) -> tuple[Simulation, Controller, DisturbanceSchedule]:
    """The simulation, controller and disturbance schedule a scenario's files describe."""
    if len(scn.controllers) != 1:
        msg = (f'scenario {scn.name}: build takes exactly one controller, not {len(scn.controllers)} '
               '(a supervised scenario: build_supervised)')
        raise scenario_mod.ScenarioError(msg)
    sim, schedule = build_plant(scn)
    return sim, _configured(_controller_values(scn), sim, schedule), schedule


def _configured(values: Mapping[str, Any], sim: Simulation, schedule: DisturbanceSchedule) -> Controller:
    """A controller with ``values`` for ``sim``'s plant, configured and reset: set points are
    checked against the model under the disturbances at t = 0, as the node checks them."""
    model, d0 = sim.model, schedule.at(0.0)
    controller, gains = _controller(values, sim.settings.dt, tuple(model.output_names))
    controller.setpoint_problems = lambda sp: model.setpoint_problems(sp, d0)
    controller.configure(gains)
    controller.reset()
    return controller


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
    if scn.supervisor is not None:
        return simulate_supervised(scn, duration)
    sim, controller, schedule = build(scn)
    model = sim.model
    steps = round((duration or scn.duration) / sim.settings.dt)
    record = _Record(sim, schedule)
    reason = None
    for _ in range(steps):
        yk = sim.measure()
        step = controller.step(sim.t, yk, model.output_names)
        if not all(map(math.isfinite, step.u)):   # floats: a tenth of np.isfinite's cost on them
            reason = f'step {sim.k}: non-finite command {list(step.u)}'
            break
        record.apply(yk, step)
        reason = model.stop_reason(sim.x)
        if reason:
            break
    return record.run(reason)


class _Record:
    """A single run as it goes: each step applied to the plant (its command held over a period)
    and recorded, the time, state, measurement, reference and sliding variable before it and the
    input held over it, then the :class:`OfflineRun` of them."""

    def __init__(self, sim: Simulation, schedule: DisturbanceSchedule):
        self.sim, self.schedule = sim, schedule
        self.t: list[float] = []
        self.x: list[np.ndarray] = []
        self.y: list[np.ndarray] = []
        self.u: list[np.ndarray] = []
        self.s: list[Any] = []
        self.r: list[Any] = []

    def apply(self, yk: np.ndarray, step: Any) -> None:
        """Record the step before it (``yk`` measured, ``step`` the controller's), then hold its command."""
        sim = self.sim
        self.t.append(sim.t)
        self.x.append(sim.x.copy())
        self.y.append(yk.copy())
        self.r.append(step.reference)
        self.s.append(step.s)
        sim.step(step.u, self.schedule.at(sim.t))
        self.u.append(sim.u.copy())

    def run(self, reason: str | None, **supervised: Any) -> OfflineRun:
        model = self.sim.model
        traj = Trajectory(np.array(self.t), np.array(self.x), np.array(self.y), np.array(self.u), np.array(self.s),
                          model.output_names, model.state_names)
        return OfflineRun(traj, np.array(self.r), reason, **supervised)


def supervisor_settings(scn: scenario_mod.Scenario, dt: float) -> Any:
    """The supervisor's settings in ``scn`` as ``hosm launch`` gives them: its files and values,
    every controller of the scenario supervised unless ``controllers`` is given, the plant's
    ``dt`` unless its own is given."""
    from hosm_ros.supervision import SUPERVISOR_SCHEMA, SupervisorSettings
    node = scn.supervisor
    values = {'controllers': [c.name for c in scn.controllers], 'dt': dt,
              **node.file_parameters(), **node.parameters, 'mode': 'lockstep'}
    return SUPERVISOR_SCHEMA.build(SupervisorSettings, _pick(values, SUPERVISOR_SCHEMA))


def build_supervised(scn: scenario_mod.Scenario) -> tuple[Simulation, dict[str, Controller], Any, DisturbanceSchedule]:
    """The simulation, each supervised controller (by node name), the supervisor's settings and
    the disturbance schedule of a scenario with a supervisor."""
    sim, schedule = build_plant(scn)
    settings = supervisor_settings(scn, float(sim.settings.dt))
    nodes = {c.name: c for c in scn.controllers}
    unknown = [name for name in settings.controllers if name not in nodes]
    if unknown:
        msg = (f'scenario {scn.name}: the supervisor names {", ".join(unknown)}, which the scenario does not start '
               f'(its controllers: {", ".join(nodes)})')
        raise scenario_mod.ScenarioError(msg)
    controllers = {name: _configured({**nodes[name].file_parameters(), **nodes[name].parameters}, sim, schedule)
                   for name in settings.controllers}
    return sim, controllers, settings, schedule


def simulate_supervised(scn: scenario_mod.Scenario, duration: float | None = None) -> OfflineRun:
    """A supervised scenario (``scn`` with its overrides) run as its lockstep run over ROS runs.

    Every controller answers every state; the supervisor forwards the active one's command.
    A switch due at step ``k`` (the start, ``schedule_times``) hands over as the controller
    node's ``set_active`` does: bumpless, the target's law takes over from the command in force
    and the state (:meth:`Controller.takeover`) and answers state ``k`` again; not bumpless, its
    standby answer. The active controller fails on a non-finite command (the fallback takes
    over at that step) or when its sliding variable leaves the envelope (judged on the status
    of step ``k``, after its command was forwarded: the fallback takes over at ``k + 1``). A
    switch whose target answers with a non-finite command is refused (the active one goes on).
    The run ends early, with the reason, when the active controller fails with no fallback
    ready (over ROS the plant would wait until a controller answers again or is switched to).
    """
    from hosm_ros.supervision import STANDBY, Board, EnvelopeMonitor
    sim, controllers, settings, schedule = build_supervised(scn)
    model, names = sim.model, sim.model.output_names
    board = Board(settings.controllers, settings.active_controller or settings.controllers[0], settings.dt)
    for t_switch, target in zip(settings.schedule_times, settings.schedule_controllers):
        board.schedule(target, board.step_of(t_switch), settings.bumpless)
    envelope = EnvelopeMonitor(settings.envelope, settings.envelope_steps, settings.envelope_fraction)
    fallback = settings.fallback_controller
    steps = round((duration or scn.duration) / sim.settings.dt)
    record = _Record(sim, schedule)
    owner: list[str] = []
    switches: list[Switch] = []
    faults: list[str] = []
    reason = None

    def finite(values: Sequence[float]) -> bool:
        return all(math.isfinite(v) for v in values)

    def fail(name: str, why: str, k: int) -> None:
        """``name`` failed: the fallback, if ready, is asked for from step ``k``."""
        faults.append(f'step {k}: {name} failed: {why}')
        board.fail(name)
        if fallback and fallback != name and board.ready(fallback):
            board.request(fallback, k, True, 'fault')

    def hand_over(k: int, answers: dict, tk: float, yk: np.ndarray) -> None:
        """Carry out the switch due at step ``k``, as the supervisor and set_active do."""
        req = board.due(k)
        board.done(k)
        if req is None or req.target == board.active:
            return
        if not board.ready(req.target):
            faults.append(f'step {k}: the switch to {req.target} is dropped: it is {board.states[req.target].value}')
            return
        if req.bumpless:
            controllers[req.target].takeover(list(sim.u), tk, yk, names)
            answers[req.target] = controllers[req.target].step(tk, yk, names)
        taken = answers[req.target].u
        if not finite(taken):
            faults.append(f'step {k}: the switch to {req.target} is refused: non-finite command {list(taken)}')
            if not switches and board.states[req.target] is STANDBY:
                board.fail(req.target)    # at the start: the next ready controller is tried
            return
        bump = float(np.max(np.abs(np.asarray(taken, dtype=float) - sim.u))) if k > 0 else 0.0
        switches.append(Switch(k, board.switched(req.target), req.target, req.source, req.bumpless, bump))
        envelope.reset()

    for _ in range(steps):
        yk, tk, k = sim.measure(), sim.t, sim.k
        answers = {name: c.step(tk, yk, names) for name, c in controllers.items()}
        for name, answer in answers.items():
            if finite(answer.u):
                board.answering(name)
        for _attempt in range(len(controllers) + 1):   # each attempt settles one controller
            hand_over(k, answers, tk, yk)
            active = board.active
            if not active and not switches and board.due(k) is None:
                candidate = board.start_candidate(fallback)    # the first would not take over
                if candidate is not None:
                    board.request(candidate, k, False, 'fault')
                    continue
            if active and not finite(answers[active].u):
                fail(active, f'non-finite command {list(answers[active].u)}', k)
                continue
            break
        active = board.active
        if not active:
            reason = f'step {k}: no controller in charge ({"; ".join(faults[-2:]) or "none answered"})'
            break
        step = answers[active]
        owner.append(active)
        record.apply(yk, step)
        why = envelope.update(step.s)
        if why:
            envelope.reset()
            if (fallback and fallback != active and board.ready(fallback)) or not finite(step.s):
                fail(active, why, k + 1)
            else:
                faults.append(f'step {k + 1}: {active}: {why}; no fallback available: it keeps commanding')
        reason = model.stop_reason(sim.x)
        if reason:
            break
    return record.run(reason, controller=tuple(owner), switches=tuple(switches), faults=tuple(faults))


#: The signals a :class:`BatchRun` can keep, each ``(K, rows, B)``.
BATCH_SIGNALS = ('x', 'y', 'u', 's', 'reference')


@dataclass(frozen=True)
class BatchRun:
    """The runs of :func:`simulate_batch`: step ``k`` of run ``j`` at ``[k, :, j]``.

    ``t`` is ``(K,)``, the longest run's steps; ``x``, ``y``, ``u``, ``s`` and ``reference``
    are ``(K, n, B)`` (``None`` when not asked for); ``steps[j]`` is how many steps run ``j``
    made before it ended, and every entry of run ``j`` from step ``steps[j]`` on is NaN;
    ``stop_reason[j]`` says why it ended early (None: it ran its duration).
    """

    t: np.ndarray
    x: np.ndarray | None
    y: np.ndarray | None
    u: np.ndarray | None
    s: np.ndarray | None
    reference: np.ndarray | None
    steps: np.ndarray
    stop_reason: tuple[str | None, ...]
    output_names: tuple[str, ...]
    state_names: tuple[str, ...]

    @property
    def runs(self) -> int:
        return len(self.steps)

    def run(self, i: int) -> OfflineRun:
        """Run ``i`` as :func:`simulate` gives it; a signal the batch did not keep is an empty
        ``(steps, 0)`` array in it."""
        k = int(self.steps[i])

        def kept(name: str) -> np.ndarray:
            rows = getattr(self, name)
            return np.empty((k, 0)) if rows is None else rows[:k, :, i]

        traj = Trajectory(self.t[:k], kept('x'), kept('y'), kept('u'), kept('s'), self.output_names, self.state_names)
        return OfflineRun(traj, kept('reference'), self.stop_reason[i])


def batch_problem(scn: scenario_mod.Scenario) -> str | None:
    """Why ``scn`` cannot run as a batch, or None if it can: a batch steps one controller, so
    a scenario with several (switched by a supervisor) runs one :func:`simulate` per run."""
    if len(scn.controllers) != 1 or scn.supervisor is not None:
        return (f'scenario {scn.name} has {len(scn.controllers)} controllers'
                f'{" and a supervisor" if scn.supervisor is not None else ""}: a batch steps one controller '
                f'(a supervised scenario runs one simulate per run)')
    return None


def _batch_plant(scenarios: Sequence[scenario_mod.Scenario]) -> tuple[Simulation, DisturbanceSchedule, list]:
    """One simulation of every run's plant, its disturbance schedule, and each run's own
    single-run model (for its stop reason and set-point checks)."""
    parts = [plant_parts(scn) for scn in scenarios]
    first = parts[0]
    if any(p.model_name != first.model_name for p in parts):
        msg = f'the runs of a batch share the plant model; they name {sorted({p.model_name for p in parts})}'
        raise scenario_mod.ScenarioError(msg)
    params = stack_params([p.params for p in parts])
    settings = stack_params([p.settings for p in parts])
    if isinstance(settings.seed, np.ndarray):
        settings = dataclasses.replace(settings, seed=settings.seed.astype(np.int64))
    model = first.model_type(params)
    singles = [first.model_type(p.params) for p in parts]
    if all(p.x0 is None for p in parts):
        x0 = None
    else:
        starts = [np.asarray(single.initial_state() if p.x0 is None else p.x0, dtype=float)
                  for p, single in zip(parts, singles)]
        n = len(model.state_names)
        for j, start in enumerate(starts):
            if start.shape != (n,):
                msg = f'run {j}: {model.name}: x0 needs {n} entries {model.state_names}'
                raise ModelError(msg)
        x0 = np.stack(starts, axis=1)
    sim = Simulation(model, settings, x0, runs=len(parts))
    return sim, DisturbanceSchedule(first.model_type, [p.disturbances for p in parts]), singles


def _batch_controller(scenarios: Sequence[scenario_mod.Scenario], sim: Simulation, models: Sequence[Any],
                      schedule: DisturbanceSchedule) -> Controller:
    """One controller configured with every run's values, each checked against its own plant."""
    values = [_controller_values(scn) for scn in scenarios]
    for name, default in (('algorithm', 'khan'), ('dt', sim.settings.dt)):
        given = {float(v.get(name, default)) if name == 'dt' else v.get(name, default) for v in values}
        if len(given) > 1:
            msg = f'the runs of a batch share the controller\'s {name}; they give {sorted(given)}'
            raise scenario_mod.ScenarioError(msg)
    controller, _ = _controller(values[0], sim.settings.dt, tuple(sim.model.output_names))
    d0 = schedule.at(0.0)
    checks = [lambda sp, m=model, d=d0[:, j]: m.setpoint_problems(sp, d) for j, model in enumerate(models)]
    controller.configure_runs([{k: v for k, v in run.items() if k in controller.schema} for run in values], checks)
    controller.reset()
    return controller


def _resolved(scn: scenario_mod.Scenario) -> scenario_mod.Scenario:
    """``scn`` with each node's parameter files read into its parameters (the same values,
    read once for every run of a batch instead of once per run)."""
    nodes = tuple(dataclasses.replace(n, params_files=(), parameters={**n.file_parameters(), **n.parameters})
                  for n in scn.nodes)
    return dataclasses.replace(scn, nodes=nodes)


def simulate_batch(name_or_path: str, runs: Sequence[Overrides], duration: float | None = None,
                   params: Path | None = None, signals: Sequence[str] | None = None,
                   outputs: Sequence[str] | None = None, states: Sequence[str] | None = None) -> BatchRun:
    """Run a scenario once per entry of ``runs`` (overrides as :func:`simulate` takes them),
    all together: run ``j`` gives what ``simulate(name_or_path, duration, params, runs[j])``
    gives. ``signals`` names the signals of :data:`BATCH_SIGNALS` to keep (default: all; a
    large batch of long runs may keep only some), ``outputs`` and ``states`` the rows of ``y``
    and ``x`` kept (default: all; the :class:`BatchRun` names only those kept)."""
    keep = tuple(BATCH_SIGNALS if signals is None else signals)
    unknown = [name for name in keep if name not in BATCH_SIGNALS]
    if unknown:
        msg = f'simulate_batch keeps the signals {", ".join(BATCH_SIGNALS)}, not {", ".join(unknown)}'
        raise ValueError(msg)
    if not runs:
        msg = 'simulate_batch needs at least one run'
        raise ValueError(msg)
    base = _resolved(load(name_or_path, params))
    problem = batch_problem(base)
    if problem:
        raise scenario_mod.ScenarioError(problem)
    scenarios = [with_overrides(base, ov) for ov in runs]
    sim, schedule, models = _batch_plant(scenarios)
    controller = _batch_controller(scenarios, sim, models, schedule)
    model, dt, count = sim.model, sim.settings.dt, len(scenarios)
    limits = np.array([round((duration or scn.duration) / dt) for scn in scenarios])
    total = int(limits.max())
    output_names = tuple(model.output_names if outputs is None else outputs)
    state_names = tuple(model.state_names if states is None else states)
    for kind, chosen, known in (('outputs', output_names, model.output_names), ('states', state_names,
                                                                                 model.state_names)):
        if any(name not in known for name in chosen):
            msg = f'simulate_batch: {model.name} has the {kind} {", ".join(known)}, not {", ".join(chosen)}'
            raise ValueError(msg)
    # the rows kept of y and x: a slice when they follow one another (a view, no copy a step)
    y_rows = _rows_kept(output_names, model.output_names)
    x_rows = _rows_kept(state_names, model.state_names)
    rows = {'x': len(state_names), 'y': len(output_names), 'u': len(model.input_names),
            's': controller.channels, 'reference': controller.channels}
    record = {name: _RunMajor(rows[name], count, total) for name in keep}
    times = np.empty(total)
    ends = {int(n) for n in limits}   # the steps after which some run reaches its duration
    alive = limits > 0
    steps = np.zeros(count, dtype=int)
    reasons: list[str | None] = [None] * count
    names = model.output_names
    kept = 0
    ended = not alive.all()   # some run has ended: its command is replaced
    can_stop = model.can_stop()
    with np.errstate(all='ignore'):
        for k in range(total):
            yk, t = sim.measure(), sim.t
            step = controller.step(t, yk, names)
            u = _rows(step.u, count)
            finite = np.isfinite(u)
            if not finite.all():
                bad = alive & ~finite.all(axis=0)
                for j in np.flatnonzero(bad):
                    reasons[j] = f'step {sim.k}: non-finite command {u[:, j].tolist()}'
                alive &= ~bad
                if not alive.any():
                    break
                ended = True
            if ended:
                u[:, ~alive] = 0.0   # an ended run's command: any finite one
            times[k] = t
            kept = k + 1
            if 'x' in record:
                record['x'].at(k)[:] = sim.x[x_rows]
            if 'y' in record:
                record['y'].at(k)[:] = yk[y_rows]
            for name in ('s', 'reference'):
                if name in record:
                    row = record[name].at(k)
                    for i, v in enumerate(getattr(step, name)):
                        row[i] = v
            steps += alive
            sim.step(u, schedule.at(t))
            if 'u' in record:
                record['u'].at(k)[:] = sim.u
            stopped = model.stopped(sim.x) if can_stop else False
            if stopped is not False and (stopped is True or stopped.any()):   # a bool, or one per run
                stopped = alive & np.asarray(stopped, dtype=bool)
                for j in np.flatnonzero(stopped):
                    reasons[j] = models[j].stop_reason(sim.x[:, j])
                alive &= ~stopped
                ended = True
            if k + 1 in ends:
                alive &= limits > k + 1
                ended = True
            if ended and not alive.any():
                break
    out = {name: record[name].finish(kept, steps) if name in record else None for name in BATCH_SIGNALS}
    return BatchRun(times[:kept].copy(), out['x'], out['y'], out['u'], out['s'], out['reference'], steps,
                    tuple(reasons), output_names, state_names)


def _rows_kept(kept: Sequence[str], names: Sequence[str]) -> slice | list[int]:
    """The rows of ``names`` that ``kept`` names, in its order: a slice where they follow one
    another (the rows of a step taken as a view), else their indices."""
    rows = [list(names).index(name) for name in kept]
    if rows and rows == list(range(rows[0], rows[0] + len(rows))):
        return slice(rows[0], rows[0] + len(rows))
    return rows


def _rows(values: Sequence[Any], runs: int) -> np.ndarray:
    """Per-channel values (floats shared by every run, or ``(B,)`` arrays) as ``(rows, B)``."""
    out = np.empty((len(values), runs))
    for i, v in enumerate(values):
        out[i] = v
    return out


class _RunMajor:
    """One signal of a batch, written a step at a time, kept run by run.

    A step gives ``(n, B)`` values; the figures of merit then read each run's signal over all
    its steps. Kept as written (step-major), one run's signal is strided by ``n B`` floats (16 kB
    for 500 runs of 4 rows), a cache line for every sample read: the figures of a
    motor_position run at 10 kHz took 11.5 ms so, 3.2 ms with the run's samples contiguous
    (measured here in one command). So the steps go into a block of :data:`BLOCK` steps
    (step-major, as they come) that is moved into the run-major store when full, a block at a
    time (both sides stay in cache). :meth:`finish` gives the ``(K, n, B)`` view that
    :class:`BatchRun` holds: indexed as before, each run's samples contiguous.
    """

    #: Steps per block (a choice: 256 steps of 4 rows of 500 runs are 4 MB, and the copy of a
    #: block costs about as much per sample from 64 steps on).
    BLOCK = 256

    def __init__(self, rows: int, runs: int, steps: int):
        # np.empty: the pages of steps never reached are never touched
        self._store = np.empty((runs, rows, steps))
        self._block = np.empty((max(1, min(self.BLOCK, steps)), rows, runs))
        self._first = 0    # the step in the block's first row

    def at(self, k: int) -> np.ndarray:
        """The ``(n, B)`` row to fill with step ``k``'s values (steps come in order, from 0)."""
        if k - self._first == len(self._block):
            self._flush(k)
        return self._block[k - self._first]

    def _flush(self, end: int) -> None:
        """Move the block's steps ``_first .. end - 1`` into the store."""
        self._store[:, :, self._first:end] = self._block[:end - self._first].transpose(2, 1, 0)
        self._first = end

    def finish(self, kept: int, steps: np.ndarray) -> np.ndarray:
        """The first ``kept`` steps as ``(kept, n, B)``, NaN in every run from its end
        (``steps[j]``) on."""
        self._flush(kept)
        store = self._store[:, :, :kept]
        for j in np.flatnonzero(steps < kept):
            store[j, :, steps[j]:] = np.nan
        return store.transpose(2, 1, 0)
