"""Engines: the identified diesel generator set and Crossley & Cook's spark-ignition engine.

Sources: M. K. Khan (2003), §4.3 (genset, eq. 4.5-4.7) and §4.5 (IC engine, eq. 4.11-4.14);
``MODELS.md`` §3 (a) and (b), which corrects the thesis where its OCR or its figures cannot be
reproduced.

Diesel generator set (:class:`Genset`), Perkins 1000-series 4-litre turbo diesel driving a
65 kW generator at 1500 rpm, identified in Goh, Spurgeon & Jones (2003) (eq. 4.5)::

    x' = A x + b u + e eta,   A = [[-0.0793, -0.2271], [0.1327, -0.0145]],  b = [-98.3846, -22.3471]
    y  = C x,                 C = [0.4119, 0.2625]   (speed deviation, rpm)
    e  = [1/c1, 0]            (so that C e = 1: eta adds to y' directly, in rpm/s; eq. 4.7)
    duty = u_op + u in [0, 1],   eta = -load_scale * load

Its poles are ``-0.0469 +- 0.1705j`` 1/s (time constant about 21 s). Recommended control period
``dt = 2.5e-3 s`` (one period of the actuator's 400 Hz PWM, §4.3, the fastest a new duty can
act), RK4 ``substeps = 1``: ``dt/substeps * |lambda_max| = 4.4e-4``.

Spark-ignition engine (:class:`ICEngine`), Crossley & Cook (1991), the MathWorks
``sldemo_engine`` benchmark; ``N`` crank speed (rad/s), ``Pm`` manifold pressure (bar),
``theta`` throttle angle (deg)::

    throttle    m_ai = f(theta) g(Pm),  f = 2.821 - 0.05231 th + 0.10299 th^2 - 0.00063 th^3  (g/s)
    manifold    Pm'  = k_m (m_ai - m_ao),  k_m = RT/V_m = 0.41328 bar/g
    pumping     m_ao = -0.366 + 0.08979 N Pm - 0.0337 N Pm^2 + 0.0001 N^2 Pm                 (g/s)
    air charge  m_a  = m_ao pi / N                                                          (g)
    torque      Te   = -181.3 + 379.36 m_a + 21.91 AFR - 0.85 AFR^2 + 0.26 s - 0.0028 s^2
                       + 0.027 N - 0.000107 N^2 + 0.00048 N s + 2.55 s m_a - 0.05 s^2 m_a   (N m)
    crank       J N' = Te - T_load,   T_load = c_L N + load_torque + appliance_power / N

with ``AFR = 14.6``, spark advance ``s = 15 deg``, ``J = 0.14 kg m^2``. The choked-flow
factor ``g`` (:func:`choked_flow`) is 1 below ``Patm/2``, ``(2/Patm) sqrt(Pm Patm - Pm^2)``
up to ``Patm`` and, as in the MathWorks model, ``-(2/Pm) sqrt(Pm Patm - Patm^2)`` (reverse
flow, -1 beyond ``2 Patm``) above it, so that a step that overshoots ``Patm`` is pushed back
instead of taking the square root of a negative number.

The manifold is stiff near wide-open throttle: ``g'(Pm)`` is unbounded as ``Pm -> Patm`` and
the manifold eigenvalue reaches -190 1/s at 30 deg, -4500 1/s at 90 deg and 300 rad/s
(-7700 at 200 rad/s, -2500 at 450 rad/s). Recommended control period ``dt = 1e-3 s`` with RK4
``substeps = 10`` (h = 0.1 ms, the seed's §4.4 step): ``h |lambda_max| = 0.45`` at wide-open
throttle and 300 rad/s, below 0.02 for throttles under 30 deg. Measured against LSODA
(rtol 1e-10) over 0.2 s at wide-open throttle: relative error 7e-3 with 1 substep, 2e-4 with
2, 5e-6 with 4 (the least to use) and 1e-7 with 10.

Torque timing (``torque_model``, read-only; see :class:`ICEngine`). Crossley & Cook's engine,
and ``sldemo_engine`` after it, is not a mean-value model in its torque: a 4-cylinder 4-stroke
engine has an induction event every 180 deg (pi rad) of crank; a charge integrator collects
``m_ao`` over each intake stroke, the charge is sampled at the stroke's end, and a unit delay of
one event (the compression stroke) passes it to the torque equation, held over the power
stroke (MathWorks, "Model Engine Timing Using Triggered Subsystems"; Khan §4.5.1: the
integrator is reset "at the end of each ingestion stroke", and "an induction to power lag of
pi radians ... a variable delay (pi/n)"). ``Te`` stays the mean torque of a power stroke in
every mode: the pulse of each firing within its stroke (at twice the crank frequency) is in
none of them. Three modes, all with the same torque equation :func:`_torque` and ``N``,
``s``, ``AFR`` at the present instant:

- ``continuous`` (the default, every scenario before this mode): ``Te(t)`` from the present
  mean-value charge ``m_a(t) = m_ao pi / N``. No delay.
- ``delayed``: ``Te`` from the charge 180 deg of crank earlier, ``m_a(phi - pi)``, ``phi`` the
  crank angle (``phi' = N``, kept with the delay line: the state stays ``(N, Pm)``). A delay
  of ``pi / N`` s: 10.5 ms at 300 rad/s, 7.0 ms at 450. The mean-value counterpart of the
  compression delay: it keeps the 180 deg from the end of induction to the start of
  combustion and leaves out the per-stroke sampling (the torque stays continuous).
- ``sampled``: the stroke structure. During stroke ``k`` (``k pi <= phi < (k+1) pi``) ``Te``
  takes the charge of the intake stroke ``[(k-2) pi, (k-1) pi]``, held constant over the
  stroke in ``m_a``. That stroke's charge ``int m_ao dt`` is computed as
  ``(1/pi) int m_a dphi`` over it, which is the same integral (``dphi = N dt``, ``m_a = m_ao
  pi / N``), so the original charge integrator is reproduced up to the quadrature of the
  delay line. Its mean lag from the middle of the intake stroke to the middle of the power
  stroke is 2 pi (pi/2 of the intake window, pi of compression, pi/2 of the hold).

The past of ``m_a`` is a :class:`plant_sim.simulation.DelayLine` kept by the simulation (one
sample ``(phi, m_a)`` per control period, ``phi`` integrated from ``N`` by the trapezoidal
rule; ``f`` gets it as ``past``), read by linear interpolation in ``phi``. The samples are
``N dt`` apart (0.3 rad at 300 rad/s, 0.45 rad at 450, ``dt = 1 ms``); linear interpolation
errs by at most ``(N dt)^2/8 max|d^2 m_a/dphi^2|``.
Measured against a line ten times finer (``dt = 0.1 ms``, the same input): below 1e-5 g in
the two delayed super-twisting scenarios (charges of 0.02-0.27 g); 1.8e-5 g after a throttle
step from 16 to 60 g/s, and 1e-3 g (0.4 % of the charge) in the first 1.5 ms after a step to
wide-open throttle, where the manifold fills in a fraction of a millisecond (bounded in
``test_engine_delay.py``). A new input acts at a sample, so the kink of a step is on the
grid. The phase of the strokes is ``initial_crank_angle`` (0 by default, a choice: an
induction event at t = 0; the original does not fix it). Before the run the line holds the
charge at ``x(0)`` (the engine ran there). The delay must exceed one control period
(``N dt < pi``: N < 3141 rad/s at 1 ms), or the line refuses the read. A torque jump at a
stroke boundary (``sampled``) falls inside an RK4 sub-step, which integrates it to first
order there; the jumps are the stroke-to-stroke change of the charge, small against its value.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from plant_sim.arrays import Value, is_batch, stack
from plant_sim.batch import Batch, SingleRun, ops
from plant_sim.delay import BatchDelayLine, DelayLine
from plant_sim.model import FloatArray, Model, ModelError
from plant_sim.schema import Constraint, param

# -- diesel generator set ------------------------------------------------------------------


@dataclass(frozen=True)
class GensetParams:
    """Identified model of eq. (4.5) in the units of the identification.

    ``A = [[a11, a12], [a21, a22]]`` (1/s), ``b = [b1, b2]`` (state units per second per unit
    duty), ``C = [c1, c2]`` (rpm per state unit); the states are not physical (§4.3). Numbers
    from eq. (4.5). Static figures: DC gain ``-C A^-1 b = -76.4 rpm`` per unit duty,
    ``C b = -46.39 rpm/s`` per unit duty (the input gain is negative: more duty, less speed),
    and a steady duty change of ``0.0415`` per rpm/s of load, so that with ``u_op = 0.5`` the
    duty range rejects at most about ``12 rpm/s`` of load (MODELS.md §3a).

    Choices (not in the thesis), documented here and made parameters:

    - ``operating_duty = 0.5`` (``u_op``): the duty at the identification's operating point,
      taken mid-range; the commanded ``u`` is its deviation, so ``u`` lies in
      ``[-u_op, 1 - u_op]``.
    - ``load_scale = 1/6 rpm/s per kW``: how the electrical load decelerates the speed
      (``eta = -load_scale * load``). The seed's 60 kW step bounded by 700 rpm/s (a 30 % speed
      drop, 5 s settling, 3.4 % overshoot on the rig) cannot be reproduced with this
      identified model, which rejects at most about 12 rpm/s within the duty range
      (MODELS.md §3a). With this scale the seed's 60 kW step is the default test of
      -10 rpm/s; a -500 rpm/s step (3000 kW at this scale, or raise the scale) is the
      saturation and anti-windup test.
    """

    a11: float = param(-0.0793, unit='1/s', doc='A[0,0] of eq. 4.5')
    a12: float = param(-0.2271, unit='1/s', doc='A[0,1] of eq. 4.5')
    a21: float = param(0.1327, unit='1/s', doc='A[1,0] of eq. 4.5')
    a22: float = param(-0.0145, unit='1/s', doc='A[1,1] of eq. 4.5')
    b1: float = param(-98.3846, unit='1/s per unit duty', doc='b[0] of eq. 4.5')
    b2: float = param(-22.3471, unit='1/s per unit duty', doc='b[1] of eq. 4.5')
    c1: float = param(0.4119, unit='rpm', doc='C[0] of eq. 4.5 (speed per x1)')
    c2: float = param(0.2625, unit='rpm', doc='C[1] of eq. 4.5 (speed per x2)')
    operating_duty: float = param(0.5, doc='duty u_op at the operating point; duty = u_op + u',
                                  min=0.0, max=1.0, min_exclusive=True)
    nominal_speed: float = param(1500.0, unit='rpm', doc='engine speed at the operating point', min=0.0)
    load_scale: float = param(1.0 / 6.0, unit='rpm/s per kW', doc='speed deceleration eta per kW of load',
                              min=0.0)

    CONSTRAINTS = (
        Constraint('A = [[a11, a12], [a21, a22]] is Hurwitz (a11 + a22 < 0 and det A > 0)',
                   lambda p: p['a11'] + p['a22'] < 0 and p['a11'] * p['a22'] - p['a12'] * p['a21'] > 0),
        Constraint('c1 != 0 (the load enters y\' through 1/c1)', lambda p: p['c1'] != 0),
        Constraint('operating_duty < 1', lambda p: p['operating_duty'] < 1),
    )

    def matrices(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(A, b, C)`` of eq. (4.5) (one run's parameters)."""
        return (np.array([[self.a11, self.a12], [self.a21, self.a22]]), np.array([self.b1, self.b2]),
                np.array([self.c1, self.c2]))


