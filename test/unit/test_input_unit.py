"""A controller that knows its plant writes the laws' input unit ``u`` as the plant's."""

from __future__ import annotations

import pytest

from hosm_ros.control.controller import controller_schema, in_input_unit


@pytest.mark.parametrize('algorithm', ['khan', 'super_twisting', 'twisting', 'pid', 'smc'])
def test_u_as_a_word_of_a_unit_becomes_the_plant_input_unit(algorithm):
    generic = controller_schema(algorithm)
    motor = in_input_unit(generic, 'V')
    for name, spec in generic.specs.items():
        words = spec.unit.replace('/', ' ').replace('(', ' ').replace(')', ' ').split()
        if 'u' in words:
            assert 'V' in motor.specs[name].unit and 'u' not in motor.specs[name].unit.replace('units', ''), name
        else:
            assert motor.specs[name].unit == spec.unit, f'{name}: only the symbol u changes'
    assert motor.constraints == generic.constraints


def test_khan_gains_read_in_volts_for_the_motor():
    motor = in_input_unit(controller_schema('khan'), 'V')
    assert (motor.specs['lam'].unit, motor.specs['W'].unit, motor.specs['k'].unit) == ('V', 'V/s', '1/s')
    assert motor.specs['reference'].unit == 'output units', 'words that merely contain a u are kept'
