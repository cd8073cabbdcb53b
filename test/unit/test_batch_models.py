"""The batch form of the engines, the mean value engine, the academic examples and the batch delay line.

A batch of runs with varied parameters, inputs, disturbances and initial states, stepped
together by ``Simulation(..., runs=B)``, must give every run's trajectory as a single run with
that run's values gives it (to 1e-12 relative; the formulas are the same, so in practice bit
for bit); the batch delay line must read, run by run, what one :class:`DelayLine` per run reads.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from plant_sim import (DoubleIntegrator, DoubleIntegratorParams, Genset, GensetParams, ICEngine, ICEngineParams,
                       JetAircraft, JetAircraftParams, LevantTest, LevantTestParams, MeanValueEngine, ModelError,
                       MvemParams, Simulation, SimulationSettings, Spacecraft, SpacecraftParams, TunnelDiode,
                       TunnelDiodeParams, TwoInput, TwoInputParams, UnderwaterVehicle, UnderwaterVehicleParams)
from plant_sim.batch import pick_params, stack_params
from plant_sim.delay import BatchDelayLine, DelayLine, batch_line

RUNS = 5
STEPS = 200


def varied(params, rng: np.random.Generator, fields: dict[str, float], runs: int = RUNS) -> list:
    """``runs`` copies of ``params`` with each named field scaled by up to +-``fields[name]``."""
    return [dataclasses.replace(params, **{name: getattr(params, name) * (1.0 + rng.uniform(-spread, spread))
                                           for name, spread in fields.items()}) for _ in range(runs)]


def held(rng: np.random.Generator, low, high, hold: int = 20) -> np.ndarray:
    """Random levels in ``[low, high]`` (arrays ``(m,)``) held for ``hold`` steps: ``(STEPS, m, RUNS)``."""
    low, high = np.atleast_1d(low), np.atleast_1d(high)
    levels = rng.uniform(low[None, :, None], high[None, :, None], (STEPS // hold, low.size, RUNS))
    return np.repeat(levels, hold, axis=0)


def run_batch_and_singles(model_type, items, settings, x0s, inputs, disturbances=None, rtol=1e-12):
    """Step a batch of ``model_type(stack_params(items))`` and one single run per item, comparing every step.

    ``x0s`` ``(n, B)``, ``inputs`` ``(K, m, B)``, ``disturbances`` ``(K, nd, B)`` or None.
    Returns the batch and the single runs.
    """
    batch = Simulation(model_type(stack_params(items)), settings, x0s, runs=len(items))
    singles = [Simulation(model_type(p), settings, x0s[:, i]) for i, p in enumerate(items)]
    scale = np.abs(x0s).max(axis=1, keepdims=True) + 1e-300
    for k in range(inputs.shape[0]):
        d = None if disturbances is None else disturbances[k]
        batch.step(inputs[k], d)
        for i, single in enumerate(singles):
            single.step(inputs[k][:, i], None if d is None else d[:, i])
        x = np.stack([s.x for s in singles], axis=1)
        y = np.stack([s.measure() for s in singles], axis=1)
        assert batch.x.shape == x.shape and batch.measure().shape == y.shape
        np.testing.assert_allclose(batch.x, x, rtol=rtol, atol=0.0, err_msg=f'x at step {k} (scale {scale.ravel()})')
        np.testing.assert_allclose(batch.measure(), y, rtol=rtol, atol=0.0, err_msg=f'y at step {k}')
        np.testing.assert_array_equal(batch.u, np.stack([s.u for s in singles], axis=1))
    model = batch.model
    np.testing.assert_array_equal(model.stopped(batch.x), [s.model.stop_reason(s.x) is not None for s in singles])
    return batch, singles


def limits_per_run(model, items) -> None:
    """The batch model's input limits are every run's own."""
    lower, upper = model.input_limits()
    for i, p in enumerate(items):
        lo, hi = type(model)(p).input_limits()
        np.testing.assert_array_equal(np.broadcast_to(lower.T if lower.ndim == 2 else lower, (RUNS, lo.size))[i], lo)
        np.testing.assert_array_equal(np.broadcast_to(upper.T if upper.ndim == 2 else upper, (RUNS, hi.size))[i], hi)


# --- the engines ----------------------------------------------------------------------------


def test_genset_batch_equals_single_runs():
    rng = np.random.default_rng(11)
    fields = {'a11': 0.2, 'a12': 0.2, 'a21': 0.2, 'a22': 0.2, 'b1': 0.3, 'b2': 0.3, 'c1': 0.2, 'c2': 0.2,
              'operating_duty': 0.4, 'nominal_speed': 0.1, 'load_scale': 0.5}
    items = varied(GensetParams(), rng, fields)
    x0s = rng.uniform(-0.5, 0.5, (2, RUNS))
    inputs = held(rng, -0.8, 0.8)                              # beyond the duty limits too
    loads = held(rng, 0.0, 80.0, hold=40)
    batch, singles = run_batch_and_singles(Genset, items, SimulationSettings(dt=2.5e-3, substeps=1), x0s,
                                           inputs, loads)
    limits_per_run(batch.model, items)
    np.testing.assert_allclose(batch.model.dc_gain(), [s.model.dc_gain() for s in singles], rtol=1e-14)


ENGINE_FIELDS = {'inertia_scale': 0.15, 'spark_scale': 0.15, 'afr_scale': 0.15, 'manifold_scale': 0.15,
                 'load_coefficient': 0.5, 'kmo1': 0.05, 'ke1': 0.05}


@pytest.mark.parametrize('torque_model', ['continuous', 'delayed', 'sampled'])
@pytest.mark.parametrize('input_mode', ['flow', 'angle'])
def test_ic_engine_batch_equals_single_runs(torque_model, input_mode):
    rng = np.random.default_rng(21)
    base = ICEngineParams(torque_model=torque_model, input_mode=input_mode)
    items = [dataclasses.replace(p, initial_crank_angle=float(rng.uniform(0.0, np.pi)))
             for p in varied(base, rng, ENGINE_FIELDS)]
    x0s = np.stack([rng.uniform(250.0, 420.0, RUNS), rng.uniform(0.35, 0.8, RUNS)])
    if input_mode == 'flow':
        inputs = held(rng, 8.0, 60.0)
        inputs[120:140, :, 2] = 400.0                          # wide-open throttle (clipped) in one run
    else:
        inputs = held(rng, 4.0, 25.0)
        inputs[120:140, :, 2] = 95.0
    disturbances = held(rng, [0.0, 0.0], [15.0, 3000.0], hold=50)
    run_batch_and_singles(ICEngine, items, SimulationSettings(dt=1e-3, substeps=10), x0s, inputs, disturbances)


def test_ic_engine_stall_is_per_run_and_nan_stays_in_its_run():
    model = ICEngine(stack_params(varied(ICEngineParams(torque_model='delayed'), np.random.default_rng(3),
                                         {'inertia_scale': 0.1})))
    x0 = np.array([[300.0, 40.0, 300.0, np.nan, 320.0], [0.6, 0.6, 0.6, 0.6, 0.6]])
    np.testing.assert_array_equal(model.stopped(x0), [False, True, False, False, False])
    sim = Simulation(model, SimulationSettings(dt=1e-3, substeps=10), x0, runs=RUNS)
    for _ in range(30):
        sim.step(np.full((1, RUNS), 20.0))
    assert np.all(np.isnan(sim.x[:, 3])) and np.all(np.isfinite(sim.x[:, [0, 2, 4]]))
    single = Simulation(ICEngine(pick_params(model.params, 4)), SimulationSettings(dt=1e-3, substeps=10), x0[:, 4])
    for _ in range(30):
        single.step([20.0])
    np.testing.assert_array_equal(sim.x[:, 4], single.x)


def test_ic_engine_history_sample_and_charge_per_run():
    items = varied(ICEngineParams(torque_model='sampled'), np.random.default_rng(5), ENGINE_FIELDS)
    model = ICEngine(stack_params(items))
    x = np.stack([np.linspace(100.0, 500.0, RUNS), np.linspace(0.2, 0.95, RUNS)])
    rate, charge = model.history_sample(x)
    for i, p in enumerate(items):
        single = ICEngine(p).history_sample(x[:, i])
        assert (rate[i], charge[i]) == single


def test_mvem_batch_equals_single_runs():
    rng = np.random.default_rng(31)
    fields = {'inertia': 0.3, 'film_fraction': 0.3, 'film_time_constant': 0.3, 'load_coefficient': 0.2,
              'closed_throttle': 0.5, 'spark_width': 0.2, 'sensor_time_constant': 0.3, 'displacement': 0.05,
              'manifold_temperature': 0.05, 'k7': 0.1}
    items = varied(MvemParams(), rng, fields)
    x0s = np.stack([MeanValueEngine(p).initial_state() for p in items], axis=1)
    x0s[1:3] *= rng.uniform(0.95, 1.05, (2, RUNS))
    inputs = held(rng, [0.6e-3, 10.0, 0.0], [1.4e-3, 45.0, 60.0])     # throttles below some closed ones
    loads = held(rng, 0.0, 10.0, hold=50)
    batch, _ = run_batch_and_singles(MeanValueEngine, items, SimulationSettings(dt=1e-3, substeps=1), x0s,
                                     inputs, loads)
    limits_per_run(batch.model, items)


def test_mvem_pieces_a_law_inverts_serve_a_batch():
    """``terms``, ``mbt_spark``, the spark and throttle inversions and ``steady_state`` per run."""
    rng = np.random.default_rng(41)
    items = varied(MvemParams(), rng, {'inertia': 0.3, 'spark_width': 0.2, 'closed_throttle': 0.5})
    batch = MeanValueEngine(stack_params(items))
    n, p, lam = rng.uniform(1.0, 3.0, RUNS), rng.uniform(0.3, 1.1, RUNS), rng.uniform(0.8, 1.2, RUNS)
    eta, beta1 = rng.uniform(-0.2, 1.2, RUNS), rng.uniform(-0.1, 1.2, RUNS)
    terms = np.array(batch.terms(n, p, lam))
    mbt = batch.mbt_spark(n, p)
    spark = batch.spark_for_efficiency(eta, mbt)
    throttle = batch.throttle_for_beta1(beta1)
    steady = batch.steady_state(1.6, 0.85)
    for i, params in enumerate(items):
        single = MeanValueEngine(params)
        np.testing.assert_allclose(terms[:, i], single.terms(n[i], p[i], lam[i]), rtol=1e-14)
        assert mbt[i] == single.mbt_spark(n[i], p[i])
        assert spark[i] == single.spark_for_efficiency(eta[i], mbt[i])
        assert throttle[i] == pytest.approx(single.throttle_for_beta1(beta1[i]), rel=1e-14)   # numpy's arccos
        assert batch.spark_efficiency(spark, mbt)[i] == single.spark_efficiency(spark[i], mbt[i])
        np.testing.assert_array_equal(steady.state[:, i], single.steady_state(1.6, 0.85).state)


def test_mvem_steady_state_is_nan_for_a_run_without_equilibrium_and_a_batch_needs_one_at_the_start():
    model = MeanValueEngine(stack_params([MvemParams(), MvemParams(load_coefficient=0.2)]))
    assert model.initial_state().shape == (4, 2)
    state = model.steady_state(1.55, np.array([0.9, 1.2])).state      # above the ambient in run 1
    np.testing.assert_array_equal(state[:, 0], MeanValueEngine().steady_state(1.55, 0.9).state)
    assert np.all(np.isnan(state[:, 1])) and MeanValueEngine().steady_state(1.55, 1.2) is None
    with pytest.raises(ValueError, match='no equilibrium'):
        MeanValueEngine(MvemParams(load_coefficient=40.0))
    with pytest.raises(ValueError, match=r'no equilibrium .* in run\(s\) \[1\]'):
        MeanValueEngine(stack_params([MvemParams(), MvemParams(load_coefficient=40.0)]))


# --- the academic examples ------------------------------------------------------------------


def test_double_integrator_batch_equals_single_runs():
    rng = np.random.default_rng(51)
    base = DoubleIntegratorParams(f0=0.5, a=-0.25, f_sin=0.3, f_cos=0.2, g0=2.0, g_sin=0.5, g_cos=0.3)
    fields = {name: 0.5 for name in ('f0', 'a', 'f_sin', 'f_cos', 'g0', 'g_sin', 'g_cos', 'u_max')}
    items = varied(base, rng, fields)
    batch, _ = run_batch_and_singles(DoubleIntegrator, items, SimulationSettings(), rng.uniform(-2, 2, (2, RUNS)),
                                     held(rng, -200.0, 200.0), held(rng, -1.0, 1.0))
    limits_per_run(batch.model, items)
    variant = [DoubleIntegratorParams(variant='eq_5_32', u_max=float(m)) for m in rng.uniform(5.0, 50.0, RUNS)]
    run_batch_and_singles(DoubleIntegrator, variant, SimulationSettings(), rng.uniform(-2, 2, (2, RUNS)),
                          held(rng, -20.0, 20.0), held(rng, -1.0, 1.0))


def test_levant_test_batch_equals_single_runs_across_its_switches():
    rng = np.random.default_rng(61)
    items = varied(LevantTestParams(), rng, {'mu': 0.5, 'f_max': 0.5, 'u_max': 0.5})
    x0s = np.stack([rng.uniform(-1, 1, RUNS), rng.uniform(-5, 5, RUNS), rng.uniform(-0.9, 0.9, RUNS)])
    run_batch_and_singles(LevantTest, items, SimulationSettings(), x0s, held(rng, -3.0, 3.0, hold=5))


def test_underwater_vehicle_batch_equals_single_runs():
    rng = np.random.default_rng(71)
    fields = {'mass': 0.3, 'mass_variation': 0.5, 'drag': 0.3, 'drag_variation': 0.5, 'force_max': 0.5}
    items = varied(UnderwaterVehicleParams(), rng, fields)
    run_batch_and_singles(UnderwaterVehicle, items, SimulationSettings(substeps=2), rng.uniform(-1, 1, (2, RUNS)),
                          held(rng, -30.0, 30.0))


def test_jet_aircraft_batch_equals_single_runs_and_stops_per_run():
    rng = np.random.default_rng(81)
    items = varied(JetAircraftParams(), rng, {'inertia': 0.5, 'torque_max': 0.5})
    items[3] = dataclasses.replace(items[3], x_max=1.62)                # this run leaves its range
    x0s = np.stack([np.full(RUNS, 1.6), rng.uniform(-0.1, 0.1, RUNS)])
    inputs = held(rng, -20.0, 20.0)
    x0s[1, 3], inputs[:, :, 3] = 0.1, 80.0
    batch, singles = run_batch_and_singles(JetAircraft, items, SimulationSettings(), x0s, inputs)
    assert batch.model.stopped(batch.x).tolist() == [False, False, False, True, False]
    assert singles[3].model.stop_reason(singles[3].x).startswith('|x| = ')
    assert JetAircraft().stopped(np.array([np.nan, 0.0])) is True and JetAircraft().stopped(np.zeros(2)) is False


@pytest.mark.parametrize('characteristic', ['sin', 'khalil'])
def test_tunnel_diode_batch_equals_single_runs(characteristic):
    rng = np.random.default_rng(91)
    fields = {'resistance': 0.3, 'capacitance': 0.3, 'inductance': 0.3, 'voltage_limit': 0.5}
    items = varied(TunnelDiodeParams(characteristic=characteristic), rng, fields)
    run_batch_and_singles(TunnelDiode, items, SimulationSettings(), rng.uniform(0.0, 1.0, (2, RUNS)),
                          held(rng, -2.0, 3.0))


def test_spacecraft_batch_equals_single_runs():
    rng = np.random.default_rng(101)
    items = varied(SpacecraftParams(), rng, {'j1': 0.2, 'j2': 0.2, 'j3': 0.2, 'torque_max': 0.5})
    batch, _ = run_batch_and_singles(Spacecraft, items, SimulationSettings(), rng.uniform(-0.6, 0.6, (3, RUNS)),
                                     held(rng, [-30000.0] * 3, [30000.0] * 3))
    limits_per_run(batch.model, items)


def test_two_input_batch_equals_single_runs():
    rng = np.random.default_rng(111)
    items = varied(TwoInputParams(), rng, {'u_max': 0.5})
    run_batch_and_singles(TwoInput, items, SimulationSettings(), rng.uniform(-1, 1, (2, RUNS)),
                          held(rng, [-15.0, -15.0], [15.0, 15.0]))


# --- the batch delay line -------------------------------------------------------------------


def lines(span: float, rng: np.random.Generator, runs: int = RUNS):
    """A batch line and one single line per run, started at different keys, values and rates."""
    keys, values, rates = rng.uniform(0.0, 3.0, runs), rng.normal(size=runs), rng.uniform(50.0, 450.0, runs)
    return (batch_line(span, keys, values, 0.0, rates),
            [DelayLine(span, keys[i], values[i], 0.0, rates[i]) for i in range(runs)])


def singles_read(singles, method: str, *keys: np.ndarray) -> np.ndarray:
    return np.array([getattr(line, method)(*(k[i] for k in keys)) for i, line in enumerate(singles)])


def test_batch_delay_line_reads_what_single_lines_read():
    """Lockstep samples at varying rates, random reads within the span: equal bit for bit,
    through many compactions of the batch's rows and prunings of the single lines."""
    rng = np.random.default_rng(7)
    span = 3.0 * np.pi
    batch, singles = lines(span, rng)
    assert isinstance(batch, BatchDelayLine) and batch.runs == RUNS
    base = rng.uniform(50.0, 450.0, RUNS)
    for k in range(1, 4000):
        t = k * 1e-3
        rate = base * (1.0 + 0.5 * np.sin(t * (1.0 + np.arange(RUNS))))
        value = rng.normal(size=RUNS)
        batch.advance(t, rate, value)
        for i, line in enumerate(singles):
            line.advance(t, rate[i], value[i])
        last = batch.last_key
        np.testing.assert_array_equal(last, [line.last_key for line in singles])
        probe = np.array([rng.uniform(line.last_key - span, line.last_key) for line in singles])
        probe[k % RUNS] = last[k % RUNS]                             # exactly at a sample
        np.testing.assert_array_equal(batch.at(probe), singles_read(singles, 'at', probe))
        a = np.maximum(last - span, probe - rng.uniform(0.0, 2.0, RUNS))
        np.testing.assert_array_equal(batch.mean(a, probe), singles_read(singles, 'mean', a, probe))
        ahead = t + 5e-4
        np.testing.assert_array_equal(batch.key_at(ahead, rate), [line.key_at(ahead, rate[i])
                                                                   for i, line in enumerate(singles)])
    assert len(batch) < 400 < len(singles[0])     # both dropped old samples; the window keeps the span


