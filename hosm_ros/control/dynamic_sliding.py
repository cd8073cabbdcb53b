"""Dynamic sliding mode and the terminal sliding surface (Khan 2003, §3.4, §3.5.1, §3.6.1).

Dynamic sliding mode (DSM), ``algorithm = dsm``
-----------------------------------------------
For a relative-degree-2 output, ``y`` the tracking error and ``y'`` its derivative, the
input-dependent surface (eq. 3.14, 3.51)::

    s = u + m1 y' + m2 y

is made attractive with the first-order reaching law ``s' = -W sign(s)``. The seed derives
the law for the double integrator ``y'' = u`` (eq. 3.52)::

    u' = -W sign(u + m1 y' + m2 y) - m1 u - m2 y'

where ``-m1 u`` stands for ``-m1 y''``. The law therefore needs a model of ``y''``. Here the
nominal model is ``y'' = b u`` (parameter ``input_gain = b``, nominal drift 0); for the plant
``y'' = f + g u``::

    s' = u' + m1 y'' + m2 y' = u' + m1 (f + g u) + m2 y'

and the law::

    u' = -W sign(s) - m1 b u - m2 y'                                  (eq. 3.52 with b)

gives ``s' = -W sign(s) + m1 (f + (g - b) u)``. With the model exact (``f = 0``, ``g = b``)
``s`` reaches 0 at ``t = |s(0)| / W`` exactly; otherwise sliding needs
``W > m1 sup|f + (g - b) u|`` (advisory ``W > m1 Phi`` when ``Phi`` is configured; the gain
mismatch term depends on ``u`` and is not checked). On ``s = 0``, ``u = -m1 y' - m2 y``, so::

    y'' + b m1 y' + b m2 y = f

which is Hurwitz for ``m1, m2, b > 0`` and is the designed polynomial ``(1, m1, m2)`` (eq.
3.50) when ``b = 1``; the design of ``m1, m2`` is for the scaled polynomial ``(1, b m1, b m2)``
otherwise. The drift is **not** rejected: a constant ``f`` leaves ``y = f / (b m2)``. That is
the seed's point (§3.6, §4.6): DSM gives asymptotic (not finite-time) convergence and a
smooth, continuous ``u`` (the switching is in ``u'``), but it needs the model.

The law integrates its own ``u``: use it with the controller's ``form = direct`` (the output
is the command, not its rate). Internal state: ``u``. ``needs_derivative = True``: ``dy`` must
be a finite number (measured, or a differentiator's estimate); a NaN or infinite ``dy``
raises ``ValueError`` instead of corrupting the state.

Discretisation: explicit Euler over the sample time ``Ts``, the output held between samples::

    u[k]   (output)
    s[k]   = u[k] + m1 dy[k] + m2 y[k]
    u[k+1] = u[k] + Ts (-W sign(s[k]) - m1 b u[k] - m2 dy[k])

so ``|u[k+1] - u[k]| <= Ts (W + m1 b |u[k]| + m2 |dy[k]|)``. With the exact model ``s``
moves by ``W Ts`` per sample and ends in a period-2 cycle of width ``W Ts``; its mean is not
zero and leaves ``y`` offset by up to about ``W Ts / (2 m2)`` (measured 1.01-1.03 times that
on the double integrator of §3.6.1 for ``Ts`` = 0.5-2 ms: first order in ``Ts``).
``discretisation = implicit`` replaces ``sign(s[k])`` by ``sat(s[k] / (W Ts))``, the
implicit Euler discretisation of the sign term (Acary & Brogliato 2010): when
``|s| <= W Ts`` the step puts ``s`` on 0 (to O(Ts^2)) and the offset disappears (``|s|``
below 1e-6 once reached, ``y`` within 1e-4 of the continuous-time solution at ``Ts = 1`` ms,
the rest being the sample hold); an unmodelled drift ``f`` then leaves ``s = m1 f Ts``.
Takeover sets ``u``: the next output is exactly the command in force.

Terminal surface, ``terminal_surface()`` and ``algorithm = terminal_smc``
------------------------------------------------------------------------
The terminal surface (eq. 3.27) for a relative-degree-2 error ``e``::

    s = e' + c |e|^(a/b) sign(e),      a < b odd positive integers, c > 0

makes ``e`` reach 0 in finite time on ``s = 0``: ``e' = -c |e|^r sign(e)`` with ``r = a/b``
reaches 0 from ``e0`` at ``t = |e0|^(1 - r) / (c (1 - r))`` (Lemma 3.5). Its slope
``d/de (c |e|^r sign e) = c r |e|^(r - 1)`` is unbounded at ``e = 0``, so ``s'`` (and the
equivalent control ``-c r |e|^(r-1) e'`` of eq. 3.30) explodes where the state crosses
``e = 0`` off the surface (§3.5.1). It is handled by switching to a linear term near 0::

    s = e' + c eps^(r - 1) e              for |e| < eps
    s = e' + c |e|^r sign(e)              for |e| >= eps

continuous at ``|e| = eps`` (both equal ``c eps^r``), with a bounded slope (at most
``c eps^(r - 1)``; the slope jumps from ``c eps^(r-1)`` inside to ``c r eps^(r-1)`` outside,
so the surface is continuous and piecewise smooth, not C1). Inside ``eps`` the motion on the
surface is exponential with the fast rate ``c eps^(r - 1)``, so ``e`` reaches zero in a finite
time up to ``eps`` and then decays with that rate; ``eps = 0`` gives the pure surface (no NaN
or inf at ``e = 0``: ``|0|^r = 0``).

``TerminalSurfaceSMC`` applies a first-order law to that surface for a relative-degree-2
plant (``form = direct``)::

    u = -K sat(s / delta)                  (delta = 0: -K sign(s))
      - c phi'(e) e'                       only with slope_term (eq. 3.30; phi the
                                           regularised |e|^r sign(e), |phi'| <= eps^(r-1))

The optional slope term is the model-based part of eq. 3.30 for ``e'' = u``: with it
``s' = -K sat(s/delta) + f`` exactly (reaching in ``|s(0)| / K``), and the linear patch keeps
``|u| <= K + c eps^(r-1) sup|e'|`` even across ``e = 0`` off the surface. Without it (the
default) reaching needs ``Gamma_m K > Phi + c eps^(r - 1) sup|e'|`` (advisory, when
``Gamma_m`` is configured, with ``dy_max`` the bound on ``|e'|``; with the slope term the
advisory is ``Gamma_m K > Phi``); on the surface itself the slope's contribution is small
(``c^2 r |e|^(2r - 1)`` for ``r >= 1/2``).

No internal state and no discretisation (a static function of the sample). Real sliding
with the sign (``delta = 0``): ``sup|s|`` about ``K Ts`` and ``|e|`` about ``K Ts^2`` in
steady state on ``e'' = u`` (measured ``2.01e-3`` and ``2e-6`` at 1 ms); below
``|e| ~ K Ts / (c eps^(r-1))`` that band, not the surface, sets the motion. With the slope
term and the sign, ``s`` ends in a period-2 cycle with a nonzero mean and ``|e|`` stays at
about ``K Ts / (2 c eps^(r-1))`` (1.5e-4 at 1 ms: first order); a boundary layer ``delta``
with ``K Ts / delta < 2`` removes the chattering. Memoryless: ``takeover`` cannot make the
next output equal a given command and is a no-op (the output is a function of ``(e, e')``).
The odd ``a, b`` of the seed are kept as hard constraints although ``|e|^r sign(e)`` is real
for any ``r``: they come from writing ``e^(a/b)`` for negative ``e``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hosm_ros.control.law import GAIN_BOUND, SampledLaw
from plant_sim.arrays import Value, as_value, is_batch, sign, where
from plant_sim.schema import Constraint, Schema, param


def _refuse_dy(dy: float, law: str) -> None:
    msg = f'{law} needs a finite derivative dy of its sliding variable, got {dy}'
    raise ValueError(msg)


def _saturated(x: np.ndarray) -> np.ndarray:
    """``sat(x)`` per run of a batch: ``x`` within (-1, 1), else its sign (-1 for NaN, as the
    single run's inline ``x if -1 < x < 1 else (1 if x > 0 else -1)`` has it)."""
    return np.where(abs(x) < 1.0, x, np.where(x > 0.0, 1.0, -1.0))


# --------------------------------------------------------------------------- DSM


@dataclass(frozen=True)
class DSMGains:
    """Gains of the dynamic sliding mode law. Defaults: the double integrator of §3.6.1."""

    m1: float = param(2.0, unit='1/s', doc="m1: coefficient of y' in s = u + m1 y' + m2 y (Hurwitz with m2)",
                      min=0.0, min_exclusive=True)
    m2: float = param(1.0, unit='1/s^2', doc='m2: coefficient of y in s = u + m1 y\' + m2 y',
                      min=0.0, min_exclusive=True)
    W: float = param(1.0, unit='u/s', doc="W: reaching rate, s' = -W sign(s)",
                     min=0.0, min_exclusive=True)
    input_gain: float = param(1.0, unit="y''/u", doc="b: nominal input gain of the model y'' = b u",
                              min=0.0, min_exclusive=True)
    discretisation: str = param('explicit', doc='explicit: sign(s[k]); implicit: the sign term solved implicitly, '
                                'sat(s[k] / (W Ts)) (removes the chattering of s; Acary & Brogliato 2010)',
                                choices=('explicit', 'implicit'))
    Phi: float = param(0.0, unit="y''", doc='bound on |f| in y\'\' = f + b u (0: not configured)', min=0.0)

    CONSTRAINTS = (
        Constraint('W > m1 * Phi (sliding despite the drift; advisory)',
                   lambda p: p['Phi'] == 0.0 or p['W'] > p['m1'] * p['Phi'], hard=False),
    )


class DynamicSlidingMode(SampledLaw):
    """Dynamic sliding mode on ``s = u + m1 y' + m2 y`` (eq. 3.52), stepped every ``dt`` s.

    Internal state: ``u``, the integrated control. ``step(y, dy)`` returns ``u`` for this
    sample and advances it with explicit Euler, the sign term optionally implicit (see the
    module docstring).
    """

    name = 'dsm'
    Gains = DSMGains
    schema = Schema.from_dataclass(DSMGains, bound=GAIN_BOUND)
    internal_names = ('u',)
    needs_derivative = True
    derivative_required = True   # no fallback on sampled increments: NaN is refused

    def set_gains(self, gains: DSMGains) -> None:
        """Change gains between samples; ``u`` carries over. Numeric gains may be arrays
        ``(B,)``, one value per run of a batch."""
        super().set_gains(gains)
        self._m1 = as_value(gains.m1)
        self._m2 = as_value(gains.m2)
        self._W = as_value(gains.W)
        self._m1b = as_value(gains.m1) * as_value(gains.input_gain)
        self._implicit = gains.discretisation == 'implicit'

    def reset(self) -> None:
        self.u = 0.0

    def internal(self) -> tuple[float, ...]:
        return (self.u,)

    def takeover(self, u_now: Value, y: Value, dy: Value = math.nan) -> None:
        """Set ``u``: the next output is ``u_now`` whatever ``y`` and ``dy``."""
        self.u = as_value(u_now)

    def surface(self, y: Value, dy: Value) -> Value:
        """``s = u + m1 dy + m2 y`` with the current ``u``."""
        return self.u + self._m1 * dy + self._m2 * y

    def step(self, y: Value, dy: Value = math.nan) -> Value:
        if (dy.__class__ is float or not isinstance(dy, np.ndarray)) and not math.isfinite(dy):
            _refuse_dy(dy, 'dsm')    # one run's (or a whole batch's); per run in a batch, NaN gives NaN
        u = self.u
        s = u + self._m1 * dy + self._m2 * y
        if s.__class__ is not float and u.__class__ is float and isinstance(s, np.ndarray):
            u = np.full(s.shape, u)       # the first batch step: the state from reset, per run
        if self._implicit:
            x = s / (self._W * self.dt)
            if x.__class__ is float or not isinstance(x, np.ndarray):    # a float first, without a call
                sign_s = x if -1.0 < x < 1.0 else (1.0 if x > 0.0 else -1.0)
            else:
                sign_s = _saturated(x)
        elif s.__class__ is float or not isinstance(s, np.ndarray):    # sign(s): a call costs a quarter of the step
            sign_s = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
        else:
            sign_s = np.sign(s)
        self.u = u + self.dt * (-self._W * sign_s - self._m1b * u - self._m2 * dy)
        return u


# --------------------------------------------------------------------------- terminal surface


def terminal_surface(e: Value, de: Value, c: Value, a: int, b: int, eps: Value) -> Value:
    """``s = e' + c |e|^(a/b) sign(e)`` (eq. 3.27), linear ``e' + c eps^(a/b - 1) e`` for ``|e| < eps``.

    Continuous in ``e``; finite at ``e = 0`` for any ``eps >= 0`` (see the module docstring).
    ``e``, ``de``, ``c``, ``eps`` (and ``a``, ``b``) may be per-run arrays ``(B,)``.
    """
    r = a / b
    ae = abs(e)
    inside = ae < eps
    if inside.__class__ is bool or not isinstance(inside, np.ndarray):
        if inside:
            return de + c * eps ** (r - 1.0) * e
        return de + c * math.copysign(ae ** r, e)
    with np.errstate(divide='ignore', invalid='ignore'):    # eps = 0 in some run: never inside there
        linear = de + c * eps ** (r - 1.0) * e
    return np.where(inside, linear, de + c * np.copysign(ae ** r, e))


def _odd_positive(n: int) -> bool:
    return n >= 1 and n % 2 == 1


@dataclass(frozen=True)
class TerminalGains:
    """Gains of the first-order law on the terminal surface (eq. 3.27-3.30)."""

    c: float = param(1.0, unit='e^(1-a/b)/s', doc="c: weight of |e|^(a/b) sign(e) in s = e' + c |e|^(a/b) sign(e)",
                     min=0.0, min_exclusive=True)
    a: int = param(3, doc='a: numerator of the exponent a/b (odd, a < b)', min=1)
    b: int = param(5, doc='b: denominator of the exponent a/b (odd, a < b)', min=1)
    eps: float = param(0.01, unit='e', doc='eps: |e| below which the surface is linear, c eps^(a/b-1) e',
                       min=0.0, min_exclusive=True)
    K: float = param(2.0, unit='u', doc='K: relay gain, u = -K sat(s/delta)', min=0.0, min_exclusive=True)
    delta: float = param(0.0, unit="e'", doc='delta: boundary layer of sat(s/delta); 0 gives sign(s)', min=0.0)
    slope_term: bool = param(False, doc="add -c phi'(e) e' (eq. 3.30), exact for e'' = u")
    Phi: float = param(0.0, unit="e''", doc="bound on |f| in e'' = f + g u (0: not configured)", min=0.0)
    Gamma_m: float = param(0.0, unit="e''/u", doc='lower bound on the input gain g (0: not configured)', min=0.0)
    dy_max: float = param(0.0, unit="e'", doc="bound on |e'| in the operating region (for the advisory)", min=0.0)

    CONSTRAINTS = (
        Constraint('a < b', lambda p: p['a'] < p['b']),
        Constraint('a and b are odd', lambda p: _odd_positive(p['a']) and _odd_positive(p['b'])),
        Constraint('Gamma_m * K > Phi + c * eps^(a/b - 1) * dy_max, the last term only without '
                   'slope_term (reaching; advisory)',
                   lambda p: p['Gamma_m'] == 0.0 or p['Gamma_m'] * p['K'] > p['Phi'] + (
                       0.0 if p['slope_term'] else p['c'] * p['eps'] ** (p['a'] / p['b'] - 1.0) * p['dy_max']),
                   hard=False),
    )


class TerminalSurfaceSMC(SampledLaw):
    """``u = -K sat(s / delta)`` on the regularised terminal surface, relative degree 2.

    ``y`` is the error ``e`` and ``dy`` its derivative. Memoryless: no internal state,
    ``takeover`` is a no-op (documented; the output depends on ``(e, e')`` only).
    """

    name = 'terminal_smc'
    Gains = TerminalGains
    schema = Schema.from_dataclass(TerminalGains, bound=GAIN_BOUND)
    internal_names: tuple[str, ...] = ()
    needs_derivative = True
    derivative_required = True   # no fallback on sampled increments: NaN is refused

    def set_gains(self, gains: TerminalGains) -> None:
        """Change gains between samples (cached for :meth:`step`; numeric gains may be arrays
        ``(B,)``, one value per run of a batch)."""
        super().set_gains(gains)
        self._c = as_value(gains.c)
        self._r = gains.a / gains.b
        self._eps = as_value(gains.eps)
        self._lin = self._c * self._eps ** (self._r - 1.0)     # c eps^(r-1), slope inside eps
        self._K = as_value(gains.K)
        self._inv_delta = where(gains.delta > 0, 1.0 / where(gains.delta > 0, gains.delta, 1.0), 0.0)
        self._layer = bool(np.any(gains.delta > 0)) if is_batch(gains.delta) else gains.delta > 0
        self._slope = bool(gains.slope_term)

    def takeover(self, u_now: Value, y: Value, dy: Value = math.nan) -> None:
        """No-op: the law is memoryless and its next output is ``-K sat(s/delta)`` regardless."""

    def surface(self, y: Value, dy: Value) -> Value:
        return terminal_surface(y, dy, self._c, self.gains.a, self.gains.b, self._eps)

    def step(self, y: Value, dy: Value = math.nan) -> Value:
        if (dy.__class__ is float or not isinstance(dy, np.ndarray)) and not math.isfinite(dy):
            _refuse_dy(dy, 'terminal_smc')    # one run's (or a whole batch's); per run in a batch, NaN gives NaN
        ae = abs(y)
        inside = ae < self._eps
        if inside.__class__ is bool or not isinstance(inside, np.ndarray):
            if inside:
                s = dy + self._lin * y
                slope = self._lin
            else:
                p = ae ** self._r
                s = dy + self._c * (p if y > 0.0 else -p)
                slope = self._c * self._r * p / ae
        else:   # a batch: both pieces, then each run's (ae = 0 only inside, where its slope is not used)
            p = ae ** self._r
            s = np.where(inside, dy + self._lin * y, dy + self._c * np.where(y > 0.0, p, -p))
            with np.errstate(divide='ignore', invalid='ignore'):
                slope = np.where(inside, self._lin, self._c * self._r * p / ae)
        if self._layer:
            x = s * self._inv_delta
            if x.__class__ is float or not isinstance(x, np.ndarray):
                switch = x if -1.0 < x < 1.0 else (1.0 if x > 0.0 else -1.0)
            else:
                switch = _saturated(x)
                if isinstance(self._inv_delta, np.ndarray):   # runs without a layer: sign(s)
                    switch = np.where(self._inv_delta > 0, switch, np.sign(s))
        elif s.__class__ is float or not isinstance(s, np.ndarray):
            switch = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
        else:
            switch = np.sign(s)
        u = -self._K * switch
        if self._slope:
            u = u - slope * dy
        return u
