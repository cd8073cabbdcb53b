"""The IC engine's delayed and sampled torque (issue 15) and the simulation's delay line.

References: the delay is 180 deg of crank, ``pi / N`` s (Crossley & Cook 1991); the modes off
must leave the mean-value model untouched; the delay changes no equilibrium.
"""

import math

import numpy as np
import pytest

from hosm_ros.offline import simulate
from plant_sim import MODELS, ModelError, Simulation, SimulationSettings
from plant_sim.engine import STROKE, TORQUE_MODELS, ICEngine, ICEngineParams, steady_state
from plant_sim.integrators import rk4
from plant_sim.schema import Schema
from plant_sim.delay import DelayLine

SETTINGS = SimulationSettings(dt=1e-3, substeps=10)     # the recommended engine step (engine.py)


def engine(torque_model: str = 'continuous', **kw) -> ICEngine:
    return ICEngine(ICEngineParams(torque_model=torque_model, **kw))


def steady_x0(n: float = 300.0) -> tuple[np.ndarray, float]:
    """The steady state at speed ``n`` and its throttle flow."""
    _theta, pm, u = steady_state(ICEngineParams(), n)
    return np.array([n, pm]), u


def trajectory(model: ICEngine, inputs, x0=None, settings: SimulationSettings = SETTINGS) -> np.ndarray:
    sim = Simulation(model, settings, x0)
    xs = [sim.x.copy()]
    for u in inputs:
        sim.step([u])
        xs.append(sim.x.copy())
    return np.array(xs)


# -- the delay line ------------------------------------------------------------------------


def test_delay_line_interpolates_and_integrates_piecewise_linear_signals_exactly():
    line = DelayLine(100.0, 0.0, 1.0)
    for key, value in ((0.5, 2.0), (1.5, 0.0), (2.0, 4.0)):
        line.record(key, value)
    assert line.at(0.25) == pytest.approx(1.5, abs=1e-15)
    assert line.at(1.0) == pytest.approx(1.0, abs=1e-15)
    assert line.at(2.0) == 4.0
    assert line.at(-3.0) == 1.0                             # before the run: the value at x(0)
    # mean over [0.25, 1.75]: trapezoids 1.5..2 over 0.25, 2..0 over 1, 0..2 over 0.25
    area = 0.25 * 1.75 + 1.0 * 1.0 + 0.25 * 1.0
    assert line.mean(0.25, 1.75) == pytest.approx(area / 1.5, rel=1e-14)
    assert line.mean(-1.0, 0.0) == pytest.approx(1.0, rel=1e-14)


def test_delay_line_refuses_the_future_a_key_that_goes_back_and_an_empty_mean():
    line = DelayLine(10.0, 0.0, 1.0)
    line.record(1.0, 2.0)
    with pytest.raises(ModelError, match='beyond its last sample'):
        line.at(1.5)
    with pytest.raises(ModelError, match='must increase'):
        line.record(1.0, 3.0)
    with pytest.raises(ModelError, match='a < b'):
        line.mean(0.5, 0.5)
    with pytest.raises(ModelError, match='span'):
        DelayLine(0.0, 0.0, 1.0)


def test_pruning_keeps_the_span_and_changes_no_read():
    rng = np.random.default_rng(3)
    keys = np.cumsum(rng.uniform(0.1, 0.5, 5000))
    values = rng.normal(size=keys.size)
    pruned, full = DelayLine(3.0, 0.0, 0.0), DelayLine(1e9, 0.0, 0.0)
    for key, value in zip(keys, values):
        pruned.record(key, value)
        full.record(key, value)
        probe = key - 2.9
        assert pruned.at(probe) == full.at(probe)
        assert pruned.mean(key - 3.0, key - 0.1) == pytest.approx(full.mean(key - 3.0, key - 0.1), rel=1e-9, abs=1e-9)
    assert len(pruned) <= DelayLine.PRUNE_BLOCK + 3.0 / 0.1 + 2
    with pytest.raises(ModelError, match='span'):
        pruned.at(keys[-1] - 1000.0)


# -- the modes -----------------------------------------------------------------------------


def test_torque_model_is_a_read_only_parameter_with_the_continuous_default():
    schema = Schema.from_dataclass(MODELS['ic_engine'][1])
    spec = schema.specs['torque_model']
    assert spec.read_only and tuple(spec.choices) == TORQUE_MODELS
    assert schema.defaults()['torque_model'] == 'continuous'
    problems = schema.validate({**schema.defaults(), 'torque_model': 'pulsed'})
    assert len(problems) == 1 and 'torque_model' in problems[0] and '\n' not in problems[0]


