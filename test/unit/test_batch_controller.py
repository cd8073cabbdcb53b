"""The controller and its expressions in batch form (issue 14): B runs stepped together give,
run by run, what B single runs give.

Expressions: for generated formulas of the language, the batch evaluation at per-run values
equals the float evaluation run by run, NaN where it is NaN (hypothesis, against the float path
that ``test_expression_properties`` bounds).

The controller: for every algorithm, a controller configured with 3 runs (:meth:`configure_runs`)
and stepped on per-run outputs gives, to 1e-12, what one controller per run gives: varied gains,
references and schedules, limits, directions, initial commands, gain expressions, feedforward,
the output stages, the three derivative sources, two channels; a fault in one run stays there.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from hosm_ros.control.controller import LAWS, Controller, law_class
from hosm_ros.control.expressions import FUNCTIONS, Expression, ExpressionError
from plant_sim.schema import SchemaError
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
    texts = [f'{name}({", ".join(["theta", "omega", "t"][:lo])})' for name, (_, lo, _) in FUNCTIONS.items()]
    texts += [f'theta {op} omega' for op in ('+', '-', '*', '/', '//', '%', '**', '<', '<=', '>', '>=', '==', '!=',
                                             'and', 'or')]
    texts += ['not theta', '-theta', 'theta if omega else 1/t', '1/theta if omega > 0 else sqrt(omega)',
              'theta < omega <= t', 'min(theta, omega, t, r)', 'max(omega, theta)', 'sat(theta, 2)',
              'exp(theta) > 1 or log(omega) < 0', 'spow(theta, -1)', 'floor(theta) + ceil(omega)']
    for text in texts:
        _batch_equals_floats(text)
        _batch_equals_floats(text, frozenset({1}))


@pytest.mark.parametrize('text', ['omega', '+omega', '5*e + omega', '-theta * 2 - abs(omega)',
                                  'min(theta, omega) + sign(t) * max(omega, 1)', '3', 'pi * t', 'omega / theta'])
def test_batch_results_are_new_arrays_equal_to_the_floats(text):
    """Error-free expressions (sums, products, abs, min, max, sign) skip the error masks: still
    run by run the float value (NaN and infinities of RUNS included), a new array of every run
    whatever the expression (never one of its inputs), the same with the caller's errstate."""
    expr = Expression(text, ['theta', 'omega', 't', 'e'])
    theta, omega = RUNS[:, 0].copy(), RUNS[:, 1].copy()
    values = [theta, omega, 0.25, theta - 1.0]
    got = expr.batch(values)
    assert got.shape == (len(RUNS),)
    assert not any(np.shares_memory(got, v) for v in values if isinstance(v, np.ndarray))
    assert _same(got, [expr([float(a), float(b), 0.25, float(a - 1.0)]) for a, b in zip(theta, omega)])
    with np.errstate(all='ignore'):
        assert _same(expr.batch(values, quiet=True), list(got))


def test_a_fault_in_one_run_leaves_the_others_alone():
    expr = Expression('1/theta + sqrt(omega)', ['theta', 'omega'])
    batch = expr([np.array([0.0, 2.0, 4.0]), np.array([1.0, -1.0, 9.0])])
    assert math.isnan(batch[0]) and math.isnan(batch[1])
    assert batch[2] == 0.25 + 3.0


# -- the controller ---------------------------------------------------------------------------

OUTPUTS = ('theta', 'omega')
STEPS = 300
DT = 1e-3


def _outputs(runs: int, steps: int = STEPS) -> np.ndarray:
    """Outputs (steps, 2, runs): a damped swing of a different amplitude and phase per run,
    theta and its derivative omega, so that s crosses zero and every law switches."""
    t = np.arange(steps)[:, None] * DT
    amp, phase = 1.0 + 0.3 * np.arange(runs), 0.7 * np.arange(runs)
    theta = amp * np.exp(-2.0 * t) * np.sin(12.0 * t + phase)
    omega = np.gradient(theta, DT, axis=0)
    return np.stack([theta, omega], axis=1)


def _varied_gain(algorithm: str, base: dict) -> dict:
    """The first of the law's real gains that accepts being 5 % larger, given 5 % larger."""
    probe = Controller(algorithm, base, dt=DT)
    for name, spec in law_class(algorithm).schema.specs.items():
        if spec.kind != 'double':
            continue
        change = {name: [v * 1.05 + (0.01 if v == 0 else 0.0) for v in probe.values[name]]}
        if not probe.check({**base, **change}):
            return change
    raise AssertionError(f'{algorithm}: no gain accepts a 5 % change')


def _compare(algorithm: str, runs: list[dict], y: np.ndarray | None = None, dt: float = DT) -> None:
    """A controller configured with ``runs`` steps ``y`` to what one controller per run gives."""
    y = _outputs(len(runs)) if y is None else y
    batch = Controller(algorithm, dt=dt)
    batch.configure_runs(runs)
    batch.reset()
    singles = []
    for values in runs:
        single = Controller(algorithm, values, dt=dt)
        singles.append(single)
    for k in range(len(y)):
        got = batch.step(k * dt, y[k], OUTPUTS)
        for j, single in enumerate(singles):
            want = single.step(k * dt, y[k][:, j], OUTPUTS)
            for field in ('u', 's', 'reference', 'error'):
                a = np.array(getattr(want, field), dtype=float)
                b = np.array([np.broadcast_to(v, (len(runs),))[j] for v in getattr(got, field)])
                ok = (np.isnan(a) & np.isnan(b)) | (np.abs(a - b) <= 1e-12 * (1.0 + np.abs(a)))
                assert ok.all(), (algorithm, k, j, field, a, b)


