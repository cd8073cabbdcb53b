"""The whitelisted expression language: what it computes and what it refuses."""

import math
import re
import time

import pytest

from hosm_ros.control.expressions import (EVALUATION_BUDGET, MAX_LENGTH, MAX_NODES, Expression, ExpressionError,
                                          check, free_names)


@pytest.mark.parametrize(('text', 'values', 'expected'), [
    ('5*e + omega', {'e': 0.5, 'omega': -1.0}, 1.5),
    ('abs(5*cos(y) - 3) + 2', {'y': 0.0}, 4.0),                  # Khan 2003, eq. 5.44 at y = 0
    ('2 + 0.5*(1 + x**2)', {'x': 1.0}, 3.0),
    ('spow(s, 0.5)', {'s': -4.0}, -2.0),
    ('sat(s / 0.1)', {'s': 0.5}, 1.0),
    ('1 if x > 0 and x < 2 else -1', {'x': 1.0}, 1.0),
    ('1 if x > 0 and x < 2 else -1', {'x': 3.0}, -1.0),
    ('min(x, 2, 3) + max(x, -1)', {'x': 0.5}, 1.0),
    ('-pi + pi', {}, 0.0),
])
def test_values(text, values, expected):
    expr = Expression(text, list(values))
    assert expr(list(values.values())) == pytest.approx(expected, abs=1e-12)


def test_variables_shadow_constants():
    assert Expression('e', ['e'])([0.25]) == 0.25
    assert Expression('e', [])([]) == pytest.approx(math.e)


@pytest.mark.parametrize(('text', 'why'), [
    ('__import__("os").system("true")', 'not allowed'),
    ('x.real', 'Attribute is not allowed'),
    ('x[0]', 'Subscript is not allowed'),
    ('eval("1")', "function 'eval' is not allowed"),
    ('(lambda: 1)()', 'not allowed'),
    ('"abc"', 'only numbers'),
    ('sin(x, 2)', 'takes 1 argument'),
    ('sin(x=1)', 'keyword arguments'),
    ('y + 1', "unknown name 'y'"),
    ('x +', 'syntax error'),
    ('', 'empty expression'),
    ('[x for x in (1, 2)]', 'not allowed'),
    ('x' + ' + x' * 600, 'longer than'),
])
def test_refusals_say_why(text, why):
    with pytest.raises(ExpressionError, match=why.replace('(', r'\(').replace(')', r'\)')):
        Expression(text, ['x'])


def test_domain_errors_give_nan_not_exceptions():
    for text in ('sqrt(x)', '1 / (x + 1)', 'log(x + 1)', 'exp(-1000*x)', 'x ** 0.5', '10.0 ** (-400*x)'):
        assert math.isnan(Expression(text, ['x'])([-1.0]))


def test_check_accepts_any_name_without_variables_and_free_names_lists_them():
    assert check(['5*e + omega', 'h1 - r']) == []
    assert "function 'foo' is not allowed" in check(['foo(x)'])[0]
    assert free_names('5*e + omega + sin(t) + pi') == {'omega', 't'}


# -- bounded evaluation (issue 10, item 3) ----------------------------------------------------

def test_evaluation_is_float_only():
    for text in ('floor(x)', 'ceil(x)', 'sign(x)', 'not x', 'x < 1', 'x ** 2', '7 // 2', 'max(1, 2)'):
        assert type(Expression(text, ['x'])([2])) is float, text   # an int input too


@pytest.mark.parametrize('text', [
    'floor(9)**floor(9)**floor(9)',      # the tracker's hang: exact integers with 370 million digits
    '9**9**9', '10**400', 'ceil(99.5)**ceil(99.5)**2', 'exp(exp(exp(9)))',
    '9**9**9 + x', 'x if x > 0 else 1/0', 'min(x, log(0))',      # a constant part without a finite value
])
def test_huge_constant_powers_are_refused_at_once(text):
    start = time.perf_counter()
    with pytest.raises(ExpressionError, match='non-finite value'):
        Expression(text, ['x'])
    assert time.perf_counter() - start < 0.05


def test_huge_powers_of_variables_give_nan_at_once():
    expr = Expression('floor(x)**floor(x)**floor(x)', ['x'])
    start = time.perf_counter()
    assert math.isnan(expr([9.0]))
    assert time.perf_counter() - start < 0.05


@pytest.mark.parametrize(('text', 'why'), [
    ('x**2**2**2', '** nested more than 2 deep'),
    ('(x**2)**(x**2)**2', '** nested more than 2 deep'),
    (' + '.join(['sin(x)'] * 70), f'more than {MAX_NODES} terms'),
    ('1e13 * x', 'beyond +-1e+12'),
    ('1' + '0' * 400, 'beyond +-1e+12'),
    ('1e999', 'the number inf'),
    ('x\x00', 'null bytes'),
    ('-' * 900 + 'x', f'more than {MAX_NODES} terms'),
    ('sin(' * 50 + 'x' + ')' * 50, 'nested deeper than 40'),
])
def test_limits_of_the_tree(text, why):
    with pytest.raises(ExpressionError, match=re.escape(why)):
        Expression(text, ['x'])


def test_accepted_shapes_near_the_limits():
    assert Expression('x ** 2 ** 0.5', ['x'])([2.0]) == pytest.approx(2 ** 2 ** 0.5)
    assert Expression('1e12 * x', ['x'])([1.0]) == 1e12
    assert Expression('spow(x, 0.5) ** 2', ['x'])([-4.0]) == pytest.approx(4.0)
    assert math.isnan(Expression('x ** (1/3)', ['x'])([-8.0]))     # no complex numbers


def balanced(function: str, terms: int) -> str:
    """A balanced tree of two-argument ``function`` calls over ``x`` with about ``terms`` terms."""
    if terms <= 1:
        return 'x'
    half = (terms - 1) // 2
    return f'{function}({balanced(function, half)},{balanced(function, terms - 1 - half)})'


def largest(function: str) -> str:
    """The largest balanced tree of ``function`` the limits of length and terms accept."""
    for terms in range(MAX_NODES, 0, -2):
        text = balanced(function, terms)
        if len(text) <= MAX_LENGTH and not check([text]):
            return text
    raise AssertionError(function)


def test_the_worst_accepted_formula_fits_the_budget_many_times():
    # the costliest accepted shapes: as many terms of the dearest functions as the limits allow
    worst = [largest('atan2'), largest('hypot'), largest('min'), 'x' + '<x' * 198, 'sin(' * 39 + 'x' + ')' * 39,
             '+'.join(['(x if x else x)'] * 40)]
    for text in worst:
        expr = Expression(text, ['x'])
        fastest = min(timed(expr, [0.3]) for _ in range(20))
        # budget per evaluation: 1 ms; measured on a loaded 2-core machine: at most 0.03 ms
        assert fastest < EVALUATION_BUDGET / 4, (text[:30], fastest)


def timed(expr, values):
    start = time.perf_counter()
    expr(values)
    return time.perf_counter() - start


def test_unknown_names_get_close_matches():
    with pytest.raises(ExpressionError, match=r"unknown name 'omgea' \(did you mean omega\?"):
        Expression('5*e + omgea', ['theta', 'omega', 'e'])
    with pytest.raises(ExpressionError, match=r"unknown name 'nosuch' \(variables: theta"):
        Expression('nosuch', ['theta'])
