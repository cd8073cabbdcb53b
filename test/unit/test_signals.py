"""Each plant model's signals message: written from the model, up to date, built, by name."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from plant_sim import MODELS
from plant_sim.signals import GROUPS, SignalNameError, definitions, fields, message_name

ROOT = Path(__file__).resolve().parents[2]


def test_every_model_has_its_message_and_each_file_is_up_to_date():
    msg = ROOT / 'msg_defs' / 'msg'
    written = dict(definitions(MODELS))
    assert set(written) == {p.stem for p in msg.glob('*Signals.msg')}, 'one message per model, none left over'
    for name, text in written.items():
        assert (msg / f'{name}.msg').read_text() == text, f'{name}.msg is stale: run python tools/gen_signal_msgs.py'
    check = subprocess.run([sys.executable, str(ROOT / 'tools' / 'gen_signal_msgs.py'), '--check'],
                           capture_output=True, text=True)
    assert check.returncode == 0, check.stderr


def test_every_signal_of_every_model_is_one_field_in_message_order():
    for model, (model_type, _) in MODELS.items():
        got = fields(model_type)
        names = [(group, name) for group, attribute in GROUPS for name in getattr(model_type, attribute)]
        assert [(g, getattr(model_type, dict(GROUPS)[g])[i]) for _, g, i in got] == names, model
        assert len({f for f, _, _ in got}) == len(got)
    assert message_name('motor_physical') == 'MotorPhysicalSignals'
    engine = dict((f, (g, i)) for f, g, i in fields(MODELS['ic_engine'][0]))
    assert engine['output_n'] == ('output', 0) and engine['output_pm'] == ('output', 1), 'ROS field names are lower case'


def test_a_name_that_makes_no_field_is_refused():
    class Clash:
        state_names, output_names, input_names, disturbance_names = ('Theta', 'theta'), (), (), ()

    class Bad:
        state_names, output_names, input_names, disturbance_names = ('x-1',), (), (), ()

    for model in (Clash, Bad):
        with pytest.raises(SignalNameError, match='gives no unique field name'):
            fields(model)


def test_the_built_messages_have_these_fields():
    """What a viewer sees: the installed interface package's classes, every signal a float64."""
    import hosm_msgs.msg as msgs
    for model, (model_type, _) in MODELS.items():
        types = getattr(msgs, message_name(model)).get_fields_and_field_types()
        assert types == {'header': 'std_msgs/Header', 'step': 'uint64', 'run_id': 'string',
                         **{f: 'double' for f, _, _ in fields(model_type)}}, model