def _solve2(p: GensetParams, r1: Value, r2: Value) -> tuple[Value, Value]:
    """``A^-1 r`` for the 2x2 ``A`` of ``p`` by Cramer's rule, per run."""
    det = p.a11 * p.a22 - p.a12 * p.a21
    return (p.a22 * r1 - p.a12 * r2) / det, (p.a11 * r2 - p.a21 * r1) / det


class Genset(Model):
    """The identified Perkins diesel generator set (Khan 2003, §4.3, eq. 4.5-4.7).

    States ``x1, x2`` (not physical); input ``duty_deviation`` ``u = duty - u_op``, clipped to
    ``[-u_op, 1 - u_op]`` (duty in [0, 1]); disturbance ``load`` (kW of electrical load, on
    the speed derivative only). Outputs ``speed_deviation`` (rpm, ``y = C x``) and ``speed``
    (rpm, ``nominal_speed + y``). Starts at the operating point: ``x(0) = 0``. The input gain
    is negative (``C b < 0``): a controller applies its law to ``y_ref - y``. Serves a batch of
    runs too (:mod:`plant_sim.arrays`): the parameters may be ``(B,)`` arrays.
    """

    name = 'genset'
    state_names = ('x1', 'x2')
    input_names = ('duty_deviation',)
    output_names = ('speed_deviation', 'speed')
    input_units = ('1',)                      # a deviation of the duty cycle, a fraction
    output_units = ('rpm', 'rpm')
    disturbance_names = ('load',)

    def __init__(self, params: GensetParams | None = None):
        self.params = p = params or GensetParams()
        e1 = 1.0 / p.c1                     # e = [1/c1, 0]
        self._load = -p.load_scale * e1
        self._dc_gain = -self._output(*_solve2(p, p.b1, p.b2))
        self._eta_gain = -self._output(*_solve2(p, e1, 0.0))

    def _output(self, x1: Value, x2: Value) -> Value:
        return self.params.c1 * x1 + self.params.c2 * x2

    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray) -> FloatArray:
        p = self.params
        o = ops(x)
        x1, x2 = o.entries(x)
        u1, d1 = o.entries(u)[0], o.entries(d)[0]
        return o.vector(p.a11 * x1 + p.a12 * x2 + p.b1 * u1 + self._load * d1, p.a21 * x1 + p.a22 * x2 + p.b2 * u1)

    def h(self, x: FloatArray) -> FloatArray:
        y = self._output(x[0], x[1])
        return ops(x).vector(y, self.params.nominal_speed + y)

    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        u_op = self.params.operating_duty
        return stack(-u_op), stack(1.0 - u_op)

    def initial_state(self) -> FloatArray:
        return np.zeros(2)

    def dc_gain(self) -> float:
        """Steady speed deviation per unit duty deviation, ``-C A^-1 b`` (rpm)."""
        return self._dc_gain

    def steady_duty(self, speed_deviation: float, load: float = 0.0) -> float:
        """The duty (``u_op + u``, unclamped) that holds ``speed_deviation`` rpm under ``load`` kW."""
        eta = -self.params.load_scale * load
        return self.params.operating_duty + (speed_deviation - self._eta_gain * eta) / self._dc_gain

    def setpoint_problems(self, setpoint: Mapping[str, float], disturbance: FloatArray | None = None) -> list[str]:
        p = self.params
        load = 0.0 if disturbance is None else float(disturbance[0])
        deviations = []
        if 'speed_deviation' in setpoint:
            deviations.append(float(setpoint['speed_deviation']))
        if 'speed' in setpoint:
            deviations.append(float(setpoint['speed']) - p.nominal_speed)
        problems = []
        for dev in deviations:
            duty = self.steady_duty(dev, load)
            if not 0.0 <= duty <= 1.0:
                eta = -p.load_scale * load
                problems.append(
                    f'speed {p.nominal_speed + dev:.1f} rpm (deviation {dev:+.1f} rpm) under a {load:g} kW load '
                    f'(eta = {eta:+.3g} rpm/s) needs a steady fuel duty of {duty:.3f}, outside [0, 1] '
                    f'(DC gain {self._dc_gain:.1f} rpm per unit duty; each rpm/s of load needs '
                    f'{abs(self._eta_gain / self._dc_gain):.4f} of duty)')
        return problems


