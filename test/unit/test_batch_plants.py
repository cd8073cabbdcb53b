"""The batch form of the simulation and of the motor, tanks and ABS models against single runs.

A batch of runs with varied parameters, inputs, disturbances and initial states, stepped
together, must give every run's trajectory as a single run with that run's values gives it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from plant_sim import DCMotor, ModelError, MotorParams, PhysicalMotor, Simulation, SimulationSettings
from plant_sim.abs import ROAD_NAMES, AbsParams, AntilockBrake
from plant_sim.batch import batch_size, pick_params, stack_params
from plant_sim.disturbance import DisturbanceSchedule
from plant_sim.motor import PhysicalMotorParams
from plant_sim.tanks import BenchmarkTanksParams, RigTanksParams, TanksBenchmark, TanksRig

RUNS = 5
STEPS = 200


def varied(params, rng: np.random.Generator, fields: dict[str, float], runs: int = RUNS) -> list:
    """``runs`` copies of ``params`` with each named field scaled by up to +-``fields[name]``."""
    return [dataclasses.replace(params, **{name: getattr(params, name) * (1.0 + rng.uniform(-spread, spread))
                                           for name, spread in fields.items()}) for _ in range(runs)]


def assert_batch_equals_single_runs(model_type, items, settings, x0s, inputs, disturbances,
                                    rtol: float = 1e-12) -> Simulation:
    """Step a batch of ``model_type(stack_params(items))`` and one single run per item; compare each step.

    ``x0s`` ``(n, B)``, ``inputs`` ``(K, m, B)``, ``disturbances`` ``(K, nd, B)``.
    """
    batch = Simulation(model_type(stack_params(items)), settings, x0s, runs=len(items))
    singles = [Simulation(model_type(p), settings, x0s[:, i]) for i, p in enumerate(items)]
    for k in range(inputs.shape[0]):
        batch.step(inputs[k], disturbances[k])
        for i, single in enumerate(singles):
            single.step(inputs[k][:, i], disturbances[k][:, i])
        x = np.stack([s.x for s in singles], axis=1)
        y = np.stack([s.measure() for s in singles], axis=1)
        u = np.stack([s.u for s in singles], axis=1)
        assert batch.x.shape == x.shape and batch.measure().shape == y.shape and batch.u.shape == u.shape
        # relative to each signal's largest magnitude over the runs (a level crossing 0 has no scale of its own)
        np.testing.assert_allclose(batch.x, x, rtol=rtol, atol=rtol * np.abs(x).max(), err_msg=f'x at step {k}')
        np.testing.assert_allclose(batch.measure(), y, rtol=rtol, atol=rtol * np.abs(y).max(),
                                   err_msg=f'y at step {k}')
        np.testing.assert_array_equal(batch.u, u)
    return batch


# --- stack_params ---------------------------------------------------------------------------


def test_stack_params_keeps_shared_fields_and_stacks_varied_ones():
    items = [MotorParams(a22=-2.0 - i, voltage_limit=10.0) for i in range(4)]
    stacked = stack_params(items)
    assert stacked.voltage_limit == 10.0 and isinstance(stacked.voltage_limit, float)
    np.testing.assert_array_equal(stacked.a22, [-2.0, -3.0, -4.0, -5.0])
    assert stacked.a22.dtype == float and batch_size(stacked) == 4
    assert pick_params(stacked, 2) == items[2]
    assert stack_params(items[:1]) == items[0] and batch_size(items[0]) is None


def test_stack_params_stacks_tuples_of_numbers_as_len_by_runs():
    items = [SimulationSettings(noise_std=(0.1 * i, 0.2)) for i in range(3)]
    stacked = stack_params(items)
    assert stacked.noise_std.shape == (2, 3)
    np.testing.assert_array_equal(stacked.noise_std[1], 0.2)
    assert pick_params(stacked, 1) == items[1]


@pytest.mark.parametrize(('items', 'field'), [
    ([SimulationSettings(integrator='rk4'), SimulationSettings(integrator='euler')], 'integrator'),
    ([SimulationSettings(noise_std=(0.1,)), SimulationSettings(noise_std=(0.1, 0.2))], 'noise_std'),
])
def test_stack_params_refuses_a_varied_non_numeric_field_by_name(items, field):
    with pytest.raises(ModelError, match=rf'SimulationSettings\.{field} differs between the runs'):
        stack_params(items)


def test_stack_params_refuses_nothing_and_mixed_types():
    with pytest.raises(ModelError, match='at least one'):
        stack_params([])
    with pytest.raises(ModelError, match='one dataclass type'):
        stack_params([MotorParams(), PhysicalMotorParams()])


# --- Model.limit_input, Model.stopped -------------------------------------------------------


def test_limit_input_clips_a_batch_against_shared_and_per_run_limits():
    u = np.array([[-20.0, -5.0, 0.0, 5.0, 20.0]])
    np.testing.assert_array_equal(DCMotor().limit_input(u), [[-10.0, -5.0, 0.0, 5.0, 10.0]])
    varied_limit = DCMotor(stack_params([MotorParams(voltage_limit=v) for v in (1.0, 2.0, 3.0, 4.0, 30.0)]))
    np.testing.assert_array_equal(varied_limit.limit_input(u), [[-1.0, -2.0, 0.0, 4.0, 20.0]])
    assert DCMotor().limit_input([12.0]).tolist() == [10.0]


def test_limit_input_refuses_a_non_finite_entry_and_a_wrong_shape():
    with pytest.raises(ModelError, match=r'non-finite input in run\(s\) \[2\]'):
        DCMotor().limit_input(np.array([[0.0, 1.0, np.nan]]))
    with pytest.raises(ModelError, match='expected 1 inputs'):
        DCMotor().limit_input(np.zeros((2, 3)))
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(ModelError, match=r'motor: non-finite input \['):
            DCMotor().limit_input([bad])
    with pytest.raises(ModelError, match='expected 1 inputs'):
        DCMotor().limit_input([1.0, 2.0])


def test_one_runs_clip_gives_the_batch_clips_values_for_every_model():
    # one run clips on Python floats, a batch with numpy: the same numbers, limits and zeros' signs
    from plant_sim import MODELS
    rng = np.random.default_rng(8)
    for model_type, params_type in MODELS.values():
        model = model_type(params_type())
        lower, upper = (np.broadcast_to(b, (len(model.input_names),)) for b in model.input_limits())
        span = np.where(np.isfinite(upper - lower), upper - lower, 10.0)
        centre = np.where(np.isfinite(lower + upper), (lower + upper) / 2, 0.0)
        u = centre[:, None] + span[:, None] * rng.uniform(-1.0, 1.0, (len(span), 40))
        u[:, 0] = -0.0
        batch = model.limit_input(u)
        for j in range(u.shape[1]):
            one = model.limit_input(u[:, j])
            assert np.array_equal(one, batch[:, j]) and np.array_equal(np.signbit(one), np.signbit(batch[:, j]))
        assert (batch >= lower[:, None]).all() and (batch <= upper[:, None]).all()
        assert (batch < u).any() or (batch > u).any()   # the draws reach beyond the limits


def test_stopped_defaults_to_never_for_a_model_without_a_stop():
    assert DCMotor().stopped(np.zeros(3)) is False
    stopped = DCMotor().stopped(np.zeros((3, 4)))
    assert stopped.shape == (4,) and not stopped.any()


# --- Simulation(runs=B) ---------------------------------------------------------------------


def test_batch_simulation_shapes_and_a_shared_start():
    sim = Simulation(DCMotor(), SimulationSettings(), runs=3)
    assert sim.x.shape == (3, 3) and sim.u.shape == (1, 3) and sim.d.shape == (1, 3)
    assert sim.measure().shape == (4, 3)
    sim.step([1.0])                      # one input for every run
    assert sim.u.shape == (1, 3) and np.all(sim.x == sim.x[:, :1])
    with pytest.raises(ModelError, match=r'x0 needs 3 entries .* or \(3, 3\)'):
        Simulation(DCMotor(), x0=np.zeros((3, 2)), runs=3)
    with pytest.raises(ModelError, match='positive number of runs'):
        Simulation(DCMotor(), runs=0)
    with pytest.raises(ModelError, match='dt is shared by every run'):
        Simulation(DCMotor(), stack_params([SimulationSettings(dt=1e-3), SimulationSettings(dt=2e-3)]), runs=2)


def test_each_runs_noise_is_the_single_run_noise_of_its_seed():
    seeds = np.array([3, 7, 3, 0, 12345])
    std = (0.01, 0.02, 0.5, 3.0)
    batch = Simulation(DCMotor(), SimulationSettings(noise_std=std, seed=seeds), runs=len(seeds))
    singles = [Simulation(DCMotor(), SimulationSettings(noise_std=std, seed=int(s))) for s in seeds]
    u = np.linspace(-1.0, 1.0, len(seeds))[None, :]
    for k in range(1500):                # past one block of noise (1024 steps)
        if k == 700:                     # the noise switched off and on again: no draws meanwhile
            for sim in (batch, *singles):
                sim.configure(SimulationSettings(seed=sim.settings.seed))
        if k == 710:
            for sim in (batch, *singles):
                sim.configure(SimulationSettings(noise_std=std, seed=sim.settings.seed))
        batch.step(u)
        for i, single in enumerate(singles):
            single.step(u[:, i])
        # the same noise; the states within the last bits (the batch's rows of eq. 7.1 may sum in
        # another order than one run's matrix product)
        np.testing.assert_allclose(batch.measure(), np.stack([s.measure() for s in singles], axis=1),
                                   rtol=1e-13, atol=1e-15)
    noise = batch.measure() - batch.model.h(batch.x)
    np.testing.assert_allclose(noise[:, 0], noise[:, 2], rtol=1e-9, atol=1e-12)    # the same seed 3
    assert np.all(np.abs(noise[:, 0] - noise[:, 1]) > 1e-6 * np.asarray(std))


def test_batch_noise_refuses_bad_seeds():
    with pytest.raises(ModelError, match='one entry per run'):
        Simulation(DCMotor(), SimulationSettings(seed=np.array([1, 2])), runs=3)
    with pytest.raises(ModelError, match='whole numbers'):
        Simulation(DCMotor(), SimulationSettings(seed=np.array([1.5, 2.0])), runs=2)


def test_a_model_with_a_past_is_refused_as_a_batch_without_a_batch_delay_line(monkeypatch):
    # the batch line itself is plant_sim.delay's (its tests); here: the refusal where it is missing
    from plant_sim import delay
    from plant_sim.engine import ICEngine, ICEngineParams
    monkeypatch.delattr(delay, 'batch_line', raising=False)
    with pytest.raises(ModelError, match='cannot run as a batch yet'):
        Simulation(ICEngine(ICEngineParams(torque_model='delayed')), runs=2)


def test_nan_in_one_run_stays_in_that_run():
    x0 = np.zeros((3, 3))
    x0[1, 1] = np.nan
    sim = Simulation(PhysicalMotor(), SimulationSettings(), x0, runs=3)
    for _ in range(20):
        sim.step([1.0])
    assert np.all(np.isnan(sim.x[1:, 1])) and np.all(np.isfinite(sim.x[:, [0, 2]]))


# --- the motors -----------------------------------------------------------------------------


def _motor_case(params, fields, seed):
    rng = np.random.default_rng(seed)
    items = varied(params, rng, fields)
    x0s = rng.uniform(-1.0, 1.0, (3, RUNS))
    inputs = rng.uniform(-12.0, 12.0, (STEPS, 1, RUNS))      # beyond the limits too
    loads = np.repeat(rng.uniform(0.0, 40.0, (STEPS // 20, 1, RUNS)), 20, axis=0)
    return items, x0s, inputs, loads


def test_dc_motor_batch_equals_single_runs():
    fields = {'a12': 0.2, 'a22': 0.3, 'a23': 0.2, 'a32': 0.2, 'a33': 0.2, 'b3': 0.3, 'voltage_limit': 0.5,
              'load_gain': 0.5, 'deg_per_volt': 0.1, 'rpm_offset': 0.5}
    items, x0s, inputs, loads = _motor_case(MotorParams(), fields, 1)
    assert_batch_equals_single_runs(DCMotor, items, SimulationSettings(dt=1e-3, substeps=2), x0s, inputs, loads)


def test_dc_motor_batch_with_shared_params_equals_single_runs():
    items, x0s, inputs, loads = _motor_case(MotorParams(), {}, 2)
    assert_batch_equals_single_runs(DCMotor, items, SimulationSettings(dt=1e-3, substeps=2), x0s, inputs, loads)


def test_physical_motor_batch_equals_single_runs():
    fields = {'resistance': 0.3, 'inductance': 0.3, 'torque_constant': 0.2, 'emf_constant': 0.2,
              'inertia': 0.5, 'friction': 0.9, 'voltage_limit': 0.5}
    items, x0s, inputs, loads = _motor_case(PhysicalMotorParams(), fields, 3)
    assert_batch_equals_single_runs(PhysicalMotor, items, SimulationSettings(dt=1e-4, substeps=4), x0s,
                                    inputs, loads * 1e-4)


def test_dc_motor_single_run_is_the_matrix_formula_and_the_batch_rows_bit_for_bit():
    # one run's f is eq. (7.1)'s A x + b u + e load to rounding, and each run of a batch gives
    # its single run's f to the last bit (both compute the rows in one order)
    p = MotorParams()
    model = DCMotor(p)
    a = np.array([[0.0, p.a12, 0.0], [0.0, p.a22, p.a23], [0.0, p.a32, p.a33]])
    b, e = np.array([0.0, 0.0, p.b3]), np.array([0.0, -p.load_gain, 0.0])
    rng = np.random.default_rng(4)
    xs, us, ds = rng.normal(size=(3, 200)) * 10.0, rng.normal(size=(1, 200)), rng.uniform(0, 50, (1, 200))
    batch = DCMotor(p).f(0.0, xs, us, ds)
    for j in range(200):
        x, u, d = xs[:, j], us[:, j], ds[:, j]
        one = model.f(0.0, x, u, d)
        matrix = a @ x + b * u[0] + e * d[0]
        assert np.allclose(one, matrix, rtol=1e-14, atol=1e-12 * np.abs(matrix).max())
        assert np.array_equal(one, batch[:, j])
        assert np.array_equal(model.h(x), [x[0], x[1], p.deg_per_volt * x[0] + p.deg_offset,
                                           p.rpm_per_volt * x[1] + p.rpm_offset])


def test_physical_motor_single_run_is_the_old_formula_bit_for_bit():
    p = PhysicalMotorParams()
    model = PhysicalMotor(p)
    rng = np.random.default_rng(5)
    for _ in range(200):
        x, u, d = rng.normal(size=3) * 10.0, rng.normal(size=1), rng.normal(size=1) * 1e-3
        old = np.array([x[1], (p.torque_constant * x[2] - p.friction * x[1] - d[0]) / p.inertia,
                        (u[0] - p.resistance * x[2] - p.emf_constant * x[1]) / p.inductance])
        assert np.array_equal(model.f(0.0, x, u, d), old)


# --- disturbance schedules ------------------------------------------------------------------


def _rig_disturbances(leak1: float, times1: tuple, values1: tuple, leak2: float = 0.0,
                      times2: tuple = (), values2: tuple = ()) -> dict:
    return {'leak1': leak1, 'leak1_times': times1, 'leak1_values': values1,
            'leak2': leak2, 'leak2_times': times2, 'leak2_values': values2}


@pytest.mark.parametrize('shared_times', [True, False])
def test_batch_schedule_equals_each_runs_schedule(shared_times):
    rng = np.random.default_rng(6)
    runs = []
    for i in range(RUNS):
        times = (1.0, 2.5, 2.5, 4.0) if shared_times else tuple(sorted(rng.uniform(0.0, 5.0, i % 3 + 1)))
        runs.append(_rig_disturbances(rng.uniform(0, 1), times, tuple(rng.uniform(0, 1, len(times))),
                                      0.1 * i, (3.0,) if i % 2 else (), (0.9,) if i % 2 else ()))
    batch = DisturbanceSchedule(TanksRig, runs)
    singles = [DisturbanceSchedule(TanksRig, run) for run in runs]
    for t in np.arange(0.0, 6.0, 0.01):
        d = batch.at(t)
        assert d.shape == (2, RUNS)
        np.testing.assert_array_equal(d, np.stack([s.at(t) for s in singles], axis=1))


def test_batch_schedule_of_levels_and_of_constants():
    runs = [{'road': 'dry_asphalt', 'road_times': (0.5,), 'road_values': ('ice',)},
            {'road': 'snow', 'road_times': (), 'road_values': ()}]
    schedule = DisturbanceSchedule(AntilockBrake, runs)
    assert schedule.at(0.0).tolist() == [[0.0, ROAD_NAMES.index('snow')]]
    assert schedule.at(0.6).tolist() == [[ROAD_NAMES.index('ice'), ROAD_NAMES.index('snow')]]
    constant = DisturbanceSchedule(AntilockBrake, runs[1:] * 3)
    assert constant.at(10.0).tolist() == [[ROAD_NAMES.index('snow')] * 3]
    assert DisturbanceSchedule(DCMotor, [{'load_torque': 1.0, 'load_torque_times': (),
                                          'load_torque_values': ()}] * 2).at(0.0).shape == (1, 2)
    assert DisturbanceSchedule(AntilockBrake, runs[0]).at(0.6).shape == (1,)


# --- the tanks ------------------------------------------------------------------------------


def test_benchmark_tanks_batch_equals_single_runs():
    rng = np.random.default_rng(7)
    fields = {'k1': 0.3, 'k2': 0.3, 'capacity1': 0.2, 'capacity1_amplitude': 0.5, 'capacity1_frequency': 0.5,
              'capacity2': 0.2, 'capacity2_amplitude': 0.5, 'capacity2_frequency': 0.5, 'flow_max': 0.5}
    items = varied(BenchmarkTanksParams(), rng, fields)
    x0s = np.stack([rng.uniform(0.0, 2.0, RUNS), rng.uniform(0.0, 2.0, RUNS)])
    x0s[:, 0] = [1.0, 1.0]                                    # equal levels: the pipe's square root at 0
    x0s[:, 1] = [0.0, 0.0]                                    # empty tanks
    inputs = rng.uniform(-1.0, 12.0, (STEPS, 2, RUNS))
    assert_batch_equals_single_runs(TanksBenchmark, items, SimulationSettings(dt=1e-2, substeps=1), x0s, inputs,
                                    np.zeros((STEPS, 0, RUNS)))


@pytest.mark.parametrize(('input_units', 'pump_curve', 'pump_lag'), [
    ('flow', 'linear', False), ('flow', 'table', False), ('flow', 'table', True), ('digits', 'table', False),
    ('digits', 'linear', True)])
def test_rig_tanks_batch_equals_single_runs(input_units, pump_curve, pump_lag):
    rng = np.random.default_rng(8)
    base = RigTanksParams(input_units=input_units, pump_curve=pump_curve, pump_lag=pump_lag)
    fields = {'area': 0.3, 'k1': 0.3, 'k2': 0.3, 'k3': 0.3, 'height': 0.1, 'pump1_gain': 0.3, 'pump2_gain': 0.3,
              'pump_natural_frequency': 0.5, 'pump_damping': 0.5, 'sensor1_gain': 0.1}
    items = [dataclasses.replace(p, pump1_deadzone=int(rng.integers(0, 40)), pump2_deadzone=int(rng.integers(0, 40)))
             for p in varied(base, rng, fields)]
    model = TanksRig(base)
    n = len(model.state_names)
    x0s = np.zeros((n, RUNS))
    x0s[:2] = rng.uniform(0.0, 14.0, (2, RUNS))               # some at or above the overflow
    x0s[:2, 0] = 5.0                                           # equal levels
    top = 260.0 if input_units == 'digits' else 250.0
    inputs = np.repeat(rng.uniform(-5.0, top, (STEPS // 10, 2, RUNS)), 10, axis=0)
    inputs[:20, :, 1] = rng.uniform(0.0, 40.0, (20, 2))        # around the dead zones
    leaks = np.repeat(rng.uniform(-0.2, 1.2, (STEPS // 50, 2, RUNS)), 50, axis=0)
    assert_batch_equals_single_runs(TanksRig, items, SimulationSettings(dt=1e-2, substeps=1), x0s, inputs, leaks)


def test_rig_pump_batch_equals_each_pump_alone():
    rng = np.random.default_rng(9)
    items = [RigTanksParams(pump_curve='table', pump1_gain=g, pump1_deadzone=int(z))
             for g, z in zip(rng.uniform(0.5, 1.2, 40), rng.integers(0, 40, 40))]
    batch = TanksRig(stack_params(items))._pumps[0]
    singles = [TanksRig(p)._pumps[0] for p in items]
    requests = np.concatenate((rng.uniform(-10.0, 260.0, 30), [0.0, 1e-9, 150.0, 1e3, *batch.table_flows[:6, 0]]))
    for request in requests:
        digits = batch.digit(np.full(40, request))
        np.testing.assert_array_equal(digits, [s.digit(request) for s in singles])
        np.testing.assert_array_equal(batch.flow(digits), [s.flow(int(d)) for s, d in zip(singles, digits)])
    np.testing.assert_array_equal(batch.flow_max, [s.flow_max for s in singles])


def test_tanks_single_run_keeps_python_floats_and_the_old_formula():
    model = TanksBenchmark()
    x, u = np.array([1.3, 0.7]), np.array([2.0, 0.5])
    h1, h2 = 1.3, 0.7
    pipe = 2.0 * np.sqrt(h1 - h2)
    c1, c2 = 4.0 + 0.8 * np.sin(h1), 1.0 + 0.2 * np.sin(h2)
    np.testing.assert_allclose(model.f(0.0, x, u, np.zeros(0)), [(2.0 - pipe) / c1, (0.5 + pipe - np.sqrt(h2)) / c2],
                               rtol=1e-15)
    digits, flows = TanksRig().pump_flows(np.array([100.0, 20.0]))
    assert all(type(v) is int for v in digits) and all(type(v) is float for v in flows)


# --- the ABS --------------------------------------------------------------------------------


def test_abs_batch_on_different_roads_equals_single_runs():
    rng = np.random.default_rng(10)
    fields = {'vehicle_mass': 0.2, 'wheel_load': 0.1, 'wheel_radius': 0.1, 'wheel_inertia': 0.3,
              'bearing_friction': 0.5, 'drag_coefficient': 0.5, 'brake_time_constant': 0.5, 'brake_gain': 0.2,
              'max_brake_torque': 0.3, 'initial_speed': 0.5, 'lock_speed': 0.5}
    items = varied(AbsParams(), rng, fields)
    x0s = AntilockBrake(stack_params(items)).initial_state()
    assert x0s.shape == (4, RUNS)
    x0s[1, 2] = 0.4                                            # a wheel nearly locked
    x0s[:2, 3] = [0.2, 0.1]                                    # below the slip guard speed
    inputs = np.repeat(rng.uniform(-100.0, 2500.0, (STEPS // 25, 1, RUNS)), 25, axis=0)
    roads = np.repeat(rng.integers(0, len(ROAD_NAMES), (4, 1, RUNS)).astype(float), STEPS // 4, axis=0)
    roads[:, :, 4] = ROAD_NAMES.index('seed')
    batch = assert_batch_equals_single_runs(AntilockBrake, items, SimulationSettings(dt=1e-4, substeps=4), x0s,
                                            inputs, roads)
    stopped = batch.model.stopped(batch.x)
    assert stopped.dtype == bool and stopped.tolist() == [False, False, False, True, False]
    single = AntilockBrake(items[3])
    assert single.stopped(batch.x[:, 3]) is True and single.stop_reason(batch.x[:, 3]).startswith('vehicle stopped')


def test_abs_batch_on_one_road_and_a_bad_road_index():
    model = AntilockBrake()
    x = np.repeat(model.initial_state()[:, None], 3, axis=1)
    x[1] *= [1.0, 0.9, 0.5]
    u = np.zeros((1, 3))
    one_road = model.f(0.0, x, u, np.full((1, 3), 3.0))
    for i in range(3):
        np.testing.assert_allclose(one_road[:, i], model.f(0.0, x[:, i], u[:, i], np.array([3.0])), rtol=1e-14)
    with pytest.raises(ModelError, match='road index 7.0 is not one of'):
        model.f(0.0, x, u, np.array([[0.0, 7.0, 1.0]]))
    assert model.stopped(model.initial_state()) is False


def test_nan_in_one_tank_run_stays_in_that_run():
    sim = Simulation(TanksRig(), SimulationSettings(dt=1e-2), runs=3)
    sim.x[:, :] = 5.0
    sim.x[0, 1] = np.nan
    for _ in range(20):
        sim.step([50.0, 50.0], [0.5, 0.5])
    assert np.isnan(sim.x[0, 1]) and np.all(np.isfinite(sim.x[:, [0, 2]]))