def test_batch_delay_line_reads_that_follow_the_samples_equal_single_lines():
    """Reads a fixed lag behind, as the engine's: the rows of the last read are reused, through
    the buffer's compactions, and give what a count gives."""
    rng = np.random.default_rng(17)
    batch, singles = lines(3.0 * np.pi, rng)
    rate = rng.uniform(100.0, 450.0, RUNS)
    for k in range(1, 1500):
        t = k * 1e-3
        value = rng.normal(size=RUNS)
        batch.advance(t, rate, value)
        for i, line in enumerate(singles):
            line.advance(t, rate[i], value[i])
        for stage in (0.0, 0.5, 0.5, 1.0):                           # the RK4 stages of the next step
            phi = batch.key_at(t + stage * 1e-3, rate) - np.pi
            np.testing.assert_array_equal(batch.at(phi), singles_read(singles, 'at', phi))
            stroke = np.floor((phi + np.pi) / np.pi)
            a, b = (stroke - 2.0) * np.pi, (stroke - 1.0) * np.pi
            np.testing.assert_array_equal(batch.mean(a, b), singles_read(singles, 'mean', a, b))


def test_batch_delay_line_reads_before_the_window_and_the_first_sample_as_single_lines():
    rng = np.random.default_rng(8)
    batch, singles = lines(1.0, rng)
    for k in range(1, 40):                              # fewer rows than the first compaction needs
        rate = rng.uniform(100.0, 300.0, RUNS)
        value = rng.normal(size=RUNS)
        batch.advance(k * 1e-3, rate, value)
        for i, line in enumerate(singles):
            line.advance(k * 1e-3, rate[i], value[i])
    first = np.array([line.at(-1e9) for line in singles])
    for _ in range(50):
        probe = batch.last_key - rng.uniform(0.0, 12.0, RUNS)        # up to 12 spans back, before the start too
        np.testing.assert_array_equal(batch.at(probe), singles_read(singles, 'at', probe))
        np.testing.assert_array_equal(batch.integral(probe), singles_read(singles, 'integral', probe))
    np.testing.assert_array_equal(batch.at(np.full(RUNS, -1e9)), first)