# -- spark-ignition engine -----------------------------------------------------------------

#: Coefficients ``k_th0..k_th3`` of the throttle flow cubic ``f(theta)`` (eq. 4.11), g/s.
THROTTLE_COEFFICIENTS = (2.821, -0.05231, 0.10299, -0.00063)
_K0, _K1, _K2, _K3 = THROTTLE_COEFFICIENTS
#: The cubic's local minimum (the "0.25 deg" of MODELS.md, exactly): ``f`` dips 0.0067 g/s
#: below ``f(0)`` on [0, 0.5] deg and is strictly increasing from here to its maximum at 108.7 deg.
THROTTLE_MIN_ANGLE = 2 * _K1 / (-2 * _K2 - math.sqrt(4 * _K2 ** 2 - 12 * _K1 * _K3))
#: Wide-open throttle (deg).
THROTTLE_MAX_ANGLE = 90.0


def throttle_flow(theta_deg: float | FloatArray) -> float | FloatArray:
    """The throttle flow cubic ``f(theta)`` of eq. (4.11), g/s, for ``theta`` in degrees."""
    return ((_K3 * theta_deg + _K2) * theta_deg + _K1) * theta_deg + _K0


#: Range of the ``u = f(theta)`` input: ``f(THROTTLE_MIN_ANGLE) = 2.8143`` to ``f(90) = 373.06`` g/s.
FLOW_MIN = float(throttle_flow(THROTTLE_MIN_ANGLE))
FLOW_MAX = float(throttle_flow(THROTTLE_MAX_ANGLE))

