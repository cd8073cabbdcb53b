"""Named signals: each model's state, outputs, inputs and disturbances as fields of a message.

``PlantState`` carries a model's signals as arrays beside their names, which every controller
reads the same way whatever the plant. Viewers do not join the two: Foxglove and PlotJuggler
plot a field by its name (``/plant/signals.output_theta_deg``), an array element only by its
index. So each model also has a message of its own whose fields are its signals, defined here
from the model's own names and units, one for each model of :data:`plant_sim.MODELS`, and
written to ``msg_defs/msg/<Model>Signals.msg`` by ``tools/gen_signal_msgs.py`` (a unit test
fails when a model and its message differ).

A field is the group and the signal's name in lower case: ``state_theta``, ``output_theta_deg``,
``input_voltage``, ``disturbance_load_torque`` (ROS field names are lower case, so the engine's
``N`` and ``Pm`` are ``output_n`` and ``output_pm``).
"""

from __future__ import annotations

import re
from collections.abc import Iterator

#: The groups of a model's signals: the message field prefix and the model's names attribute.
GROUPS = (('state', 'state_names'), ('output', 'output_names'), ('input', 'input_names'),
          ('disturbance', 'disturbance_names'))
#: What ROS 2 accepts as a field name.
FIELD_NAME = re.compile(r'[a-z][a-z0-9]*(_[a-z0-9]+)*')
#: Where the plant publishes its model's signals message.
TOPIC = 'plant/signals'


class SignalNameError(ValueError):
    """A model's signal name that makes no message field."""


def message_name(model: str) -> str:
    """The message type of model ``model``: ``motor_physical`` -> ``MotorPhysicalSignals``."""
    return ''.join(part.capitalize() for part in model.split('_')) + 'Signals'


def fields(model_type: type) -> list[tuple[str, str, int]]:
    """``(field, group, index)`` for every signal of ``model_type``, in message order."""
    out, seen = [], set()
    for group, attribute in GROUPS:
        for index, name in enumerate(getattr(model_type, attribute)):
            field = f'{group}_{name.lower()}'
            if not FIELD_NAME.fullmatch(field) or field in seen:
                raise SignalNameError(f'{model_type.__name__}: {group} {name!r} gives no unique field name ({field})')
            seen.add(field)
            out.append((field, group, index))
    return out


def _units(model_type: type, group: str) -> tuple[str, ...]:
    return tuple(getattr(model_type, f'{group}_units', ()))


def definition(model: str, model_type: type) -> str:
    """The ``.msg`` text of model ``model``'s signals message."""
    lines = [f'# The signals of plant model "{model}" ({model_type.__module__}.{model_type.__name__}) by name,',
             '# published on plant/signals beside plant/state with the same stamp and step, for viewers that',
             '# plot a field by its name (Foxglove, PlotJuggler). Written from the model by',
             '# tools/gen_signal_msgs.py: do not edit.',
             '',
             'std_msgs/Header header        # stamp: simulation time of the state (PlantState.header)',
             'uint64 step                   # PlantState.step',
             'string run_id                 # PlantState.run_id']
    for field, group, index in fields(model_type):
        units = _units(model_type, group)
        original = getattr(model_type, dict(GROUPS)[group])[index]
        notes = [f'[{units[index]}]' if index < len(units) else '',
                 f'"{original}"' if original != original.lower() else '']
        note = ' '.join(n for n in notes if n)
        lines.append((f'float64 {field:<21} # {note}' if note else f'float64 {field}'))
    return '\n'.join(lines) + '\n'


def definitions(models: dict[str, tuple[type, type]]) -> Iterator[tuple[str, str]]:
    """``(message name, .msg text)`` for every model of ``models`` (``plant_sim.MODELS``)."""
    for model, (model_type, _params) in models.items():
        yield message_name(model), definition(model, model_type)
