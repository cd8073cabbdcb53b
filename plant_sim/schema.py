"""One definition of each parameter: a dataclass field carries its unit, range and meaning.

Models and control laws keep their parameters in frozen dataclasses whose fields are made with
:func:`param`. :class:`Schema` reads those fields (plus cross-parameter :class:`Constraint`
objects) and is the single source for defaults, validation, ROS parameter descriptors and
documentation. Nothing here imports ROS.

Example
-------
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Gains:
...     u0: float = param(1.0, unit='V', doc='relay amplitude', min=0.0, min_exclusive=True)
...     lam: float = param(2.0, unit='V', doc='lambda', min=0.0)
...     CONSTRAINTS = (Constraint('lam > u0', lambda p: p['lam'] > p['u0']),)
>>> schema = Schema.from_dataclass(Gains)
>>> schema.validate({'u0': 1.0, 'lam': 0.5})
['lam > u0 is violated (u0=1, lam=0.5)']
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, NamedTuple

#: Parameter kinds, named as ROS 2 names its parameter types.
KINDS = ('double', 'integer', 'bool', 'string', 'double_array', 'string_array')


class SchemaError(ValueError):
    """A parameter value or a set of values is not acceptable."""


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """What one parameter is: kind, default, unit, meaning and hard bounds."""

    name: str
    kind: str
    default: Any
    unit: str = ''
    doc: str = ''
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = False
    #: A ``double_array`` with one value per channel, where one number stands for every
    #: channel: it takes a number or a list (ROS: a dynamically typed double or double array).
    per_channel: bool = False

    def coerce(self, value: Any) -> Any:
        """``value`` as this parameter's schema value where that loses nothing (see :func:`coerce`)."""
        return coerce(self.kind, value)

    def check(self, value: Any) -> str | None:
        """Return why ``value`` is refused, or None when it is acceptable."""
        if self.per_channel and value.__class__ is not tuple and (isinstance(value, (str, bytes, bool))
                                                                 or not isinstance(value, Sequence)):
            return f'{self.name} must be a number or a list of numbers (one per channel), not {value!r}'
        if self.kind in ('double', 'integer'):
            return self._check_number(value)
        if self.kind == 'bool':
            return None if isinstance(value, bool) else f'{self.name} must be true or false'
        if self.kind == 'string':
            if not isinstance(value, str):
                return f'{self.name} must be a string'
            if self.choices and value not in self.choices:
                return f'{self.name} must be one of {", ".join(self.choices)}, not {value!r}'
            return None
        if self.kind == 'double_array':
            if value.__class__ is not tuple and (isinstance(value, (str, bytes)) or not isinstance(value, Sequence)):
                return f'{self.name} must be a list of numbers'
            for item in value:
                reason = self._check_number(item)
                if reason:
                    return reason
            return None
        if self.kind == 'string_array':
            ok = isinstance(value, Sequence) and all(isinstance(v, str) for v in value)
            return None if ok else f'{self.name} must be a list of strings'
        return f'{self.name} has unknown kind {self.kind}'

    def _check_number(self, value: Any) -> str | None:
        if value.__class__ is not float and (isinstance(value, bool) or not isinstance(value, (int, float))):
            return f'{self.name} must be a number, not {value!r}'
        if self.kind == 'integer' and value.__class__ is not int and not isinstance(value, int):
            return f'{self.name} must be an integer, not {value!r}'
        if not math.isfinite(value):
            return f'{self.name} must be finite, not {value}'
        if self.min is not None:
            if self.min_exclusive and value <= self.min:
                return f'{self.name} must be > {self.min:g}, not {value:g}'
            if value < self.min:
                return f'{self.name} must be >= {self.min:g}, not {value:g}'
        if self.max is not None and value > self.max:
            return f'{self.name} must be <= {self.max:g}, not {value:g}'
        return None


class Constraint(NamedTuple):
    """A condition on several parameters, e.g. ``lam > u0``.

    ``hard`` constraints are refused; advisory ones (sufficient conditions that depend on
    plant bounds) are only reported.
    """

    description: str
    test: Callable[[Mapping[str, Any]], bool]
    hard: bool = True