# Depressed cubic t^3 + p t + q = 0 of f(theta) = u, theta = t + shift (Viete's trigonometric form).
_B, _C = _K2 / _K3, _K1 / _K3
_SHIFT = -_B / 3.0
_P = _C - _B * _B / 3.0
_Q0 = 2.0 * _B ** 3 / 27.0 - _B * _C / 3.0 + _K0 / _K3
_M = 2.0 * math.sqrt(-_P / 3.0)
_ACOS_SCALE = 1.5 / _P * math.sqrt(-3.0 / _P)


def throttle_angle(u: float | FloatArray) -> float | FloatArray:
    """The throttle angle (deg) in ``[THROTTLE_MIN_ANGLE, 90]`` with ``f(theta) = u``.

    ``u`` is first clipped to ``[FLOW_MIN, FLOW_MAX]``, where ``f`` is strictly increasing and
    the cubic has three real roots; the middle one is the angle (Viete's closed form), then
    polished by one Newton step where that lowers the residual. Vectorised; the residual
    ``|f(theta) - u|`` is at rounding level (below 1e-12 g/s).
    """
    uc = np.clip(u, FLOW_MIN, FLOW_MAX)
    q = _Q0 - uc / _K3
    phi = np.arccos(np.clip(_ACOS_SCALE * q, -1.0, 1.0)) / 3.0
    theta = np.clip(_M * np.cos(phi - 2.0 * math.pi / 3.0) + _SHIFT, THROTTLE_MIN_ANGLE, THROTTLE_MAX_ANGLE)
    residual = throttle_flow(theta) - uc
    slope = (3.0 * _K3 * theta + 2.0 * _K2) * theta + _K1
    with np.errstate(divide='ignore', invalid='ignore'):
        polished = np.clip(theta - residual / slope, THROTTLE_MIN_ANGLE, THROTTLE_MAX_ANGLE)
    better = np.abs(throttle_flow(polished) - uc) < np.abs(residual)
    result = np.where(better, polished, theta)
    return float(result) if result.ndim == 0 else result


