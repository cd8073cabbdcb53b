"""Every plant model declares the unit of each input and output, as data next to the names."""

import json
import re
from pathlib import Path

import pytest

from plant_sim import MODELS, RigTanksParams, TanksRig
from plant_sim.engine import ICEngine, ICEngineParams

#: A unit as the figures print it: SI-like symbols, products with spaces, powers, '1' if none.
UNIT = re.compile(r"^(1|[A-Za-z%]+(\^[0-9.]+)?([ /][A-Za-z]+(\^[0-9.]+)?)*)$")


@pytest.mark.parametrize('name', sorted(MODELS))
def test_every_model_has_one_unit_per_input_and_output(name):
    model_type, params_type = MODELS[name]
    model = model_type(params_type())
    assert len(model.output_units) == len(model.output_names)
    assert len(model.input_units) == len(model.input_names)
    for unit in (*model.output_units, *model.input_units, model.time_unit):
        assert UNIT.match(unit), f'{name}: {unit!r}'


def test_units_follow_an_input_mode_that_renames_the_inputs():
    assert TanksRig(RigTanksParams(input_units='digits')).input_units == ('digits', 'digits')
    assert TanksRig().input_units == ('cm^3/s', 'cm^3/s')
    assert ICEngine(ICEngineParams(input_mode='angle')).input_units == ('deg',)
    assert ICEngine().input_units == ('g/s',)


def test_the_motor_says_its_identified_units():
    model_type, params_type = MODELS['motor']
    model = model_type(params_type())
    assert dict(zip(model.output_names, model.output_units)) == {'theta': 'V', 'omega': 'V', 'theta_deg': 'deg',
                                                                 'speed_rpm': 'rpm'}


def _run(plant: str, custom_data: dict[str, str]):
    import numpy as np

    from hosm_ros.bag.run_data import PlantTrace, Run
    empty = np.zeros((0, 0))
    trace = PlantTrace('/plant/state', plant, np.zeros(0), np.zeros(0, dtype=np.int64), (), empty, (), empty, (),
                       empty, empty)
    return Run(Path('bag'), trace, {}, custom_data=custom_data)


def test_a_bag_gets_the_units_of_its_plant_as_the_launcher_configured_it():
    from hosm_ros.bag.run_data import surface_unit, surfaces, units
    run = _run('tanks_rig', {'plant': 'tanks_plant', 'parameters.tanks_plant': json.dumps({'input_units': 'digits'}),
                             'parameters.controller': json.dumps({'surfaces': ['e', '2*e + h2']})})
    u = units(run)
    assert u.inputs == {'q1_digits': 'digits', 'q2_digits': 'digits'} and u.output('h1') == 'cm'
    assert surfaces(run, 'controller') == ('e', '2*e + h2')
    assert [surface_unit(s, 'h1', u.outputs) for s in surfaces(run, 'controller')] == ['cm', 'cm']
    assert units(_run('tanks_rig', {})).inputs == {'q1': 'cm^3/s', 'q2': 'cm^3/s'}, 'the defaults without them'
    assert units(_run('no_such_model', {})).outputs == {}


def test_the_unit_of_a_surface_is_told_only_when_it_can_be():
    from hosm_ros.bag.run_data import surface_unit
    outputs = {'theta': 'V', 'omega': 'V', 'theta_deg': 'deg'}
    assert surface_unit('5*e + omega', 'theta', outputs) == 'V'
    assert surface_unit('abs(e)', 'theta', outputs) == 'V'
    assert surface_unit('e*e', 'theta', outputs) == '', 'not linear in e: no unit is claimed'
    assert surface_unit('omega + theta_deg', 'theta', outputs) == '', 'two units in one sum'
