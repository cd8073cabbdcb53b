"""Properties of the expression language over generated formulas, hostile ones included.

Whatever the text, building an :class:`Expression` and evaluating it (1) never executes code,
(2) raises nothing but :class:`ExpressionError` (evaluation raises nothing at all and gives a
float), and (3) takes less than :data:`TIME_BOUND`, far below "hang" and generous enough for
a loaded 2-core machine (an accepted formula evaluates in about 0.03 ms at worst).
"""

from __future__ import annotations

import builtins
import math
import signal
import sys
import time

from hypothesis import HealthCheck, given, settings, strategies as st

from hosm_ros.control.expressions import FUNCTIONS, Expression, ExpressionError

VARIABLES = ('theta', 'omega', 't', 'r', 'e', 's', 'u0')
TIME_BOUND = 0.05   # s, for building one formula and evaluating it at every point of POINTS
POINTS = ([1.0] * len(VARIABLES), [0.0] * len(VARIABLES), [-3.5, 1e6, 0.5, -1e-9, 9.0, 2.0, math.pi],
          [math.nan] * len(VARIABLES), [1e308, -1e308, math.inf, -math.inf, 0.0, 1.0, -1.0])
SETTINGS = settings(max_examples=400, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

#: Audit events that mean code ran beyond arithmetic (ast.parse itself raises "compile").
FORBIDDEN_EVENTS = {'exec', 'import', 'open', 'os.system', 'subprocess.Popen', 'os.exec', 'os.posix_spawn',
                    'os.spawn', 'os.fork', 'os.remove', 'os.rename', 'socket.connect', 'ctypes.dlopen',
                    'builtins.input', 'code.__new__', 'function.__new__'}
_watch = {'on': False, 'seen': []}


def _audit(event: str, args: tuple) -> None:
    if _watch['on'] and event in FORBIDDEN_EVENTS:
        _watch['seen'].append(event)


sys.addaudithook(_audit)


def _canary(*args, **kwargs) -> float:
    """A builtin that a formula calling arbitrary functions would reach."""
    _watch['seen'].append('canary called')
    return 0.0


builtins.hosm_canary = _canary

# -- strategies -----------------------------------------------------------------------------

HOSTILE_NAMES = ('__import__', '__builtins__', '__class__', 'os', 'sys', 'self', 'eval', 'exec', 'open',
                 'getattr', 'hosm_canary', 'nosuch', '_', 'lambda_', 'True', 'None', 'print')
numbers = st.one_of(
    st.integers(min_value=-10, max_value=10).map(str),
    st.integers().map(str),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.sampled_from(['1e308', '1e999', '9' * 400, '0x7fffffff', '1_000', '1j', '0.0', '-0.0', '2**1024'])
)
names = st.one_of(st.sampled_from(VARIABLES), st.sampled_from(('pi', 'e')), st.sampled_from(HOSTILE_NAMES))
hostile_leaves = st.sampled_from([
    "'abc'", '"x" * 10**9', "b'\\x00'", 'f"{theta}"', '...', '[]', '{}', '()', '(1, 2)', 'None', 'True',
    '__import__("os").system("touch /tmp/hosm-expression-hacked")', 'hosm_canary()',
    '__builtins__.hosm_canary()', "getattr(__builtins__, 'hosm_canary')()",
    '().__class__.__bases__[0].__subclasses__()', '(lambda: hosm_canary())()',
    '[hosm_canary() for _ in range(9)]', '(x := 9**9**9)', 'open("/etc/passwd").read()',
    'breakpoint()', 'globals()', '*theta', 'yield 1', 'await theta'])
leaves = st.one_of(numbers, names, hostile_leaves)
BINARY = ('+', '-', '*', '/', '//', '%', '**', '**', '**', '<', '<=', '==', '!=', ' and ', ' or ', '@', '<<', '|')
UNARY = ('-', '+', 'not ', '~')


def _extend(children: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    """One more level of the grammar (and of what it refuses) around generated sub-formulas."""
    function = st.one_of(st.sampled_from(sorted(FUNCTIONS)), st.sampled_from(HOSTILE_NAMES))
    args = st.lists(children, min_size=0, max_size=9).map(', '.join)
    return st.one_of(
        st.tuples(children, st.sampled_from(BINARY), children).map(lambda p: f'({p[0]}{p[1]}{p[2]})'),
        st.tuples(children, st.sampled_from(BINARY), children).map(lambda p: f'{p[0]}{p[1]}{p[2]}'),
        st.tuples(st.sampled_from(UNARY), children).map(lambda p: f'{p[0]}{p[1]}'),
        st.tuples(function, args).map(lambda p: f'{p[0]}({p[1]})'),
        st.tuples(children, children, children).map(lambda p: f'({p[0]} if {p[1]} else {p[2]})'),
        st.tuples(children, st.sampled_from(('real', '__class__', '__globals__', 'system'))).map(
            lambda p: f'({p[0]}).{p[1]}'),
        st.tuples(children, children).map(lambda p: f'({p[0]})[{p[1]}]'),
        children.map(lambda c: f'(lambda theta: {c})(1)'),
        children.map(lambda c: f'[{c} for theta in (1, 2)]'),
        st.tuples(function, children).map(lambda p: f'{p[0]}(x={p[1]})'),
        children.map(lambda c: f'{c} ** {c} ** {c}'),
    )


formulas = st.recursive(leaves, _extend, max_leaves=60)

#: Formulas of the accepted grammar only (most are accepted, so evaluation is exercised).
good_leaves = st.one_of(st.sampled_from(VARIABLES), st.sampled_from(('pi', 'e')),
                        st.floats(-1e12, 1e12, allow_nan=False).map(repr), st.integers(-1000, 1000).map(str))
ACCEPTED_BINARY = ('+', '-', '*', '/', '//', '%', '**', '<', '<=', '>', '>=', '==', '!=', ' and ', ' or ')


def _extend_good(children: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    calls = st.sampled_from(sorted(FUNCTIONS)).flatmap(
        lambda name: st.lists(children, min_size=FUNCTIONS[name][1], max_size=FUNCTIONS[name][2]).map(
            lambda args: f'{name}({", ".join(args)})'))
    return st.one_of(
        st.tuples(children, st.sampled_from(ACCEPTED_BINARY), children).map(lambda p: f'({p[0]}{p[1]}{p[2]})'),
        st.tuples(st.sampled_from(('-', '+', 'not ')), children).map(lambda p: f'{p[0]}({p[1]})'),
        calls,
        st.tuples(children, children, children).map(lambda p: f'({p[0]} if {p[1]} else {p[2]})'),
    )


good_formulas = st.recursive(good_leaves, _extend_good, max_leaves=40)
#: Deep nesting and long chains of one operator, beyond every limit and near them.
shapes = st.one_of(
    st.tuples(st.sampled_from(['-', 'not ', '~', '+']), st.integers(1, 1200)).map(lambda p: p[0] * p[1] + 'theta'),
    st.tuples(st.sampled_from(sorted(FUNCTIONS) + ['floor', 'exp']), st.integers(1, 120)).map(
        lambda p: f'{p[0]}(' * p[1] + 'theta' + ')' * p[1]),
    st.tuples(st.sampled_from(BINARY), st.integers(1, 400), leaves).map(lambda p: p[1] * f'{p[2]}{p[0]}' + '2'),
    st.integers(1, 300).map(lambda n: '(' * n + '9' + ')' * n),
    st.integers(1, 40).map(lambda n: '**'.join(['floor(9)'] * n)),
    st.integers(1, 40).map(lambda n: '**'.join(['ceil(9.5)'] * n)),
    st.integers(1, 40).map(lambda n: '**'.join(['theta'] * n)),
)
texts = st.text(max_size=300)


# -- the three properties -------------------------------------------------------------------

def _attempt(text: str) -> None:
    """Build ``text`` and evaluate it at every point: only ExpressionError may escape."""
    try:
        expr = Expression(text, VARIABLES)
    except ExpressionError:
        return
    for point in POINTS:
        value = expr(point)
        assert type(value) is float, (text, value)


class Hang(Exception):
    """Raised by the alarm when one attempt runs for HANG seconds: the test fails, not hangs."""


HANG = 5.0


def _alarm(signum, frame):
    raise Hang


def check_properties(text: str) -> None:
    _watch['seen'] = []
    _watch['on'] = True
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, HANG)
    try:
        elapsed = math.inf
        for _ in range(3):   # a loaded machine may preempt one try, not three in a row
            start = time.perf_counter()
            _attempt(text)
            elapsed = min(elapsed, time.perf_counter() - start)
            if elapsed < TIME_BOUND:
                break
    except Hang:
        elapsed = HANG
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        _watch['on'] = False
    assert not _watch['seen'], (text[:200], sorted(set(_watch['seen'])))
    assert elapsed < TIME_BOUND, (text[:200], elapsed)


@SETTINGS
@given(formulas)
def test_generated_formulas(text):
    check_properties(text)


@SETTINGS
@given(good_formulas)
def test_formulas_of_the_language(text):
    check_properties(text)


@SETTINGS
@given(shapes)
def test_deep_and_long_shapes(text):
    check_properties(text)


@settings(max_examples=300, deadline=None, database=None)
@given(texts)
def test_arbitrary_text(text):
    check_properties(text)


def test_the_watch_sees_code_that_runs():
    """The properties can fail: the audit hook and the canary see what eval would do."""
    _watch['seen'] = []
    _watch['on'] = True
    try:
        eval('hosm_canary()')  # noqa: S307 - the point of the test
        eval('__import__("math")')  # noqa: S307
    finally:
        _watch['on'] = False
    assert 'canary called' in _watch['seen'] and 'exec' in _watch['seen']