def test_continuous_mode_is_the_mean_value_model_stepped_as_before():
    """Mode off: two states, no delay line, and each step is exactly rk4 on ``f(t, x, u, d)``."""
    default, explicit = ICEngine(), engine('continuous')
    assert default.state_names == explicit.state_names == ('N', 'Pm')
    sim = Simulation(default, SETTINGS)
    assert sim.past is None
    inputs = np.r_[np.full(300, 16.0), np.full(300, 40.0), 8.0 + 4.0 * np.sin(np.arange(400) * 0.05)]
    np.testing.assert_array_equal(trajectory(default, inputs), trajectory(explicit, inputs))
    x, d = default.initial_state(), default.zero_disturbance()
    for k, u in enumerate(inputs):
        sim.step([u])
        x = rk4(lambda t, x, u=np.array([u]): default.f(t, x, u, d), k * SETTINGS.dt, x, SETTINGS.dt,
                SETTINGS.substeps)
        assert np.array_equal(sim.x, x), k


@pytest.mark.parametrize('torque_model', ['delayed', 'sampled'])
def test_delayed_modes_keep_the_signals_and_need_the_history(torque_model):
    model = engine(torque_model, initial_crank_angle=1.0)
    for names in ('state_names', 'output_names', 'input_names', 'disturbance_names'):
        assert getattr(model, names) == getattr(ICEngine, names)      # the signals message is the same
    with pytest.raises(ModelError, match=f'torque_model {torque_model!r}'):
        model.f(0.0, model.initial_state(), np.array([16.0]), model.zero_disturbance())
    sim = Simulation(model, SETTINGS)
    speeds = [sim.x[0]]
    for _ in range(50):
        sim.step([30.0])
        speeds.append(sim.x[0])
    # the line's key is the crank angle: the integral of N from initial_crank_angle
    turned = 1.0 + np.sum(0.5 * (np.array(speeds[1:]) + speeds[:-1])) * SETTINGS.dt
    assert sim.past.last_key == pytest.approx(turned, rel=1e-13)
    assert np.ptp(speeds) > 1.0


@pytest.mark.parametrize('torque_model', TORQUE_MODELS)
def test_the_delay_changes_no_equilibrium(torque_model):
    x0, u = steady_x0()
    xs = trajectory(engine(torque_model), np.full(500, u), x0)
    np.testing.assert_allclose(xs[-1, :2], x0[:2], rtol=0, atol=1e-9)


def crossing(t: np.ndarray, a: np.ndarray, level: float) -> float:
    """When ``a`` first reaches ``level`` (interpolated linearly between samples)."""
    i = int(np.nonzero(a >= level)[0][0])
    return float(t[i - 1] + (level - a[i - 1]) / (a[i] - a[i - 1]) * (t[i] - t[i - 1]))


@pytest.mark.parametrize('n', [300.0, 450.0])
def test_a_throttle_step_moves_the_acceleration_by_pi_over_n(n):
    """At constant speed (the step adds 0.1 % to N before the crossings) the delayed torque's
    response is the mean-value one shifted by ``pi / N``: 10.5 ms at 300 rad/s, 7.0 ms at 450."""
    dt = SETTINGS.dt
    runs = {}
    for torque_model in ('continuous', 'delayed'):
        x0, u = steady_x0(n)
        xs = trajectory(engine(torque_model), np.r_[np.full(20, u), np.full(60, 1.2 * u)], x0)
        runs[torque_model] = np.diff(xs[:, 0]) / dt            # the mean acceleration over each step
    t = np.arange(runs['continuous'].size) * dt
    before, after = runs['continuous'][19], runs['continuous'][-1]
    for fraction in (0.25, 0.5, 0.75):                  # the whole rise is shifted, not only its middle
        level = before + fraction * (after - before)
        shift = crossing(t, runs['delayed'], level) - crossing(t, runs['continuous'], level)
        assert shift == pytest.approx(math.pi / n, abs=2e-4)
    # before the delay has passed, the delayed torque has not moved (only the load follows N)
    assert np.abs(runs['delayed'][20:int(20 + 0.9 * math.pi / n / dt)] - runs['delayed'][19]).max() < 0.05


