"""Every plant model declares the unit of each input and output, as data next to the names."""

import re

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
