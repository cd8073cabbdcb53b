"""Every scenario in params/scenarios does what its description says, run offline.

The same parameter files as ``hosm launch`` uses, stepped by :mod:`hosm_ros.offline` without
ROS; the integration tests run the same scenarios over DDS.
"""

from pathlib import Path

import numpy as np
import pytest

from hosm_ros import scenario
from hosm_ros.offline import OfflineRun, params_dir, simulate
from plant_sim.abs import ideal_stopping_distance, locked_wheel_stop
from plant_sim import AbsParams

SCENARIOS = sorted(p.stem for p in (params_dir() / 'scenarios').glob('*.yaml'))


def window(run: OfflineRun, t0: float, t1: float) -> slice:
    return slice(int(np.searchsorted(run.t, t0 - 1e-9)), int(np.searchsorted(run.t, t1 - 1e-9)))


def settle_time(run: OfflineRun, name: str, channel: int, band: float) -> float:
    err = np.abs(run.output(name) - run.reference[:, channel])
    outside = np.nonzero(err > band)[0]
    return 0.0 if outside.size == 0 else float(run.t[min(outside[-1] + 1, run.t.size - 1)])


@pytest.fixture(scope='module')
def runs():
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = simulate(name)
        return cache[name]
    return get


def test_every_scenario_loads_and_names_a_known_plant_and_controller():
    folder = params_dir()
    for name in SCENARIOS:
        scn = scenario.load(scenario.find(name, folder), folder)
        assert scn.description, name
        assert len(scn.controllers) == 1 or scn.supervisor is not None, name


def test_motor_position_holds_each_step(runs):
    run = runs('motor_position')
    deg = run.output('theta_deg') - 39.5011
    for t_end, target in ((2.0, 200.0), (4.0, 100.0), (6.0, 0.0)):
        assert abs(deg[window(run, t_end - 0.5, t_end)] - target).max() < 0.5


def test_genset_recovers_from_the_load_steps(runs):
    run = runs('genset_load_step')
    y = run.output('speed_deviation')
    assert -5.0 < y.min() < -1.0                          # the 60 kW step is felt
    for t0 in (15.0, 35.0):                               # 10 s after each step
        assert np.abs(y[window(run, t0, t0 + 5.0)]).max() < 1.5
    duty = run.u[:, 0] + 0.5
    assert duty.min() >= 0.0 and duty.max() <= 1.0


def test_ic_engine_tracks_the_speed_steps(runs):
    run = runs('ic_engine_speed_steps')
    n = run.output('N')
    assert np.abs(n[window(run, 4.0, 5.0)] - 450).max() < 0.5
    assert np.abs(n[window(run, 7.0, 8.0)] - 300).max() < 2.0    # slower down: the throttle closes
    assert np.abs(n[window(run, 9.5, 10.0)] - 300).max() < 1.0    # after the 20 N m step


def test_abs_stop_on_dry_asphalt(runs):
    run = runs('abs_stop')
    assert run.stop_reason and 'stopped' in run.stop_reason
    slip = run.output('slip')
    assert settle_time(run, 'slip', 0, 0.02) < 0.1          # within +-0.02 of -0.12 in 0.07 s
    distance = run.output('distance')[-1]
    p = AbsParams()
    ideal = ideal_stopping_distance(p, 'dry_asphalt', 20.0, v_end=1.0)
    locked = locked_wheel_stop(p, 'dry_asphalt')              # simulated full-torque stop: the wheel slides
    assert ideal < distance < 1.1 * ideal                    # 19.5 m vs 18.6 m at the peak all the way
    # what ABS is for, measured against the locked-wheel run: 19.5 m vs 28.1 m, 1.8 s vs 2.7 s
    assert distance < 0.8 * locked.distance
    assert run.t[-1] < 0.8 * locked.duration
    assert np.all(np.isfinite(slip))