def test_sampled_torque_holds_each_strokes_mean_charge_two_strokes_later():
    model = engine('sampled')
    sim = Simulation(model, SETTINGS)
    for k in range(200):
        sim.step([16.0 if k < 40 else 60.0])
    phi = sim.past.last_key
    stroke = math.floor(phi / STROKE)
    inside = np.linspace(stroke * STROKE, phi, 7)
    charges = [model.charge(p, sim.past) for p in inside]
    assert np.ptp(charges) == 0.0                                   # held over the stroke
    assert charges[0] == sim.past.mean((stroke - 2) * STROKE, (stroke - 1) * STROKE)
    before = model.charge(stroke * STROKE - 1e-9, sim.past)
    assert before == sim.past.mean((stroke - 3) * STROKE, (stroke - 2) * STROKE)
    assert before != charges[0]                                     # the manifold is still filling


@pytest.mark.parametrize(('flow', 'bound', 'bound_later'), [(60.0, 5e-5, 5e-5), (373.0, 3e-3, 1e-6)])
def test_interpolation_error_after_a_throttle_step_is_small_against_the_charge(flow, bound, bound_later):
    """The 1 ms line against one ten times finer, the same input (the engine docstring's measured
    error: 1.8e-5 g after a step to 60 g/s, 1e-3 g in the first 1.5 ms after one to wide-open)."""
    model = engine('delayed')
    sim = Simulation(model, SimulationSettings(dt=1e-4, substeps=1))
    keys, values = [sim.past.last_key], [model.history_sample(sim.x)[1]]
    for k in range(3000):
        sim.step([16.0 if k < 1000 else flow])
        keys.append(sim.past.last_key)
        values.append(model.history_sample(sim.x)[1])
    coarse = DelayLine(1e9, keys[0], values[0])
    for key, value in zip(keys[10::10], values[10::10]):
        coarse.record(key, value)
    errors = np.abs([coarse.at(key) - value for key, value in zip(keys, values)])
    assert errors.max() < bound
    assert errors[1200:].max() < bound_later                        # 20 ms after the step
    assert errors[:1000].max() < 1e-6                               # the settled charge is nearly linear
    assert min(values) > 0.1


@pytest.mark.parametrize('torque_model', ['delayed', 'sampled'])
def test_delayed_runs_are_deterministic_and_start_afresh(torque_model):
    model = engine(torque_model)
    inputs = 20.0 + 15.0 * np.sign(np.sin(np.arange(1500) * 0.01))
    first = trajectory(model, inputs)
    second = trajectory(model, inputs)                  # the same model object, a new Simulation
    np.testing.assert_array_equal(first, second)
    settings = SimulationSettings(dt=1e-3, substeps=4)
    assert not np.array_equal(trajectory(model, inputs, settings=settings), first)
    np.testing.assert_array_equal(trajectory(model, inputs, settings=settings),
                                  trajectory(model, inputs, settings=settings))


def test_a_control_period_longer_than_the_delay_is_refused():
    sim = Simulation(engine('delayed'), SimulationSettings(dt=0.012, substeps=100))   # N dt = 3.6 rad > pi
    with pytest.raises(ModelError, match='shorten dt'):
        for _ in range(3):
            sim.step([16.0])


# -- the scenarios -------------------------------------------------------------------------


@pytest.fixture(scope='module')
def runs():
    return {name: simulate(name) for name in ('ic_engine_st_tuned', 'ic_engine_st_tuned_delayed',
                                              'ic_engine_st_sufficient', 'ic_engine_st_sufficient_delayed')}


def ripple(run, t0: float, t1: float) -> float:
    window = (run.t >= t0 - 1e-9) & (run.t < t1 - 1e-9)
    return float(np.ptp(run.output('N')[window]))


def test_delayed_scenarios_track_the_steps_with_a_wider_ripple(runs):
    for gains in ('tuned', 'sufficient'):
        plain, delayed = runs[f'ic_engine_st_{gains}'], runs[f'ic_engine_st_{gains}_delayed']
        assert delayed.stop_reason is None
        for t0, t1 in ((5.0, 6.0), (10.0, 11.0)):
            assert ripple(delayed, t0, t1) > 1.5 * ripple(plain, t0, t1)
        for t0, t1, level in ((4.0, 6.0, 450.0), (9.0, 11.0, 300.0)):
            window = (delayed.t >= t0) & (delayed.t < t1)
            assert abs(np.mean(delayed.output('N')[window]) - level) < 2.0
    # the descriptions: about 2 rad/s (tuned) and about 20 rad/s (sufficient) peak to peak at 300 rad/s
    assert 1.0 < ripple(runs['ic_engine_st_tuned_delayed'], 10.0, 11.0) < 4.0
    assert 14.0 < ripple(runs['ic_engine_st_sufficient_delayed'], 10.0, 11.0) < 28.0
