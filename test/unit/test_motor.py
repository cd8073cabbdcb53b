"""The DC motor models against independent references."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant_sim import DCMotor, ModelError, MotorParams, PhysicalMotor, Simulation, SimulationSettings


def test_identified_static_gains_match_the_thesis():
    # Cramer's rule on the 2x2 speed/current block: omega_ss / u = a23 b3 / det
    p = MotorParams()
    det = p.a22 * p.a33 - p.a23 * p.a32
    omega_per_volt = p.a23 * p.b3 / det
    assert omega_per_volt == pytest.approx(26.76, abs=0.01)           # MODELS.md §1
    assert p.a12 * omega_per_volt == pytest.approx(49.95, abs=0.01)
    np.testing.assert_allclose(DCMotor(p).dc_gain()[:2], [p.a12 * omega_per_volt, omega_per_volt], rtol=1e-12)


def test_simulated_steady_speed_equals_the_dc_gain():
    sim = Simulation(DCMotor(), SimulationSettings(dt=1e-3, substeps=2))
    for _ in range(3000):
        sim.step([0.1])
    theta, omega, current = sim.x
    assert omega == pytest.approx(2.676, rel=1e-3)
    # theta ramps at a12 * omega once the speed has settled
    before = theta
    sim.step([0.1])
    assert (sim.x[0] - before) / 1e-3 == pytest.approx(1.8665 * omega, rel=1e-3)
    # 3000 rpm needs only about 0.32 V (MODELS.md §1)
    assert 3000 / 352.03 / 26.76 == pytest.approx(0.32, abs=0.005)


def test_rk4_with_held_input_matches_solve_ivp():
    model = DCMotor()
    dt, steps = 1e-3, 400
    rng = np.random.default_rng(1)
    inputs = rng.uniform(-1, 1, steps)
    loads = rng.uniform(0, 40, steps)
    sim = Simulation(model, SimulationSettings(dt=dt, substeps=4))
    x_ref = np.zeros(3)
    for k in range(steps):
        sim.step([inputs[k]], [loads[k]])
        u, d = np.array([inputs[k]]), np.array([loads[k]])
        sol = solve_ivp(lambda t, x, u=u, d=d: model.f(t, x, u, d),
                        (k * dt, (k + 1) * dt), x_ref, method='DOP853', rtol=1e-12, atol=1e-12)
        x_ref = sol.y[:, -1]
    # RK4 at h = 0.25 ms (h * |lambda_max| = 0.03); explicit Euler would miss by ~1e-3
    np.testing.assert_allclose(sim.x, x_ref, rtol=1e-6, atol=1e-7)


def test_outputs_and_calibrations():
    p = MotorParams()
    y = DCMotor(p).h(np.array([1.0, 2.0, 0.0]))
    np.testing.assert_allclose(y, [1.0, 2.0, 33.8836 + 39.5011, 2 * 352.03 - 9.8518])


def test_voltage_limit_and_bad_inputs():
    model = DCMotor(MotorParams(voltage_limit=2.0))
    np.testing.assert_allclose(model.limit_input([5.0]), [2.0])
    np.testing.assert_allclose(model.limit_input([-5.0]), [-2.0])
    with pytest.raises(ModelError, match='non-finite'):
        model.limit_input([float('nan')])
    with pytest.raises(ModelError, match='expected 1 inputs'):
        model.limit_input([1.0, 2.0])


def test_load_torque_slows_the_motor():
    free, braked = (Simulation(DCMotor()) for _ in range(2))
    for _ in range(2000):
        free.step([0.2])
        braked.step([0.2], [60.0])
    assert braked.x[1] < free.x[1]
    # steady state with a load L = load_gain * tau on the speed equation: delta_omega = L a33 / det
    p = MotorParams()
    det = p.a22 * p.a33 - p.a23 * p.a32
    expected = free.x[1] + p.load_gain * 60.0 * p.a33 / det
    assert braked.x[1] == pytest.approx(expected, rel=1e-3)


def test_noise_is_seeded_and_has_the_requested_size():
    settings = SimulationSettings(noise_std=(0.01, 0.02, 0.0, 0.0), seed=7)
    a, b = Simulation(DCMotor(), settings), Simulation(DCMotor(), settings)
    ya, yb = [], []
    for _ in range(2000):
        a.step([0.0])
        b.step([0.0])
        ya.append(a.measure())
        yb.append(b.measure())
    ya = np.array(ya)
    np.testing.assert_array_equal(ya, np.array(yb))
    assert np.std(ya[:, 0]) == pytest.approx(0.01, rel=0.1)
    assert np.std(ya[:, 1]) == pytest.approx(0.02, rel=0.1)
    np.testing.assert_array_equal(ya[:, 2], 39.5011)   # no noise, motor at rest
    with pytest.raises(ModelError, match='noise_std needs 4'):
        Simulation(DCMotor(), SimulationSettings(noise_std=(0.1,)))


def test_physical_motor_steady_speed():
    model = PhysicalMotor()
    p = model.params
    sim = Simulation(model, SimulationSettings(dt=1e-4, substeps=4))
    for _ in range(20000):   # 2 s, many mechanical time constants
        sim.step([5.0])
    expected = p.torque_constant * 5.0 / (p.resistance * p.friction + p.torque_constant * p.emf_constant)
    assert sim.x[1] == pytest.approx(expected, rel=1e-4)
    assert sim.measure()[3] == pytest.approx(expected * 30 / np.pi, rel=1e-4)
