"""First-order sliding-mode control and the reaching laws (Khan 2003, §2.4-2.6).

Both laws act on a channel of relative degree 1, ``s' = gamma u + f`` with the drift
``|f| <= Phi`` and ``0 < Gamma_m <= gamma <= Gamma_M`` (ALGORITHMS.md §2 calls the drift
``phi``; here ``phi`` is the switching function). The law's input ``y = s`` is already
multiplied by the control direction (more ``u`` raises ``s'``), so ``-K phi(s)`` drives ``s``
to 0.

First-order SMC (:class:`FirstOrderSMC`, registry ``smc``; eq. 2.17, §2.6)::

    u = u_eq - K * phi(s)

with ``phi`` chosen by ``smoothing``:

============  ==========================================================  ========
``sign``      ``sign(s)`` (``sign(0) = 0``)                                eq. 2.17
``sat``       ``sat(s/delta) = clip(s/delta, -1, 1)``                      eq. 2.37
``power``     ``(|s|/delta)^q sign(s)`` if ``|s| <= delta``, else          eq. 2.38
              ``sign(s)``; ``q in [0, 1)``
``sigmoid``   signum-like ``s / (|s| + delta)``                            eq. 2.39
``atan``      ``(2/pi) atan(s/delta)``                                     eq. 2.40
``tanh``      ``tanh(s/delta)``                                            eq. 2.41
============  ==========================================================  ========

``u_eq`` is a constant parameter (default 0). The model-based equivalent control of
eq. 2.16 (``-f/g`` of the known drift) belongs in the controller's ``feedforward``
expression, which the controller adds to the law's output; ``u_eq`` is there for a
constant offset (e.g. the hold torque of a known load).

Gain condition (eq. 2.18-2.20, after Slotine & Li): with ``u = -K sign(s)`` and the
residual drift (``f + gamma u_eq``) bounded by ``Phi``,
``s s' <= -(Gamma_m K - Phi) |s|``, so ``K > Phi / Gamma_m`` makes ``s = 0`` reached in a
time ``t_r <= |s0| / (Gamma_m K - Phi)`` and kept. The seed's eq. 2.19 adds a reaching
margin ``eta`` and a gain-margin term to the same bound; here the condition is advisory and
checked only when ``Phi`` and ``Gamma_m`` are configured (``Gamma_m = 0``: not configured).
The boundary-layer functions give up ideal sliding: ``s`` stays where ``K phi(s)`` balances
the drift, ``|s| <= phi^-1(Phi / (Gamma_m K))`` (``delta Phi / (Gamma_m K)`` for ``sat``),
with a continuous ``u``.

Discretisation (sample time ``dt``, output held between samples):

- ``explicit`` (default): ``u[k] = u_eq - K phi(s[k])``. With ``sign``, ``s`` chatters in a
  band ``sup|s| = O(dt)``, about ``dt (Gamma_M K + Phi)`` (real sliding, ALGORITHMS.md §8).
  A boundary layer behaves as a layer only when ``delta`` is well above ``dt Gamma_M K``
  (for ``sat`` the sampled loop inside the layer is ``s[k+1] = (1 - dt gamma K/delta) s[k]``,
  stable for ``dt gamma K / delta < 2``); below that it chatters like ``sign``.
- ``implicit`` (``sign`` only; Acary & Brogliato 2010, Brogliato, Polyakov & Efimov 2020):
  the set-valued sign is evaluated at the *next* sample of the nominal model
  ``s' = b (u - u_eq)`` (``b = input_gain``; ``u_eq`` cancels the known drift)::

      s[k+1] = s[k] - dt b K v,   v in Sgn(s[k+1])
      <=>  v = proj_[-1,1](s[k] / (dt b K)),   u[k] = u_eq - K v

  (if ``|s[k]| > dt b K`` then ``s[k+1]`` keeps the sign of ``s[k]`` and ``v = sign s[k]``;
  otherwise ``s[k+1] = 0`` with ``v = s[k] / (dt b K)`` inside ``[-1, 1]``). Far from the
  surface this is the sign law; once ``|s| <= dt b K`` it lands ``s`` on 0 in one step and
  ``u`` settles at the equivalent control, with no discretisation chattering. With an
  unknown drift ``f``, ``s[k+1]`` is the drift's integral over one step,
  ``|s| <= dt Phi`` (O(dt) but independent of ``K``); with an input gain other than ``b``,
  ``s`` shrinks by ``|1 - gamma/b|`` per step (converges for ``0 < gamma < 2 b``).

:class:`FirstOrderSMC` is memoryless: it has no state, so :meth:`FirstOrderSMC.takeover` is a
no-op and the first output after a takeover is ``u_eq - K phi(s)``, not the command in force
(use the controller's ``equivalent_control_time`` to carry the mean command over).

Reaching laws (:class:`ReachingLaw`, registry ``reaching``; eq. 2.13-2.15, 2.22): the control
that makes the nominal plant ``s' = b u`` (``b = input_gain``) follow a prescribed ``s'``:

=================  =================================  ==================================  ========
``reaching``       ``s'`` (nominal)                   ``u``                               eq.
=================  =================================  ==================================  ========
``proportional``   ``-k1 s``                          ``-(k1/b) s``                       2.13
``constant_rate``  ``-k2 sign(s)``                    ``-(k2/b) sign(s)``                 2.14
``combined``       ``-k1 s - k2 sign(s)``             ``-(1/b)(k1 s + k2 sign(s))``       2.15
``power``          ``-lam |s|^(1/2) sign(s)``         ``-(lam/b) |s|^(1/2) sign(s)``      2.22
=================  =================================  ==================================  ========

Reaching from ``s0`` (nominal plant, continuous time): ``proportional`` asymptotic,
``s = s0 exp(-k1 t)``; ``constant_rate`` at ``|s0| / k2``; ``combined`` at
``ln(1 + k1 |s0| / k2) / k1``; ``power`` at ``2 |s0|^(1/2) / lam`` (the seed's
``t_r <= 2 |s0|^(1/2) / lambda``). Against a drift bounded by ``Phi`` the sign terms need
``Gamma_m k2 / b > Phi`` (advisory); ``proportional`` and ``power`` only keep ``s`` within
``b Phi / (Gamma_m k1)`` and ``(b Phi / (Gamma_m lam))^2`` of 0. A known drift goes in the
controller's ``feedforward``. Discretisation: explicit, ``u[k]`` from ``s[k]``; on the
nominal plant ``proportional`` gives ``s[k] = (1 - k1 dt)^k s0`` (stable for
``k1 dt < 2``) and ``power`` ends in a band ``|s| <= (lam dt)^2``. Memoryless, like the SMC:
takeover is a no-op.

One run or a batch (``hosm_ros.control.law``): ``y`` and the numeric gains are floats or arrays
``(B,)``; ``smoothing``, ``discretisation`` and ``reaching`` are the same in every run. The
switching functions take ``sign(NaN) = 0``, as they always have on one run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hosm_ros.control.law import GAIN_BOUND, SampledLaw, clip, select, sign0, ssqrt
from plant_sim.arrays import elementwise, is_batch
from plant_sim.schema import Constraint, Schema, param

SMOOTHING = ('sign', 'sat', 'power', 'sigmoid', 'atan', 'tanh')
REACHING = ('proportional', 'constant_rate', 'combined', 'power')

_SIGN, _SAT, _POWER, _SIGMOID, _ATAN, _TANH, _IMPLICIT = range(7)
_TWO_OVER_PI = 2.0 / math.pi
_atan = elementwise(math.atan, np.arctan)
_tanh = elementwise(math.tanh, np.tanh)


def _inverse(x):
    """``1/x`` where ``x > 0``, inf elsewhere (per run)."""
    if x.__class__ is float or not is_batch(x):
        return 1.0 / x if x > 0 else math.inf
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(x > 0, 1.0 / x, math.inf)


def _advisory_gain(p) -> bool:
    return p['Gamma_m'] == 0 or p['Gamma_m'] * p['K'] > p['Phi']   # Gamma_m = 0: not configured


@dataclass(frozen=True)
class FirstOrderGains:
    """Gains of the first-order sliding-mode law ``u = u_eq - K phi(s)``."""

    K: float = param(1.0, unit='u', doc='K: switching gain of u = u_eq - K phi(s)', min=0.0, min_exclusive=True)
    u_eq: float = param(0.0, unit='u', doc='constant equivalent control added to the switching term '
                        '(the model-based part belongs in feedforward)')
    smoothing: str = param('sign', doc='phi: sign, sat (eq. 2.37), power (2.38), sigmoid s/(|s|+delta) (2.39), '
                           'atan (2.40) or tanh (2.41)', choices=SMOOTHING)
    delta: float = param(0.1, unit='s units', doc='boundary-layer width (sat, power) or slope scale '
                         '(sigmoid, atan, tanh); unused by sign', min=0.0)
    q: float = param(0.5, doc='exponent of the power-law interpolation (|s|/delta)^q, in [0, 1)', min=0.0, max=1.0)
    discretisation: str = param('explicit', doc='explicit: phi(s[k]); implicit: set-valued sign solved for the '
                                'next sample (sign only, Acary-Brogliato)', choices=('explicit', 'implicit'))
    input_gain: float = param(1.0, unit="(s units/s)/u", doc="nominal b of s' = b u + ... (implicit form)",
                              min=0.0, min_exclusive=True)
    Phi: float = param(0.0, unit='s units/s', doc='bound on the residual drift |f| (0: not configured)', min=0.0)
    Gamma_m: float = param(0.0, unit='(s units/s)/u', doc='lower bound on the input gain (0: not configured)',
                           min=0.0)

    CONSTRAINTS = (
        Constraint('delta > 0 unless smoothing is sign', lambda p: p['smoothing'] == 'sign' or p['delta'] > 0),
        Constraint('q < 1 (eq. 2.38: q in [0, 1))', lambda p: p['q'] < 1.0),
        Constraint('discretisation implicit needs smoothing sign',
                   lambda p: p['discretisation'] == 'explicit' or p['smoothing'] == 'sign'),
        Constraint('K > Phi / Gamma_m (eq. 2.19: reaching and sliding against the drift)', _advisory_gain,
                   hard=False),
    )


class FirstOrderSMC(SampledLaw):
    """First-order sliding-mode law ``u = u_eq - K phi(s)`` on one channel (see the module).

    No internal state: :meth:`takeover` cannot make the next output equal the command in
    force and does nothing; :meth:`reset` does nothing either.
    """

    name = 'smc'
    Gains = FirstOrderGains
    schema = Schema.from_dataclass(FirstOrderGains, bound=GAIN_BOUND)
    internal_names: tuple[str, ...] = ()
    needs_derivative = False

    def set_gains(self, gains: FirstOrderGains) -> None:
        """Change gains between samples (cached for :meth:`step`: floats, or arrays ``(B,)`` for a batch)."""
        super().set_gains(gains)
        self._K = gains.K * 1.0   # * 1.0: a float for an int, a (B,) array stays one
        self._u_eq = gains.u_eq * 1.0
        self._q = gains.q * 1.0
        self._delta = gains.delta * 1.0
        self._inv_delta = _inverse(gains.delta)   # delta = 0 (sign): 1/delta is not used
        if gains.discretisation == 'implicit':
            self._mode = _IMPLICIT
            self._inv_hbk = 1.0 / (self.dt * gains.input_gain * gains.K)
        else:
            self._mode = SMOOTHING.index(gains.smoothing)

    def takeover(self, u_now: float, y: float, dy: float = math.nan) -> None:
        """No-op: a memoryless law has no state to set (its next output is ``u_eq - K phi(y)``)."""

    def phi(self, s: float) -> float:
        """The switching function of the current gains at ``s`` (for the implicit form, the
        selected ``v`` in ``Sgn``), i.e. ``(u_eq - step(s)) / K``."""
        return (self._u_eq - self.step(s)) / self._K

    def step(self, y: float, dy: float = math.nan) -> float:
        m = self._mode
        if m == _SIGN:
            v = sign0(y)
        elif m == _IMPLICIT:
            v = clip(y * self._inv_hbk, -1.0, 1.0)
        elif m == _SAT:
            v = clip(y * self._inv_delta, -1.0, 1.0)
        elif m == _POWER:
            a = abs(y)
            sg = sign0(y)
            v = select(a >= self._delta, sg, a > 0.0, sg * (a * self._inv_delta) ** self._q, 0.0)
        elif m == _SIGMOID:
            v = y / (abs(y) + self._delta)
        elif m == _ATAN:
            v = _TWO_OVER_PI * _atan(y * self._inv_delta)
        else:
            v = _tanh(y * self._inv_delta)
        return self._u_eq - self._K * v


def _advisory_rate(p) -> bool:
    if p['reaching'] in ('proportional', 'power') or p['Gamma_m'] == 0:
        return True   # no sign term, or the bounds are not configured
    return p['Gamma_m'] * p['k2'] > p['Phi'] * p['input_gain']


@dataclass(frozen=True)
class ReachingGains:
    """Gains of the reaching laws (eq. 2.13-2.15, 2.22) for ``s' = b u + f``."""

    reaching: str = param('combined', doc="prescribed s': proportional -k1 s (eq. 2.13), constant_rate "
                          '-k2 sign(s) (2.14), combined -k1 s - k2 sign(s) (2.15), power '
                          '-lam |s|^(1/2) sign(s) (2.22)', choices=REACHING)
    k1: float = param(1.0, unit='1/s', doc='k1: proportional rate (proportional, combined)',
                      min=0.0, min_exclusive=True)
    k2: float = param(1.0, unit='s units/s', doc='k2: constant rate (constant_rate, combined)',
                      min=0.0, min_exclusive=True)
    lam: float = param(1.0, unit='s units^(1/2)/s', doc='lambda: gain of the power law (power)',
                       min=0.0, min_exclusive=True)
    input_gain: float = param(1.0, unit="(s units/s)/u", doc="nominal b of s' = b u + f: u = (prescribed s')/b",
                              min=0.0, min_exclusive=True)
    Phi: float = param(0.0, unit='s units/s', doc='bound on the unknown drift |f| (0: not configured)', min=0.0)
    Gamma_m: float = param(0.0, unit='(s units/s)/u', doc='lower bound on the true input gain (0: not configured)',
                           min=0.0)

    CONSTRAINTS = (
        Constraint('Gamma_m k2 / input_gain > Phi (the sign term of constant_rate and combined dominates the drift)',
                   _advisory_rate, hard=False),
    )


