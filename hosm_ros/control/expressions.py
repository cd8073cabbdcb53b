"""A small, whitelisted expression language for sliding variables and state-dependent gains.

Parameter files may give a surface or a gain as a formula of the measured outputs, e.g.
``"5*e + omega"`` or ``"abs(5*cos(y) - 3) + 2"`` (Khan 2003, eq. 5.44). Such text is never
handed to ``eval``: it is parsed with :mod:`ast` and only the node types below are accepted,
then compiled into nested closures over a fixed list of variable names.

Accepted: numbers; the variables the caller names; ``pi`` and ``e`` when not shadowed; unary
``+ - not``; binary ``+ - * / // % **``; comparisons; ``and``, ``or``; ``a if c else b``; and
calls to the functions in :data:`FUNCTIONS`. Anything else (attributes, subscripts, strings,
lambdas, comprehensions, keyword arguments, unknown names) is refused with the position and
the reason. Evaluation never raises: a domain error (``sqrt(-1)``, ``1/0``, overflow) gives
NaN, which the controller treats as a fault rather than a command.

Bounded by construction, so that no formula can hang the controller that evaluates it:

- evaluation is float-only: literals, variables and every result (``floor``, ``ceil``,
  ``sign``, comparisons) are floats and ``**`` is :func:`math.pow`, so there is no exact
  big-integer arithmetic (``floor(9)**floor(9)**floor(9)`` overflows to an error at once
  instead of computing a number with 300 million digits);
- the tree is limited: at most :data:`MAX_NODES` nodes, :data:`MAX_DEPTH` levels,
  :data:`MAX_POWER_NESTING` ``**`` inside one another and literals up to
  :data:`MAX_LITERAL` in magnitude, so one evaluation costs at most a few hundred float
  operations (about 0.1 ms, see ``test_expressions``);
- a new expression is evaluated once per :data:`SAMPLE_VALUES` entry (every variable at
  that value) when it is parsed: one that takes longer than :data:`EVALUATION_BUDGET` at
  every sample is refused, and so is one with a part without variables that has no finite
  value (``9**9**9 + omega`` would be NaN for every omega).

The same expression evaluates a batch of runs (``hosm sweep``, :mod:`plant_sim.arrays`): when
a variable's value is an array of shape ``(B,)`` (one entry per run), ``expr(values)`` (or
:meth:`Expression.batch`) gives the ``(B,)`` array whose entry ``j`` is exactly what the float
evaluation gives for run ``j``: the same IEEE operations (numpy's ufuncs where they round as
:mod:`math` does, :mod:`math` itself element by element for ``tanh`` and ``hypot``, whose numpy
forms differ in the last digit), the same Python semantics for ``min``/``max`` with NaN,
``sign``, truthiness and short-circuits, and NaN for a run where the float evaluation raises (a
domain error, a division by zero, an overflow that :mod:`math` reports), but only where the
float evaluation would have evaluated that part (the branch not taken of ``a if c else b``,
``and``, ``or`` raises nothing). The float path, its bounds and its evaluation budget are those
above; a batch costs about the same numpy operation per term whatever ``B`` is.
"""

from __future__ import annotations

import ast
import math
import difflib
import operator
import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

MAX_LENGTH = 1000
MAX_DEPTH = 40
#: Terms (syntax-tree expression nodes) an expression may have: ``abs(5*cos(y) - 3) + 2`` has 11.
MAX_NODES = 200
#: ``**`` inside the operands of ``**``: ``x**2**0.5`` (2) is accepted, ``x**2**2**2`` is not.
MAX_POWER_NESTING = 2
#: Largest magnitude of a number written in an expression.
MAX_LITERAL = 1e12
#: The values every variable takes in the parse-time evaluations.
SAMPLE_VALUES = (1.0, 0.5, -1.0, 2.0)
#: Longest one evaluation may take (s); the worst accepted tree takes about a tenth of it.
EVALUATION_BUDGET = 1e-3


def _sign(x: float) -> float:
    return float((x > 0) - (x < 0))


def _sat(x: float, limit: float = 1.0) -> float:
    return max(-limit, min(limit, x))


def _clip(x: float, lo: float, hi: float) -> float:
    return max(lo, min(hi, x))


