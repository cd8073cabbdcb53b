"""Levant's and Bartolini's second-order sliding algorithms (Khan 2003, §3.5.2; ALGORITHMS.md §3).

The plant seen through the sliding variable is ``s'' = phi + gamma w`` with ``|phi| <= Phi``
and ``0 < Gamma_m <= gamma <= Gamma_M`` (eq. 3.38-3.39), where ``w`` is either

- the control ``u`` itself (relative degree 2, the **direct** form: the law's output is the
  command), or
- ``v = u'`` for a plant ``s' = f + g u`` of relative degree 1 (the **integrated** form: the
  law keeps ``u`` as internal state, integrates ``v`` into it and returns ``u``, which is
  continuous; eq. 3.36-3.38).

Every law sees one channel: ``y`` is ``s`` times the control direction and ``dy`` its
derivative (measured, or a differentiator's estimate, ALGORITHMS.md §7). ``sign(0) = 0``.

Laws (registry names of ``hosm_ros.control.controller.LAWS`` in brackets):

- :class:`Twisting` [``twisting``], eq. 3.40, conditions 3.41;
- :class:`SubOptimal` [``suboptimal``], Bartolini's sub-optimal algorithm, eq. 3.42-3.43;
- :class:`PrescribedLaw` [``prescribed``], algorithm with a prescribed law of convergence,
  eq. 3.44;
- :class:`DriftAlgorithm` [``drift``], eq. 3.45.

Discretisation (all laws): sample time ``Ts = dt``, the measurement ``y[k]`` taken at the
sample, the output held until the next one. Integrated forms use explicit Euler: ``step``
returns ``u[k]`` and sets ``u[k+1] = u[k] + Ts * v[k]``, with ``v[k]`` evaluated at
``(u[k], y[k], dy[k])``. Where a law uses the sampled increment ``ds[k] = y[k] - y[k-1]``
(the drift algorithm and the peak detector always; twisting and the prescribed law when
``dy`` is NaN), the previous sample ``y_prev`` is internal state: NaN after :meth:`reset`
("no sample yet"), and the first increment is taken as 0. The increment is the mean slope
over the last period, i.e. ``s'`` delayed by half a sample.

Real sliding (§3.3.2, ALGORITHMS.md §8): the twisting and sub-optimal algorithms are
homogeneous, so with the sample time ``tau`` they keep ``sup|s| = O(tau^2)`` and
``sup|s'| = O(tau)``; the tests measure the log-log slopes.

One run or a batch (``hosm_ros.control.law``): ``y``, ``dy`` and the numeric gains are floats
or arrays ``(B,)``; the forms are the same in every run. The state (``u``, ``y_prev``, the
peak detector's ``s_M`` and ``direction``) starts as floats and becomes ``(B,)`` at the first
batch step, so each run keeps its own previous sample and last extremum, and a run whose
``dy`` is NaN takes its own sampled increment while the others use theirs. ``y_prev`` keeps
``y * 1.0``: the float itself on one run, a copy of a batch's array (its caller may reuse the
buffer).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hosm_ros.control.law import (GAIN_BOUND, SampledLaw, bounded_rate, increment, per_run, relay, select, sign0, slope,
                                  ssqrt)
from plant_sim.arrays import as_value, where
from plant_sim.schema import Constraint, Schema, param

_NAN = math.nan
_TINY = 2.0 ** -40   # relative size of the fabricated increment of a direct-form takeover


def _bounds_ordered(p) -> bool:
    """``Gamma_m <= Gamma_M`` when both are configured (0: not configured)."""
    return p['Gamma_m'] == 0 or p['Gamma_M'] == 0 or p['Gamma_m'] <= p['Gamma_M']


_FORMS = ('direct', 'integrated')


def _phi():
    return param(0.0, unit='[s]/s^2', doc='Phi: bound of |phi| in s\'\' = phi + gamma w (0: not configured)', min=0.0)


def _gamma_m():
    return param(0.0, doc='Gamma_m: lower bound of the input gain gamma (0: not configured)', min=0.0)


def _gamma_M():
    return param(0.0, doc='Gamma_M: upper bound of the input gain gamma (0: not configured)', min=0.0)


# ---------------------------------------------------------------------------------------
# Twisting
# ---------------------------------------------------------------------------------------


class _ControlAndLastSample(SampledLaw):
    """The state of the twisting, prescribed and drift laws: the control ``u`` (integrated
    forms) and the previous sample ``y_prev`` (for the sampled increment of ``s``)."""

    internal_names = ('u', 'y_prev')

    def reset(self) -> None:
        self.u = 0.0
        self.y_prev = _NAN

    def internal(self) -> tuple[float, ...]:
        return (self.u, self.y_prev)


@dataclass(frozen=True)
class TwistingGains:
    """Gains of the twisting algorithm. Defaults: the seed's double-integrator example
    (§3.6.1: ``u0 = 2, V_M = 2, V_m = 0.8``), where ``u0`` is the control bound of eq. 3.40
    (``U_M`` here), not an initial condition."""

    V_M: float = param(2.0, unit='u (direct) or u/s', doc='V_M: amplitude while s s\' > 0 (moving away from s = 0)',
                       min=0.0, min_exclusive=True)
    V_m: float = param(0.8, unit='u (direct) or u/s', doc='V_m: amplitude while s s\' <= 0 (approaching s = 0)',
                       min=0.0, min_exclusive=True)
    U_M: float = param(2.0, unit='u', doc='U_M: integrated form, u\' = -u while |u| > U_M (the seed\'s u0)',
                       min=0.0, min_exclusive=True)
    twisting_form: str = param('direct', doc='direct: u = twisting relay (relative degree 2); integrated: '
                               'u\' = twisting relay, the law returns u (relative degree 1)', choices=_FORMS)
    Phi: float = _phi()
    Gamma_m: float = _gamma_m()
    Gamma_M: float = _gamma_M()
    s0: float = param(0.0, unit='s', doc='s0: bound of |s| in the operating region (0: not configured)', min=0.0)

    CONSTRAINTS = (
        Constraint('V_M > V_m (eq. 3.41)', lambda p: p['V_M'] > p['V_m']),
        Constraint('Gamma_m <= Gamma_M', _bounds_ordered),
        Constraint('integrated form: V_m > 4 Gamma_M / s0 (eq. 3.41)',
                   lambda p: p['twisting_form'] != 'integrated' or p['Gamma_M'] == 0 or p['s0'] == 0
                   or p['V_m'] > 4 * p['Gamma_M'] / p['s0'], hard=False),
        Constraint('V_m > Phi / Gamma_m (eq. 3.41)',
                   lambda p: p['Gamma_m'] == 0 or p['V_m'] > p['Phi'] / p['Gamma_m'], hard=False),
        Constraint('Gamma_m V_M - Phi > Gamma_M V_m + Phi (eq. 3.41)',
                   lambda p: p['Gamma_m'] == 0 or p['Gamma_M'] == 0
                   or p['Gamma_m'] * p['V_M'] - p['Phi'] > p['Gamma_M'] * p['V_m'] + p['Phi'], hard=False),
    )


class Twisting(_ControlAndLastSample):
    """Levant's twisting algorithm (§3.5.2, eq. 3.40; Levant 1993).

    Integrated form (relative degree 1, ``v = u'``, eq. 3.40)::

        u' = -u              if |u| > U_M
           = -V_M sign(s)    if s s' > 0,  |u| <= U_M
           = -V_m sign(s)    if s s' <= 0, |u| <= U_M

    Direct form (relative degree 2, the double-integrator example of §3.6.1)::

        u = -V_M sign(s) if s s' > 0 else -V_m sign(s)

    Sufficient conditions (eq. 3.41, with ``s'' = phi + gamma w``): ``V_M > V_m > 0`` (hard),
    and, advisory when the bounds are configured, ``V_m > Phi / Gamma_m``,
    ``Gamma_m V_M - Phi > Gamma_M V_m + Phi``, and for the integrated form
    ``V_m > 4 Gamma_M / s0`` (it belongs to the relative-degree-1 case with the ``|u| > U_M``
    branch; the direct form's conditions, Levant 2003, are the other two). The integrated form
    also needs ``U_M`` above the equivalent control ``sup|f/g|`` of ``s' = f + g u``; that
    bound is not a parameter here.

    ``sign(s')`` comes from ``dy``; when ``dy`` is NaN, from the sampled increment
    ``y[k] - y[k-1]`` (see the module docstring). Discretisation: explicit Euler (module
    docstring). Internal state: ``u`` (integrated form; 0 in the direct form) and ``y_prev``.

    Takeover: the integrated form sets ``u`` (exact). The direct form is memoryless, its
    output is one of ``-V_M sign(y)``, ``-V_m sign(y)``: it cannot return an arbitrary
    ``u_now``. With ``dy`` given the output is fixed by ``(y, dy)``; with ``dy`` NaN the
    takeover picks the branch nearest ``u_now`` for the next ``step(y)`` at the same sample by
    setting ``y_prev`` (to ``y`` for ``V_m``, to ``y (1 - 2^-40)`` for ``V_M``, an increment
    with the sign of ``y`` and no other effect).
    """

    name = 'twisting'
    Gains = TwistingGains
    schema = Schema.from_dataclass(TwistingGains, bound=GAIN_BOUND)
    internal_names = ('u', 'y_prev')
    needs_derivative = True

    # gains change between samples; a change of ``twisting_form`` to integrated starts from
    # the stored ``u``: take over to make it bumpless

    def takeover(self, u_now: float, y: float, dy: float = math.nan) -> None:
        """Integrated: ``u = u_now``. Direct: the nearest branch (see the class docstring)."""
        g = self.gains
        y = as_value(y) * 1.0
        self.y_prev = y
        if g.twisting_form == 'integrated':
            self.u = as_value(u_now)
        else:   # with dy NaN (no derivative given) the increment picks the branch
            u_m, u_big = -g.V_m * sign0(y), -g.V_M * sign0(y)
            big = (dy != dy) & (y != 0.0) & (abs(u_now - u_big) < abs(u_now - u_m))
            self.y_prev = where(big, y * (1.0 - _TINY), y)

    def step(self, y: float, dy: float = math.nan) -> float:
        g = self.gains
        prev = self.y_prev
        self.y_prev = y * 1.0
        dy = slope(dy, y, prev)   # where NaN: the sampled increment
        if g.twisting_form == 'direct':
            return relay(y * dy, y, g.V_M, g.V_m)
        u = self.u
        self.u = u + self.dt * bounded_rate(u, g.U_M, y * dy, y, g.V_M, g.V_m)
        return u if y.__class__ is float else per_run(u, y)


# ---------------------------------------------------------------------------------------
# Sub-optimal (Bartolini)
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SubOptimalGains:
    """Gains of Bartolini's sub-optimal algorithm."""

    alpha_star: float = param(0.5, doc='alpha*: gain factor while s lies between s_M/2 and s_M',
                              min=0.0, max=1.0, min_exclusive=True)
    V_M: float = param(3.0, unit='u (direct) or u/s', doc='V_M: control amplitude', min=0.0, min_exclusive=True)
    suboptimal_form: str = param('direct', doc='direct: the law\'s v is the control (relative degree 2); '
                                 'integrated: u\' = v, the law returns u (relative degree 1)', choices=_FORMS)
    Phi: float = _phi()
    Gamma_m: float = _gamma_m()
    Gamma_M: float = _gamma_M()

    CONSTRAINTS = (
        Constraint('Gamma_m <= Gamma_M', _bounds_ordered),
        Constraint('alpha_star < 3 Gamma_m / Gamma_M (eq. 3.43)',
                   lambda p: p['Gamma_m'] == 0 or p['Gamma_M'] == 0
                   or p['alpha_star'] < 3 * p['Gamma_m'] / p['Gamma_M'], hard=False),
        Constraint('V_M > max(Phi / (alpha_star Gamma_m), 4 Phi / (3 Gamma_m - alpha_star Gamma_M)) (eq. 3.43)',
                   lambda p: _suboptimal_gain_ok(p), hard=False),
    )


def _suboptimal_gain_ok(p) -> bool:
    if p['Gamma_m'] == 0 or p['Gamma_M'] == 0:
        return True
    margin = 3 * p['Gamma_m'] - p['alpha_star'] * p['Gamma_M']
    if margin <= 0:
        return False   # alpha_star too large for the gain spread: no V_M is sufficient
    return p['V_M'] > max(p['Phi'] / (p['alpha_star'] * p['Gamma_m']), 4 * p['Phi'] / margin)


class SubOptimal(SampledLaw):
    """Bartolini's sub-optimal 2-sliding algorithm (§3.5.2, eq. 3.42; Bartolini et al. 1997, 1998)::

        w     = -alpha V_M sign(s - s_M / 2)
        alpha = alpha*  if (s - s_M / 2)(s_M - s) > 0
              = 1       otherwise

    ``s_M`` is the last extremal value of ``s``. ``w`` is the control (direct form, relative
    degree 2) or ``v = u'`` (integrated form: ``u`` internal, explicit Euler, the law returns
    ``u``). Conditions (eq. 3.43): ``0 < alpha* <= 1`` and ``V_M > 0`` (hard); advisory when
    the bounds are configured: ``alpha* < 3 Gamma_m / Gamma_M`` and
    ``V_M > max(Phi / (alpha* Gamma_m), 4 Phi / (3 Gamma_m - alpha* Gamma_M))``.

    Peak detector on the samples (no ``s'`` needed): ``s_M = s(0)`` at the first sample; an
    extremum is detected at sample ``k - 1`` when the increment ``y[k] - y[k-1]`` has the
    opposite sign of the last nonzero increment, and then ``s_M = y[k-1]`` (one sample late;
    zero increments keep the direction). Internal state: ``u``, ``s_M``, ``y_prev`` and
    ``direction`` (sign of the last nonzero increment; 0 none yet).

    Without uncertainty (``s'' = w``, ``alpha* < 1``) the extremal values of ``s`` keep
    their sign and shrink by ``(1 - alpha*) / 2`` every half-cycle (each extremum of ``|s|``
    the detector records is followed, one sample later, by a marginally larger one).

    Takeover: the integrated form sets ``u`` (exact) and restarts the peak detector at ``y``
    (``s_M = y``, as at the start). The direct form's output is one of ``-V_M sign(y)`` or
    ``-alpha* V_M sign(y)`` (the values pushing ``s`` to 0): the takeover restarts the detector
    with ``s_M = y`` (gives ``-V_M sign(y)``) or ``s_M = 1.5 y`` (gives
    ``-alpha* V_M sign(y)``, as if ``s`` came from an extremum at ``1.5 y``), whichever is
    nearer ``u_now``; it cannot return other values.
    """

    name = 'suboptimal'
    Gains = SubOptimalGains
    schema = Schema.from_dataclass(SubOptimalGains, bound=GAIN_BOUND)
    internal_names = ('u', 's_M', 'y_prev', 'direction')
    needs_derivative = False   # the peak detector works on the samples

    # gains change between samples; a change of ``suboptimal_form`` to integrated starts
    # from the stored ``u``: take over to make it bumpless

    def reset(self) -> None:
        self.u = 0.0
        self.s_M = _NAN
        self.y_prev = _NAN
        self.direction = 0.0

    def internal(self) -> tuple[float, ...]:
        return (self.u, self.s_M, self.y_prev, self.direction)

    def takeover(self, u_now: float, y: float, dy: float = math.nan) -> None:
        """Integrated: ``u = u_now``; direct: the nearest output (see the class docstring)."""
        g = self.gains
        y = as_value(y) * 1.0
        self.y_prev = y
        self.direction = 0.0
        self.s_M = y
        if g.suboptimal_form == 'integrated':
            self.u = as_value(u_now)
        else:
            full, reduced = -g.V_M * sign0(y), -g.alpha_star * g.V_M * sign0(y)
            self.s_M = where((y != 0.0) & (abs(u_now - reduced) < abs(u_now - full)), 1.5 * y, y)

    def step(self, y: float, dy: float = math.nan) -> float:
        g = self.gains
        prev = self.y_prev
        self.y_prev = y = y * 1.0   # s_M may keep it too
        d = y - prev
        moved = (prev == prev) & (d != 0.0)   # y_prev NaN: the first sample, no increment
        sd = (d > 0.0) * 2.0 - 1.0            # +1 or -1
        turned = moved & (sd * self.direction < 0.0)   # against the last nonzero increment
        self.s_M = select(prev != prev, y, turned, prev, self.s_M)   # first sample: s_M = s(0)
        self.direction = where(moved, sd, self.direction)
        s_m = self.s_M
        e = y - 0.5 * s_m
        w = relay(e * (s_m - y), e, g.alpha_star, 1.0) * g.V_M   # -alpha V_M sign(e)
        if g.suboptimal_form == 'direct':
            return w
        u = self.u
        self.u = u + self.dt * w
        return u if y.__class__ is float else per_run(u, y)


# ---------------------------------------------------------------------------------------
# Prescribed law of convergence
# ---------------------------------------------------------------------------------------


class _IntegratingLaw(_ControlAndLastSample):
    """What the prescribed law and the drift algorithm share besides their state: the
    integrated control ``u`` is the output, so a takeover sets it."""

    def takeover(self, u_now: float, y: float, dy: float = math.nan) -> None:
        """Set ``u`` so that the next output is ``u_now``."""
        self.u = as_value(u_now)
        self.y_prev = as_value(y) * 1.0


@dataclass(frozen=True)
class PrescribedGains:
    """Gains of the algorithm with a prescribed law of convergence."""

    alpha: float = param(2.0, unit='u/s', doc='alpha: rate of u while |u| <= U_M', min=0.0, min_exclusive=True)
    lam: float = param(1.0, unit='s^(1/2)/s', doc='lambda of the guiding function g(s) = -lambda |s|^(1/2) sign(s)',
                       min=0.0, min_exclusive=True)
    U_M: float = param(1.0, unit='u', doc='U_M: u\' = -u while |u| > U_M (the seed normalises it to 1)',
                       min=0.0, min_exclusive=True)
    Phi: float = _phi()
    Gamma_m: float = _gamma_m()

    CONSTRAINTS = (
        Constraint('alpha Gamma_m - Phi > lam^2 / 2 (s\'\' along s\' = g(s) is lam^2/2 sign(s))',
                   lambda p: p['Gamma_m'] == 0 or p['alpha'] * p['Gamma_m'] - p['Phi'] > p['lam'] ** 2 / 2,
                   hard=False),
    )


class PrescribedLaw(_IntegratingLaw):
    """Algorithm with a prescribed law of convergence (§3.5.2, eq. 3.44; Emel'yanov et al.)::

        u' = -u                       if |u| > U_M
           = -alpha sign(s' - g(s))   otherwise,     g(s) = -lambda |s|^(1/2) sign(s)

    Integrated form for a relative-degree-1 plant ``s' = f + g u``: ``u`` is internal and the
    law returns it (explicit Euler, module docstring). The trajectory is steered onto the
    guiding curve ``s' = g(s)``, on which ``s`` vanishes in the finite time
    ``2 |s|^(1/2) / lambda``. Keeping it there needs ``|s''| = lambda^2 / 2``, hence the
    advisory ``alpha Gamma_m - Phi > lambda^2 / 2`` (when ``Gamma_m`` is configured), with
    ``s'' = phi + gamma u'``. ``U_M`` must exceed the equivalent control ``sup|f/g|``.

    ``s'`` is ``dy``; when ``dy`` is NaN the difference quotient ``(y[k] - y[k-1]) / Ts`` (0 at
    the first sample). Internal state: ``u`` and ``y_prev``. Takeover sets ``u`` (exact).
    """

    name = 'prescribed'
    Gains = PrescribedGains
    schema = Schema.from_dataclass(PrescribedGains, bound=GAIN_BOUND)
    needs_derivative = True

    def step(self, y: float, dy: float = math.nan) -> float:
        g = self.gains
        prev = self.y_prev
        self.y_prev = y * 1.0
        dy = slope(dy, y, prev, self.dt)   # where NaN: the difference quotient
        e = dy + g.lam * ssqrt(y)          # s' - g(s)
        u = self.u
        self.u = u + self.dt * bounded_rate(u, g.U_M, e, e, g.alpha, g.alpha)   # -alpha sign(e) within U_M
        return u if y.__class__ is float else per_run(u, y)


# ---------------------------------------------------------------------------------------
# Drift algorithm
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DriftGains:
    """Gains of the drift algorithm."""

    V_M: float = param(2.0, unit='u/s', doc='V_M: rate while s ds > 0 (moving away from s = 0)',
                       min=0.0, min_exclusive=True)
    V_m: float = param(0.8, unit='u/s', doc='V_m: rate while s ds <= 0 (approaching s = 0)',
                       min=0.0, min_exclusive=True)
    U_M: float = param(1.0, unit='u', doc='U_M: u\' = -u while |u| > U_M (the seed normalises it to 1)',
                       min=0.0, min_exclusive=True)

    CONSTRAINTS = (
        Constraint('V_M > V_m', lambda p: p['V_M'] > p['V_m']),
    )


class DriftAlgorithm(_IntegratingLaw):
    """Emel'yanov, Korovin and Levantovsky's drift algorithm (§3.5.2, eq. 3.45)::

        ds = s(t_k) - s(t_{k-1})
        u' = -u                 if |u| > U_M
           = -V_m sign(ds)      if s ds <= 0, |u| <= U_M
           = -V_M sign(ds)      if s ds > 0,  |u| <= U_M

    for a relative-degree-1 plant ``s' = f + g u`` (``u`` internal, explicit Euler, the law
    returns it). The law steers ``s'`` to a chattering neighbourhood of 0 whose mean points
    to ``s = 0`` (``V_M > V_m``: pushing back when moving away is stronger than braking when
    approaching), so ``s`` drifts to 0 without overshoot. **It is meaningful only with a
    sampling delay**: with ideal (infinitely fast) switching ``s'`` is held at 0 wherever
    ``s`` is, and the algorithm ceases to converge (§3.5.2); the drift speed scales with the
    sample time. With ``sign(0) = 0`` an exactly steady ``s`` (``ds = 0``) is an equilibrium
    wherever it is: the law needs motion (a disturbance, a set-point change) to start
    drifting. The seed and spec give no sufficient conditions; only ``V_M > V_m`` is
    enforced. ``U_M`` must exceed the equivalent control ``sup|f/g|``.

    Internal state: ``u`` and ``y_prev`` (the first increment is 0). Takeover sets ``u``
    (exact) and ``y_prev = y``.
    """

    name = 'drift'
    Gains = DriftGains
    schema = Schema.from_dataclass(DriftGains, bound=GAIN_BOUND)
    needs_derivative = False   # the sampled increment is part of the algorithm

    def step(self, y: float, dy: float = math.nan) -> float:
        g = self.gains
        prev = self.y_prev
        self.y_prev = y * 1.0
        d = increment(y, prev)
        u = self.u
        self.u = u + self.dt * bounded_rate(u, g.U_M, y * d, d, g.V_M, g.V_m)
        return u if y.__class__ is float else per_run(u, y)
