"""A supervised scenario offline (hosm_ros.offline.simulate_supervised) and swept (hosm sweep):
the switches, the faults and the fallback as the supervisor makes them in lockstep. That the
offline run is the lockstep run over ROS, step for step, is checked in
test/integration/test_supervisor.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hosm_ros import offline
from hosm_ros.sweep import runner, spec

SHORT = {'supervisor': {'schedule_times': [0.5, 1.0]}}
#: Khan's surface on the motor (params/khan_motor_position.yaml) with a term that is 0 up to
#: t = 0.2005 s and NaN after it.
NAN_AFTER_200 = '5*e + omega + 0*sqrt(0.2005 - t)'


@pytest.fixture(scope='module')
def short():
    return offline.simulate('motor_switching', duration=1.5, overrides=SHORT)


def test_a_schedule_hands_over_at_its_steps_bumplessly(short):
    assert short.controller == ('khan',) * 500 + ('pid',) * 500 + ('khan',) * 500
    assert [(w.step, w.from_controller, w.to_controller, w.source) for w in short.switches] == [
        (0, '', 'khan', 'start'), (500, 'khan', 'pid', 'schedule'), (1000, 'pid', 'khan', 'schedule')]
    assert all(w.bumpless and w.bump < 1e-9 for w in short.switches[1:])
    assert abs(short.u[500, 0] - short.u[499, 0]) < 1e-9
    assert short.faults == () and short.stop_reason is None and np.all(np.isfinite(short.u))


def test_not_bumpless_takes_the_standby_command_and_jumps():
    run = offline.simulate('motor_switching', duration=1.5,
                           overrides={'supervisor': {'schedule_times': [0.5, 1.0], 'bumpless': False}})
    assert not any(w.bumpless for w in run.switches)
    assert max(w.bump for w in run.switches[1:]) > 1e-3


def test_a_sliding_variable_outside_the_envelope_hands_over_to_the_fallback_the_next_step():
    # Khan's s is far from 0 during the 200 deg step: with a tight envelope its 50th step outside
    # (step 49) is a fault, judged on that step's status, so the PID commands from step 50
    run = offline.simulate('motor_switching', duration=0.5, overrides={'supervisor': {
        'schedule_times': [], 'schedule_controllers': [], 'envelope': 0.01, 'envelope_steps': 50,
        'envelope_fraction': 1.0}})
    assert run.controller == ('khan',) * 50 + ('pid',) * 450
    assert run.faults[0].startswith('step 50: khan failed: |s| above the envelope 0.01 in 50 of the last 50 steps')
    # the PID's s is outside too, but it is the fallback: it keeps commanding, and says so
    assert all(f.split(': ')[1] == 'pid' and f.endswith('no fallback available: it keeps commanding')
               for f in run.faults[1:])
    assert [(w.step, w.to_controller, w.source, w.bumpless) for w in run.switches[1:]] == [(50, 'pid', 'fault', True)]


def test_without_a_fallback_an_envelope_fault_leaves_the_controller_commanding():
    run = offline.simulate('motor_switching', duration=0.5, overrides={'supervisor': {
        'schedule_times': [], 'schedule_controllers': [], 'fallback_controller': '', 'envelope': 0.01,
        'envelope_steps': 50, 'envelope_fraction': 1.0}})
    assert set(run.controller) == {'khan'} and len(run.t) == 500 and run.stop_reason is None
    assert run.faults and all('no fallback available: it keeps commanding' in f for f in run.faults)


def test_a_non_finite_command_is_never_applied_the_fallback_takes_that_step():
    # Khan's surface has a term that is NaN after t = 0.2005 s: from step 201 its command is not finite
    run = offline.simulate('motor_switching', duration=0.4, overrides={
        'supervisor': {'schedule_times': [], 'schedule_controllers': []}, 'khan': {'surfaces': [NAN_AFTER_200]}})
    assert run.controller == ('khan',) * 201 + ('pid',) * 199
    assert run.faults[0].startswith('step 201: khan failed: non-finite command')
    assert run.switches[-1].step == 201 and run.switches[-1].to_controller == 'pid'
    assert np.all(np.isfinite(run.u))


def test_without_a_fallback_a_non_finite_command_ends_the_run_with_the_reason():
    run = offline.simulate('motor_switching', duration=0.4, overrides={
        'supervisor': {'schedule_times': [], 'schedule_controllers': [], 'fallback_controller': ''},
        'khan': {'surfaces': [NAN_AFTER_200]}})
    assert len(run.t) == 201 and np.all(np.isfinite(run.u))
    assert run.stop_reason.startswith('step 201: no controller in charge (step 201: khan failed: non-finite command')


def test_a_supervised_scenario_sweeps_one_run_at_a_time_each_row_its_run():
    scn = offline.load('motor_switching')
    plan = spec.plan(scn, ['khan:lam=0.4,0.6', 'supervisor:schedule_times[0]=0.5,0.8'], duration=1.2,
                     sets=['supervisor:schedule_times=[0.5, 1.0]'])
    assert not plan.batched and plan.columns == ('khan:lam', 'supervisor:schedule_times[0]')
    assert plan.runs[1].overrides['supervisor'] == {'schedule_times': [0.8, 1.0]}
    work = runner.chunks(plan, 'motor_switching', None)
    assert [len(c.runs) for c in work] == [1, 1, 1, 1] and not any(c.batched for c in work)
    rows = runner.run_local(work, workers=2)
    for row, run_spec in zip(rows, plan.runs):
        assert spec.parse_set_arguments(row['set']) == run_spec.overrides
        alone = offline.simulate('motor_switching', overrides=run_spec.overrides)
        dt = float(alone.t[1] - alone.t[0])
        e = alone.output('theta') - alone.reference[:, 0]
        assert row['steps'] == len(alone.t) == 1200
        assert row['theta.iae'] == pytest.approx(float(np.sum(np.abs(e)) * dt), rel=1e-12)
    assert len({row['theta.iae'] for row in rows}) == 4


@pytest.mark.parametrize(('grids', 'says'), [
    (['controller:lam=0.4,0.6'], "no node 'controller'"),
    (['supervisor:command_timeout=1,2'], 'cannot vary over the runs (a node setting)'),
    (['supervisor:schedule_controllers=pid,khan'], 'is a list of strings: give it whole with --set'),
    (['supervisor:active_controller=khan,nobody'], 'active_controller is one of controllers'),
    (['pid:kp=1,-1'], 'pid: '),
])
def test_bad_supervised_specifications_are_refused_in_one_line(grids, says):
    with pytest.raises(spec.SpecError) as info:
        spec.plan(offline.load('motor_switching'), grids)
    assert says in str(info.value) and '\n' not in str(info.value)


def test_the_supervisors_values_are_the_scenarios():
    base = spec.Baseline(offline.load('motor_switching'))
    assert base.value(spec.Target('supervisor', 'schedule_times')) == (3.0, 5.0)
    assert base.value(spec.Target('supervisor', 'fallback_controller')) == 'pid'
    assert math.isclose(base.entry('--grid', spec.Target('supervisor', 'schedule_times', 1)), 5.0)