def _spow(x: float, p: float) -> float:
    """``|x|^p sign(x)``, the signed power of homogeneous sliding-mode laws."""
    return math.copysign(math.pow(abs(x), p), x) if x else 0.0


def _floor(x: float) -> float:
    return float(math.floor(x))


def _ceil(x: float) -> float:
    return float(math.ceil(x))


def _not(x: float) -> float:
    return float(not x)


#: Functions an expression may call, with how many arguments each takes (min, max).
FUNCTIONS: dict[str, tuple[Callable[..., float], int, int]] = {
    'sin': (math.sin, 1, 1), 'cos': (math.cos, 1, 1), 'tan': (math.tan, 1, 1),
    'asin': (math.asin, 1, 1), 'acos': (math.acos, 1, 1), 'atan': (math.atan, 1, 1),
    'atan2': (math.atan2, 2, 2), 'sinh': (math.sinh, 1, 1), 'cosh': (math.cosh, 1, 1),
    'tanh': (math.tanh, 1, 1), 'exp': (math.exp, 1, 1), 'log': (math.log, 1, 1),
    'log10': (math.log10, 1, 1), 'sqrt': (math.sqrt, 1, 1), 'abs': (abs, 1, 1),
    'sign': (_sign, 1, 1), 'sat': (_sat, 1, 2), 'clip': (_clip, 3, 3), 'spow': (_spow, 2, 2),
    'min': (min, 2, 8), 'max': (max, 2, 8), 'hypot': (math.hypot, 2, 2),
    'floor': (_floor, 1, 1), 'ceil': (_ceil, 1, 1),
}
CONSTANTS = {'pi': math.pi, 'e': math.e}

_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.FloorDiv: operator.floordiv, ast.Mod: operator.mod,
           ast.Pow: math.pow}
_UNARY = {ast.UAdd: operator.pos, ast.USub: operator.neg, ast.Not: _not}
_COMPARE = {ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge,
            ast.Eq: operator.eq, ast.NotEq: operator.ne}

Env = Sequence[float]
Node = Callable[[Env], float]


#: A batch term's value: its values for every run and the runs where the float evaluation
#: would have raised (``None``: none), both broadcasting to ``(B,)``.
Batch = tuple[Any, Any]
BatchNode = Callable[[Sequence[Any]], Batch]


def _either(*errors: Any) -> Any:
    """The runs where any of ``errors`` (bool arrays or None) raises."""
    found = [e for e in errors if e is not None]
    if not found:
        return None
    out = np.asarray(found[0], dtype=bool)
    for e in found[1:]:
        out = out | e
    return out


def _only(mask: Any, error: Any) -> Any:
    """``error`` in the runs of ``mask`` only (a part the float evaluation reaches only there)."""
    return None if error is None else np.logical_and(mask, error)


def _math_errors(result: Any, *args: Any) -> Any:
    """Where :mod:`math` raises for ``fn(*args) == result`` (its C wrappers' rule): a NaN from
    non-NaN arguments (a domain error) or an infinity from finite ones (a pole, an overflow)."""
    nan_in = np.zeros(np.shape(result), dtype=bool)
    finite_in = np.ones(np.shape(result), dtype=bool)
    for a in args:
        nan_in = nan_in | np.isnan(a)
        finite_in = finite_in & np.isfinite(a)
    return (np.isnan(result) & ~nan_in) | (np.isinf(result) & finite_in)


def _ufunc(ufunc: Callable[..., Any]) -> Callable[..., Batch]:
    """A :mod:`math` function as the numpy ufunc that rounds as it does, with its errors."""
    def apply(*args: Any) -> Batch:
        result = ufunc(*args)
        return result, _math_errors(result, *args)
    return apply


def _elementwise(fn: Callable[..., float]) -> Callable[..., Batch]:
    """A :mod:`math` function applied run by run (where numpy's form rounds differently)."""
    def one(*args: float) -> tuple[float, bool]:
        try:
            return fn(*args), False
        except (ArithmeticError, ValueError):
            return math.nan, True

    def apply(*args: Any) -> Batch:
        arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in args))
        pairs = [one(*map(float, entries)) for entries in zip(*(a.ravel() for a in arrays))]
        shape = arrays[0].shape
        return (np.array([v for v, _ in pairs], dtype=float).reshape(shape),
                np.array([e for _, e in pairs], dtype=bool).reshape(shape))
    return apply