class ReachingLaw(SampledLaw):
    """A reaching law (see the module): ``u = (1/b) * (prescribed s')``, memoryless."""

    name = 'reaching'
    Gains = ReachingGains
    schema = Schema.from_dataclass(ReachingGains, bound=GAIN_BOUND)
    internal_names: tuple[str, ...] = ()
    needs_derivative = False

    def set_gains(self, gains: ReachingGains) -> None:
        """Change gains between samples (cached for :meth:`step`: floats, or arrays ``(B,)`` for a batch)."""
        super().set_gains(gains)
        b = gains.input_gain * 1.0
        self._mode = REACHING.index(gains.reaching)
        # a reaching law is linear in its rates: fold 1/b into them once
        self._c1 = gains.k1 / b if gains.reaching in ('proportional', 'combined') else 0.0
        self._c2 = gains.k2 / b if gains.reaching in ('constant_rate', 'combined') else 0.0
        self._c3 = gains.lam / b if gains.reaching == 'power' else 0.0

    def takeover(self, u_now: float, y: float, dy: float = math.nan) -> None:
        """No-op: a memoryless law has no state to set."""

    def step(self, y: float, dy: float = math.nan) -> float:
        if self._mode == 0:
            return -self._c1 * y
        if self._mode == 3:
            return -self._c3 * ssqrt(y)
        return -self._c1 * y - self._c2 * sign0(y)