def choked_flow(pm: Value, atmospheric_pressure: Value = 1.0) -> Value:
    """Flow factor ``g(Pm)`` of the throttle: 1 when choked, 0 at ``Patm``, negative above (reverse flow).

    Per run. Both square roots are one: with ``lo = min(Pm, Patm)``, ``hi = max(Pm, Patm)`` the
    subsonic ``(2/Patm) sqrt(Pm Patm - Pm^2)`` and the reverse ``-(2/Pm) sqrt(Pm Patm - Patm^2)``
    are ``+-(2/hi) sqrt(lo hi - lo^2)``, whose radicand is >= 0 wherever it is used (rounding
    is monotone), so its ``abs`` changes nothing there and keeps the unused branch of a
    negative ``Pm`` real.
    """
    return _choked(Batch if is_batch(pm) or is_batch(atmospheric_pressure) else SingleRun, pm, atmospheric_pressure)


def _choked(o: _Ops, pm: Value, pa: Value) -> Value:
    """:func:`choked_flow` with the per-run operations ``o`` (:data:`_Ops`)."""
    lo, hi = o.minimum(pm, pa), o.maximum(pm, pa)
    flow = (2.0 - 4.0 * (pm > pa)) / hi * o.sqrt(abs(lo * hi - lo * lo))    # abs: lo < 0 is choked, unused
    return o.where(pm <= 0.5 * pa, 1.0, o.where(pm < 2.0 * pa, flow, -1.0))


#: The ``torque_model`` choices (module docstring): no delay, the 180 deg delay, the per-stroke charge.
TORQUE_MODELS = ('continuous', 'delayed', 'sampled')
#: Crank angle between induction events of the 4-cylinder 4-stroke engine (rad).
STROKE = math.pi


@dataclass(frozen=True)
class ICEngineParams:
    """Crossley & Cook (1991) engine constants, as in the MathWorks benchmark and Khan §4.5.

    Pumping ``m_ao = kmo0 + kmo1 N Pm + kmo2 N Pm^2 + kmo3 N^2 Pm`` and torque ``Te = ke0 +
    ke1 m_a + ke2 AFR + ke3 AFR^2 + ke4 s + ke5 s^2 + ke6 N + ke7 N^2 + ke8 N s + ke9 s m_a +
    ke10 s^2 m_a`` (coefficient names of the seed's §4.5.1); all numbers from MODELS.md §3b.
    The throttle cubic is fixed (:data:`THROTTLE_COEFFICIENTS`): the control input is defined
    as ``u = f(theta)`` (eq. 4.12) and a controller turns its output into an angle with
    :func:`throttle_angle`, so both sides must use the same cubic.

    Choices (not in the thesis), documented here and made parameters:

    - ``load_coefficient = 0.05 N m s/rad``: the nominal load ``T_L = c_L N`` (the seed's
      rolling friction, engine friction and drag, whose coefficients it does not give): 15 N m
      at 300 rad/s, steady throttle 10.35 deg there and 15.35 deg at 450 rad/s (MODELS.md).
    - ``stall_speed = 50 rad/s`` (480 rpm, below idle): the air charge ``m_a = m_ao pi / N``
      and the appliance torque ``P / N`` use ``max(N, stall_speed)``, and the run stops below
      it (:meth:`ICEngine.stop_reason`): the mean-value model means nothing at a standstill.
    - ``input_mode``: ``flow`` (the default, ``u = f(theta)`` in g/s, eq. 4.12) or ``angle``
      (``theta`` in degrees, limited to [0, 90]).
    - ``inertia_scale``, ``spark_scale``, ``afr_scale``, ``manifold_scale``: the seed's up to
      +-20 % variations of J, spark advance, AFR and of the manifold temperature (scaling
      ``RT/V_m = 0.41328``), Figs. 4.11-4.12; 1 is nominal.
    - ``torque_model``: ``continuous`` (the default: the mean-value torque, as before this
      parameter), ``delayed`` or ``sampled`` (Crossley & Cook's 180 deg crank-angle delay and
      per-stroke charge; module docstring). ``initial_crank_angle = 0 rad``: the crank angle at
      t = 0, i.e. where the strokes start (``sampled`` only; a choice, the original leaves it open).
    """

    input_mode: str = param('flow', doc='input: flow u = f(theta) (g/s) or angle theta (deg)',
                            choices=('flow', 'angle'), read_only=True)
    kmo0: float = param(-0.366, unit='g/s', doc='pumping constant term')
    kmo1: float = param(0.08979, unit='g/(rad bar)', doc='pumping N Pm coefficient')
    kmo2: float = param(-0.0337, unit='g/(rad bar^2)', doc='pumping N Pm^2 coefficient')
    kmo3: float = param(0.0001, unit='g s/(rad^2 bar)', doc='pumping N^2 Pm coefficient')
    ke0: float = param(-181.3, unit='N m', doc='torque constant term')
    ke1: float = param(379.36, unit='N m/g', doc='torque per g of air charge m_a')
    ke2: float = param(21.91, unit='N m', doc='torque AFR coefficient')
    ke3: float = param(-0.85, unit='N m', doc='torque AFR^2 coefficient')
    ke4: float = param(0.26, unit='N m/deg', doc='torque spark advance coefficient')
    ke5: float = param(-0.0028, unit='N m/deg^2', doc='torque spark advance^2 coefficient')
    ke6: float = param(0.027, unit='N m s/rad', doc='torque N coefficient')
    ke7: float = param(-0.000107, unit='N m s^2/rad^2', doc='torque N^2 coefficient')
    ke8: float = param(0.00048, unit='N m s/(rad deg)', doc='torque N s coefficient')
    ke9: float = param(2.55, unit='N m/(g deg)', doc='torque s m_a coefficient')
    ke10: float = param(-0.05, unit='N m/(g deg^2)', doc='torque s^2 m_a coefficient')
    manifold_constant: float = param(0.41328, unit='bar/g', doc='RT/V_m of the intake manifold',
                                     min=0.0, min_exclusive=True)
    atmospheric_pressure: float = param(1.0, unit='bar', doc='Patm upstream of the throttle',
                                        min=0.0, min_exclusive=True)
    inertia: float = param(0.14, unit='kg m^2', doc='effective engine inertia J', min=0.0, min_exclusive=True)
    afr: float = param(14.6, doc='air-fuel ratio (held stoichiometric by another controller)',
                       min=0.0, min_exclusive=True)
    spark_advance: float = param(15.0, unit='deg', doc='spark advance s (before top dead centre)')
    load_coefficient: float = param(0.05, unit='N m s/rad', doc='nominal load torque per rad/s, T_L = c_L N',
                                    min=0.0)
    stall_speed: float = param(50.0, unit='rad/s', doc='below this speed the engine has stalled',
                               min=0.0, min_exclusive=True)
    inertia_scale: float = param(1.0, doc='variation of J (1 = nominal)', min=0.8, max=1.2)
    spark_scale: float = param(1.0, doc='variation of the spark advance (1 = nominal)', min=0.8, max=1.2)
    afr_scale: float = param(1.0, doc='variation of the AFR (1 = nominal)', min=0.8, max=1.2)
    manifold_scale: float = param(1.0, doc='variation of RT/V_m, i.e. manifold temperature (1 = nominal)',
                                  min=0.8, max=1.2)
    torque_model: str = param('continuous', doc='torque from the present mean-value air charge (continuous), from '
                              'the charge 180 deg of crank earlier (delayed), or per stroke, the charge of the '
                              'intake stroke before the last held over each stroke (sampled)',
                              choices=TORQUE_MODELS, read_only=True)
    initial_crank_angle: float = param(0.0, unit='rad', doc='crank angle at t = 0, the phase of the 180 deg '
                                       'strokes (torque_model sampled)', min=0.0, max=STROKE, read_only=True)

    CONSTRAINTS = (
        Constraint('ke1 + ke9 s + ke10 s^2 > 0 with s = spark_advance * spark_scale (torque rises with air charge)',
                   lambda p: _torque_per_charge(p['ke1'], p['ke9'], p['ke10'], p['spark_advance'] * p['spark_scale'])
                   > 0),
        Constraint('kmo1 + 2 kmo2 atmospheric_pressure > 0 and kmo3 >= 0 (pumping rises with Pm below Patm)',
                   lambda p: p['kmo1'] + 2 * p['kmo2'] * p['atmospheric_pressure'] > 0 and p['kmo3'] >= 0),
    )


