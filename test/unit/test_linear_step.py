"""A linear model is stepped by the matrix its integrator makes of it (issue 14).

``Model.linear_system`` says ``f(t, x, u, d) = a x + g [u; d]``; the simulation then steps such a
model by ``integrators.linear_map``: the integrator's own numbers to rounding, one matrix-vector
product a period. These tests hold the three links: the map is the integrator's step, the
models' matrices are their ``f``, and a simulation stepped by the map follows the one stepped
by the integrator's stages, run by run in a batch as alone.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from plant_sim import MODELS, DCMotor, MotorParams, PhysicalMotor, PhysicalMotorParams, Simulation, SimulationSettings
from plant_sim.batch import stack_params
from plant_sim.integrators import INTEGRATORS, linear_map

CASES = [('rk4', 1), ('rk4', 3), ('euler', 1), ('euler', 4)]


class StagedMotor(DCMotor):
    """The identified motor without its matrices: stepped by the integrator's stages."""

    def linear_system(self):
        return None


class StagedPhysicalMotor(PhysicalMotor):
    def linear_system(self):
        return None


@pytest.mark.parametrize(('integrator', 'substeps'), CASES)
def test_linear_map_is_the_integrators_step(integrator, substeps):
    rng = np.random.default_rng(1)
    a, g = rng.normal(size=(4, 4)), rng.normal(size=(4, 2))
    step = linear_map(INTEGRATORS[integrator], a, g, 0.05, substeps)
    assert step.shape == (4, 6)
    for _ in range(20):
        x, w = rng.normal(size=4), rng.normal(size=2)
        stages = INTEGRATORS[integrator](lambda t, x: a @ x + g @ w, 0.0, x, 0.05, substeps)
        np.testing.assert_allclose(step @ np.concatenate([x, w]), stages, rtol=1e-13, atol=1e-14)


def test_linear_map_of_rk4_is_the_fourth_order_taylor_polynomial():
    # one RK4 step of x' = a x is I + h a + (h a)^2 / 2 + (h a)^3 / 6 + (h a)^4 / 24, exactly
    a = np.array([[0.0, 1.0], [-4.0, -0.4]])
    ha = 0.1 * a
    taylor = np.eye(2) + ha + ha @ ha / 2 + ha @ ha @ ha / 6 + ha @ ha @ ha @ ha / 24
    np.testing.assert_allclose(linear_map(INTEGRATORS['rk4'], a, np.zeros((2, 1)), 0.1)[:, :2], taylor, rtol=1e-14)


def _models_with_matrices():
    return [(name, model_type, params_type) for name, (model_type, params_type) in MODELS.items()
            if model_type(params_type()).linear_system() is not None]


def test_the_motors_say_they_are_linear_and_the_nonlinear_models_do_not():
    assert {name for name, *_ in _models_with_matrices()} == {'motor', 'motor_physical'}


@pytest.mark.parametrize(('name', 'model_type', 'params_type'), _models_with_matrices())
def test_a_linear_models_matrices_are_its_right_hand_side(name, model_type, params_type):
    model = model_type(params_type())
    a, g = model.linear_system()
    n, m, nd = len(model.state_names), len(model.input_names), len(model.disturbance_names)
    assert a.shape == (n, n) and g.shape == (n, m + nd)
    rng = np.random.default_rng(2)
    for _ in range(50):
        x, u, d = rng.normal(size=n) * 10, rng.normal(size=m) * 5, rng.normal(size=nd)
        f = model.f(rng.uniform(0, 10), x, u, d)
        np.testing.assert_allclose(a @ x + g @ np.concatenate([u, d]), f, rtol=1e-12, atol=1e-12 * np.abs(f).max())


@pytest.mark.parametrize(('model_type', 'staged', 'params', 'fields', 'dt'), [
    (DCMotor, StagedMotor, MotorParams(), ('a22', 'a33', 'b3', 'load_gain'), 1e-3),
    (PhysicalMotor, StagedPhysicalMotor, PhysicalMotorParams(), ('inertia', 'inductance', 'resistance'), 1e-4),
])
@pytest.mark.parametrize(('integrator', 'substeps'), CASES)
def test_a_linear_plant_follows_its_integrators_stages_and_a_batch_its_single_runs(
        model_type, staged, params, fields, dt, integrator, substeps):
    rng = np.random.default_rng(3)
    runs = [dataclasses.replace(params, **{f: getattr(params, f) * rng.uniform(0.8, 1.2) for f in fields})
            for _ in range(4)] + [params]
    settings = SimulationSettings(dt=dt, substeps=substeps, integrator=integrator)
    mapped = [Simulation(model_type(p), settings) for p in runs]
    stages = [Simulation(staged(p), settings) for p in runs]
    batch = Simulation(model_type(stack_params(runs)), settings, runs=len(runs))
    for k in range(1500):
        u = rng.uniform(-12.0, 12.0, (1, len(runs)))          # beyond the limits too
        d = np.full((1, len(runs)), 30.0 * (k // 300 % 2) * (1e-4 if model_type is PhysicalMotor else 1.0))
        batch.step(u, d)
        for j, (one, other) in enumerate(zip(mapped, stages)):
            one.step(u[:, j], d[:, j])
            other.step(u[:, j], d[:, j])
    for j, (one, other) in enumerate(zip(mapped, stages)):
        scale = np.abs(other.x).max()
        np.testing.assert_allclose(one.x, other.x, rtol=1e-11, atol=1e-11 * scale)
        assert np.array_equal(batch.x[:, j], one.x)            # the same products in the same order
        assert np.array_equal(batch.measure()[:, j], one.measure())


def test_a_new_model_or_new_settings_step_by_their_own_map():
    # the plant node replaces the model (new parameters) and the settings (new sub-steps) of a
    # running simulation: each step after that is the new one's
    settings = SimulationSettings(dt=1e-3, substeps=2)
    sim = Simulation(DCMotor(), settings)
    for _ in range(100):
        sim.step([3.0], [0.0])
    faster = DCMotor(dataclasses.replace(MotorParams(), b3=3000.0))
    sim.model = faster
    fresh = Simulation(StagedMotor(faster.params), settings, sim.x.copy())
    for _ in range(100):
        sim.step([3.0], [0.0])
        fresh.step([3.0], [0.0])
    np.testing.assert_allclose(sim.x, fresh.x, rtol=1e-12)
    finer = SimulationSettings(dt=1e-3, substeps=7, integrator='euler')
    sim.configure(finer)
    fresh = Simulation(StagedMotor(faster.params), finer, sim.x.copy())
    for _ in range(100):
        sim.step([-2.0], [10.0])
        fresh.step([-2.0], [10.0])
    np.testing.assert_allclose(sim.x, fresh.x, rtol=1e-12)
