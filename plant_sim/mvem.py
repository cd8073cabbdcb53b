"""Hendricks' three-state mean value engine model (MVEM) of a spark-ignition engine.

Source of the structure: M. K. Khan (2003), §4.6.1-4.6.2 (eq. 4.17-4.26), after E. Hendricks
and S. C. Sorenson, "Mean value modelling of spark ignition engines", SAE 900616 (1990) and
E. Hendricks, A. Chevalier, M. Jensen, S. C. Sorenson, D. Trumpy and J. Asik, "Modelling of
the intake manifold filling dynamics", SAE 960037 (1996). Units as in the seed: fuel flows in
kg/s, crank speed ``n`` in krpm, manifold pressure ``p`` in bar, powers in kW, angles in deg::

    fuel film     m_ff' = (-m_ff + X m_fi) / Tf                                  (4.17)
                  m_fv  = (1 - X) m_fi,   m_f = m_ff + m_fv                      (4.18-4.19)
    air-fuel      lam_c = m_ap / (L_th m_f),   L_th = 14.67                      (4.20)
    crank         n' = (Hu eta_i m_f - P_l - P_b - P_d) / (c I n),  c = 1000 (pi/30)^2   (4.21)
                  P_l = n (k1 + k2 n + k3 n^2) + n (-k4 + k5 n) p                (4.22)
                  P_b = kb n^3,   P_d = T_d (pi/30) n   (unknown load torque T_d, N m)  (4.23)
                  eta_i = eta_in(n) eta_ip(p) eta_il(lam) eta_is(theta)          (4.24)
                  eta_in = k6 (1 - k7 n^-0.36),  eta_ip = k8 + k9 p - k10 p^2,
                  eta_il = -k11 + k12 lam - k13 lam^2
                  theta_mbt = min(k14 p + k15 + n47, k16 p + k17 + n47, 45),  n47 = 4.7 min(n, 4.8)
    manifold      p' = 1e-5 R Ti / Vi (m_at - m_ap)
                  m_ap = 1e5 Vd / (120 R Ti) (k18 p + k19) 1000 n    (speed-density; n in krpm)
                  m_at = k20 beta1(alpha) beta2(p / pa),  k20 = m_at1 pa / sqrt(Ta)
                  beta1 = 1 - cos(alpha - alpha0),
                  beta2 = sqrt(pr^p1 - pr^p2) / pn for pc <= pr < 1, 1 below pc, 0 from 1
    lambda sensor lam' = (lam_c - lam) / tau_lam

``c I n n'`` is the rate of the crank's kinetic energy ``I w w'`` in kW with ``w = 1000 (pi/30) n``
rad/s, which gives the seed's eq. (4.21) in krpm.

Two departures from the seed, both choices:

- **Spark efficiency.** The OCR gives ``eta_is = exp(-theta^2 / (2 theta_mbt^2))``, which is
  largest at ``theta = 0``, not at the maximum brake torque timing its name refers to. Here
  ``eta_is = exp(-(theta - theta_mbt)^2 / (2 w^2))`` with a width ``w = spark_width``: 1 at
  MBT, lower either side. The seed's spark advance (20-40 deg, Fig. 4.19) lies above its MBT
  timing (10-18 deg, Fig. 4.21), so the controller uses the advanced side,
  ``theta = theta_mbt + w sqrt(-2 ln eta_is)`` (:func:`spark_for_efficiency`).
- **Lambda sensor.** In the seed the air-fuel ratio is an algebraic function of the state and
  of the injected fuel (relative degree 0, eq. 4.20). A plant model here has outputs ``h(x)``
  only, so the measured ratio ``lam`` is the exhaust sensor's, a first-order lag of the
  in-cylinder ``lam_c`` with ``tau_lam`` (a state). The in-cylinder ratio stays available as
  :meth:`MeanValueEngine.cylinder_lambda`.

Constants. The search for SAE 900616 and SAE 960037 in the sources this work could reach
(stored documentation, web pages and code) did not return their tables, so **no value below
was checked against the papers**. Where a number is named "recalled" it is the value as the
author remembers it being quoted from Hendricks & Sorenson (1990) for their 1.1 l engine;
every other value is a choice, made physically consistent as stated. All are parameters.

- Displacement ``Vd = 1.275e-3 m^3``: the 1275 cc British Leyland engine of §4.6.4.
- ``Hu = 43000 kJ/kg`` (lower heating value of gasoline), ``R = 287 J/(kg K)``,
  ``L_th = 14.67`` (§4.6.1), ``pa = 1.013 bar``, ``Ta = 298 K``.
- ``k6 = 0.558, k7 = 0.392`` (recalled; the exponent -0.36 is the seed's), ``k8, k9, k10 =
  0.9301, 0.2154, 0.1657`` and ``k11, k12, k13 = 1.299, 3.599, 1.332`` (recalled): indicated
  efficiency 0.369 at 1.5 krpm, ``eta_ip(0.9) = 0.99``, ``eta_il(1) = 0.968``.
- Losses ``k1 ... k5`` (chosen): friction from Heywood's SI-engine correlation
  ``fmep = 0.97 + 0.15 n + 0.05 n^2`` bar (n in krpm; *Internal Combustion Engine
  Fundamentals*, 1988, §13.6) and the ideal pumping work ``(pa - p) Vd n / 120``. With
  ``q = 1e5 Vd 1000 / 120 / 1000 = 1.0625 kW/(krpm bar)``: ``k1 = q (0.97 + pa) = 2.1069``,
  ``k2 = 0.15 q``, ``k3 = 0.05 q``, ``k4 = q``, ``k5 = 0``. 2.26 kW of losses at 1.5 krpm,
  0.9 bar.
- ``k14 ... k17`` (chosen): ``theta_mbt = min(-15 p + 22, -30 p + 36) + n47`` deg, 15.6 deg at
  1.5 krpm and 0.9 bar, within the seed's 10-18 deg of Fig. 4.21 over its operating range.
- ``k18 = 0.95, k19 = -0.07 bar`` (chosen): volumetric efficiency ``(k18 p + k19) / p`` of
  0.87 at 0.9 bar.
- ``beta2``: the seed names ``pc`` and an exponent without values (its OCR is garbled
  there); the form and the constants ``p1 = 0.4404, p2 = 2.3143, pn = 0.7404, pc = 0.4125``
  are Hendricks' (SAE 960037), as quoted by an open-source Python MVEM (the ``engine_lab``
  package's Hirth 3203 model, ``params.py``, class ``Throttle``, "formula (4)"); with them
  ``beta2`` is continuous at ``pc`` (1.00005) and 0 at ``pr = 1``. The seed's ``beta1 =
  1 - cos(alpha - alpha0)`` is kept (that source's ``1 - a1 cos(alpha) + a2 cos^2(alpha)``,
  ``a1 = 1.4073, a2 = 0.4087``, is not used).
- ``k20`` through ``m_at1 = 2.5407 kg K^0.5/(s bar)`` (chosen): the seed's initial throttle
  of 35 deg (the controller state of §4.6.4) then holds its operating point 1.5 krpm, 0.9
  bar. ``alpha0 = 1.5 deg`` (closed throttle, chosen).
- Fuel film ``X = 0.3``, ``Tf = 0.25 s`` (chosen, constants; Hendricks' film parameters vary
  with load and temperature around these orders).
- ``Vi = 1.0e-3 m^3`` intake manifold, ``Ti = 300 K`` (chosen): manifold time constant about
  0.07 s at 1.5 krpm.
- ``I = 0.5 kg m^2`` engine with flywheel and load, load ``kb = 2.4 kW/krpm^3`` (chosen): at
  1.5 krpm and 0.9 bar the engine then runs at a spark efficiency of 0.69 (about 17 deg beyond
  MBT, like the seed's Fig. 4.19), and the seed's demand ``n_d = 1.5 + 0.1 sin t + 0.05 cos
  1.5t``, ``p_d = 0.9 + 0.06 sin 1.5t`` needs between 0.55 and 0.86 at equilibrium, which
  leaves authority both ways for the accelerations and a 5 N m load.
- ``spark_width = 20 deg`` (chosen): 12 % torque loss 10 deg from MBT.
- ``tau_lam = 0.05 s`` (chosen): a heated exhaust-gas oxygen sensor's order of response.

The seed's initial state ``(1.2e-3, 1.55, 0.9)`` and fuel command ``2.1e-3 kg/s`` are not an
equilibrium of a 1275 cc engine: at 1.55 krpm and 0.9 bar it pumps about 15 g/s of air, which
needs 1.0 g/s of fuel for ``lam = 1``. The default initial state is therefore the equilibrium
at 1.55 krpm and 0.9 bar with ``lam = 1`` (:meth:`MeanValueEngine.steady_state`).

Recommended control period ``dt = 1e-3 s``, RK4 ``substeps = 1``: the fastest eigenvalue is
the manifold's, -64 1/s at 1.5 krpm and 0.9 bar (the sensor's -20, the film's -4, the crank's -1.1).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from plant_sim.arrays import Value, is_batch
from plant_sim.batch import Batch, SingleRun, ops
from plant_sim.model import FloatArray, Model
from plant_sim.schema import Constraint, param

#: Stoichiometric air-fuel ratio of gasoline (Khan 2003, §4.6.1).
STOICHIOMETRIC_AFR = 14.67
#: ``c`` of the crank equation: kW per (kg m^2 krpm krpm/s), ``1000 (pi/30)^2``.
CRANK_FACTOR = 1000.0 * (math.pi / 30.0) ** 2
#: Largest MBT spark timing (deg), eq. (4.24).
MBT_CAP = 45.0
#: Widest throttle angle (deg).
THROTTLE_MAX = 90.0
#: Spark advance range (deg before top dead centre) of the actuator.
SPARK_MIN, SPARK_MAX = 0.0, 60.0
#: Largest injected fuel flow (kg/s): four injectors of about 3 g/s each.
FUEL_MAX = 0.012
#: Degrees to radians and back, the factors of ``math.radians`` and ``math.degrees`` (bit-identical).
_RADIANS, _DEGREES = math.pi / 180.0, 180.0 / math.pi


@dataclass(frozen=True)
class MvemParams:
    """Constants of the mean value engine model; sources and choices in the module docstring."""

    k1: float = param(2.1069, unit='kW/krpm', doc='loss power n (k1 + k2 n + k3 n^2): friction and pumping at p = 0')
    k2: float = param(0.159375, unit='kW/krpm^2', doc='loss power k2')
    k3: float = param(0.053125, unit='kW/krpm^3', doc='loss power k3')
    k4: float = param(1.0625, unit='kW/(krpm bar)', doc='loss power n (-k4 + k5 n) p: pumping relief by p')
    k5: float = param(0.0, unit='kW/(krpm^2 bar)', doc='loss power k5')
    k6: float = param(0.558, doc='eta_in = k6 (1 - k7 n^-0.36)', min=0.0, min_exclusive=True, max=1.0)
    k7: float = param(0.392, doc='eta_in speed term k7', min=0.0)
    k8: float = param(0.9301, doc='eta_ip = k8 + k9 p - k10 p^2')
    k9: float = param(0.2154, unit='1/bar', doc='eta_ip k9')
    k10: float = param(0.1657, unit='1/bar^2', doc='eta_ip k10')
    k11: float = param(1.299, doc='eta_il = -k11 + k12 lam - k13 lam^2')
    k12: float = param(3.599, doc='eta_il k12')
    k13: float = param(1.332, doc='eta_il k13')
    k14: float = param(-15.0, unit='deg/bar', doc='theta_mbt first line: k14 p + k15 + n47')
    k15: float = param(22.0, unit='deg', doc='theta_mbt first line k15')
    k16: float = param(-30.0, unit='deg/bar', doc='theta_mbt second line: k16 p + k17 + n47')
    k17: float = param(36.0, unit='deg', doc='theta_mbt second line k17')
    k18: float = param(0.95, doc='speed-density k18 p + k19 (volumetric efficiency times p)',
                       min=0.0, min_exclusive=True)
    k19: float = param(-0.07, unit='bar', doc='speed-density k19')
    displacement: float = param(1.275e-3, unit='m^3', doc='displacement Vd (1275 cc, §4.6.4)',
                                min=0.0, min_exclusive=True)
    manifold_volume: float = param(1.0e-3, unit='m^3', doc='intake manifold volume Vi', min=0.0, min_exclusive=True)
    manifold_temperature: float = param(300.0, unit='K', doc='intake manifold temperature Ti',
                                        min=0.0, min_exclusive=True)
    gas_constant: float = param(287.0, unit='J/(kg K)', doc='gas constant of air R', min=0.0, min_exclusive=True)
    ambient_pressure: float = param(1.013, unit='bar', doc='pa upstream of the throttle', min=0.0, min_exclusive=True)
    ambient_temperature: float = param(298.0, unit='K', doc='Ta upstream of the throttle', min=0.0, min_exclusive=True)
    throttle_flow_constant: float = param(2.5407, unit='kg K^0.5/(s bar)', doc='m_at1; k20 = m_at1 pa / sqrt(Ta)',
                                          min=0.0, min_exclusive=True)
    closed_throttle: float = param(1.5, unit='deg', doc='closed throttle angle alpha0', min=0.0, max=30.0)
    critical_pressure_ratio: float = param(0.4125, doc='pc of beta2 (Hendricks)', min=0.0, max=1.0,
                                           min_exclusive=True)
    beta2_p1: float = param(0.4404, doc='p1 of beta2 = sqrt(pr^p1 - pr^p2) / pn (Hendricks)', min=0.0)
    beta2_p2: float = param(2.3143, doc='p2 of beta2 (Hendricks)', min=0.0)
    beta2_pn: float = param(0.7404, doc='pn of beta2 (Hendricks)', min=0.0, min_exclusive=True)
    film_fraction: float = param(0.3, doc='X: fraction of the injected fuel deposited as film', min=0.0, max=1.0)
    film_time_constant: float = param(0.25, unit='s', doc='Tf: fuel film evaporation time constant',
                                      min=0.0, min_exclusive=True)
    heating_value: float = param(43000.0, unit='kJ/kg', doc='Hu: fuel lower heating value', min=0.0, min_exclusive=True)
    inertia: float = param(0.5, unit='kg m^2', doc='I: engine and load inertia', min=0.0, min_exclusive=True)
    load_coefficient: float = param(2.4, unit='kW/krpm^3', doc='kb of the load power P_b = kb n^3', min=0.0)
    spark_width: float = param(20.0, unit='deg', doc='w of eta_is = exp(-(theta - theta_mbt)^2 / (2 w^2))',
                               min=0.0, min_exclusive=True)
    sensor_time_constant: float = param(0.05, unit='s', doc='tau_lam of the exhaust lambda sensor',
                                        min=0.0, min_exclusive=True)
    stall_speed: float = param(0.5, unit='krpm', doc='below this speed the engine has stalled',
                               min=0.0, min_exclusive=True)

    CONSTRAINTS = (
        Constraint('film_fraction < 1 (some fuel reaches the cylinders at once)', lambda p: p['film_fraction'] < 1),
        Constraint('closed_throttle < 90 deg', lambda p: p['closed_throttle'] < THROTTLE_MAX),
        Constraint('beta2_p1 < beta2_p2 (beta2 falls from pc to 0 at pr = 1)', lambda p: p['beta2_p1'] < p['beta2_p2']),
    )


class Terms(NamedTuple):
    """The canonical form of the speed and pressure equations at ``(n, p)`` (eq. 4.26).

    ``n' = f_n + g_n eta_is - load`` with the fuel that gives ``lam``, ``p' = f_p + g_p beta1``.
    """

    f_n: float
    g_n: float
    f_p: float
    g_p: float


class MeanValueEngine(Model):
    """Hendricks' MVEM (Khan 2003, §4.6): fuel, spark and throttle to lambda, speed and pressure.

    States ``m_ff`` (kg/s), ``n`` (krpm), ``p`` (bar), ``lam`` (the sensor's normalised air-fuel
    ratio). Inputs ``fuel`` ``m_fi`` (kg/s, [0, 0.012]), ``spark`` ``theta`` (deg, [0, 60]) and
    ``throttle`` ``alpha`` (deg, [alpha0, 90]). Disturbance ``load_torque`` (N m, unknown to a
    controller). Outputs ``lam``, ``afr = 14.67 lam``, ``n``, ``p``, ``m_ff`` and
    ``speed_rpm``. Stops below ``stall_speed``.

    Serves a batch of runs too (:mod:`plant_sim.arrays`): the parameters may be ``(B,)``
    arrays, and every method that takes a state or signals (``f``, ``h``, :meth:`terms`,
    :meth:`beta1`, :meth:`spark_for_efficiency`, ...) takes per-run values, so that a law
    that inverts the model serves a batch as well. :meth:`steady_state` gives ``(4, B)``
    states with NaN for the runs that have no equilibrium there; ``setpoint_problems`` and
    ``stop_reason`` are for one run.
    """

    name = 'mvem'
    state_names = ('m_ff', 'n', 'p', 'lam')
    input_names = ('fuel', 'spark', 'throttle')
    output_names = ('lam', 'afr', 'n', 'p', 'm_ff', 'speed_rpm')
    input_units = ('kg/s', 'deg', 'deg')
    output_units = ('1', '1', 'krpm', 'bar', 'kg/s', 'rpm')
    disturbance_names = ('load_torque',)

    def __init__(self, params: MvemParams | None = None):
        self.params = params or MvemParams()
        p = self.params
        #: Whether a parameter varies over a batch of runs (then every method works per run).
        self._batch = any(is_batch(getattr(p, field.name)) for field in dataclasses.fields(p))
        self._k20 = p.throttle_flow_constant * p.ambient_pressure / self._ops().sqrt(p.ambient_temperature)
        self._pumping = 1e5 * p.displacement * 1000.0 / (120.0 * p.gas_constant * p.manifold_temperature)
        self._manifold = 1e-5 * p.gas_constant * p.manifold_temperature / p.manifold_volume
        self._x0 = self.steady_state(1.55, 0.9)
        if self._x0 is None or not np.all(np.isfinite(self._x0.state)):
            runs = '' if self._x0 is None else f' in run(s) {np.flatnonzero(np.isnan(self._x0.state[0])).tolist()}'
            msg = f'mvem: the parameters give no equilibrium at 1.55 krpm and 0.9 bar for the initial state{runs}'
            raise ValueError(msg)

    def _ops(self, *values: Value) -> _Ops:
        """The per-run operations for ``values`` and the parameters: a batch if any of them is per run."""
        return Batch if self._batch or any(is_batch(v) for v in values) else SingleRun

    # -- the model's pieces, one definition each; ``o`` are the per-run operations (from f) ---
    def air_flow(self, n: Value, p: Value) -> Value:
        """Air flow into the cylinders ``m_ap`` (kg/s), speed-density (§4.6.1)."""
        return self._pumping * (self.params.k18 * p + self.params.k19) * n

    def beta2(self, p: Value, o: _Ops | None = None) -> Value:
        """Pressure-ratio factor of the throttle flow; 0 at and above ``pa``.

        Per run: the middle branch is evaluated at ``pr`` clipped to ``[pc, 1]`` (where it is
        used, ``pr`` itself), so that no branch takes a power of a negative ratio.
        """
        q, o = self.params, o or self._ops(p)
        pr = p / q.ambient_pressure
        mid = o.clip(pr, q.critical_pressure_ratio, 1.0)
        middle = o.sqrt(o.maximum(mid ** q.beta2_p1 - mid ** q.beta2_p2, 0.0)) / q.beta2_pn
        return o.where(pr <= q.critical_pressure_ratio, 1.0, o.where(pr >= 1.0, 0.0, middle))

    def throttle_air(self, p: Value, beta1: Value, o: _Ops | None = None) -> Value:
        """Air flow past the throttle plate ``m_at`` (kg/s) for ``beta1 = 1 - cos(alpha - alpha0)``."""
        return self._k20 * beta1 * self.beta2(p, o)

    def beta1(self, alpha: Value, o: _Ops | None = None) -> Value:
        return 1.0 - (o or self._ops(alpha)).cos((alpha - self.params.closed_throttle) * _RADIANS)

    def throttle_for_beta1(self, beta1: Value) -> Value:
        """The throttle angle (deg) with ``1 - cos(alpha - alpha0) = beta1``, clipped to the range."""
        o = self._ops(beta1)
        b = o.minimum(o.maximum(beta1, 0.0), self.beta1(THROTTLE_MAX, o))
        return self.params.closed_throttle + o.acos(1.0 - b) * _DEGREES

    def mbt_spark(self, n: Value, p: Value, o: _Ops | None = None) -> Value:
        """Maximum brake torque spark timing ``theta_mbt`` (deg), eq. (4.24)."""
        q, o = self.params, o or self._ops(n, p)
        n47 = 4.7 * o.minimum(n, 4.8)
        return o.minimum(o.minimum(q.k14 * p + q.k15 + n47, q.k16 * p + q.k17 + n47), MBT_CAP)

    def spark_efficiency(self, theta: Value, theta_mbt: Value, o: _Ops | None = None) -> Value:
        """``eta_is = exp(-(theta - theta_mbt)^2 / (2 w^2))`` (see the module docstring)."""
        return (o or self._ops(theta, theta_mbt)).exp(-0.5 * ((theta - theta_mbt) / self.params.spark_width) ** 2)

    def spark_for_efficiency(self, eta: Value, theta_mbt: Value) -> Value:
        """The advanced-side spark (deg) with ``eta_is = eta`` (``eta`` clipped to (0, 1]), clipped to the range."""
        o = self._ops(eta, theta_mbt)
        e = o.minimum(o.maximum(eta, 1e-12), 1.0)
        theta = theta_mbt + self.params.spark_width * o.sqrt(-2.0 * o.log(e))
        return o.minimum(o.maximum(theta, SPARK_MIN), SPARK_MAX)

    def efficiency(self, n: Value, p: Value, lam: Value, o: _Ops | None = None) -> Value:
        """``eta_in(n) eta_ip(p) eta_il(lam)``, the indicated efficiency at MBT spark."""
        q, o = self.params, o or self._ops(n, p, lam)
        eta_n = q.k6 * (1.0 - q.k7 * o.maximum(n, 1e-3) ** -0.36)
        eta_p = q.k8 + (q.k9 - q.k10 * p) * p
        eta_l = -q.k11 + (q.k12 - q.k13 * lam) * lam
        return eta_n * eta_p * eta_l

    def losses(self, n: Value, p: Value) -> Value:
        """Friction, pumping and load power ``P_l + P_b`` (kW), eq. (4.22-4.23)."""
        q = self.params
        return n * (q.k1 + (q.k2 + q.k3 * n) * n) + n * (-q.k4 + q.k5 * n) * p + q.load_coefficient * n ** 3

    def load_power(self, n: Value, load_torque: Value) -> Value:
        """Power (kW) of an extra load torque (N m) at ``n`` krpm."""
        return load_torque * math.pi / 30.0 * n

    def cylinder_lambda(self, x: FloatArray, fuel: Value) -> Value:
        """In-cylinder normalised air-fuel ratio ``lam_c`` for state ``x`` and injected ``fuel``."""
        m_f = x[0] + (1.0 - self.params.film_fraction) * fuel
        return self.air_flow(x[1], x[2]) / (STOICHIOMETRIC_AFR * self._ops(m_f).maximum(m_f, 1e-12))

    def terms(self, n: Value, p: Value, lam: Value = 1.0) -> Terms:
        """Speed and pressure equations in the canonical form of eq. (4.26) at ``(n, p)``.

        The fuel is the one that gives the air-fuel ratio ``lam``, ``m_f = m_ap / (14.67 lam)``.
        """
        q, o = self.params, self._ops(n, p, lam)
        m_ap = self.air_flow(n, p)
        m_f = m_ap / (STOICHIOMETRIC_AFR * lam)
        denominator = CRANK_FACTOR * q.inertia * o.maximum(n, q.stall_speed)
        g_n = q.heating_value * self.efficiency(n, p, lam, o) * m_f / denominator
        f_n = -self.losses(n, p) / denominator
        return Terms(f_n, g_n, -self._manifold * m_ap, self._manifold * self._k20 * self.beta2(p, o))

    # -- Model ------------------------------------------------------------------------
    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray) -> FloatArray:
        q, o = self.params, ops(x)
        m_ff, n, p, lam = o.entries(x)
        fuel, theta, alpha = o.entries(u)
        m_f = m_ff + (1.0 - q.film_fraction) * fuel
        m_ap = self.air_flow(n, p)
        lam_c = m_ap / (STOICHIOMETRIC_AFR * o.maximum(m_f, 1e-12))
        eta = self.efficiency(n, p, lam_c, o) * self.spark_efficiency(theta, self.mbt_spark(n, p, o), o)
        power = q.heating_value * eta * m_f - self.losses(n, p) - self.load_power(n, o.entries(d)[0])
        return o.vector(
            (-m_ff + q.film_fraction * fuel) / q.film_time_constant,
            power / (CRANK_FACTOR * q.inertia * o.maximum(n, q.stall_speed)),
            self._manifold * (self.throttle_air(p, self.beta1(alpha, o), o) - m_ap),
            (lam_c - lam) / q.sensor_time_constant)

    def h(self, x: FloatArray) -> FloatArray:
        return ops(x).vector(x[3], STOICHIOMETRIC_AFR * x[3], x[1], x[2], x[0], 1000.0 * x[1])

    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        return (self._ops().vector(0.0, SPARK_MIN, self.params.closed_throttle),
                np.array([FUEL_MAX, SPARK_MAX, THROTTLE_MAX]))

    def initial_state(self) -> FloatArray:
        return self._x0.state.copy()

    def setpoint_problems(self, setpoint: Mapping[str, float], disturbance: FloatArray | None = None) -> list[str]:
        q = self.params
        load = 0.0 if disturbance is None else float(disturbance[0])
        problems = []
        lam = float(setpoint.get('lam', setpoint.get('afr', STOICHIOMETRIC_AFR) / STOICHIOMETRIC_AFR))
        if not 0.7 <= lam <= 1.3:
            problems.append(f'lam = {lam:g} is outside 0.7-1.3, where the efficiency fit eta_il holds')
        n = float(setpoint.get('n', setpoint.get('speed_rpm', 1550.0) / 1000.0))
        p = float(setpoint.get('p', 0.9))
        if n <= q.stall_speed:
            problems.append(f'n = {n:g} krpm is at or below the stall speed {q.stall_speed:g} krpm')
        elif not 0.0 < p < q.ambient_pressure:
            problems.append(f'p = {p:g} bar must lie between 0 and the ambient {q.ambient_pressure:g} bar')
        elif not problems and (reason := _infeasible(self, n, p, lam, load)):
            problems.append(reason)
        return problems

    def steady_state(self, n: Value, p: Value, lam: Value = 1.0, load_torque: Value = 0.0) -> SteadyState | None:
        """The equilibrium at speed ``n`` (krpm), pressure ``p`` (bar) and ratio ``lam``, or None.

        Balances: film ``m_ff = X m_fi``, so the cylinders receive ``m_f = m_fi``; air in = out,
        ``m_at = m_ap``, gives ``beta1 = m_ap / (k20 beta2)``; lambda ``m_f = m_ap / (14.67 lam)``;
        power ``Hu eta_i m_f = P_l + P_b + P_d`` gives the spark efficiency. None when an input
        would leave its range (see :meth:`setpoint_problems`). For a batch (per-run parameters
        or arguments) the state and inputs are ``(4, B)`` and ``(3, B)``, NaN for the runs that
        have no equilibrium there.
        """
        q = self.params
        ranged = np.logical_and(n > q.stall_speed, np.logical_and(p > 0.0, p < q.ambient_pressure))
        if not is_batch(ranged) and not ranged:
            return None
        with np.errstate(all='ignore'):
            fuel, eta_is, beta1, theta, checks = _equilibrium(self, n, p, lam, load_torque)
            failed = functools.reduce(np.logical_or, (fails for fails, _ in checks))
            holds = np.logical_and(ranged, np.logical_not(failed))
            if not is_batch(holds) and not holds:
                return None
            o = self._ops(n, p, lam, load_torque)
            state = o.vector(q.film_fraction * fuel, n, p, lam)
            inputs = o.vector(fuel, theta, self.throttle_for_beta1(beta1))
        if is_batch(holds):
            state, inputs = (np.where(holds, v.reshape(len(v), -1), np.nan) for v in (state, inputs))
        return SteadyState(state, inputs, eta_is, beta1)

    def stopped(self, x: FloatArray) -> bool | FloatArray:
        return ops(x).where(x[1] < self.params.stall_speed, True, False)

    def stop_reason(self, x: FloatArray) -> str | None:
        if self.stopped(x):
            return f'engine stalled: n = {x[1]:.3f} krpm < stall_speed {self.params.stall_speed:g} krpm'
        return None


class SteadyState(NamedTuple):
    """An equilibrium of the MVEM and the inputs that hold it."""

    state: FloatArray       # m_ff, n, p, lam
    inputs: FloatArray      # fuel, spark, throttle
    spark_efficiency: Value
    beta1: Value


def _balance(model: MeanValueEngine, n: Value, p: Value, lam: Value, load: Value) -> tuple[Value, Value, Value]:
    """``(fuel, eta_is, beta1)`` that make every derivative vanish at ``(n, p, lam)``."""
    q = model.params
    m_ap = model.air_flow(n, p)
    m_f = m_ap / (STOICHIOMETRIC_AFR * lam)          # lam_c = lam: the sensor at rest
    # film at rest: m_ff = X m_fi, so m_f = X m_fi + (1 - X) m_fi = m_fi
    power = model.losses(n, p) + model.load_power(n, load)
    eta_is = power / (q.heating_value * model.efficiency(n, p, lam) * m_f)
    passes = model.beta2(p) > 0                      # no air passes at and above the ambient pressure
    where = model._ops(p).where
    beta1 = where(passes, m_ap / where(passes, model.throttle_air(p, 1.0), 1.0), math.inf)
    return m_f, eta_is, beta1


def _equilibrium(model: MeanValueEngine, n: Value, p: Value, lam: Value,
                 load: Value) -> tuple[Value, Value, Value, Value, tuple[tuple[Value, Callable[[], str]], ...]]:
    """``(fuel, eta_is, beta1, spark)`` of the equilibrium and the checks on them: per check,
    whether it fails (per run) and why (one run)."""
    fuel, eta_is, beta1 = _balance(model, n, p, lam, load)
    mbt = model.mbt_spark(n, p)
    theta = model.spark_for_efficiency(eta_is, mbt)
    checks = (
        (eta_is > 1.0, lambda: f'n = {n:g} krpm at p = {p:g} bar needs a spark efficiency of {eta_is:.3f} > 1 '
                               f'(more torque than MBT spark gives, load torque {load:g} N m)'),
        (eta_is <= 0.0, lambda: f'n = {n:g} krpm at p = {p:g} bar needs a negative torque'),
        (beta1 > model.beta1(THROTTLE_MAX),
         lambda: f'p = {p:g} bar at n = {n:g} krpm needs more air than the wide-open throttle passes'),
        (fuel > FUEL_MAX,
         lambda: f'n = {n:g} krpm at p = {p:g} bar needs {fuel:.4f} kg/s of fuel, more than {FUEL_MAX:g}'),
        (abs(model.spark_efficiency(theta, mbt) - eta_is) > 1e-9,
         lambda: f'n = {n:g} krpm at p = {p:g} bar needs a spark advance outside {SPARK_MIN:g}-{SPARK_MAX:g} deg'),
    )
    return fuel, eta_is, beta1, theta, checks


def _infeasible(model: MeanValueEngine, n: float, p: float, lam: float, load: float) -> str | None:
    """Why no inputs within their ranges hold ``(n, p, lam)`` (one run), or None."""
    *_, checks = _equilibrium(model, n, p, lam, load)
    return next((why() for fails, why in checks if fails), None)


#: The per-run operations the model's pieces take (:func:`plant_sim.batch.ops`).
_Ops = type[SingleRun] | type[Batch]


def steady_state(params: MvemParams, n: float, p: float, lam: float = 1.0,
                 load_torque: float = 0.0) -> SteadyState | None:
    """:meth:`MeanValueEngine.steady_state` of the engine with ``params``."""
    return MeanValueEngine(params).steady_state(n, p, lam, load_torque)
