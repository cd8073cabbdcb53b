"""The controller and its expressions in batch form (issue 14): B runs stepped together give,
run by run, what B single runs give.

Expressions: for generated formulas of the language, the batch evaluation at per-run values
equals the float evaluation run by run, NaN where it is NaN (hypothesis, against the float path
that ``test_expression_properties`` bounds).
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, strategies as st

from hosm_ros.control.expressions import Expression, ExpressionError
from unit.test_expression_properties import POINTS, SETTINGS, VARIABLES, good_formulas

#: Runs of the batch: the hostile points of the float tests and a few ordinary ones, so that
#: one batch mixes domain errors, overflows, NaN and plain values.
RUNS = np.array([*POINTS, [0.3, -2.0, 1.5, 4.0, -0.5, 700.0, 1e-3], [-1.0, 0.5, 2.0, -3.0, 1e3, -0.25, 9.5]])


def _same(batch: np.ndarray, floats: list[float]) -> bool:
    expected = np.array(floats)
    return bool(np.all((batch == expected) | (np.isnan(batch) & np.isnan(expected))))


def _batch_equals_floats(text: str, shared: frozenset[int] = frozenset()) -> None:
    """``text``'s batch value over RUNS equals its float value run by run; the variables in
    ``shared`` are given as one float (run 0's) for every run."""
    try:
        expr = Expression(text, VARIABLES)
    except ExpressionError:
        return
    runs = RUNS.copy()
    for j in shared:
        runs[:, j] = runs[0, j]
    values = [float(runs[0, j]) if j in shared else runs[:, j] for j in range(len(VARIABLES))]
    batch = expr(values) if len(shared) < len(VARIABLES) else np.full(len(runs), expr(values))
    floats = [expr(list(row)) for row in runs]
    assert batch.shape == (len(runs),)
    assert _same(batch, floats), (text, batch, floats)


@SETTINGS
@given(good_formulas)
def test_batch_expressions_equal_float_ones_run_by_run(text):
    _batch_equals_floats(text)


@SETTINGS
@given(good_formulas, st.frozensets(st.integers(0, len(VARIABLES) - 1)))
def test_batch_expressions_with_shared_variables(text, shared):
    _batch_equals_floats(text, shared)


def test_every_function_and_operator_in_batch_form():
    from hosm_ros.control.expressions import FUNCTIONS
    texts = [f'{name}({", ".join(["theta", "omega", "t"][:lo])})' for name, (_, lo, _) in FUNCTIONS.items()]
    texts += [f'theta {op} omega' for op in ('+', '-', '*', '/', '//', '%', '**', '<', '<=', '>', '>=', '==', '!=',
                                             'and', 'or')]
    texts += ['not theta', '-theta', 'theta if omega else 1/t', '1/theta if omega > 0 else sqrt(omega)',
              'theta < omega <= t', 'min(theta, omega, t, r)', 'max(omega, theta)', 'sat(theta, 2)',
              'exp(theta) > 1 or log(omega) < 0', 'spow(theta, -1)', 'floor(theta) + ceil(omega)']
    for text in texts:
        _batch_equals_floats(text)
        _batch_equals_floats(text, frozenset({1}))


def test_a_fault_in_one_run_leaves_the_others_alone():
    expr = Expression('1/theta + sqrt(omega)', ['theta', 'omega'])
    batch = expr([np.array([0.0, 2.0, 4.0]), np.array([1.0, -1.0, 9.0])])
    assert math.isnan(batch[0]) and math.isnan(batch[1])
    assert batch[2] == 0.25 + 3.0
