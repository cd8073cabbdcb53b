"""Levant's super-twisting 2-sliding law, three forms (Khan 2003, §3.5.2, §4.2-4.3).

For a sliding variable of relative degree 1, ``s' = phi(t, x) + gamma(t, x) u`` (so that
``s'' = Phi_t + gamma u'`` with the bounds of eq. 3.46 on the part not due to ``u'``), only
``s`` measured (the law needs no ``s'``)::

    bounded    (eq. 3.47, 4.3)  u  = u1 + u2
                                u1' = -u                if |u| > U_M
                                    = -W sign(s)        otherwise
                                u2 = -lam |s0|^rho sign(s)   if |s| > s0
                                   = -lam |s|^rho sign(s)    otherwise
    simplified (eq. 3.49)       u  = -lam |s|^rho sign(s) + u1,   u1' = -W sign(s)
    genset     (eq. 4.9)        u  = -L s - lam |s|^rho sign(s) + u1,   u1' = -W sign(s)

with ``sign(0) = 0`` and ``0 < rho <= 0.5`` (``rho = 0.5`` is the homogeneous, usual
choice; eq. 4.9 prints it). ``U_M`` is the control bound the seed normalises to 1; ``s0`` the
radius beyond which ``u2`` is clipped; here ``s0 = 0`` means *no clipping* (the seed's
``s0 = infinity``, which a ROS parameter cannot hold). The genset form is the simplified form
plus the linear term ``-L s`` the seed tuned on the rig (``W = 0.01, lambda = 0.0064,
L = 0.0005, rho = 0.5``, §4.3.1: these are the defaults, for the genset's rpm scale).

Sufficient conditions (advisory; Levant 1993, *Sliding order and sliding accuracy in sliding
mode control*, the source of eq. 3.48 / 4.4 whose OCR is garbled). With ``|Phi_t| <= Phi``
(the drift of ``s''`` that is not due to ``u'``: for ``s' = f(t) + u``, ``Phi = sup |f'|``,
the Lipschitz constant of the perturbation) and ``0 < Gamma_m <= gamma <= Gamma_M``::

    W > Phi / Gamma_m
    lam^2 >= 4 Phi Gamma_M (Gamma_m W + Phi) / (Gamma_m^3 (Gamma_m W - Phi))    (rho = 0.5)

This is the dimensionally consistent form; it equals the printed
``4 Phi Gamma_M (W + Phi) / (Gamma_m^3 (W - Phi))`` when ``Gamma_m = 1`` and tends to
``lam^2 >= 4 Phi Gamma_M / Gamma_m^3`` for large ``W``, the limit the seed's printed genset
value uses (``Phi = 1.49e3, Gamma_m = 93.46, Gamma_M = 103.30`` give ``lam = 0.87``; its
``W = 14.45`` is ``Phi / Gamma_M``, just below the bound ``Phi / Gamma_m = 15.94``). For the
bounded form also ``U_M > Phi / Gamma_m`` (ALGORITHMS.md §3; the control bound must also
exceed the equivalent control ``sup |phi| / Gamma_m``). The ``lam`` condition is given for
``rho = 0.5`` only; for ``rho < 0.5`` only the ``W`` condition is checked. The conditions
are conservative: the common choice :func:`suggested_gains` (``lam = 1.5 sqrt(L_b),
W = 1.1 L_b`` for ``|f'| <= L_b``, ``gamma = 1``) violates the ``lam`` bound and works.
The bounds default to 0, meaning "not configured": the advisories then pass.

Discretisation (``discretisation``):

- ``explicit`` (default): explicit Euler at the sample time ``dt``, output held::

      u[k]    = u1[k] + u2(s[k])                (bounded; the others analogously)
      u1[k+1] = u1[k] + dt * (-u[k] if |u[k]| > U_M else -W sign(s[k]))

  Real-sliding accuracy ``sup|s| = O(dt^2)`` (Levant 1993; measured log-log slope 1.94 for
  ``s' = 0.5 sin t + u``, ``dt`` from 4e-3 to 2.5e-4), with discretisation chattering of
  ``u`` of size ``O(dt)``.

- ``implicit``: the implicit (backward) Euler discretisation of the closed loop
  (Brogliato, Polyakov & Efimov 2020, *The implicit discretization of the super-twisting
  sliding-mode control algorithm*, IEEE TAC 65(8)), for ``s' = b u + f`` with the nominal
  input gain ``b = input_gain``. The next sample is predicted, ``s^ = s[k] + dt (b u[k] +
  f^)``, and ``(s^, u1[k+1])`` are solved from the set-valued equations::

      u[k]    = -L s^ - lam |s^|^rho sign(s^) + u1[k+1]          (u2 clipped at s0 likewise)
      u1[k+1] in u1[k] - dt W Sgn(s^)                           (Sgn(0) = [-1, 1])

  Closed form (derivation): let ``p = s[k] + dt f^ + dt b u1[k]`` (the prediction with
  ``u = u1[k]``) and ``c = |p| - dt^2 b W``. If ``c <= 0`` then ``s^ = 0``, ``u[k] = u1[k+1] = u1[k] -
  p / (dt b)`` (the set-valued branch: ``s`` is steered exactly onto the prediction's
  zero, no switching). Otherwise ``sigma = sign(p)``, ``u1[k+1] = u1[k] - dt W sigma`` and
  ``x = |s^|`` solves ``(1 + dt b L) x + dt b lam x^rho = c`` (> 0; left side
  increasing, unique root): for ``rho = 1/2``, with ``z = sqrt(x)``, the quadratic
  ``(1 + dt b L) z^2 + dt b lam z - c = 0`` gives ``z = 2c / (dt b lam + sqrt((dt b lam)^2 +
  4 (1 + dt b L) c))``; for other ``rho`` a safeguarded Newton iteration (monotone from
  below, the left side being concave). With clipping at ``s0`` the root beyond ``s0`` is
  linear. Then ``u[k] = -L s^ - lam |s^|^rho sigma + u1[k+1]``.

  The unknown perturbation is reconstructed from the last measured increment,
  ``f^ = (s[k] - s[k-1]) / dt - b u[k-1]`` (0 at the first sample), so that the realised
  closed loop is the implicit Euler scheme of the paper with the perturbation's increment
  ``f[k] - f[k-1] = O(Phi dt)`` entering explicitly, one sample late: steady ``|s| <= about
  Phi dt^2``, exactly 0 for a constant ``f``, and no discretisation chattering (``u`` moves
  by at most ``dt W`` per sample once ``s^ = 0``). The reconstruction ``f^`` is this
  implementation's choice (the paper's text was not at hand to check how it realises the
  unknown perturbation in a controller): predicting from the nominal model alone,
  ``s[k] + dt b u``, the steady error would be ``dt |f|``, first order. In the bounded form the
  leak ``u1' = -u`` (active only while ``|u| > U_M``, during reaching) is stepped
  explicitly. Inside ``s^ = 0`` the law is a deadbeat on the nominal model: with the
  ``f^`` term it is stable for ``0 < gamma / b < 4/3`` (linear analysis:
  ``e[k+1] = (2 - 2r) e[k] - (1 - r) e[k-1]``, ``r = gamma / b``), so choose
  ``input_gain >= 3/4 Gamma_M`` (advisory). Beyond, the deadbeat oscillates, held by the
  super-twisting terms: discretisation chattering returns, somewhat larger than the explicit
  form's (measured, ``s' = 0.5 sin t + 2.5 u``, ``b = 1``, ``dt = 1e-3``: sup ``|s|``
  ``2.6e-5`` against ``1.3e-5``). The law assumes its output is what acts on ``s'``: a
  command limit that clips it, or a missed sample, is read as perturbation (keep ``|u|``
  inside the actuator's range).

``takeover(u_now, s)`` sets ``u1`` so that the next output is exactly ``u_now`` (explicit:
``u1 = u_now - u2(s)``; implicit: ``s^ = s + dt (b u_now)`` with ``f^ = 0`` at the next
sample, ``u1 = u_now + L s^ + lam phi(s^) + dt W sign(s^)``) and forgets the previous
sample.

Cost per ``step`` (timeit, best of 5): explicit 0.2-0.5 us; implicit 0.7-0.9 us with
``rho = 0.5`` (closed form), 1.4-2.3 us otherwise (Newton).

Sources: Khan (2003) §3.5.2 eq. 3.46-3.49, §4.2 eq. 4.1-4.4, §4.3.1 eq. 4.9; Levant (1993);
Brogliato, Polyakov & Efimov (2020); ALGORITHMS.md §3, §8.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hosm_ros.control.law import GAIN_BOUND, SampledLaw
from plant_sim.arrays import Value, as_value, is_batch, sign, where
from plant_sim.schema import Constraint, Schema, param

FORMS = ('bounded', 'simplified', 'genset')
DISCRETISATIONS = ('explicit', 'implicit')


def _configured(p) -> bool:
    return p['Phi'] > 0 and p['Gamma_m'] > 0 and p['Gamma_M'] > 0


def _lam_bound_holds(p) -> bool:
    if not _configured(p) or p['rho'] != 0.5:
        return True
    phi, gm, gM, w = p['Phi'], p['Gamma_m'], p['Gamma_M'], p['W']
    if gm * w <= phi:
        return False
    return p['lam'] ** 2 >= 4 * phi * gM * (gm * w + phi) / (gm ** 3 * (gm * w - phi))


@dataclass(frozen=True)
class SuperTwistingGains:
    """Gains of the super-twisting law. Defaults: the seed's genset rig values (§4.3.1)."""

    st_form: str = param('genset', doc='bounded (eq. 3.47), simplified (eq. 3.49) or genset (eq. 4.9: '
                         'simplified plus -L s)', choices=FORMS)
    lam: float = param(0.0064, unit='u/|s|^rho', doc='lambda: gain of the continuous term -lam |s|^rho sign(s)',
                       min=0.0, min_exclusive=True)
    W: float = param(0.01, unit='u/s', doc='W: rate of the integral term u1\' = -W sign(s)',
                     min=0.0, min_exclusive=True)
    rho: float = param(0.5, doc='rho: exponent of |s| in the continuous term, 0 < rho <= 0.5',
                       min=0.0, max=1.0, min_exclusive=True)
    U_M: float = param(1.0, unit='u', doc='bounded form: control bound; u1 leaks (u1\' = -u) while |u| > U_M '
                       '(ignored by the other forms)', min=0.0, min_exclusive=True)
    s0: float = param(0.0, unit='s units', doc='bounded form: |s| beyond which the continuous term is clipped '
                      '(0: no clipping; ignored by the other forms)', min=0.0)
    L: float = param(0.0005, unit='u/(s units)', doc='genset form: linear gain of -L s (ignored by the other forms)',
                     min=0.0)
    discretisation: str = param('explicit', doc='explicit Euler, or the implicit (backward Euler) form without '
                                'discretisation chattering', choices=DISCRETISATIONS)
    input_gain: float = param(1.0, unit='(s units)/(u s)', doc='implicit form: nominal input gain b of '
                              's\' = b u + f (choose >= 3/4 Gamma_M)', min=0.0, min_exclusive=True)
    Phi: float = param(0.0, unit='(s units)/s^2', doc='bound on the drift of s\'\' (sup|f\'| for s\' = f + u); '
                       '0: not configured', min=0.0)
    Gamma_m: float = param(0.0, unit='(s units)/(u s)', doc='lower bound of the input gain; 0: not configured',
                           min=0.0)
    Gamma_M: float = param(0.0, unit='(s units)/(u s)', doc='upper bound of the input gain; 0: not configured',
                           min=0.0)
    allow_nonconvergent: bool = param(False, doc='accept 0.5 < rho <= 1 (rho = 1: PI law, not finite-time)')

    CONSTRAINTS = (
        Constraint('rho <= 0.5 (set allow_nonconvergent to study 0.5 < rho <= 1)',
                   lambda p: p['allow_nonconvergent'] or p['rho'] <= 0.5),
        Constraint('Gamma_m <= Gamma_M when both are configured',
                   lambda p: p['Gamma_m'] == 0 or p['Gamma_M'] == 0 or p['Gamma_m'] <= p['Gamma_M']),
        Constraint('W > Phi/Gamma_m (Levant 1993)',
                   lambda p: p['Phi'] == 0 or p['Gamma_m'] == 0 or p['Gamma_m'] * p['W'] > p['Phi'],
                   hard=False),
        Constraint('lam^2 >= 4 Phi Gamma_M (Gamma_m W + Phi) / (Gamma_m^3 (Gamma_m W - Phi)) for rho = 0.5 '
                   '(Levant 1993)', _lam_bound_holds, hard=False),
        Constraint('U_M > Phi/Gamma_m (bounded form)',
                   lambda p: p['st_form'] != 'bounded' or p['Phi'] == 0 or p['Gamma_m'] == 0
                   or p['Gamma_m'] * p['U_M'] > p['Phi'], hard=False),
        Constraint('input_gain >= 3/4 Gamma_M (implicit form: chattering-free for gamma < 4/3 input_gain)',
                   lambda p: p['discretisation'] != 'implicit' or p['Gamma_M'] == 0
                   or p['input_gain'] >= 0.75 * p['Gamma_M'], hard=False),
    )