def _batch_min(*args: Any) -> Batch:
    """Python's ``min``: the first argument, replaced by each later one that is smaller
    (so ``min(nan, 1)`` is NaN and ``min(1, nan)`` is 1)."""
    out = args[0]
    for x in args[1:]:
        out = np.where(x < out, x, out)
    return out, None


def _batch_max(*args: Any) -> Batch:
    """Python's ``max``: the first argument, replaced by each later one that is larger."""
    out = args[0]
    for x in args[1:]:
        out = np.where(x > out, x, out)
    return out, None


def _batch_sign(x: Any) -> Batch:
    return (np.asarray(x > 0, dtype=float) - np.asarray(x < 0, dtype=float)), None


def _batch_sat(x: Any, limit: Any = 1.0) -> Batch:
    return _batch_max(-limit, _batch_min(limit, x)[0])


def _batch_clip(x: Any, lo: Any, hi: Any) -> Batch:
    return _batch_max(lo, _batch_min(hi, x)[0])


def _batch_spow(x: Any, p: Any) -> Batch:
    """:func:`_spow` per run: 0 where ``x`` is 0, else ``copysign(pow(|x|, p), x)``."""
    power, error = _ufunc(np.power)(np.abs(x), p)
    nonzero = x != 0
    return np.where(nonzero, np.copysign(power, x), 0.0), nonzero & error


def _batch_rounding(ufunc: Callable[[Any], Any]) -> Callable[[Any], Batch]:
    """``float(math.floor(x))``: :func:`math.floor` raises for NaN and the infinities."""
    def apply(x: Any) -> Batch:
        return ufunc(x), ~np.isfinite(x)
    return apply


#: The batch form of each of :data:`FUNCTIONS`: ``fn(*values) -> (values, errors)``.
BATCH_FUNCTIONS: dict[str, Callable[..., Batch]] = {
    'sin': _ufunc(np.sin), 'cos': _ufunc(np.cos), 'tan': _ufunc(np.tan),
    'asin': _ufunc(np.arcsin), 'acos': _ufunc(np.arccos), 'atan': _ufunc(np.arctan),
    'atan2': _ufunc(np.arctan2), 'sinh': _ufunc(np.sinh), 'cosh': _ufunc(np.cosh),
    'tanh': _elementwise(math.tanh), 'exp': _ufunc(np.exp), 'log': _ufunc(np.log),
    'log10': _ufunc(np.log10), 'sqrt': _ufunc(np.sqrt), 'abs': lambda x: (np.abs(x), None),
    'sign': _batch_sign, 'sat': _batch_sat, 'clip': _batch_clip, 'spow': _batch_spow,
    'min': _batch_min, 'max': _batch_max, 'hypot': _elementwise(math.hypot),
    'floor': _batch_rounding(np.floor), 'ceil': _batch_rounding(np.ceil),
}


def _batch_divide(ufunc: Callable[[Any, Any], Any]) -> Callable[[Any, Any], Batch]:
    """``/``, ``//``, ``%`` of floats: Python raises ZeroDivisionError for a zero divisor."""
    def apply(a: Any, b: Any) -> Batch:
        return ufunc(a, b), np.asarray(b == 0)
    return apply


def _batch_arithmetic(ufunc: Callable[[Any, Any], Any]) -> Callable[[Any, Any], Batch]:
    """``+ - *`` of floats: IEEE, never raising (an overflow is inf)."""
    def apply(a: Any, b: Any) -> Batch:
        return ufunc(a, b), None
    return apply


_BATCH_BINARY = {ast.Add: _batch_arithmetic(np.add), ast.Sub: _batch_arithmetic(np.subtract),
                 ast.Mult: _batch_arithmetic(np.multiply), ast.Div: _batch_divide(np.true_divide),
                 ast.FloorDiv: _batch_divide(np.floor_divide), ast.Mod: _batch_divide(np.remainder),
                 ast.Pow: _ufunc(np.power)}
#: The operations and functions of :data:`_BATCH_BINARY` and :data:`BATCH_FUNCTIONS` that never
#: fail (their error mask is None), which an expression's plain batch form is made of.
_PLAIN_BINARY = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply}
_PLAIN_FUNCTIONS = ('abs', 'min', 'max', 'sign')
_BATCH_UNARY = {ast.UAdd: lambda x: x, ast.USub: np.negative, ast.Not: lambda x: np.asarray(x == 0, dtype=float)}


