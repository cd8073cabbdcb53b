"""Disturbance inputs as parameters: a value and a piecewise-constant schedule for each.

A model lists its disturbance inputs (``load_torque``, ``leak1``, ``road``, ...). For each,
:func:`disturbance_parameters` gives three parameters: the value ``d``, and the schedule
``d_times`` / ``d_values`` (from sim time ``d_times[i]`` on, ``d_values[i]``; before the
first time, ``d``). A disturbance with named levels (``Model.disturbance_levels``) takes the
level names and enters ``d`` as the level's index. :class:`DisturbanceSchedule` evaluates
them; plant nodes and offline runs use the same code, for one run or a batch of runs.
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from plant_sim.schema import Constraint, ParamSpec, Schema


def disturbance_parameters(model_type: type) -> Schema:
    """Value and schedule parameters of each disturbance input of a model."""
    specs = []
    for name in model_type.disturbance_names:
        levels = model_type.disturbance_levels.get(name)
        if levels:
            specs.append(ParamSpec(name, 'string', levels[0], doc=f'disturbance {name}, live', choices=levels))
            values = ParamSpec(f'{name}_values', 'string_array', (), doc=f'{name} from each {name}_times entry on')
        else:
            specs.append(ParamSpec(name, 'double', 0.0, doc=f'disturbance input {name} (model units), live'))
            values = ParamSpec(f'{name}_values', 'double_array', (), doc=f'{name} from each {name}_times entry on')
        specs += [ParamSpec(f'{name}_times', 'double_array', (), unit='s', min=0.0,
                            doc=f'sim times at which {name} changes (empty: no schedule)'), values]
    constraints = []
    for name in model_type.disturbance_names:
        levels = model_type.disturbance_levels.get(name, ())
        constraints += [
            Constraint(f'{name}_values has one entry per {name}_times entry',
                       lambda p, n=name: len(p[f'{n}_values']) == len(p[f'{n}_times'])),
            Constraint(f'{name}_times is nondecreasing',
                       lambda p, n=name: all(a <= b for a, b in zip(p[f'{n}_times'], p[f'{n}_times'][1:]))),
        ]
        if levels:
            constraints.append(Constraint(f'{name}_values are among {", ".join(levels)}',
                                          lambda p, n=name, lv=levels: all(v in lv for v in p[f'{n}_values'])))
    return Schema(specs, constraints)


class DisturbanceSchedule:
    """``d(t)`` from the disturbance parameters: piecewise constant, levels as indices.

    ``values`` is one run's parameter mapping (``at(t)`` gives ``(nd,)``) or a sequence of
    them, one per run of a batch (``at(t)`` gives ``(nd, B)``; each column is what the
    schedule of that run's mapping gives). In a batch the runs that share a disturbance's
    change times share one look-up of the time, so a batch whose runs share the times (values
    varied, the usual sweep) costs about as much as one run.
    """

    def __init__(self, model_type: type, values: Mapping[str, Any] | Sequence[Mapping[str, Any]]):
        self._batch = not isinstance(values, Mapping)
        runs = list(values) if self._batch else [values]
        if not runs:
            msg = 'a batch disturbance schedule needs the parameters of at least one run'
            raise ValueError(msg)
        self._runs = len(runs)
        self._entries = []
        for name in model_type.disturbance_names:
            levels = model_type.disturbance_levels.get(name)
            code = (lambda v, lv=levels: float(lv.index(v))) if levels else float
            # runs with the same change times: (times, run indices, values table (1 + len(times), runs))
            groups: dict[tuple[float, ...], tuple[list[int], list[list[float]]]] = {}
            for i, run in enumerate(runs):
                times = tuple(run[f'{name}_times'])
                column = [code(run[name]), *(code(v) for v in run[f'{name}_values'])]
                indices, columns = groups.setdefault(times, ([], []))
                indices.append(i)
                columns.append(column)
            self._entries.append([(times, np.array(indices) if len(groups) > 1 else slice(None),
                                   np.array(columns, dtype=float).T) for times, (indices, columns) in groups.items()])
        self._constant = not any(times for entry in self._entries for times, _, _ in entry)
        self._d = self._evaluate(None)
        self._steps, self._last = (0,) * sum(len(entry) for entry in self._entries), self._d

    def at(self, t: float) -> np.ndarray:
        """The disturbances in force at sim time ``t``: ``(nd,)``, or ``(nd, B)`` for a batch.

        The array returned is shared until the next change: read it, do not write to it."""
        if self._constant:
            return self._d
        # stamps are whole nanoseconds
        steps = tuple(bisect.bisect_right(times, t + 1e-9) for entry in self._entries for times, _, _ in entry)
        if steps != self._steps:
            self._steps, self._last = steps, self._evaluate(steps)
        return self._last

    def _evaluate(self, steps: tuple[int, ...] | None) -> np.ndarray:
        """``d`` for the change ``steps[g]`` in force in each group of runs (None: before every change)."""
        d = np.empty((len(self._entries), self._runs))
        g = 0
        for i, entry in enumerate(self._entries):
            for _, runs, table in entry:
                d[i, runs] = table[0 if steps is None else steps[g]]
                g += 1
        return d if self._batch else d[:, 0]