def _torque_per_charge(ke1: float, ke9: float, ke10: float, spark: float) -> float:
    return ke1 + ke9 * spark + ke10 * spark * spark


class _Constants(NamedTuple):
    """The engine's constants with the variation scales applied; ``Te = t0 + tma m_a + (tn + tnn N) N``."""

    manifold: float
    inertia: float
    patm: float
    kmo0: float
    kmo1: float
    kmo2: float
    kmo3: float
    t0: float
    tma: float
    tn: float
    tnn: float
    load: float
    n_min: float


def _constants(p: ICEngineParams) -> _Constants:
    s, afr = p.spark_advance * p.spark_scale, p.afr * p.afr_scale
    return _Constants(
        manifold=p.manifold_constant * p.manifold_scale, inertia=p.inertia * p.inertia_scale,
        patm=p.atmospheric_pressure, kmo0=p.kmo0, kmo1=p.kmo1, kmo2=p.kmo2, kmo3=p.kmo3,
        t0=p.ke0 + p.ke2 * afr + p.ke3 * afr * afr + p.ke4 * s + p.ke5 * s * s,
        tma=_torque_per_charge(p.ke1, p.ke9, p.ke10, s), tn=p.ke6 + p.ke8 * s, tnn=p.ke7,
        load=p.load_coefficient, n_min=p.stall_speed)


def _pumped(c: _Constants, n: Value, pm: Value) -> Value:
    """Air flow out of the manifold into the cylinders, ``m_ao`` (g/s)."""
    return c.kmo0 + (c.kmo1 * n + c.kmo2 * n * pm + c.kmo3 * n * n) * pm


#: The per-run operations the engine's pieces take first (:func:`plant_sim.batch.ops`).
_Ops = type[SingleRun] | type[Batch]