def _number(value: Any) -> Any:
    """An int as a float, and a number written as text (``'1e-05'``, ``'inf'``) as its float:
    YAML 1.1 reads ``1e-05`` as a string, so ``ros2 param load`` sends such a value as one."""
    if value.__class__ is float:   # the common case first (a batch checks every run's values)
        return value
    if isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def _numbers(value: Any) -> Any:
    """A list of numbers as a tuple of floats; a list written as text (``'[1e-05, 0.5]'``, as
    ``ros2 param load`` sends a list with such a number) read item by item."""
    if value.__class__ is tuple and all(v.__class__ is float for v in value):
        return value   # already the schema value (a batch checks every run's values)
    if isinstance(value, str):
        text = value.strip()
        if not (text.startswith('[') and text.endswith(']')):
            number = _number(text)
            return (number,) if isinstance(number, float) else value
        items = [_number(v.strip()) for v in text[1:-1].split(',')] if text[1:-1].strip() else []
        return tuple(items) if all(isinstance(v, float) for v in items) else value
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return (float(value),)
    if isinstance(value, Sequence) or hasattr(value, 'tolist'):
        return tuple(_number(v) for v in value)
    return value


def coerce(kind: str, value: Any) -> Any:
    """``value`` (from YAML, a ROS parameter or Python) as the schema value of a ``kind``
    parameter, where the conversion loses nothing; anything else is returned as it is, for
    :meth:`ParamSpec.check` to refuse with the reason.

    The one place where values are converted: ints (``lam 1``) become floats, numbers written
    as text become numbers, one number or string becomes a one-entry array (``u0: 0.2`` is
    ``(0.2,)``), arrays become tuples, and an array of no entries of any type (ROS gives
    ``'[]'`` the type bool array) is the empty tuple.
    """
    if kind == 'double':
        return _number(value)
    if kind == 'double_array':
        return _numbers(value)
    if kind == 'string_array':
        if isinstance(value, str):
            return (value,)
        if isinstance(value, Sequence) or hasattr(value, 'tolist'):
            return tuple(value)
    return value


def param(default: Any, *, unit: str = '', doc: str = '', min: float | None = None,
          max: float | None = None, min_exclusive: bool = False,
          choices: Iterable[str] = (), read_only: bool = False, per_channel: bool = False) -> Any:
    """A dataclass field that carries its parameter specification in its metadata.

    ``per_channel``: a list of numbers with one per channel, where one number stands for
    every channel (see :attr:`ParamSpec.per_channel`).
    """
    meta = {'unit': unit, 'doc': doc, 'min': min, 'max': max, 'min_exclusive': min_exclusive,
            'choices': tuple(choices), 'read_only': read_only, 'per_channel': per_channel}
    if isinstance(default, list):
        frozen = tuple(default)
        return dataclasses.field(default_factory=lambda: frozen, metadata={'hosm': meta})
    return dataclasses.field(default=default, metadata={'hosm': meta})


def _kind_of(annotation: Any) -> str:
    if isinstance(annotation, str):
        text = annotation
    elif isinstance(annotation, type):
        text = annotation.__name__
    else:
        text = str(annotation)
    text = text.replace(' ', '')
    table = {'float': 'double', 'int': 'integer', 'bool': 'bool', 'str': 'string',
             'tuple[float,...]': 'double_array', 'tuple[str,...]': 'string_array'}
    if text not in table:
        msg = f'unsupported parameter annotation {text!r}'
        raise SchemaError(msg)
    return table[text]


def _format(value: Any) -> str:
    return f'{value:g}' if isinstance(value, float) else str(value)


#: What :meth:`Schema.from_dataclass` read of each (class, bound): its frozen specs and its
#: constraints (``hosm sweep`` builds the same schemas for every run of a batch).
_FROM_DATACLASS: dict[tuple[type, float | None], tuple[tuple[ParamSpec, ...], tuple[Constraint, ...]]] = {}