def suggested_gains(lipschitz_bound: float) -> dict[str, float]:
    """``lam = 1.5 sqrt(L_b)``, ``W = 1.1 L_b`` for a perturbation with ``|f'| <= L_b``
    (unit input gain; the usual choice, Levant 1998; not within the 1993 sufficient bound)."""
    if not lipschitz_bound > 0:
        msg = f'lipschitz_bound must be > 0, got {lipschitz_bound}'
        raise ValueError(msg)
    return {'lam': 1.5 * math.sqrt(lipschitz_bound), 'W': 1.1 * lipschitz_bound}


class SuperTwistingLaw(SampledLaw):
    """Super-twisting on one channel, stepped every ``dt`` seconds (see the module docstring).

    Internal state: ``u1``, the integral part; ``s_prev`` and ``u_prev``, the previous sample
    and output (NaN when there is none; only the implicit form uses them).
    """

    name = 'super_twisting'
    Gains = SuperTwistingGains
    schema = Schema.from_dataclass(SuperTwistingGains, bound=GAIN_BOUND)
    internal_names = ('u1', 's_prev', 'u_prev')
    needs_derivative = False   # s only

    def set_gains(self, gains: SuperTwistingGains) -> None:
        """Change gains between samples; the internal state carries over. Numeric gains may
        be arrays ``(B,)``, one value per run of a batch."""
        super().set_gains(gains)
        self._bounded = gains.st_form == 'bounded'
        self._implicit = gains.discretisation == 'implicit'
        # the closed form for rho = 1/2 when every run has it; a batch varying rho takes Newton
        self._sqrt = not is_batch(gains.rho) and gains.rho == 0.5
        # clipping radius s0 of the bounded form, inf (no clipping) where s0 = 0
        clipped = gains.s0 > 0
        self._clipped = self._bounded and bool(clipped.any() if is_batch(clipped) else clipped)
        self._clip = where(gains.s0 > 0, gains.s0, math.inf) if self._clipped else math.inf
        self._clip_runs = is_batch(self._clip)
        self._L = gains.L if gains.st_form == 'genset' else 0.0
        self._dtW = self.dt * gains.W

    def reset(self) -> None:
        self.u1 = 0.0
        self.s_prev = math.nan
        self.u_prev = math.nan

    def internal(self) -> tuple[float, ...]:
        return (self.u1, self.s_prev, self.u_prev)

    def _phi(self, a: Value) -> Value:
        """``|s|^rho`` for ``a = |s|``, clipped at ``s0``."""
        if self._clipped:
            clip = self._clip
            if self._clip_runs or (a.__class__ is not float and isinstance(a, np.ndarray)):
                a = np.minimum(a, clip)
            elif a > clip:
                a = clip
        if self._sqrt:
            return math.sqrt(a) if a.__class__ is float or not isinstance(a, np.ndarray) else np.sqrt(a)
        return a ** self.gains.rho

    def takeover(self, u_now: Value, y: Value, dy: Value = math.nan) -> None:
        """Set ``u1`` so that the next output for measurement ``y`` equals ``u_now``."""
        g, u_now, s = self.gains, as_value(u_now), as_value(y)
        self.s_prev = self.u_prev = math.nan
        if self._implicit:
            s_hat = s + self.dt * g.input_gain * u_now
            sg = sign(s_hat)
            self.u1 = u_now + self._L * s_hat + g.lam * self._phi(abs(s_hat)) * sg + self._dtW * sg
        else:
            sg = sign(s)
            self.u1 = u_now + self._L * s + g.lam * self._phi(abs(s)) * sg

    def step(self, y: Value, dy: Value = math.nan) -> Value:
        if self._implicit:
            return self._step_implicit(y)
        g = self.gains
        # sign(y); a float first and inline, without a call (one costs a quarter of the step)
        if y.__class__ is float or not isinstance(y, np.ndarray):
            sg = 1.0 if y > 0 else (-1.0 if y < 0 else 0.0)
        else:
            sg = np.sign(y)
        u = self.u1 - g.lam * self._phi(abs(y)) * sg - self._L * y
        if self._bounded:    # the leak u1' = -u while |u| > U_M
            leak = abs(u) > g.U_M
            if leak.__class__ is bool or not isinstance(leak, np.ndarray):
                self.u1 = self.u1 - (self.dt * u if leak else self._dtW * sg)
            else:
                self.u1 = self.u1 - np.where(leak, self.dt * u, self._dtW * sg)
        else:
            self.u1 = self.u1 - self._dtW * sg
        self.s_prev, self.u_prev = y, u
        return u

    def _step_implicit(self, s: Value) -> Value:
        g, h = self.gains, self.dt
        b = g.input_gain
        hb = h * b
        # prediction base s[k] + h f^, with f^ = (s[k] - s[k-1]) / h - b u[k-1] (none at the first sample)
        prev = self.s_prev
        known, ahead = prev == prev, 2.0 * s - prev - hb * self.u_prev
        if known.__class__ is bool or not isinstance(known, np.ndarray):
            base = ahead if known else s
        else:
            base = np.where(known, ahead, s)
        p = base + hb * self.u1
        band = h * hb * g.W
        inside = abs(p) <= band
        u = v = self.u1 - p / hb          # within the band: s^ = 0
        batch = inside.__class__ is not bool and isinstance(inside, np.ndarray)
        if batch or not inside:     # beyond it (a batch evaluates both and picks)
            c = abs(p) - band
            if not batch:
                sigma = 1.0 if p > 0 else -1.0
            else:
                sigma, c = np.sign(p), np.maximum(c, 0.0)
            x = self._solve(c, 1.0 + hb * self._L, hb * g.lam)
            v_out = self.u1 - self._dtW * sigma
            u_out = v_out - (self._L * x + g.lam * self._phi(x)) * sigma
            if not batch:
                u, v = u_out, v_out
            else:
                u, v = np.where(inside, u, u_out), np.where(inside, v, v_out)
        if self._bounded:     # the leak, explicitly
            leak = abs(u) > g.U_M
            if leak.__class__ is bool or not isinstance(leak, np.ndarray):
                v = self.u1 - h * u if leak else v
            else:
                v = np.where(leak, self.u1 - h * u, v)
        self.u1 = v
        self.s_prev, self.u_prev = s, u
        return u

    def _solve(self, c: Value, a1: Value, a2: Value) -> Value:
        """The root ``x >= 0`` of ``a1 x + a2 min(x, s0)^rho = c`` (``c >= 0``)."""
        rho = self.gains.rho
        if self._clipped:     # beyond s0 the root is that of the linear equation
            clip = self._clip
            cap = a2 * clip ** rho
            linear = a1 * clip + cap <= c
            if linear.__class__ is bool or not isinstance(linear, np.ndarray):
                if linear:
                    return (c - cap) / a1
            elif linear.all():
                return (c - cap) / a1
        if self._sqrt:
            d = a2 * a2 + 4.0 * a1 * c
            z = 2.0 * c / (a2 + (math.sqrt(d) if d.__class__ is float or not isinstance(d, np.ndarray) else np.sqrt(d)))
            x = z * z
        else:
            x = _newton(c, a1, a2, rho)
        if self._clipped and linear.__class__ is not bool and isinstance(linear, np.ndarray):
            x = np.where(linear, (c - cap) / a1, x)
        return x


def _newton(c: Value, a1: Value, a2: Value, rho: Value) -> Value:
    """The root of ``g(x) = a1 x + a2 x^rho - c`` for ``0 < rho < 1``: ``g`` is increasing and
    concave, so Newton from a point below the root climbs monotonically to it. In a batch the
    runs that have converged stay where they are while the others iterate."""
    x, x2 = c / (2.0 * a1), (c / (2.0 * a2)) ** (1.0 / rho)
    batch = isinstance(x, np.ndarray) or isinstance(x2, np.ndarray)
    x = np.minimum(x, x2) if batch else min(x, x2)
    live = x > 0
    if not (live.any() if batch else live):
        return np.where(live, x, 0.0) if batch else 0.0
    if batch:
        done, x = ~live, np.where(live, x, 1.0)     # 1: a placeholder where there is nothing to solve
    for _ in range(60):
        xr = x ** rho
        step = (a1 * x + a2 * xr - c) / (a1 + a2 * rho * xr / x)
        if batch:
            step[done] = 0.0
            x = x - step
            done |= -step <= 1e-15 * x
            if done.all():
                break
        else:
            x = x - step
            if -step <= 1e-15 * x:
                break
    return np.where(live, x, 0.0) if batch else x