class ExpressionError(ValueError):
    """An expression that is not accepted, with the reason."""


class Expression:
    """A compiled expression: ``expr(values)`` with ``values`` in the order of ``variables``.

    >>> Expression('2*x + sin(0)', ['x'])([1.5])
    3.0
    """

    def __init__(self, text: str, variables: Sequence[str]):
        if not isinstance(text, str) or not text.strip():
            msg = 'empty expression'
            raise ExpressionError(msg)
        if len(text) > MAX_LENGTH:
            msg = f'expression longer than {MAX_LENGTH} characters'
            raise ExpressionError(msg)
        self.text = text
        self.variables = tuple(variables)
        self._index = {name: i for i, name in enumerate(self.variables)}
        self.used: set[str] = set()
        tree = self._parse(text)
        self._limit(tree.body)
        self._tree = tree
        self._batch_root: BatchNode | None = None   # compiled at the first batch evaluation
        self._batch_plain: Callable[[Sequence[Any]], Any] | None = None   # and this, when error-free
        self._root = self._compile(tree.body, 0)
        self.constant = not self.used
        self._check_constants(tree.body)
        self._try_samples()

    def __call__(self, values: Env) -> Any:
        """The value at ``values`` (floats), NaN where evaluation fails; with any value an
        array of shape ``(B,)``, the ``(B,)`` array of :meth:`batch`."""
        try:
            floats = [float(v) for v in values]
        except TypeError:
            return self.batch(values)
        try:
            return float(self._root(floats))
        except (ArithmeticError, ValueError, TypeError):
            return math.nan

    def batch(self, values: Sequence[Any], quiet: bool = False) -> np.ndarray:
        """The values for a batch of runs: each of ``values`` a float (every run) or an array
        of shape ``(B,)``; entry ``j`` of the result is what the float evaluation gives at
        run ``j``'s values (NaN where it fails). ``quiet``: the caller already evaluates under
        ``numpy.errstate(all='ignore')`` (the controller's batch step), so no context here."""
        if quiet:
            return self._batch(values)
        with np.errstate(all='ignore'):
            return self._batch(values)

    def _batch(self, values: Sequence[Any]) -> np.ndarray:
        """:meth:`batch` under the caller's ``numpy.errstate``. An expression whose every term
        is free of errors (``5*e + omega``: sums, products, negations, ``abs``, ``min``, ``max``,
        ``sign`` of variables and numbers) is evaluated by its plain form, the same ufuncs
        without the error masks; the result is a new array unless the expression made one."""
        if self._batch_root is None:
            self._batch_plain = self._compile_plain(self._tree.body)
            self._batch_root = self._compile_batch(self._tree.body)
        env = [v if v.__class__ is np.ndarray and v.dtype == np.float64 else np.asarray(v, dtype=float)
               for v in values]
        if self._batch_plain is not None:
            value, error = self._batch_plain(env), None
        else:
            value, error = self._batch_root(env)
        # values are floats or (B,): a new float array of one dimension is the result as it is
        if not (value.__class__ is np.ndarray and value.ndim == 1 and value.dtype == np.float64
                and not any(value is v for v in env)):
            size = max((v.shape[-1] for v in env if v.ndim), default=1)
            value = np.array(np.broadcast_to(value, (size,)), dtype=float)
        if error is not None:
            value[np.broadcast_to(np.asarray(error, dtype=bool), value.shape)] = math.nan
        return value

    def _parse(self, text: str) -> ast.Expression:
        try:
            return ast.parse(text.strip(), mode='eval')
        except SyntaxError as exc:
            where = f' at column {exc.offset}' if exc.offset else ''
            msg = f'{_short(text, 80)}: syntax error{where}: {exc.msg}'
            raise ExpressionError(msg) from None
        except (ValueError, MemoryError, RecursionError) as exc:   # NUL bytes, parser stack limits
            msg = f'{_short(text, 80)}: not an expression ({exc})'
            raise ExpressionError(msg) from None

    def _limit(self, root: ast.AST) -> None:
        """Refuse trees too large, powers nested too deep and literals too large to be sensible."""
        nodes = [(root, 0)]
        count = 0
        while nodes:
            node, powers = nodes.pop()
            count += isinstance(node, ast.expr)
            if count > MAX_NODES:
                raise self._fail(root, f'more than {MAX_NODES} terms')
            if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
                powers += 1
                if powers > MAX_POWER_NESTING:
                    raise self._fail(node, f'** nested more than {MAX_POWER_NESTING} deep')
            if (isinstance(node, ast.Constant) and isinstance(node.value, (int, float))
                    and not isinstance(node.value, bool) and not abs(node.value) <= MAX_LITERAL):
                raise self._fail(node, f'the number {_short(node.value)} is beyond +-{MAX_LITERAL:g}')
            nodes.extend((child, powers) for child in ast.iter_child_nodes(node))

    def _check_constants(self, root: ast.AST) -> None:
        """Refuse a part without variables that has no finite value (``9**9**9 + omega``):
        it would make every value of the formula NaN. Each largest such part is evaluated once."""
        nodes = [root]
        while nodes:
            node = nodes.pop()
            if not any(isinstance(n, ast.Name) and n.id in self._index for n in ast.walk(node)):
                value = self._evaluate(self._compile(node, 0))
                if not math.isfinite(value):
                    part = '' if node is root else f' {_short(ast.unparse(node), 60)}'
                    raise ExpressionError(f'{_short(self.text, 80)}:{part} gives a non-finite value ({value})')
                continue
            children = node.args if isinstance(node, ast.Call) else ast.iter_child_nodes(node)
            nodes.extend(n for n in children if isinstance(n, ast.expr))

    @staticmethod
    def _evaluate(root: Node) -> float:
        try:
            return float(root([]))
        except (ArithmeticError, ValueError, TypeError):
            return math.nan

    def _try_samples(self) -> None:
        """Evaluate at every :data:`SAMPLE_VALUES` point; refuse a formula that is too slow
        at all of them (the fastest decides: a loaded machine only slows some)."""
        fastest = math.inf
        for sample in SAMPLE_VALUES:
            env = [sample] * len(self.variables)
            start = time.perf_counter()
            self(env)
            fastest = min(fastest, time.perf_counter() - start)
        if fastest > EVALUATION_BUDGET:
            msg = (f'{_short(self.text, 80)}: takes {fastest * 1e3:.1f} ms to evaluate '
                   f'(at most {EVALUATION_BUDGET * 1e3:g} ms)')
            raise ExpressionError(msg)

    def __repr__(self) -> str:
        return f'Expression({self.text!r})'

    def _fail(self, node: ast.AST, why: str) -> ExpressionError:
        col = getattr(node, 'col_offset', 0) + 1
        return ExpressionError(f'{_short(self.text, 80)}, column {col}: {why}')

    def _compile(self, node: ast.AST, depth: int) -> Node:  # noqa: C901 - one case per node type
        if depth > MAX_DEPTH:
            raise self._fail(node, f'nested deeper than {MAX_DEPTH}')
        sub = depth + 1
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise self._fail(node, f'only numbers are allowed, not {_short(node.value)}')
            value = float(node.value)
            return lambda env: value
        if isinstance(node, ast.Name):
            if node.id in self._index:
                i = self._index[node.id]
                self.used.add(node.id)
                return lambda env: env[i]
            if node.id in CONSTANTS:
                value = CONSTANTS[node.id]
                return lambda env: value
            raise self._fail(node, unknown_name(node.id, self.variables))
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            op, a, b = _BINARY[type(node.op)], self._compile(node.left, sub), self._compile(node.right, sub)
            return lambda env: op(a(env), b(env))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
            op, a = _UNARY[type(node.op)], self._compile(node.operand, sub)
            return lambda env: op(a(env))
        if isinstance(node, ast.Compare):
            if not all(type(o) in _COMPARE for o in node.ops):
                raise self._fail(node, 'only < <= > >= == != comparisons are allowed')
            ops = [_COMPARE[type(o)] for o in node.ops]
            terms = [self._compile(n, sub) for n in [node.left, *node.comparators]]

            def compare(env: Env) -> float:
                values = [t(env) for t in terms]
                return float(all(op(x, y) for op, x, y in zip(ops, values, values[1:])))
            return compare
        if isinstance(node, ast.BoolOp):
            terms = [self._compile(n, sub) for n in node.values]
            if isinstance(node.op, ast.And):
                return lambda env: float(all(t(env) for t in terms))
            return lambda env: float(any(t(env) for t in terms))
        if isinstance(node, ast.IfExp):
            cond, yes, no = (self._compile(n, sub) for n in (node.test, node.body, node.orelse))
            return lambda env: yes(env) if cond(env) else no(env)
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
                name = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
                raise self._fail(node, f'function {name!r} is not allowed (allowed: {", ".join(FUNCTIONS)})')
            if node.keywords:
                raise self._fail(node, 'keyword arguments are not allowed')
            fn, lo, hi = FUNCTIONS[node.func.id]
            if not lo <= len(node.args) <= hi:
                count = str(lo) if lo == hi else f'{lo} to {hi}'
                raise self._fail(node, f'{node.func.id} takes {count} argument(s), not {len(node.args)}')
            args = [self._compile(n, sub) for n in node.args]
            if len(args) == 1:
                a = args[0]
                return lambda env: fn(a(env))
            return lambda env: fn(*(a(env) for a in args))
        raise self._fail(node, f'{type(node).__name__} is not allowed in an expression')

    def _compile_plain(self, node: ast.AST) -> Callable[[Sequence[Any]], Any] | None:
        """The batch form of a tree none of whose terms can fail (see :meth:`_batch`):
        ``env -> values`` by the same ufuncs as :meth:`_compile_batch`'s; None for any other."""
        if isinstance(node, (ast.Constant, ast.Name)):
            term = self._compile_batch(node)
            if isinstance(node, ast.Name) and node.id in self._index:
                i = self._index[node.id]
                return lambda env: env[i]
            value = term(())[0]
            return lambda env: value
        if isinstance(node, ast.BinOp) and type(node.op) in _PLAIN_BINARY:
            op, a, b = _PLAIN_BINARY[type(node.op)], self._compile_plain(node.left), self._compile_plain(node.right)
            if a is None or b is None:
                return None
            return lambda env: op(a(env), b(env))
        if isinstance(node, ast.UnaryOp) and type(node.op) in (ast.UAdd, ast.USub):
            operand = self._compile_plain(node.operand)
            if operand is None:
                return None
            uop = _BATCH_UNARY[type(node.op)]
            return lambda env: uop(operand(env))
        if isinstance(node, ast.Call) and node.func.id in _PLAIN_FUNCTIONS:
            fn = BATCH_FUNCTIONS[node.func.id]
            args = [self._compile_plain(n) for n in node.args]
            if any(a is None for a in args):
                return None
            if len(args) == 1:
                (a,) = args
                return lambda env: fn(a(env))[0]
            return lambda env: fn(*(a(env) for a in args))[0]
        return None

    def _compile_batch(self, node: ast.AST) -> BatchNode:  # noqa: C901 - one case per node type
        """The batch form of a tree :meth:`_compile` accepted: ``env -> (values, errors)``."""
        if isinstance(node, ast.Constant):
            value = float(node.value)
            return lambda env: (value, None)
        if isinstance(node, ast.Name):
            if node.id in self._index:
                i = self._index[node.id]
                return lambda env: (env[i], None)
            value = CONSTANTS[node.id]
            return lambda env: (value, None)
        if isinstance(node, ast.BinOp):
            op, a, b = _BATCH_BINARY[type(node.op)], self._compile_batch(node.left), self._compile_batch(node.right)

            def binary(env: Sequence[Any]) -> Batch:
                (x, ex), (y, ey) = a(env), b(env)
                value, error = op(x, y)
                return value, _either(ex, ey, error)
            return binary
        if isinstance(node, ast.UnaryOp):
            uop, operand = _BATCH_UNARY[type(node.op)], self._compile_batch(node.operand)

            def unary(env: Sequence[Any]) -> Batch:
                x, error = operand(env)
                return uop(x), error
            return unary
        if isinstance(node, ast.Compare):
            ops = [_COMPARE[type(o)] for o in node.ops]
            terms = [self._compile_batch(n) for n in [node.left, *node.comparators]]

            def compare(env: Sequence[Any]) -> Batch:
                pairs = [t(env) for t in terms]   # every term is evaluated, as in the float form
                values = [v for v, _ in pairs]
                result = np.ones(np.broadcast(*values).shape, dtype=bool)
                for op, x, y in zip(ops, values, values[1:]):
                    result = result & op(x, y)
                return result.astype(float), _either(*(e for _, e in pairs))
            return compare
        if isinstance(node, ast.BoolOp):
            terms = [self._compile_batch(n) for n in node.values]
            conjunction = isinstance(node.op, ast.And)

            def boolean(env: Sequence[Any]) -> Batch:
                """``all``/``any`` with short-circuits: a term's errors count only in the runs
                that reach it (every earlier term true for ``and``, false for ``or``)."""
                reached, result, errors = True, conjunction, None
                for t in terms:
                    x, error = t(env)
                    errors = _either(errors, error if reached is True else _only(reached, error))
                    truth = np.asarray(x != 0)
                    if conjunction:
                        result = result & truth
                        reached = reached & truth
                    else:
                        result = result | truth
                        reached = reached & ~truth
                return np.asarray(result, dtype=float), errors
            return boolean
        if isinstance(node, ast.IfExp):
            cond, yes, no = (self._compile_batch(n) for n in (node.test, node.body, node.orelse))

            def choose(env: Sequence[Any]) -> Batch:
                (c, ec), (a, ea), (b, eb) = cond(env), yes(env), no(env)
                truth = np.asarray(c != 0)
                return np.where(truth, a, b), _either(ec, _only(truth, ea), _only(np.logical_not(truth), eb))
            return choose
        fn = BATCH_FUNCTIONS[node.func.id]
        args = [self._compile_batch(n) for n in node.args]

        def call(env: Sequence[Any]) -> Batch:
            pairs = [a(env) for a in args]
            value, error = fn(*(v for v, _ in pairs))
            return value, _either(*(e for _, e in pairs), error)
        return call


