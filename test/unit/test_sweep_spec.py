"""hosm sweep's specifications: the runs a grid and draws make, and the refusals before any run."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from hosm_ros import offline
from hosm_ros.sweep import spec


@pytest.fixture(scope='module')
def motor():
    return offline.load('motor_position')


def test_a_grid_makes_every_point_in_order_the_last_axis_fastest(motor):
    plan = spec.plan(motor, ['controller:lam=0.25:0.6:3', 'controller:k=0.3,0.41'])
    assert plan.columns == ('controller:lam', 'controller:k')
    assert [r.values for r in plan.runs] == [(lam, k) for lam in (0.25, 0.425, 0.6) for k in (0.3, 0.41)]
    assert [r.point for r in plan.runs] == [(i, j) for i in range(3) for j in range(2)]
    assert all(r.draw == -1 for r in plan.runs)
    assert plan.runs[3].overrides == {'controller': {'lam': 0.425, 'k': 0.41}}


def test_percent_is_relative_to_the_scenarios_value_and_aliases_name_the_real_nodes(motor):
    base = offline.build(motor)[0].model.params.b3
    plan = spec.plan(motor, ['plant:b3=-20%:+20%:3'])
    assert plan.columns == ('motor_plant:b3',)
    assert [r.values[0] for r in plan.runs] == pytest.approx([0.8 * base, base, 1.2 * base], rel=1e-15)
    assert plan.runs[0].overrides == {'motor_plant': {'b3': pytest.approx(0.8 * base, rel=1e-15)}}


def test_an_indexed_entry_goes_into_the_scenarios_vector(motor):
    plan = spec.plan(motor, ['plant:initial_state[1]=0.5,1.5'], sets=['controller:u0=0.25'])
    x0 = offline.build(motor)[0].x
    assert plan.runs[1].overrides == {'controller': {'u0': 0.25},
                                      'motor_plant': {'initial_state': [x0[0], 1.5, *x0[2:]]}}


def test_draws_follow_the_seed_the_same_draws_at_every_grid_point(motor):
    varies = ['plant:b3=uniform:-10%:+10%', 'plant:load_torque=normal:0:5', 'controller:W=loguniform:0.05:0.2']
    a = spec.plan(motor, ['controller:lam=0.3,0.5'], varies, n=200, seed=1)
    b = spec.plan(motor, ['controller:lam=0.3,0.5'], varies, n=200, seed=1)
    c = spec.plan(motor, ['controller:lam=0.3,0.5'], varies, n=200, seed=2)
    assert [r.overrides for r in a.runs] == [r.overrides for r in b.runs]
    assert [r.values for r in a.runs] != [r.values for r in c.runs]
    first, second = np.array([r.values for r in a.runs[:200]]), np.array([r.values for r in a.runs[200:]])
    assert np.array_equal(first[:, 1:], second[:, 1:]) and set(first[:, 0]) == {0.3}
    b3 = offline.build(motor)[0].model.params.b3
    assert np.all((first[:, 1] >= 0.9 * b3) & (first[:, 1] <= 1.1 * b3))
    assert abs(np.mean(first[:, 2])) < 4 * 5 / math.sqrt(200) and 3.5 < np.std(first[:, 2]) < 6.5
    assert np.all((first[:, 3] >= 0.05) & (first[:, 3] <= 0.2))
    assert [r.draw for r in a.runs[:3]] == [0, 1, 2]


@pytest.mark.parametrize(('grids', 'varies', 'n', 'says'), [
    (['controller:uo=1,2'], [], None, "no parameter 'uo' (did you mean 'u0'?)"),
    (['motr_plant:b3=1,2'], [], None, "no node 'motr_plant' (did you mean 'motor_plant'?)"),
    (['controller:lam=0.1:0.6:3'], [], None, 'run 0 (controller:lam=0.1) is refused: lam > u0'),
    (['plant:dt=0.001,-0.002'], [], None, 'run 1 (motor_plant:dt=-0.002) is refused: dt must be > 0'),
    (['controller:algorithm=1,2'], [], None, 'cannot vary over the runs (a node setting)'),
    (['plant:mode=lockstep,realtime'], [], None, 'cannot vary over the runs (a node setting)'),
    (['plant:integrator=rk4,rk5'], [], None, "integrator must be one of rk4, euler, not 'rk5'"),
    (['plant:integrator=rk4:euler:2'], [], None, 'a range LO:HI:N is for numbers; list the values of a string'),
    (['controller:surfaces=e,omega'], [], None, 'surfaces is a list of strings: give it whole with --set'),
    (['plant:substeps=1:4:3'], [], None, '3 points from 1 to 4 are not whole numbers'),
    (['plant:seed=1.5,2'], [], None, 'an integer parameter takes whole numbers, not 1.5'),
    (['plant:seed[0]=1,2'], [], None, 'seed is not a vector, it has no entries'),
    (['motor_plant:dt,plant:integrator=1,2'], [], None, 'the targets of one axis take the same kind of value'),
    ([], ['plant:seed=uniform:0:9'], 5, 'an integer parameter draws with integers:LO:HI, not uniform'),
    ([], ['plant:integrator=uniform:0:1'], 5, 'a string is not drawn; list its values with --grid'),
    ([], ['controller:lam=integers:1:3'], 5, 'integers:LO:HI draws an integer parameter'),
    ([], ['plant:seed=integers:0:2.5'], 5, 'an integer parameter takes whole numbers, not 2.5'),
    (['plant:initial_state=1,2'], [], None, 'vary one entry, motor_plant:initial_state[i]'),
    (['plant:initial_state[3]=1,2'], [], None, 'initial_state has 3 entries (0 to 2)'),
    (['controller:lam=0.3:0.6'], [], None, 'a range is LO:HI:N'),
    (['controller:lam=0.3:0.6:0'], [], None, 'N must be at least 1'),
    (['controller:lam=0.3:x:3'], [], None, "'x' is not a number"),
    (['controller:lam'], [], None, '--grid takes NODE:PARAM=LO:HI:N'),
    ([], ['controller:lam=unifrm:0.3:0.6'], 5, "no distribution 'unifrm' (did you mean 'uniform'"),
    ([], ['controller:lam=uniform:0.6:0.3'], 5, 'HI (0.3) must not be below LO (0.6)'),
    ([], ['controller:lam=normal:0.5:-1'], 5, 'standard deviation must be >= 0'),
    ([], ['controller:lam=loguniform:0:1'], 5, 'loguniform needs LO > 0'),
    ([], ['controller:lam=uniform:0.3:0.6'], 0, '-n must be at least 1 draw, not 0'),
    ([], ['controller:lam=uniform:0.3:0.6'], -3, '-n must be at least 1 draw'),
    ([], ['controller:lam=uniform:0.3:0.6'], None, '--vary needs -n N'),
    (['controller:lam=0.3,0.5'], [], 10, '-n draws need a --vary'),
    (['controller:lam=0.3,0.5'], ['controller:lam=uniform:0.3:0.6'], 2, 'given more than once'),
])
def test_bad_specifications_are_refused_in_one_line(motor, grids, varies, n, says):
    with pytest.raises(spec.SpecError, match='^.*$') as info:
        spec.plan(motor, grids, varies, n=n)
    assert says in str(info.value)
    assert '\n' not in str(info.value)


def test_a_run_the_schema_refuses_is_named_with_its_values_and_the_count(motor):
    with pytest.raises(spec.SpecError) as info:
        spec.plan(motor, ['controller:u0=0.2,0.3,0.5'], ['controller:lam=uniform:0.25:0.45'], n=20, seed=3)
    text = str(info.value)
    assert text.startswith('run ') and 'controller:u0=' in text and 'lam > u0' in text and 'more of the 60 runs' in text


def test_a_fixed_set_and_duration_are_checked_and_carried(motor):
    with pytest.raises(spec.SpecError, match='--duration must be > 0'):
        spec.plan(motor, duration=0.0)
    with pytest.raises(spec.SpecError, match="no parameter 'lamda'"):
        spec.plan(motor, sets=['controller:lamda=0.4'])
    plan = spec.plan(motor, sets=['controller:lam=0.4'], duration=1.5)
    assert [r.overrides for r in plan.runs] == [{'controller': {'lam': 0.4}, 'motor_plant': {'duration': 1.5}}]


@pytest.mark.parametrize('value', ['rk4', 'yes', 'null', '5*e + omega', '', 3, -7, True, False, None])
def test_strings_whole_numbers_bools_and_none_read_back_as_themselves_every_time(value):
    first = spec.value_text(value)
    assert spec.value_text(value) == first   # the second answer is the remembered one
    assert yaml.safe_load(first) == value and type(yaml.safe_load(first)) is type(value)


@pytest.mark.parametrize('value', [0.1 + 0.2, 1e-05, 2.5e20, -3.0e-300, 1 / 3, 5.0, 123456789.123456789])
def test_set_arguments_read_back_at_full_precision(value):
    assert yaml.safe_load(spec.value_text(value)) == value
    overrides = {'controller': {'lam': value, 'surfaces': ['5*e + omega']},
                 'motor_plant': {'initial_state': [value, 0.0, -value]}}
    back = spec.parse_set_arguments(spec.set_arguments(overrides))
    assert back == overrides


def test_a_plant_constant_that_makes_a_set_point_infeasible_is_refused_before_any_run():
    """The tanks' pipe constant k1: at 2.1 the unequal levels (h1 = 1, h2 = 0.8) need a negative
    flow of pump 2; the run is refused as its plant node and controller would refuse it."""
    scn = offline.load('tanks_benchmark_unequal')
    with pytest.raises(spec.SpecError) as info:
        spec.plan(scn, ['plant:k1=2.0,2.1'])
    text = str(info.value)
    assert text.startswith('run 1 (tanks_plant:k1=2.1) is refused: set point h1 = 1, h2 = 0.8 is infeasible')
    assert 'pump 2 would need a negative flow' in text and '\n' not in text
    assert len(spec.plan(scn, ['plant:k1=1.9,2.0']).runs) == 2