def _charge(o: _Ops, c: _Constants, n: Value, pumped: Value) -> Value:
    """The mean-value air charge per stroke ``m_a = m_ao pi / N`` (g)."""
    return pumped * math.pi / o.maximum(n, c.n_min)


def _torque(o: _Ops, c: _Constants, n: Value, pumped: Value, charge: Value | None = None) -> Value:
    """Engine torque ``Te`` (N m) at speed ``n``.

    From the pumped flow ``m_ao``, air charge ``m_a = m_ao pi / N`` (the mean-value model), or,
    when ``charge`` is given, from that air charge (g) of an earlier stroke.
    """
    charge_torque = c.tma * pumped * math.pi / o.maximum(n, c.n_min) if charge is None else c.tma * charge
    return c.t0 + charge_torque + (c.tn + c.tnn * n) * n


def _load_torque(o: _Ops, c: _Constants, n: Value, load_torque: Value, appliance_power: Value) -> Value:
    return c.load * n + load_torque + appliance_power / o.maximum(n, c.n_min)


def _settled_torque(c: _Constants, n: float, flow: float) -> float:
    """Engine torque at speed ``n`` once the manifold has settled for throttle flow ``flow``."""
    from scipy.optimize import brentq  # scipy loads in 0.5 s: only when a figure of merit is asked for
    pm = brentq(lambda pm: flow * choked_flow(pm, c.patm) - _pumped(c, n, pm), 0.0, c.patm, xtol=1e-14)
    return _torque(SingleRun, c, n, _pumped(c, n, pm))


def torque_range(params: ICEngineParams, n: float) -> tuple[float, float]:
    """Engine torque (N m) at speed ``n`` (rad/s) at closed and at wide-open throttle, manifold settled."""
    c = _constants(params)
    return _settled_torque(c, n, FLOW_MIN), _settled_torque(c, n, FLOW_MAX)


def steady_state(params: ICEngineParams, n: float, load_torque: float = 0.0,
                 appliance_power: float = 0.0) -> tuple[float, float, float] | None:
    """``(theta_deg, Pm, u)`` that hold speed ``n`` (rad/s) against the load, or None.

    ``N' = 0`` fixes the air charge (the torque is linear in ``m_a``), hence ``m_ao``; the
    pumping quadratic gives ``Pm`` (its smaller root, §4.5.1 Remark 1); ``Pm' = 0`` gives
    ``u = m_ao / g(Pm)``. None when the speed is below the stall speed, or when the throttle
    would have to open beyond 90 deg or close beyond its minimum.
    """
    c = _constants(params)
    if n <= c.n_min:
        return None
    needed = _load_torque(SingleRun, c, n, load_torque, appliance_power)
    charge = (needed - c.t0 - (c.tn + c.tnn * n) * n) / c.tma
    pumped = charge * n / math.pi
    a, b, k = c.kmo2 * n, c.kmo1 * n + c.kmo3 * n * n, c.kmo0 - pumped
    disc = b * b - 4.0 * a * k
    if disc < 0.0:
        return None
    pm = 2.0 * k / (-b - math.sqrt(disc))
    if not 0.0 < pm < c.patm:
        return None
    u = pumped / choked_flow(pm, c.patm)
    if not FLOW_MIN <= u <= FLOW_MAX:
        return None
    return float(throttle_angle(u)), pm, u


