"""Sliding mode on the air-fuel ratio, dynamic sliding mode on speed and pressure (Khan 2003, §4.6.3).

``algorithm = mvem_dsm``, for the mean value engine :class:`plant_sim.mvem.MeanValueEngine`,
three channels in the order of its inputs: fuel (tracking ``lam``), spark (``n``) and
throttle (``p``). Each channel's surface must be its tracking error ``x_i - x_id`` (``e``, or
``e - 0.1*sin(t)`` for a demand given as an expression of ``t``).

Why one law for three channels. The thesis's controller (eq. 4.30-4.37) is not three scalar
laws: the speed channel's reaching law needs the time derivative of its canonical-form terms
along the whole state, so it needs the pressure channel's input, and all channels need the
plant's state, not only their sliding variable. The law is therefore one object shared by its
channels (:meth:`MvemSlidingMode.channel`); the controller gives it the measured outputs once
per step (:meth:`MvemSlidingMode.observe`, the controller's only hook for it) and then steps
each channel as any other law. The model is :class:`plant_sim.mvem.MeanValueEngine` with its
default parameters (nothing of the plant is written again here); the unknown load torque and
any difference between the plant's parameters and these are disturbances to the law.

Channels, with the decoupled reaching law ``s_i' = -K_i s_i - k0_i sign(s_i)`` (eq. 4.33):

- **AFR, standard SMC** (eq. 4.30, ``s1 = e1 = lam - lam_d``). The measured ``lam`` is the
  sensor's lag of the in-cylinder ratio, ``lam' = (lam_c - lam) / tau_lam`` (see
  :mod:`plant_sim.mvem`: relative degree 1 here where the seed's algebraic ratio has
  relative degree 0 and eq. 4.35 integrates the fuel). The reaching law gives the wanted
  ``lam_c = lam + tau_lam (lam_d' - K1 s1 - k01 sign(s1))``, and the fuel follows from the
  film state: ``m_fi = (m_ap / (14.67 lam_c) - m_ff) / (1 - X)``. A direct (not integrated)
  command: the injector takes a switching input. With ``K1 = 1 / tau_lam`` the measured
  ``lam`` enters only through the sign, so measurement noise moves ``lam_c`` by at most
  ``tau_lam k01``.
- **Speed and pressure, dynamic sliding mode** (eq. 4.31-4.32, 4.36-4.37). In the canonical
  form ``n' = f_n + g_n v2`` with ``v2 = eta_is`` (the spark efficiency) and
  ``p' = f_p + g_p v3`` with ``v3 = beta1 = 1 - cos(alpha - alpha0)``
  (:meth:`~plant_sim.mvem.MeanValueEngine.terms`; the speed terms are taken at the fuel that
  gives ``lam_d``, the decoupling that the faster AFR channel provides). The surfaces
  ``s_i = a_i e_i + e_i'`` with ``e_i' = f_i + g_i v_i - x_id'`` depend on the input, and
  ``s_i' = -K s_i - k0 sign(s_i)`` gives the input's rate::

      v_i' = (-K s_i - k0 sign(s_i) - a_i e_i' - (grad f_i + v_i grad g_i) . (n', p') + x_id'') / g_i

  integrated with explicit Euler over ``dt``: ``v_i`` is smooth, the switching is in
  ``v_i'`` (chattering-free, §3.4). The gradients are central differences of the model's
  terms (step 1e-6); ``x_id'`` and ``x_id''`` are backward differences of the demand
  ``x_id = x_i - e_i`` over the last samples, so demands must be smooth (a step makes a
  one-sample spike of ``v_i'``; outputs with measurement noise must not be tracked here).
  ``v2`` is kept within the spark efficiencies of 60 deg to MBT (``<= 1``: the spark can only
  take torque away from MBT) and ``v3`` within the throttle's range, the integrators held at
  the limit (anti-windup by clamping). Sampled, the sign term makes ``v_i`` alternate by
  ``k0 dt / g_i`` per sample (0.18 deg of spark at the seed's gains: the slope of
  ``theta(v2)`` is about 33 deg per unit efficiency); ``discretisation = implicit`` replaces
  ``sign(s)`` by ``sat(s / (k0 dt))``, the implicit Euler solution of the sign term (as in
  :mod:`hosm_ros.control.dynamic_sliding`), which ends that alternation. The commands are the physical angles,
  ``theta = theta_mbt + w sqrt(-2 ln v2)`` and ``alpha = alpha0 + acos(1 - v3)``.

On ``s_i = 0`` the error obeys ``e_i' = -a_i e_i`` with the model's ``e_i'``; an unknown load
``P_d`` makes the true rate ``P_d / (c I n)`` lower, so the speed settles ``P_d / (c I n a2)``
below its demand: the thesis's DSM needs the model (§4.6, Conclusions) and does not reject
what is not in it.
The same holds for a wrong model: with a manifold 10 % hotter than the model's the
pressure settles about 25 mbar off, and the AFR channel, which computes the fuel from the
model's air flow, can correct a wanted-ratio error of at most ``tau_lam k0`` (0.01 with the
scenario's ``k0 = 0.2``): the ratio stays 9 % lean unless ``k0`` is raised (3 holds it; see
``test/unit/test_mvem_control.py``).

Defaults: the seed's ``a2 = a3 = 29, K = 225, k0 = 5`` (§4.6.4); for the AFR channel give
``K = 1 / tau_lam = 20`` and a small ``k0`` (the scenario uses 0.2).

Internal state per channel ``v``: the fuel command (kg/s), ``v2`` and ``v3``. With no
``initial_command`` the DSM states start at the equilibrium inputs of the first measured
state; ``takeover`` makes the next command exactly the one given.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hosm_ros.control.law import GAIN_BOUND, SampledLaw
from plant_sim.arrays import Value, as_value, is_batch
from plant_sim.mvem import SPARK_MAX, STOICHIOMETRIC_AFR, THROTTLE_MAX, MeanValueEngine
from plant_sim.schema import Schema, param

#: The outputs of the mvem plant the law reads.
NEEDED = ('m_ff', 'n', 'p', 'lam')
#: Step of the central differences of the canonical-form terms.
_H = 1e-6


@dataclass(frozen=True)
class MvemGains:
    """Per-channel gains of eq. (4.30-4.33); defaults from §4.6.4."""

    a: float = param(29.0, unit='1/s', doc="a_i of s_i = a_i e_i + e_i' (speed and pressure; unused for AFR)",
                     min=0.0, min_exclusive=True)
    K: float = param(225.0, unit='1/s', doc="K_i of s_i' = -K_i s_i - k0_i sign(s_i)", min=0.0, min_exclusive=True)
    k0: float = param(5.0, unit='s_i/s', doc="k0_i of s_i' = -K_i s_i - k0_i sign(s_i)", min=0.0)
    discretisation: str = param('explicit', doc='explicit: sign(s[k]); implicit: sat(s[k] / (k0 dt)), the sign '
                                'term solved implicitly (Acary & Brogliato 2010), no switching once |s| <= k0 dt',
                                choices=('explicit', 'implicit'))


def _switch(s: Value, gains: MvemGains, dt: float) -> Value:
    """``sign(s)``, or with ``discretisation = implicit`` ``sat(s / (k0 dt))`` (where ``k0 > 0``;
    ``s`` and ``k0`` per run in a batch)."""
    if not is_batch(s) and not is_batch(gains.k0):
        if gains.discretisation == 'implicit' and gains.k0 > 0.0:
            x = s / (gains.k0 * dt)
            return x if -1.0 < x < 1.0 else (1.0 if x > 0.0 else -1.0)
        return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    signs = np.where(s > 0.0, 1.0, np.where(s < 0.0, -1.0, 0.0))
    if gains.discretisation != 'implicit':
        return signs
    with np.errstate(all='ignore'):      # k0 = 0 in some run: the sign there
        x = s / (gains.k0 * dt)
    return np.where(gains.k0 > 0.0, np.where(abs(x) < 1.0, x, np.where(x > 0.0, 1.0, -1.0)), signs)


def _clip(x: Value, lower: Value, upper: Value) -> Value:
    """``min(max(x, lower), upper)``, per run in a batch (NaN stays NaN either way)."""
    if is_batch(x) or is_batch(lower) or is_batch(upper):
        return np.minimum(np.maximum(x, lower), upper)
    return min(max(x, lower), upper)


class _Core:
    """The state the three channels share: the measured state, the inputs, the demands."""

    def __init__(self, dt: float):
        self.dt = dt
        self.model = MeanValueEngine()
        self.index: dict[str, int] | None = None
        self.names: tuple[str, ...] = ()
        self.x = (0.0, 0.0, 0.0, 1.0)        # m_ff, n, p, lam as measured
        self.v: list[float | None] = [None, None, None]
        self.pending: list[float | None] = [None, None, None]
        self.demand: list[list[float]] = [[], [], []]
        self.lam_d = 1.0
        self.channels = 1                    # views made on this core (channel 0 makes it)

    def reset(self, i: int) -> None:
        self.v[i] = None
        self.pending[i] = None
        self.demand[i] = []

    def observe(self, y: Sequence[float], names: Sequence[str]) -> None:
        if self.channels != 3:
            msg = (f'mvem_dsm needs three channels, fuel -> lam, spark -> n, throttle -> p, '
                   f'not {self.channels}: set tracked_outputs to [lam, n, p]')
            raise ValueError(msg)
        names = tuple(names)
        if names != self.names:
            missing = [n for n in NEEDED if n not in names]
            if missing:
                msg = f'mvem_dsm needs the outputs {", ".join(NEEDED)} of the mvem plant; missing {", ".join(missing)}'
                raise ValueError(msg)
            self.names, self.index = names, {n: names.index(n) for n in NEEDED}
        self.x = tuple(as_value(y[self.index[n]]) for n in NEEDED)   # floats, or (B,) each in a batch

    def _derivatives(self, i: int, value: float) -> tuple[float, float]:
        """Backward differences of channel ``i``'s demand: first and second derivative."""
        history = self.demand[i]
        history.append(value)
        del history[:-3]
        dt = self.dt
        if len(history) < 2:
            return 0.0, 0.0
        first = (history[-1] - history[-2]) / dt
        if len(history) < 3:
            return first, 0.0
        return first, (history[-1] - 2.0 * history[-2] + history[-3]) / (dt * dt)

    def _terms(self, n: float, p: float) -> tuple[float, float, float, float]:
        return self.model.terms(n, p, self.lam_d)

    def _equilibrium(self, i: int) -> float:
        _, n, p, _ = self.x
        f_n, g_n, f_p, g_p = self._terms(n, p)
        return -f_n / g_n if i == 1 else -f_p / g_p

    def _limits(self, i: int) -> tuple[float, float]:
        _, n, p, _ = self.x
        model = self.model
        if i == 1:
            return model.spark_efficiency(SPARK_MAX, model.mbt_spark(n, p)), 1.0
        return 0.0, model.beta1(THROTTLE_MAX)

    def _virtual(self, i: int) -> float:
        """Channel ``i``'s virtual input, from a takeover, the last step, or the equilibrium."""
        _, n, p, _ = self.x
        model = self.model
        if self.pending[i] is not None:
            u = self.pending[i]
            v = model.spark_efficiency(u, model.mbt_spark(n, p)) if i == 1 else model.beta1(u)
        elif self.v[i] is None:
            v = self._equilibrium(i)
        else:
            v = self.v[i]
        lo, hi = self._limits(i)
        return _clip(v, lo, hi)

    def fuel(self, s: float, gains: MvemGains) -> float:
        m_ff, n, p, lam = self.x
        model = self.model
        self.lam_d = lam - s
        d1, _ = self._derivatives(0, self.lam_d)
        if self.pending[0] is not None:
            u, self.pending[0] = self.pending[0], None
            self.v[0] = u
            return u
        tau = model.params.sensor_time_constant
        lam_c = lam + tau * (d1 - gains.K * s - gains.k0 * _switch(s, gains, self.dt))
        lam_c = np.maximum(lam_c, 0.1) if is_batch(lam_c) else max(lam_c, 0.1)
        fuel = (model.air_flow(n, p) / (STOICHIOMETRIC_AFR * lam_c) - m_ff) / (1.0 - model.params.film_fraction)
        lower, upper = model.input_limits()
        self.v[0] = _clip(fuel, float(lower[0]), float(upper[0]))
        return self.v[0]

    def dynamic(self, i: int, e: float, gains: MvemGains) -> float:
        """Channel 1 (speed, spark) or 2 (pressure, throttle): the command, then ``v_i`` advanced."""
        _, n, p, _ = self.x
        model = self.model
        d1, d2 = self._derivatives(i, self.x[i] - e)
        exact = self.pending[i]
        v = self._virtual(i)
        self.pending[i] = None
        other = self._virtual(3 - i) if self.v[3 - i] is None else self.v[3 - i]
        v2, v3 = (v, other) if i == 1 else (other, v)
        f_n, g_n, f_p, g_p = self._terms(n, p)
        rates = (f_n + g_n * v2, f_p + g_p * v3)                      # n', p' of the model
        plus_n, minus_n = self._terms(n + _H, p), self._terms(n - _H, p)
        plus_p, minus_p = self._terms(n, p + _H), self._terms(n, p - _H)
        f, g = (0, 1) if i == 1 else (2, 3)
        grad_f = ((plus_n[f] - minus_n[f]) / (2 * _H), (plus_p[f] - minus_p[f]) / (2 * _H))
        grad_g = ((plus_n[g] - minus_n[g]) / (2 * _H), (plus_p[g] - minus_p[g]) / (2 * _H))
        fi, gi = (f_n, g_n) if i == 1 else (f_p, g_p)
        de = fi + gi * v - d1
        s = gains.a * e + de
        drift = sum((gf + v * gg) * r for gf, gg, r in zip(grad_f, grad_g, rates))
        rate = (-gains.K * s - gains.k0 * _switch(s, gains, self.dt) - gains.a * de - drift + d2) / gi
        lo, hi = self._limits(i)
        self.v[i] = _clip(v + self.dt * rate, lo, hi)
        if exact is not None:
            return exact
        theta_mbt = model.mbt_spark(n, p)
        return model.spark_for_efficiency(v, theta_mbt) if i == 1 else model.throttle_for_beta1(v)