def test_abs_recovers_the_slip_after_each_road_change(runs):
    run = runs('abs_road_change')
    assert run.stop_reason
    slip = run.output('slip')
    for change in (0.5, 1.0, 1.5):
        after = slip[window(run, change + 0.15, change + 0.5)]
        assert np.abs(after + 0.05).max() < 0.02, change


@pytest.mark.parametrize('name', ['tanks_benchmark_equal', 'tanks_benchmark_antiwindup', 'tanks_benchmark_unequal',
                                  'tanks_benchmark_ramps', 'tanks_benchmark_ramps_unequal'])
def test_benchmark_tanks_reach_their_set_points(runs, name):
    run = runs(name)
    for i, level in enumerate(('h1', 'h2')):
        assert abs(run.output(level)[-1] - run.reference[-1, i]) < 2e-3
    assert run.u.min() >= 0.0                                # the plant never gets a negative flow


def test_anti_windup_respects_the_flow_limits_and_cuts_the_overshoot(runs):
    free, guarded = runs('tanks_benchmark_equal'), runs('tanks_benchmark_antiwindup')
    assert guarded.u.max() <= 3.0 + 1e-12 and free.u.max() > 3.0
    for level in ('h1', 'h2'):
        assert guarded.output(level).max() - 1.0 < 0.5 * (free.output(level).max() - 1.0)
    assert settle_time(guarded, 'h1', 0, 0.02) < settle_time(free, 'h1', 0, 0.02)


def test_ramps_are_tracked_on_the_way(runs):
    for name in ('tanks_benchmark_ramps', 'tanks_benchmark_ramps_unequal'):
        run = runs(name)
        for i, level in enumerate(('h1', 'h2')):
            err = run.output(level)[window(run, 0.5, 9.0)] - run.reference[window(run, 0.5, 9.0), i]
            assert np.abs(err).max() < 0.02, (name, level)


def test_rig_holds_12_cm_and_makes_up_for_the_leak(runs):
    tight, leak = runs('tanks_rig_12cm'), runs('tanks_rig_leak')
    for run in (tight, leak):
        for level in ('h1', 'h2'):
            assert abs(run.output(level)[-1] - 12.0) < 0.05
        assert run.output('h1').max() <= 13.0 + 1e-9            # never above the stand-pipe
    before, after = leak.u[window(leak, 90, 100), 0].mean(), leak.u[window(leak, 190, 200), 0].mean()
    # the leak k3 sqrt(12 cm) = 91 cm^3/s is made up by pump 1 (Q1 = 0 without the leak)
    assert after - before == pytest.approx(26.26 * np.sqrt(12.0), rel=0.1)


@pytest.mark.parametrize(('name', 'settle', 'residual'), [
    ('example_underwater_vehicle', 4.0, 1e-3),     # Khan 2003 §5.5.1
    ('example_jet_aircraft', 3.0, 1e-3),           # §5.5.2, state-dependent gains
    ('example_tunnel_diode', 2.5, 1e-3),           # §5.5.3, gains and known drift [ns]
    ('example_spacecraft', 6.0, 1e-3),             # §6.4, three channels, dynamic form
    ('example_two_input', 7.0, 5e-3),              # §6.4, two channels, dynamic form
    ('example_levant_test', 20.0, 1.2e-2),         # Ex. 5.1 from (0, 5): the driven disturbance keeps pushing
    ('example_levant_test_small', 0.0, 1.2e-2),    # Ex. 5.1 from (0, 0.001)
])
def test_academic_examples_converge_with_the_seeds_gains(runs, name, settle, residual):
    run = runs(name)
    assert run.stop_reason is None
    for i in range(run.s.shape[1]):
        s = np.abs(run.s[:, i])
        outside = np.nonzero(s > 1e-2)[0]
        settled = 0.0 if outside.size == 0 else run.t[outside[-1]]
        assert settled <= settle, (name, i, settled)
        assert s[window(run, run.t[-1] - 1.0, run.t[-1] + 1.0)].max() < residual, (name, i)


