"""Parameter schemas: one definition gives defaults, validation and reasons."""

import math
from dataclasses import dataclass

import pytest

from hosm_ros.control import Controller, KhanGains, KhanLaw, controller_schema
from plant_sim import MotorParams, SimulationSettings
from plant_sim.schema import Constraint, ParamSpec, Schema, SchemaError, param


@dataclass(frozen=True)
class Example:
    gain: float = param(1.0, unit='V', doc='a gain', min=0.0, min_exclusive=True)
    count: int = param(2, doc='a count', min=1, max=5)
    mode: str = param('a', doc='a mode', choices=('a', 'b'))
    times: tuple[float, ...] = param([], doc='times', min=0.0)

    CONSTRAINTS = (Constraint('count > gain', lambda p: p['count'] > p['gain']),)


SCHEMA = Schema.from_dataclass(Example)


def test_kinds_and_defaults_come_from_the_dataclass():
    assert [s.kind for s in SCHEMA] == ['double', 'integer', 'string', 'double_array']
    assert SCHEMA.defaults() == {'gain': 1.0, 'count': 2, 'mode': 'a', 'times': ()}


@pytest.mark.parametrize(('changes', 'reason'), [
    ({'gain': 0.0}, 'gain must be > 0'),
    ({'gain': math.nan}, 'gain must be finite'),
    ({'gain': math.inf}, 'gain must be finite'),
    ({'gain': 'x'}, 'gain must be a number'),
    ({'count': 2.5}, 'count must be an integer'),
    ({'count': 9}, 'count must be <= 5'),
    ({'mode': 'c'}, 'mode must be one of a, b'),
    ({'times': [1.0, -1.0]}, 'times must be >= 0'),
    ({'gain': 3.0}, 'count > gain is violated (gain=3, count=2)'),
])
def test_refusals_say_why(changes, reason):
    reasons = SCHEMA.validate({**SCHEMA.defaults(), **changes})
    assert reasons and reason in reasons[0]


def test_build_refuses_and_accepts():
    assert SCHEMA.build(Example, {'gain': 0.5, 'times': [1.0]}) == Example(0.5, 2, 'a', (1.0,))
    with pytest.raises(SchemaError, match='count > gain'):
        SCHEMA.build(Example, {'gain': 4.0})


def test_every_model_and_law_parameter_is_documented():
    schemas = [Schema.from_dataclass(MotorParams), Schema.from_dataclass(SimulationSettings),
               controller_schema('khan')]
    for schema in schemas:
        for spec in schema:
            assert isinstance(spec, ParamSpec) and spec.doc, spec.name
            assert spec.check(spec.default) is None, spec.name


def test_khan_constraint_is_hard_unless_flagged():
    schema = KhanLaw.schema
    values = {**schema.defaults(), 'u0': 1.0, 'lam': 0.8}
    assert 'lam > u0' in schema.validate(values)[0]
    assert schema.validate({**values, 'allow_nonconvergent': True}) == []
    assert schema.build(KhanGains, {'u0': 1.0, 'lam': 0.8, 'allow_nonconvergent': True}).lam == 0.8


def test_controller_refuses_a_change_and_keeps_old_values():
    c = Controller('khan')
    before = dict(c.values)
    reasons = c.check({'lam': [0.1]})
    assert reasons and 'lam > u0' in reasons[0]
    with pytest.raises(SchemaError):
        c.configure({'lam': [0.1]})
    assert c.values == before
    assert c.check({'surfaces': ['e', 'e']})[0].startswith(
        'surfaces has one entry per tracked_outputs entry is violated')
    assert c.check({'no_such_gain': 1.0}) == ['unknown parameter no_such_gain for algorithm khan']
    with pytest.raises(SchemaError, match='unknown algorithm'):
        Controller('bogus')


@pytest.mark.parametrize(('kind', 'given', 'value'), [
    ('double', 1, 1.0),                      # lam 1, as users type it
    ('double', '1e-05', 1e-05),              # YAML 1.1 reads 1e-05 as text; ros2 param load sends it so
    ('double', 'inf', math.inf),             # a number still, for check() to refuse as not finite
    ('double', True, True),                  # not a number: left for check() to refuse
    ('double_array', 0.2, (0.2,)),           # u0: 0.2 for an array of one per channel
    ('double_array', [1, 2.5], (1.0, 2.5)),
    ('double_array', [], ()),
    ('double_array', '[1e-05, 0.5]', (1e-05, 0.5)),
    ('double_array', '[]', ()),
    ('double_array', 'abc', 'abc'),
    ('string_array', 'e + omega', ('e + omega',)),
    ('string_array', ['e', 'e'], ('e', 'e')),
    ('string', 5, 5),
])
def test_coerce_converts_only_what_loses_nothing(kind, given, value):
    from plant_sim.schema import coerce
    assert coerce(kind, given) == value
    assert type(coerce(kind, given)) is type(value)


def test_a_per_channel_parameter_takes_a_number_or_a_list():
    schema = controller_schema('khan')
    for name in ('lam', 'u0', 'reference', 'u_max', 'control_direction', 'initial_command'):
        assert schema.specs[name].per_channel and schema.specs[name].kind == 'double_array', name
    assert not schema.specs['reference_times'].per_channel
    lam = schema.specs['lam']
    assert lam.check(lam.coerce(0.35)) is None and lam.check(lam.coerce([0.35, 0.4])) is None
    assert 'lam must be a number or a list of numbers' in lam.check('strong')
    c = Controller('khan')
    c.configure({'lam': 1, 'reference': 2.95, 'u_max': []})   # a scalar, an integer, an empty limit
    assert (c.values['lam'], c.values['reference'], c.values['u_max']) == ((1.0,), (2.95,), ())