def _short(value: object, width: int = 40) -> str:
    """``repr(value)``, cut to ``width`` characters so that it fits in a one-line reason."""
    text = repr(value)
    return text if len(text) <= width else f'{text[:width - 3]}...'


def unknown_name(name: str, variables: Iterable[str]) -> str:
    """Why ``name`` is refused: with the close matches among ``variables`` and the constants."""
    variables = list(variables)
    close = difflib.get_close_matches(name, [*variables, *CONSTANTS], n=3)
    hint = f'did you mean {" or ".join(close)}? ' if close else ''
    known = ', '.join(variables) or 'none'
    return f'unknown name {name!r} ({hint}variables: {known}; constants: pi, e)'


def free_names(text: str) -> set[str]:
    """The variable names ``text`` refers to (not functions, not ``pi``/``e``); no checks
    (none for a text longer than an expression may be)."""
    if not isinstance(text, str) or len(text) > MAX_LENGTH:
        return set()
    try:
        tree = ast.parse(text.strip(), mode='eval')
    except (SyntaxError, ValueError, MemoryError, RecursionError):
        return set()
    called = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    return {n.id for n in ast.walk(tree)
            if isinstance(n, ast.Name) and id(n) not in called and n.id not in CONSTANTS}


def check(texts: Sequence[str], variables: Sequence[str] | None = None) -> list[str]:
    """Reasons why any of ``texts`` does not compile (empty: all fine).

    With ``variables=None`` any name is accepted (the names are checked later, against the
    plant's outputs); syntax, node types and functions are checked either way.
    """
    names = None if variables is None else tuple(variables)
    reasons = []
    for text in texts:
        key = (text, names)
        try:
            reason = _CHECKED.get(key, False)
        except TypeError:   # not a text: refused by Expression
            key, reason = None, False
        if reason is False:
            reason = _check_one(text, names)
            if reason is None and key is not None and len(_CHECKED) < _CHECKED_SIZE:
                _CHECKED[key] = reason
        if reason is not None:
            reasons.append(reason)
    return reasons


#: The (text, variables) pairs :func:`check` accepted, so that the runs of a batch, which give
#: the same expressions, parse each once; refusals are not kept (the evaluation budget depends on
#: the machine's load); at most _CHECKED_SIZE entries (a choice: far more than the expressions of
#: any sweep).
_CHECKED: dict[tuple[Any, tuple[str, ...] | None], None] = {}
_CHECKED_SIZE = 4096


def _check_one(text: Any, variables: tuple[str, ...] | None) -> str | None:
    try:
        Expression(text, sorted(free_names(text)) if variables is None else variables)
    except ExpressionError as exc:
        return str(exc)
    return None