def test_batch_delay_line_gives_nan_only_to_the_run_a_single_line_refuses():
    rng = np.random.default_rng(9)
    batch, _ = lines(10.0, rng)
    batch.record(batch.last_key + 0.5, rng.normal(size=RUNS))
    last = batch.last_key
    beyond = last - 0.1
    beyond[1] = last[1] + 0.1                                         # the future of run 1
    assert np.flatnonzero(np.isnan(batch.at(beyond))).tolist() == [1]
    b = last - 0.1
    a = b - 0.2
    a[2] = b[2]                                                       # an empty interval in run 2
    assert np.flatnonzero(np.isnan(batch.mean(a, b))).tolist() == [2]
    keys = batch.last_key + 0.3
    keys[4] = batch.last_key[4]                                       # run 4's key stops increasing
    batch.record(keys, rng.normal(size=RUNS))
    for _ in range(3):
        batch.record(batch.last_key + 0.3, rng.normal(size=RUNS))
    read = batch.at(batch.last_key - 0.2)
    assert np.flatnonzero(np.isnan(read)).tolist() == [4] and np.all(np.isfinite(read[:4]))
    with pytest.raises(ModelError, match='span'):
        batch_line(0.0, 0.0, np.zeros(RUNS))
    with pytest.raises(ModelError, match='one value per run'):
        batch_line(1.0, 0.0, np.zeros((2, RUNS)))


def test_simulation_gives_a_model_with_a_past_a_batch_line():
    sim = Simulation(ICEngine(ICEngineParams(torque_model='sampled')), SimulationSettings(dt=1e-3, substeps=10),
                     runs=3)
    assert isinstance(sim.past, BatchDelayLine) and sim.past.runs == 3
    sim.step(np.full((1, 3), 20.0))
    assert len(sim.past) == 2 and np.all(np.isfinite(sim.x))