ALGORITHMS = sorted(name for name in LAWS if name != 'mvem_dsm')   # mvem_dsm: the MVEM's outputs, see offline


@pytest.mark.parametrize('algorithm', ALGORITHMS)
def test_every_algorithm_in_batch_equals_single_runs(algorithm):
    base = {'derivative_source': 'measured', 'surface_derivatives': ['5*omega']} \
        if LAWS[algorithm].needs_derivative else {}
    runs = [base, {**base, **_varied_gain(algorithm, base)},
            {**base, 'reference': [0.2], 'u_max': [0.25], 'u_min': [-0.3]}]
    _compare(algorithm, runs)


@pytest.mark.parametrize('algorithm', ['twisting', 'prescribed', 'dsm', 'super_twisting'])
def test_differentiated_and_differenced_derivatives_in_batch(algorithm):
    runs = [{}, _varied_gain(algorithm, {}), {'reference': [-0.1]}]
    _compare(algorithm, runs)
    if not getattr(LAWS[algorithm], 'derivative_required', False):
        _compare(algorithm, [{**r, 'derivative_source': 'difference'} for r in runs])


def test_output_stages_in_batch():
    dynamic = {'form': 'dynamic', 'u_min': [-0.2], 'u_max': [0.2]}
    _compare('super_twisting', [{**dynamic, 'anti_windup_gain': 5.0}, {**dynamic, 'anti_windup_gain': 20.0},
                                {**dynamic, 'anti_windup_gain': 0.0}])
    _compare('super_twisting', [{**dynamic, 'initial_command': [0.1]}, {**dynamic, 'initial_command': [-0.15]}])
    _compare('super_twisting', [{'initial_command': [0.1]}, {'initial_command': [-0.15]}])   # the law's own state
    _compare('khan', [{'equivalent_control_time': 0.05}, {'equivalent_control_time': 0.2},
                      {'equivalent_control_time': 0.05, 'lam': [0.4]}])
    _compare('khan', [{'equivalent_control_time': 0.05, 'initial_command': [0.3]},
                      {'equivalent_control_time': 0.1, 'initial_command': [0.1]}])
    _compare('khan', [{'feedforward': ['0.1*theta + 0.2']}, {'feedforward': ['0.1*theta + 0.2'], 'lam': [0.35]}])
    _compare('khan', [{'control_direction': [1.0]}, {'control_direction': [-1.0]}])


def test_reference_schedules_and_gain_expressions_in_batch():
    schedule = {'reference_times': [0.05, 0.15], 'reference_values': [0.3, -0.2]}
    for mode in ('hold', 'linear'):
        _compare('khan', [{**schedule, 'reference_interpolation': mode},
                          {**schedule, 'reference_interpolation': mode, 'reference_values': [0.5, 0.1]},
                          {**schedule, 'reference_interpolation': mode, 'reference': [0.1]}])
    rule = {'gain_expressions': ['u0 = abs(5*cos(theta) - 3)*0.05 + W', 'lam = 2*u0']}
    _compare('khan', [rule, {**rule, 'W': [0.2]}, {**rule, 'W': [0.05]}])


def test_two_channels_in_batch():
    two = {'tracked_outputs': ['theta', 'omega'], 'surfaces': ['e', 'e'], 'reference': [0.0, 0.1],
           'u0': [0.21, 0.3], 'lam': [0.3, 0.4]}
    _compare('khan', [two, {**two, 'u0': [0.22, 0.31]}, {**two, 'reference': [0.2, -0.1], 'u_max': [0.5, 0.6]}])


def test_a_fault_in_one_run_stays_in_that_run():
    """NaN outputs in run 1 from step 100 and a gain expression out of range in run 2 from
    step 200: those runs give NaN from there, the others what single runs give."""
    rule = {'gain_expressions': ['u0 = 0.21 if t < 0.2 else W - 0.2']}
    runs = [{**rule, 'W': [0.4]}, {**rule, 'W': [0.4]}, {**rule, 'W': [0.1]}]
    y = _outputs(3)
    y[100:, :, 1] = np.nan
    _compare('khan', runs, y)
    batch = Controller('khan', dt=DT)
    batch.configure_runs(runs)
    batch.reset()
    u = np.array([batch.step(k * DT, y[k], OUTPUTS).u[0] for k in range(STEPS)])
    assert np.isfinite(u[:, 0]).all()
    assert np.isfinite(u[:100, 1]).all() and np.isnan(u[100:, 1]).all()
    assert np.isfinite(u[:200, 2]).all() and np.isnan(u[200, 2])


@pytest.mark.parametrize(('runs', 'words'), [
    ([{'surfaces': ['e']}, {}], 'surfaces differs between the runs'),
    ([{'reference_times': [1.0], 'reference_values': [0.1]}, {'reference_times': [2.0], 'reference_values': [0.1]}],
     'reference_times differs'),
    ([{'lam': [0.1]}, {}], 'run 0: lam > u0'),
    ([{'initial_command': [0.1]}, {}], 'initial_command is given'),
    ([], 'at least one run'),
])
def test_runs_one_controller_cannot_hold_are_refused(runs, words):
    with pytest.raises(SchemaError, match=words):
        Controller('khan', dt=DT).configure_runs(runs)


def test_reset_starts_a_batch_again_from_its_initial_commands():
    runs = [{'form': 'dynamic', 'initial_command': [0.1]}, {'form': 'dynamic', 'initial_command': [-0.2]}]
    batch = Controller('super_twisting', dt=DT)
    batch.configure_runs(runs)
    y = _outputs(2, 50)
    for repeat in range(2):
        batch.reset()
        u = [batch.step(k * DT, y[k], OUTPUTS).u[0] for k in range(50)]
        if repeat:
            assert np.array_equal(np.array(u), first)
        first = np.array(u)