def error(run: OfflineRun, output: str) -> np.ndarray:
    return run.output(output) - run.reference[:, 0]


def test_genset_super_twisting_rig_and_sufficient_gains(runs):
    rig = error(runs('genset_st_rig'), 'speed_deviation')
    t = runs('genset_st_rig').t
    assert 30.0 < -rig.min() < 45.0                                # the 60 kW step dips about 38 rpm
    assert np.abs(rig[t >= 22.5]).max() < 15.0                     # within +-15 rpm about 17 s after it
    assert np.abs(error(runs('genset_st_sufficient'), 'speed_deviation')).max() < 0.05
    assert np.abs(error(runs('genset_st_20kw_sufficient'), 'speed_deviation')).max() < 0.05
    steps = runs('genset_st_20kw')
    e = error(steps, 'speed_deviation')
    assert np.abs(e[window(steps, 20.0, 25.0)]).max() < 2.0 and np.abs(e[window(steps, 44.0, 45.0)]).max() < 2.5


def test_ic_engine_super_twisting_sufficient_gains_oscillate_and_tuned_settle(runs):
    tuned, sufficient = runs('ic_engine_st_tuned'), runs('ic_engine_st_sufficient')
    late = window(tuned, 10.0, 11.0)
    assert np.ptp(tuned.output('N')[late]) < 1.0                    # a small ripple
    assert np.abs(error(tuned, 'N')[window(tuned, 3.0, 6.0)]).max() < 0.5
    assert np.ptp(sufficient.output('N')[late]) > 5.0               # about 10 rad/s peak to peak
    loaded = runs('ic_engine_st_load')
    assert -error(loaded, 'N')[window(loaded, 3.0, 6.0)].min() > 20.0   # the 50 N m load: a deep dip


def test_double_integrator_twisting_and_dsm(runs):
    twisting = runs('double_integrator_twisting')
    assert np.abs(twisting.output('y')[window(twisting, 7.0, 10.0)]).max() < 1e-3     # finite time
    assert np.abs(twisting.output('dy')[window(twisting, 7.0, 10.0)]).max() < 1e-2
    dsm = runs('double_integrator_dsm')
    assert abs(dsm.output('y')[-1]) < 2e-3
    assert np.abs(np.diff(dsm.u[:, 0])).max() < 0.01               # continuous u: at most W dt a step (+ m1 u dt)


def test_super_twisting_fails_where_khans_law_converges(runs):
    """§4.4 and Fig. 5.10: on y'' = 2 + u super-twisting keeps a limit cycle; Khan's law converges."""
    st, khan = runs('drift_super_twisting'), runs('drift_khan')
    late = window(st, 8.0, 10.0)
    assert np.abs(st.output('y')[late]).max() > 0.5
    assert np.abs(st.output('y')[late]).max() > 0.5 * np.abs(st.output('y')[window(st, 2.0, 4.0)]).max()
    assert np.abs(khan.output('y')[window(khan, 9.0, 10.0)]).max() < 2e-3


def test_baselines_on_the_motor_hold_the_steps_and_do_not_chatter(runs):
    khan = runs('motor_position')
    for name, late in (('motor_position_pid', 4.0), ('motor_position_smc', 0.5)):
        run = runs(name)
        deg = run.output('theta_deg') - 39.5011
        assert abs(deg[window(run, 1.7, 2.0)] - 200.0).max() < 0.5, name
        for t_end, target in ((4.0, 100.0), (6.0, 0.0)):      # PID: the integral's slow tail after saturation
            assert abs(deg[window(run, t_end - 0.3, t_end)] - target).max() < late, name
        # once a set point is reached, a smooth command: far less total variation than Khan's switching law
        steady = [window(run, t - 0.3, t) for t in (2.0, 4.0, 6.0)]
        tv = sum(np.abs(np.diff(run.u[w, 0])).sum() for w in steady)
        assert tv < 0.01 * sum(np.abs(np.diff(khan.u[w, 0])).sum() for w in steady), name