class Schema:
    """An ordered set of :class:`ParamSpec` plus constraints, built from a dataclass."""

    def __init__(self, specs: Iterable[ParamSpec], constraints: Iterable[Constraint] = ()):
        self.specs: dict[str, ParamSpec] = {s.name: s for s in specs}
        self.constraints: tuple[Constraint, ...] = tuple(constraints)

    @classmethod
    def from_dataclass(cls, klass: type, bound: float | None = None) -> Schema:
        """The schema of ``klass``'s :func:`param` fields and ``CONSTRAINTS``.

        ``bound`` (optional): every number without a min or max of its own gets ``-bound`` or
        ``+bound`` there, so that no value of it is absurd (a gain of 1e308); the range is in
        the spec and so in the parameter descriptor.
        """
        key = (klass, bound)
        cached = _FROM_DATACLASS.get(key)
        if cached is None:
            cached = _FROM_DATACLASS[key] = cls._specs_of(klass, bound)
        return cls(*cached)

    @staticmethod
    def _specs_of(klass: type, bound: float | None) -> tuple[tuple[ParamSpec, ...], tuple[Constraint, ...]]:
        """The specs and constraints :meth:`from_dataclass` builds a schema of (read once per
        class: they are frozen, and each schema gets its own dict of them)."""
        specs = []
        for fld in dataclasses.fields(klass):
            meta = fld.metadata.get('hosm')
            if meta is None:
                continue
            if fld.default is not dataclasses.MISSING:
                default = fld.default
            else:
                default = fld.default_factory()  # type: ignore[misc]
            kind = _kind_of(fld.type)
            if kind == 'double' and isinstance(default, int):
                default = float(default)
            if bound is not None and kind in ('double', 'integer', 'double_array'):
                meta = _bounded(meta, bound, kind == 'integer')
            specs.append(ParamSpec(name=fld.name, kind=kind, default=default, **meta))
        constraints: Sequence[Constraint] = getattr(klass, 'CONSTRAINTS', ())
        return tuple(specs), tuple(constraints)

    def __contains__(self, name: str) -> bool:
        return name in self.specs

    def __iter__(self):
        return iter(self.specs.values())

    def defaults(self) -> dict[str, Any]:
        return {name: spec.default for name, spec in self.specs.items()}

    def coerce(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """``values`` as schema values (see :func:`coerce`); names not in the schema unchanged."""
        return {name: self.specs[name].coerce(v) if name in self.specs else v for name, v in values.items()}

    def validate(self, values: Mapping[str, Any]) -> list[str]:
        """Reasons why ``values`` (a complete set) is refused; empty when it is accepted."""
        reasons = [r for name, spec in self.specs.items()
                   if name in values and (r := spec.check(values[name]))]
        if reasons:
            return reasons
        return [self._violation(c, values) for c in self.constraints
                if c.hard and not self._holds(c, values)]

    def advisories(self, values: Mapping[str, Any]) -> list[str]:
        """Advisory (sufficient) conditions that ``values`` violate."""
        return [self._violation(c, values) for c in self.constraints
                if not c.hard and not self._holds(c, values)]

    @staticmethod
    def _holds(constraint: Constraint, values: Mapping[str, Any]) -> bool:
        try:
            return bool(constraint.test(values))
        except (KeyError, TypeError, ValueError, ZeroDivisionError):
            return False

    def _violation(self, constraint: Constraint, values: Mapping[str, Any]) -> str:
        involved = [n for n in self.specs if _mentions(constraint.description, n)]
        shown = ', '.join(f'{n}={_format(values[n])}' for n in involved if n in values)
        return f'{constraint.description} is violated ({shown})' if shown else f'{constraint.description} is violated'

    def build(self, klass: type, values: Mapping[str, Any]) -> Any:
        """Construct ``klass`` from ``values`` after validation; raise SchemaError if refused."""
        merged = self.coerce({**self.defaults(), **{k: v for k, v in values.items() if k in self.specs}})
        reasons = self.validate(merged)
        if reasons:
            raise SchemaError('; '.join(reasons))
        return klass(**merged)


def _bounded(meta: dict[str, Any], bound: float, integer: bool) -> dict[str, Any]:
    """``meta`` with ``-bound``/``+bound`` where it has no min/max."""
    limit = int(bound) if integer else float(bound)
    return {**meta, 'min': -limit if meta['min'] is None else meta['min'],
            'max': limit if meta['max'] is None else meta['max']}


def _mentions(text: str, name: str) -> bool:
    return re.search(rf'(?<![A-Za-z0-9_]){re.escape(name)}(?![A-Za-z0-9_])', text) is not None