class ICEngine(Model):
    """Crossley & Cook's spark-ignition engine, throttle to speed (Khan 2003, §4.5).

    States ``N`` (rad/s) and ``Pm`` (bar). Input ``throttle_flow`` ``u = f(theta)`` (g/s),
    clipped to ``[FLOW_MIN, FLOW_MAX] = [2.8143, 373.06]``, or with ``input_mode = 'angle'``
    ``throttle_angle`` (deg) in [0, 90]. Disturbances ``load_torque`` (N m, on top of the
    nominal ``load_coefficient * N``) and ``appliance_power`` (W, a constant-power load whose
    torque is ``P / N``). Outputs ``N``, ``Pm`` and ``speed_rpm``. Starts at ``N = 300 rad/s,
    Pm = 0.6 bar`` (§4.5.3); stops when ``N`` falls below ``stall_speed``.

    With ``torque_model`` ``delayed`` or ``sampled`` the torque reads the past air charge
    (module docstring): the :class:`plant_sim.Simulation` keeps a delay line of ``m_a`` against
    the crank angle (``phi' = N`` from ``initial_crank_angle``; ``history_span``,
    ``history_origin``, :meth:`history_sample`) and hands it to :meth:`f` as ``past``. The
    state stays ``(N, Pm)``.

    Serves a batch of runs too (:mod:`plant_sim.arrays`): the numeric parameters may be
    ``(B,)`` arrays (``initial_crank_angle`` too), and a batch's ``past`` is a
    :class:`plant_sim.delay.BatchDelayLine`, one line per run, read per run by :meth:`charge`.
    """

    name = 'ic_engine'
    state_names = ('N', 'Pm')
    input_names = ('throttle_flow',)
    output_names = ('N', 'Pm', 'speed_rpm')
    input_units = ('g/s',)                    # ('deg',) with input_mode = 'angle'
    output_units = ('rad/s', 'bar', 'rpm')
    disturbance_names = ('load_torque', 'appliance_power')

    def __init__(self, params: ICEngineParams | None = None):
        self.params = params or ICEngineParams()
        self._angle_input = self.params.input_mode == 'angle'
        if self._angle_input:
            self.input_names = ('throttle_angle',)
            self.input_units = ('deg',)
        self._c = _constants(self.params)
        self._torque_model = self.params.torque_model
        #: How far back (rad of crank) the torque reads the air charge; 0: it does not.
        self.history_span = 0.0
        #: The crank angle at x(0) (rad).
        self.history_origin = self.params.initial_crank_angle
        if self._torque_model != 'continuous':
            self.history_span = 3.0 * STROKE     # sampled: back to the start of the stroke before last

    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray,
          past: DelayLine | BatchDelayLine | None = None) -> FloatArray:
        c, o = self._c, ops(x)
        n, pm = o.entries(x)
        load_torque, power = o.entries(d)
        flow = throttle_flow(o.entries(u)[0]) if self._angle_input else o.entries(u)[0]
        pumped = _pumped(c, n, pm)
        if self._torque_model == 'continuous':
            torque = _torque(o, c, n, pumped)
        else:
            if past is None:
                msg = (f'ic_engine: torque_model {self._torque_model!r} reads the past air charge; step the '
                       f'model with plant_sim.Simulation, which passes the delay line as past')
                raise ModelError(msg)
            torque = _torque(o, c, n, pumped, self.charge(past.key_at(t, n), past))
        torque -= _load_torque(o, c, n, load_torque, power)
        return o.vector(torque / c.inertia, c.manifold * (flow * _choked(o, pm, c.patm) - pumped))

    def charge(self, phi: Value, past: DelayLine | BatchDelayLine) -> Value:
        """The air charge (g) that drives the torque at crank angle ``phi`` (delayed or sampled), per run."""
        if self._torque_model == 'delayed':
            return past.at(phi - STROKE)
        stroke = (Batch if is_batch(phi) else SingleRun).floor(phi / STROKE)
        return past.mean((stroke - 2) * STROKE, (stroke - 1) * STROKE)

    def history_sample(self, x: FloatArray) -> tuple[Value, Value]:
        """``(N, m_a)`` at state ``x``: the crank angle's rate and the charge the delay line records (per run)."""
        o = ops(x)
        n, pm = o.entries(x)
        return n, _charge(o, self._c, n, _pumped(self._c, n, pm))

    def h(self, x: FloatArray) -> FloatArray:
        return ops(x).vector(x[0], x[1], x[0] * 30.0 / math.pi)

    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        if self._angle_input:
            return np.array([0.0]), np.array([THROTTLE_MAX_ANGLE])
        return np.array([FLOW_MIN]), np.array([FLOW_MAX])

    def initial_state(self) -> FloatArray:
        return np.array([300.0, 0.6])

    def setpoint_problems(self, setpoint: Mapping[str, float], disturbance: FloatArray | None = None) -> list[str]:
        speeds = []
        if 'N' in setpoint:
            speeds.append(float(setpoint['N']))
        if 'speed_rpm' in setpoint:
            speeds.append(float(setpoint['speed_rpm']) * math.pi / 30.0)
        load_torque, power = (0.0, 0.0) if disturbance is None else (float(disturbance[0]), float(disturbance[1]))
        return [reason for n in speeds if (reason := self._speed_problem(n, load_torque, power))]

    def _speed_problem(self, n: float, load_torque: float, power: float) -> str | None:
        c = self._c
        if n <= c.n_min:
            return f'N = {n:g} rad/s is at or below the stall speed {c.n_min:g} rad/s'
        if steady_state(self.params, n, load_torque, power) is not None:
            return None
        needed = _load_torque(SingleRun, c, n, load_torque, power)
        parts = f'nominal {c.load * n:.1f} + load {load_torque:g} + appliances {power / n:.1f} N m'
        closed, wide_open = torque_range(self.params, n)
        if needed > wide_open:
            return (f'N = {n:g} rad/s needs {needed:.1f} N m of engine torque ({parts}) but wide-open '
                    f'throttle gives only {wide_open:.1f} N m at that speed: the throttle would have to '
                    f'open beyond 90 deg')
        return (f'N = {n:g} rad/s needs only {needed:.1f} N m of engine torque ({parts}) but even the '
                f'closed throttle ({THROTTLE_MIN_ANGLE:.2f} deg) gives {closed:.1f} N m at that speed')

    def stopped(self, x: FloatArray) -> bool | FloatArray:
        return ops(x).where(x[0] < self._c.n_min, True, False)

    def stop_reason(self, x: FloatArray) -> str | None:
        if self.stopped(x):
            return f'engine stalled: N = {x[0]:.1f} rad/s < stall_speed {self._c.n_min:g} rad/s'
        return None
