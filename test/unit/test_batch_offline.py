"""The offline driver's overrides and its batch form (issue 14).

``simulate(..., overrides=...)`` applies ``{node: {parameter: value}}`` as ``hosm launch --set``
does; ``simulate_batch`` steps several runs of a scenario together and must give, run by run,
what ``simulate`` gives with that run's overrides.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hosm_ros import scenario as scenario_mod
from hosm_ros.cli.overrides import OverrideError
from hosm_ros.control.controller import law_class
from hosm_ros import offline
from hosm_ros.offline import (batch_problem, build, load, params_dir, plant_parts, simulate, simulate_batch,
                              with_overrides)


def test_overrides_change_the_run_as_launch_set_does():
    base = simulate('motor_position', duration=0.5)
    same = simulate('motor_position', duration=0.5, overrides={'controller': {'lam': 0.294}})
    finer = simulate('motor_position', duration=0.5,
                     overrides={'motor_plant': {'dt': 5e-4}, 'controller': {'dt': 5e-4, 'u0': [0.25]}})
    assert np.array_equal(base.u, same.u)   # the file's value given again: the same run
    assert len(finer.t) == 2 * len(base.t)
    assert not np.allclose(finer.u[::2], base.u)


def test_plant_duration_override_sets_the_run_length():
    run = simulate('motor_position', overrides={'motor_plant': {'duration': 0.25}})
    assert len(run.t) == 250


@pytest.mark.parametrize(('overrides', 'words'), [
    ({'plant': {'dt': 1e-4}}, "no node of scenario motor_position: 'plant'"),
    ({'controller': {'lamm': 1.0}}, "has no parameter 'lamm'"),
])
def test_unknown_override_is_refused_with_the_launch_message(overrides, words):
    with pytest.raises(OverrideError, match=words):
        simulate('motor_position', duration=0.1, overrides=overrides)


# -- simulate_batch against simulate, scenario by scenario -----------------------------------

#: Sim time compared (s): every scenario's start, its first set-point change or load step in most.
SPAN = 1.5
#: Shorter spans (s) for the scenarios whose runs cost the most to compute (at 10 kHz: the ABS
#: and the drift examples; the IC engines and the MVEM, whose steps are the slowest; the PID's
#: motor runs), so that the file takes about a minute of one core: each still compares a few
#: hundred steps of every signal from the start. A choice: the models' batch tests
#: (test_batch_models, test_batch_plants) step these plants against single runs on their own.
SPANS = {'abs_road_change': 0.08, 'abs_stop': 0.08, 'drift_khan': 0.1, 'drift_super_twisting': 0.1,
         'ic_engine_speed_steps': 0.2, 'ic_engine_st_load': 0.2, 'ic_engine_st_sufficient': 0.2,
         'ic_engine_st_sufficient_delayed': 0.2, 'ic_engine_st_tuned': 0.2, 'ic_engine_st_tuned_delayed': 0.2,
         'mvem_dsm_load_noise': 0.2, 'mvem_dsm_tracking': 0.2, 'motor_position_pid': 0.5,
         #: the long run: Khan's law on the motor (the sweep's scenario) through its 2 s set-point step
         'motor_position': 2.5}
TOLERANCE = 1e-9
SCENARIOS = sorted(p.stem for p in (params_dir() / 'scenarios').glob('*.yaml'))
SINGLE = [name for name in SCENARIOS if batch_problem(load(name)) is None]
SUPERVISED = [name for name in SCENARIOS if name not in SINGLE]


def _runs_to_compare(name: str) -> list[dict]:
    """The nominal run, one with the law's first gain that accepts it 3 % larger, one with the
    plant's first non-zero real parameter that accepts it 2 % larger (each checked by building
    the run as simulate does: the constraints, lam > u0, feasible set points)."""
    scn = load(name)
    _, controller, _ = build(scn)
    runs = [{}]
    gains = [g for g, spec in law_class(controller.algorithm).schema.specs.items() if spec.kind == 'double']
    params = plant_parts(scn).params
    plant = [(f.name, getattr(params, f.name)) for f in dataclasses.fields(params)
             if type(getattr(params, f.name)) is float and getattr(params, f.name) != 0.0]
    candidates = ([{scn.controllers[0].name: {g: [v * 1.03 for v in controller.values[g]]}} for g in gains],
                  [{scn.plant.name: {p: v * 1.02}} for p, v in plant])
    for options in candidates:
        for overrides in options:
            try:
                build(with_overrides(scn, overrides))
            except (ValueError, ArithmeticError):
                continue
            runs.append(overrides)
            break
    return runs


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    both_nan = np.isnan(a) & np.isnan(b)
    return bool(np.all(both_nan | (np.abs(a - b) <= TOLERANCE * (1.0 + np.abs(a)))))


def test_every_short_span_names_a_single_controller_scenario():
    assert set(SPANS) <= set(SINGLE)


@pytest.mark.parametrize('name', SINGLE)
def test_batch_equals_single_runs(name):
    runs = _runs_to_compare(name)
    assert len(runs) == 3, runs   # a gain and a plant parameter varied
    span = SPANS.get(name, SPAN)
    batch = simulate_batch(name, runs, duration=span)
    assert batch.runs == 3 and batch.x.shape[2] == 3
    for j, overrides in enumerate(runs):
        single = simulate(name, duration=span, overrides=overrides)
        run = batch.run(j)
        assert (len(run.t), run.stop_reason) == (len(single.t), single.stop_reason), (j, overrides)
        assert np.array_equal(run.t, single.t)
        for signal in ('x', 'y', 'u', 's'):
            assert _close(getattr(single.trajectory, signal), getattr(run.trajectory, signal)), (j, signal, overrides)
        assert _close(single.reference, run.reference), (j, overrides)
        assert np.all(np.isnan(batch.u[int(batch.steps[j]):, :, j]))   # nothing kept after a run's end


@pytest.mark.parametrize('name', SUPERVISED)
def test_supervised_scenarios_are_refused_with_the_reason(name):
    reason = batch_problem(load(name))
    assert 'supervisor' in reason and 'controllers' in reason
    with pytest.raises(scenario_mod.ScenarioError, match='a batch steps one controller'):
        simulate_batch(name, [{}, {}], duration=0.01)


def test_a_run_that_fails_ends_alone():
    """A gain expression out of range in one run only: that run ends at its first NaN command,
    as simulate ends it, and the other runs go on unchanged."""
    rule = ['u0 = 0.21 if t < 0.2 else W - 0.2']   # u0 < 0 from t = 0.2 on where W < 0.2
    bad = {'controller': {'gain_expressions': rule, 'W': [0.1]}}
    good = {'controller': {'gain_expressions': rule, 'W': [0.4]}}
    batch = simulate_batch('motor_position', [good, bad, good], duration=0.5)
    single = simulate('motor_position', duration=0.5, overrides=bad)
    assert batch.steps.tolist() == [500, len(single.t), 500] and len(single.t) == 200
    assert batch.stop_reason[1] == single.stop_reason and 'non-finite command' in single.stop_reason
    assert np.array_equal(batch.u[:, :, 0], batch.u[:, :, 2])
    assert _close(simulate('motor_position', duration=0.5, overrides=good).u, batch.run(0).u)


def test_runs_of_different_durations_end_at_their_own():
    batch = simulate_batch('motor_position', [{'motor_plant': {'duration': 0.3}}, {}], duration=None,
                           signals=('u',))
    assert batch.steps.tolist() == [300, 6000] and batch.x is None
    assert math.isnan(batch.u[300, 0, 0]) and np.isfinite(batch.u[:, :, 1]).all()
    first = batch.run(0)   # what was kept, the rest empty
    assert first.u.shape == (300, 1) and first.trajectory.x.shape == (300, 0)


def test_runs_ending_inside_a_block_or_on_its_edge_keep_their_own_steps():
    # the batch keeps its signals a block of steps at a time (offline._RunMajor): runs that end
    # inside a block, at its last step and after several blocks give what they give alone, NaN
    # from their end on, each run's samples contiguous
    block = offline._RunMajor.BLOCK
    durations = [0.3, 2 * block / 1000, 0.7]   # motor_position at 1 kHz: 300, 512, 700 steps
    runs = [{'motor_plant': {'duration': d}} for d in durations]
    batch = simulate_batch('motor_position', runs)
    assert batch.steps.tolist() == [round(d * 1000) for d in durations]
    for j, overrides in enumerate(runs):
        single = simulate('motor_position', overrides=overrides)
        run = batch.run(j)
        for signal in ('x', 'y', 'u', 's'):
            assert _close(getattr(single.trajectory, signal), getattr(run.trajectory, signal)), (j, signal)
        assert _close(single.reference, run.reference), j
        assert np.isnan(batch.y[batch.steps[j]:, :, j]).all()
        assert batch.y[:, 0, j].flags.c_contiguous


@pytest.mark.parametrize(('runs', 'words'), [
    ([{'controller': {'algorithm': 'pid'}}, {}], 'algorithm'),
    ([{'controller': {'surfaces': ['e']}}, {}], 'surfaces differs between the runs'),
    ([{'controller': {'lam': [0.1]}}], 'run 0: lam > u0'),
    ([{'motor_plant': {'dt': 5e-4}}, {}], 'dt is shared by every run'),
])
def test_runs_a_batch_cannot_hold_are_refused(runs, words):
    with pytest.raises(ValueError, match=words):
        simulate_batch('motor_position', runs, duration=0.01)


def test_a_batch_keeps_only_the_outputs_and_states_asked_for():
    runs = [{}, {'controller': {'lam': [0.4]}}]
    full = simulate_batch('motor_position', runs, duration=0.05)
    some = simulate_batch('motor_position', runs, duration=0.05, outputs=('theta_deg',), states=('current',))
    assert some.output_names == ('theta_deg',) and some.state_names == ('current',)
    assert some.y.shape == (50, 1, 2) and some.x.shape == (50, 1, 2)
    assert np.array_equal(some.y[:, 0], full.y[:, full.output_names.index('theta_deg')])
    assert np.array_equal(some.run(1).state('current'), full.run(1).state('current'))
    with pytest.raises(ValueError, match='has the outputs theta, omega, theta_deg, speed_rpm, not speed'):
        simulate_batch('motor_position', runs, duration=0.05, outputs=('speed',))