class MvemSlidingMode(SampledLaw):
    """One channel of the MVEM controller (module docstring); channels share one core."""

    name = 'mvem_dsm'
    Gains = MvemGains
    schema = Schema.from_dataclass(MvemGains, bound=GAIN_BOUND)
    internal_names = ('v',)
    needs_derivative = False

    def __init__(self, gains: MvemGains | None = None, dt: float = 1e-3, core: _Core | None = None, index: int = 0):
        if not dt > 0:
            msg = f'sample time must be > 0, got {dt}'
            raise ValueError(msg)
        if index not in (0, 1, 2):
            msg = f'mvem_dsm has three channels (fuel, spark, throttle), not a channel {index}'
            raise ValueError(msg)
        self._core = core or _Core(float(dt))
        self.index = index
        super().__init__(gains, dt)

    def channel(self, index: int) -> MvemSlidingMode:
        """Channel ``index`` (0 fuel, 1 spark, 2 throttle) on the same core."""
        view = MvemSlidingMode(self.gains, self.dt, self._core, index)
        self._core.channels = max(self._core.channels, index + 1)
        return view

    def observe(self, t: float, y: Sequence[float], output_names: Sequence[str]) -> None:
        """The plant's measured outputs at this step, before any channel steps."""
        self._core.observe(y, output_names)

    def reset(self) -> None:
        self._core.reset(self.index)

    def internal(self) -> tuple[float, ...]:
        v = self._core.v[self.index]
        return (math.nan if v is None else v,)

    def takeover(self, u_now: float, y: float, dy: float = math.nan) -> None:
        """The next command of this channel is ``u_now``; the virtual input continues from it."""
        self._core.pending[self.index] = as_value(u_now)

    def step(self, y: float, dy: float = math.nan) -> float:
        if self.index == 0:
            return self._core.fuel(y, self.gains)
        return self._core.dynamic(self.index, y, self.gains)
