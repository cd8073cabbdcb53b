"""Coupled twin tanks: Chang's benchmark and the Leicester laboratory rig (Khan 2003, §7.5-§7.6).

Two tanks joined by a pipe (admittance ``k1``); tank 2 drains through an outlet (``k2``); a pump
feeds each tank, ``q1, q2 >= 0`` (eq. 7.17-7.19, MODELS.md §2)::

    C1(h1) h1' = -k1 sq(h1 - h2)                 + q1          sq(d) = sign(d) sqrt(|d|)
    C2(h2) h2' =  k1 sq(h1 - h2) - k2 sqrt(h2)   + q2

``C(h)`` is the cross-section area at height ``h``, so a tank holds ``V = integral C dh``. Steady
flows (eq. 7.24-7.25): ``Q1 = k1 sq(h1 - h2)``, ``Q2 = -k1 sq(h1 - h2) + k2 sqrt(h2)``; both are
>= 0 only when ``h1 >= h2 >= k1^2 / (k1^2 + k2^2) h1`` (eq. 7.26-7.28: 0.8 for the benchmark,
0.6391 for the rig, the seed says 63.89 %). :func:`steady_flows` computes them (with the rig's open leaks) and
``setpoint_problems`` of both models refuses set points that need a negative flow or more than a
pump gives.

Empty tanks: every head enters the square roots as ``max(h, 0)``, so an empty tank has no
outflow and its level derivative is >= 0 (the flows are never negative). RK4 can still end a
sub-step a little below 0 while a tank drains dry (measured with ``dt = 1e-3 s``, one substep:
-1.5e-10 cm for the rig, -6e-7 for the benchmark; -6e-3 for the benchmark at ``dt = 0.1``); the
level outputs are clipped at 0 (and at the rig's ``height``).

:class:`TanksBenchmark` (``tanks_benchmark``), Chang's benchmark (§7.5.3): ``k1 = 2``, ``k2 = 1``,
``C_i(h) = c_i + a_i sin(w_i h)`` with ``c = (4, 1)``, ``a = (0.8, 0.2)`` (so ``3.2 <= C1 <= 4.8``,
``0.8 <= C2 <= 1.2`` as in the seed). The argument of the sines is lost in the seed's OCR: the
default ``w = (1, 1)`` (``sin(h1)``, ``sin(h2)``) is the choice of MODELS.md, and ``c, a, w`` are
parameters. Dimensionless units; no disturbance.

:class:`TanksRig` (``tanks_rig``), the laboratory rig (§7.6): equal rectangular tanks of
``A = 11.6 x 13.4 = 155.44 cm^2``, ``k1 = 23.45``, ``k2 = 17.62``, leak outlet ``k3 = 26.26``
cm^2.5/s (§7.6.2, §7.6.6), cm, s and cm^3/s. The disturbances ``leak1``, ``leak2`` open the leak
outlet of tank 1 / tank 2 (0 closed, 1 fully open; clipped to [0, 1]), which drains
``leak * k3 sqrt(h)``. See its docstring for the pumps, the pump lag, the sensors and the overflow.

Both models serve one run and a batch of runs (:mod:`plant_sim.arrays`): numeric parameters
may be ``(B,)`` arrays (:func:`plant_sim.batch.stack_params`), states ``(n, B)``; the rig's
choices (``input_units``, ``pump_curve``, ``pump_lag``) are shared by the runs of a batch.

Sampling (measured with the numerical Jacobian of ``f``): both plants are slow except where a
square root has an infinite slope, at ``h1 = h2`` (the pipe) and ``h = 0``.

- Benchmark: ``|lambda_max| = 2.8`` 1/s at ``(h1, h2) = (1, 0.8)``, 5.2 at ``(0.2, 0.1)``; near
  equal levels ``k1 (1/C1 + 1/C2) / (2 sqrt|h1 - h2|)``, 1.07 / sqrt|h1 - h2| at 1 (11 at
  ``|h1 - h2| = 0.01``).
- Rig: ``|lambda_max| = 0.098`` 1/s at ``(12, 9)`` cm, 0.26 at ``(1, 0.5)``; near equal levels
  ``k1 / (A sqrt|h1 - h2|)`` = 0.151 / sqrt|h1 - h2| (1.5 at 0.01 cm); the pump lag adds
  ``|lambda| = wn = 10`` 1/s.

Recommended: ``dt = 1e-3 s``, RK4 ``substeps = 1`` for both (``dt |lambda| <= 0.011`` at the
points above; the rig's own sample time, 2.66e-4 s, buys nothing for the plant). At an
equal-levels set point RK4 (stable for ``dt |lambda| < 2.78``) is stable down to
``|h1 - h2| = 1.5e-7`` (benchmark) and 3e-9 cm (rig), far below anything a controller resolves.
Open-loop runs of the rig over minutes (its outlet time constant at 12 cm is
``2 A sqrt(h) / k2 = 61 s``) are accurate with ``dt = 0.1 s`` (2e-10 cm from LSODA after 300 s);
at the overflow a level can sit up to one step of inflow, ``dt q / A``, above the height (1e-3 cm
there).
"""

from __future__ import annotations

import abc
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from plant_sim.arrays import Value, is_batch, minimum, stack, where
from plant_sim.batch import Batch, SingleRun, column, ops
from plant_sim.model import FloatArray, Model
from plant_sim.schema import Constraint, param

#: Full scale of the rig's 8-bit pump D/A commands (digits).
DIGITS_MAX = 255
#: Table 7.1, pump commands (digits) at which the flows were measured.
PUMP_TABLE_DIGITS = (40, 50, 60, 70, 80, 90, 100, 110, 120, 130, 140, 150, 160, 170, 180, 190, 200, 225)
#: Table 7.1, measured flow of pump 1 (litres/min) at :data:`PUMP_TABLE_DIGITS`.
PUMP1_TABLE_LPM = (1.25, 1.5, 2.5, 3.45, 4.1, 4.5, 5.0, 5.6, 6.0, 6.4, 6.75, 7.1, 7.4, 7.5, 7.6, 7.95, 8.1, 8.5)
#: Table 7.1, measured flow of pump 2 (litres/min) at :data:`PUMP_TABLE_DIGITS`.
PUMP2_TABLE_LPM = (2.4, 3.2, 3.8, 4.4, 4.75, 5.2, 5.6, 6.2, 6.5, 6.8, 7.1, 7.45, 7.6, 7.75, 7.95, 8.0, 8.1, 8.4)
#: cm^3/s per litre/min.
LPM_TO_CM3S = 1000.0 / 60.0


def _sq(d: Value) -> Value:
    """``sign(d) sqrt(|d|)`` (eq. 7.19), per run."""
    if is_batch(d):
        return np.sign(d) * np.sqrt(np.abs(d))
    return math.sqrt(d) if d >= 0.0 else -math.sqrt(-d)


def _sq_inverse(v: float) -> float:
    """The ``d`` with ``sq(d) = v``."""
    return math.copysign(v * v, v)


def _root(h: float) -> float:
    return math.sqrt(h) if h > 0.0 else 0.0


@dataclass(frozen=True)
class BenchmarkTanksParams:
    """Chang's coupled tanks (Khan 2003, §7.5.3), dimensionless.

    ``C_i(h) = capacity_i + capacity_i_amplitude * sin(capacity_i_frequency * h)``. The seed's
    OCR lost the argument of the sines; ``sin(h_i)`` (frequency 1) is MODELS.md's choice.

    ``flow_max = 10`` is a choice: the seed's plant has no upper flow limit (its anti-windup
    study limits the controller to 3, §7.5.4, a controller setting); 10 is well above the steady
    flows near the set points (``sqrt(1.5) = 1.22`` at ``h1 = h2 = 1.5``) and the transient flows
    of Fig. 7.33 (up to about 4), so that it acts only as a sanity bound.
    """

    k1: float = param(2.0, doc='pipe admittance k1 (flow per sqrt of the level difference)', min=0.0,
                      min_exclusive=True)
    k2: float = param(1.0, doc='outlet admittance k2 of tank 2', min=0.0, min_exclusive=True)
    capacity1: float = param(4.0, doc='mean capacity c1 of tank 1 (cross-section area)', min=0.0, min_exclusive=True)
    capacity1_amplitude: float = param(0.8, doc='capacity variation a1 of tank 1: C1 = c1 + a1 sin(w1 h1)')
    capacity1_frequency: float = param(1.0, unit='1/level', doc='w1 in C1 = c1 + a1 sin(w1 h1)')
    capacity2: float = param(1.0, doc='mean capacity c2 of tank 2', min=0.0, min_exclusive=True)
    capacity2_amplitude: float = param(0.2, doc='capacity variation a2 of tank 2: C2 = c2 + a2 sin(w2 h2)')
    capacity2_frequency: float = param(1.0, unit='1/level', doc='w2 in C2 = c2 + a2 sin(w2 h2)')
    flow_max: float = param(10.0, doc='largest pump flow q1, q2 (lower limit 0)', min=0.0, min_exclusive=True)

    CONSTRAINTS = (
        Constraint('capacity1 > |capacity1_amplitude| (C1 stays positive)',
                   lambda p: p['capacity1'] > abs(p['capacity1_amplitude'])),
        Constraint('capacity2 > |capacity2_amplitude| (C2 stays positive)',
                   lambda p: p['capacity2'] > abs(p['capacity2_amplitude'])),
    )


@dataclass(frozen=True)
class RigTanksParams:
    """The twin-tanks laboratory rig (Khan 2003, §7.6); cm, s, cm^3/s.

    Sources: area, ``k1``, ``k2`` §7.6.2; ``k3`` §7.6.6; pump dead zones §7.6.5; pump gains and
    sensor gains §7.6.1 (gradients of Fig. 7.45/7.46); height: "about 13 cm" (MODELS.md, the
    overflow stand-pipe, Table 7.1's levels go to 13 cm).

    Choices (not in the seed), all parameters:

    - ``height = 13 cm``.
    - Pump lag (§7.6.5 says only "second order"): ``pump_natural_frequency = 10 rad/s``,
      ``pump_damping = 0.7``, i.e. a small DC pump that settles (2 %) in about 0.6 s with a 4.6 %
      overshoot: slow enough to matter for a 2-sliding law tuned on the lag-free model, as the seed
      found on the rig.
    """

    area: float = param(155.44, unit='cm^2', doc='cross-section A of each tank (11.6 x 13.4 cm)',
                        min=0.0, min_exclusive=True)
    k1: float = param(23.45, unit='cm^2.5/s', doc='admittance k1 of the connecting holes', min=0.0,
                      min_exclusive=True)
    k2: float = param(17.62, unit='cm^2.5/s', doc='admittance k2 of the outlet of tank 2', min=0.0,
                      min_exclusive=True)
    k3: float = param(26.26, unit='cm^2.5/s', doc='admittance k3 of the wide leak outlet (leak1, leak2)', min=0.0)
    height: float = param(13.0, unit='cm', doc='overflow height of both tanks', min=0.0, min_exclusive=True)
    input_units: str = param('flow', doc='pump inputs: flow requests (cm^3/s) or D/A commands (digits)',
                             choices=('flow', 'digits'), read_only=True)
    pump_curve: str = param('linear', doc='pump flow per digit: linear gain, or Table 7.1 interpolated',
                            choices=('linear', 'table'))
    pump1_gain: float = param(0.7913, unit='cm^3/s/digit', doc='linear flow gain of pump 1 (flow = gain * digit)',
                              min=0.0, min_exclusive=True)
    pump2_gain: float = param(0.9042, unit='cm^3/s/digit', doc='linear flow gain of pump 2 (flow = gain * digit)',
                              min=0.0, min_exclusive=True)
    pump1_deadzone: int = param(25, unit='digits', doc='pump 1 gives no flow at or below this command', min=0)
    pump2_deadzone: int = param(30, unit='digits', doc='pump 2 gives no flow at or below this command', min=0)
    pump_lag: bool = param(False, doc='second-order pump dynamics (adds the pump flow states)', read_only=True)
    pump_natural_frequency: float = param(10.0, unit='rad/s', doc='natural frequency of the pump lag',
                                          min=0.0, min_exclusive=True)
    pump_damping: float = param(0.7, doc='damping ratio of the pump lag', min=0.0, min_exclusive=True)
    sensor1_gain: float = param(17.134, unit='digits/cm', doc='level sensor 1 calibration', min=0.0,
                                min_exclusive=True)
    sensor2_gain: float = param(17.2543, unit='digits/cm', doc='level sensor 2 calibration', min=0.0,
                                min_exclusive=True)

    CONSTRAINTS = (
        Constraint('pump1_deadzone < 40 (Table 7.1 measures flows from 40 digits on)',
                   lambda p: p['pump1_deadzone'] < PUMP_TABLE_DIGITS[0]),
        Constraint('pump2_deadzone < 40 (Table 7.1 measures flows from 40 digits on)',
                   lambda p: p['pump2_deadzone'] < PUMP_TABLE_DIGITS[0]),
    )


def steady_flows(params: BenchmarkTanksParams | RigTanksParams, h1: float, h2: float,
                 leak1: float = 0.0, leak2: float = 0.0) -> tuple[float, float]:
    """Pump flows ``(Q1, Q2)`` that hold the levels ``h1, h2`` (eq. 7.24-7.25).

    ``Q1 = k1 sq(h1 - h2) + leak1 k3 sqrt(h1)``, ``Q2 = -k1 sq(h1 - h2) + (k2 + leak2 k3) sqrt(h2)``;
    the leaks (clipped to [0, 1]) exist only on the rig. A negative result is a flow no pump gives.
    """
    leak1, leak2 = min(max(leak1, 0.0), 1.0), min(max(leak2, 0.0), 1.0)
    rig = isinstance(params, RigTanksParams)
    if (leak1 or leak2) and not rig:
        msg = 'the benchmark tanks have no leak outlet'
        raise ValueError(msg)
    k3 = params.k3 if rig else 0.0
    pipe = params.k1 * _sq(max(h1, 0.0) - max(h2, 0.0))
    return pipe + leak1 * k3 * _root(h1), -pipe + (params.k2 + leak2 * k3) * _root(h2)


class _TwinTanks(Model):
    """What both tank models share: the set-point check of eq. (7.24)-(7.28)."""

    _k1: float
    _height: float
    _level_unit: str
    _flow_unit: str

    @abc.abstractmethod
    def _outlets(self, disturbance: FloatArray | None) -> tuple[float, float]:
        """``(L1, K2)``: tank 1 drains ``L1 sqrt(h1)`` besides the pipe, tank 2 ``K2 sqrt(h2)``."""

    @abc.abstractmethod
    def _flow_max(self) -> tuple[float, float]:
        """The largest flow of each pump."""

    @abc.abstractmethod
    def _flow_max_text(self, pump: int) -> str:
        """The largest flow of ``pump`` (1 or 2) as it is named in a reason."""

    def _setpoint_levels(self, setpoint: Mapping[str, float]) -> tuple[dict[str, float], list[str]]:
        """The levels named in ``setpoint`` (``{'h1': ..., 'h2': ...}``, either may be missing)."""
        return {n: float(setpoint[n]) for n in ('h1', 'h2') if n in setpoint}, []

    def setpoint_problems(self, setpoint: Mapping[str, float], disturbance: FloatArray | None = None) -> list[str]:
        """Refuse levels below the bottom or above the overflow, and levels no pump flows can hold.

        Both levels given: the steady flows (eq. 7.24-7.25, open leaks included) must lie in
        ``[0, flow max]``. One level given: the other is free, and some level of the other tank
        must keep both steady flows in range (``Q1`` falls and ``Q2`` rises with ``h2``, so that is
        checked at the end of the range that one pump's limits leave).
        """
        levels, problems = self._setpoint_levels(setpoint)
        lu = self._level_unit
        for name, h in levels.items():
            if not math.isfinite(h):
                problems.append(f'{name} = {h} is not a level')
            elif h < 0.0:
                problems.append(f'{name} = {h:g}{lu} < 0: a level cannot be below the bottom of the tank')
            elif h > self._height:
                problems.append(f'{name} = {h:g}{lu} is above the tank height {self._height:g}{lu}: '
                                f'the water would spill over the overflow')
        if problems or not levels:
            return problems
        l1, k2 = self._outlets(disturbance)
        if len(levels) == 2:
            return self._flow_problems(levels['h1'], levels['h2'], l1, k2)
        if 'h1' in levels:
            return self._free_h2_problems(levels['h1'], l1, k2)
        return self._free_h1_problems(levels['h2'], l1, k2)

    def _flows(self, h1: float, h2: float, l1: float, k2: float) -> tuple[float, float, float]:
        pipe = self._k1 * _sq(h1 - h2)
        return pipe, pipe + l1 * _root(h1), -pipe + k2 * _root(h2)

    def _flow_problems(self, h1: float, h2: float, l1: float, k2: float) -> list[str]:
        k1, lu, fu = self._k1, self._level_unit, self._flow_unit
        pipe, q1, q2 = self._flows(h1, h2, l1, k2)
        q1max, q2max = self._flow_max()
        levels = f'h1 = {h1:g}{lu}, h2 = {h2:g}{lu}'
        problems = []
        if q1 < 0.0:
            ratio = 1.0 + (l1 / k1) ** 2
            bound = f'{ratio:.4g} h1 = {ratio * h1:.4g}{lu}' if l1 else f'h1 = {h1:g}{lu}'
            drain = f'more than its leak drains, {l1 * _root(h1):.4g}{fu}' if l1 else 'which has no other outlet'
            problems.append(
                f'h2 = {h2:g}{lu} > {bound}: pump 1 would need a negative flow '
                f'Q1 = {q1:.4g}{fu}: the pipe would bring k1 sqrt(h2 - h1) = {-pipe:.4g}{fu} back into tank 1, '
                f'{drain} (eq. 7.24, 7.26)')
        if q2 < 0.0:
            ratio = k1 ** 2 / (k1 ** 2 + k2 ** 2)
            problems.append(
                f'h2 = {h2:g}{lu} < {ratio:.4g} h1 = {ratio * h1:.4g}{lu}: pump 2 would need a negative flow '
                f'Q2 = {q2:.4g}{fu}: the pipe brings k1 sqrt(h1 - h2) = {pipe:.4g}{fu} into tank 2, more than '
                f'its outlet drains, {k2:.4g} sqrt(h2) = {k2 * _root(h2):.4g}{fu} (eq. 7.25, 7.27)')
        for pump, q, qmax in ((1, q1, q1max), (2, q2, q2max)):
            if q > qmax:
                problems.append(f'{levels}: pump {pump} would need Q{pump} = {q:.4g}{fu}, more than it gives '
                                f'({self._flow_max_text(pump)}) (eq. 7.24, 7.25)')
        return problems

    def _free_h2_problems(self, h1: float, l1: float, k2: float) -> list[str]:
        # Q1(h2) = k1 sq(h1 - h2) + L1 sqrt(h1) falls as h2 rises: 0 <= Q1 <= q1max for h2 in [lo, hi]
        lu, fu = self._level_unit, self._flow_unit
        q1max, q2max = self._flow_max()
        leak = l1 * _root(h1)
        lo = max(0.0, h1 - _sq_inverse((q1max - leak) / self._k1))
        hi = min(self._height, h1 - _sq_inverse(-leak / self._k1))
        if lo > hi:
            return [f'h1 = {h1:g}{lu} (h2 free): pump 1 would need more than it gives '
                    f'({self._flow_max_text(1)}) for every level h2 up to {hi:g}{lu}: its leak alone drains '
                    f'{leak:.4g}{fu}']
        # Q2 rises with h2 and Q2(hi) >= 0 (hi >= h1): feasible unless Q2(lo) is too large
        q2 = self._flows(h1, lo, l1, k2)[2]
        if q2 > q2max:
            return [f'h1 = {h1:g}{lu} (h2 free): pump 1 gives at most {self._flow_max_text(1)}, so tank 2 must '
                    f'stay at h2 >= {lo:.4g}{lu}, where pump 2 would need Q2 = {q2:.4g}{fu}, more than it gives '
                    f'({self._flow_max_text(2)}) (eq. 7.24, 7.25)']
        return []

    def _free_h1_problems(self, h2: float, l1: float, k2: float) -> list[str]:
        # Q2(h1) = -k1 sq(h1 - h2) + K2 sqrt(h2) falls as h1 rises: 0 <= Q2 <= q2max for h1 in [lo, hi]
        lu, fu = self._level_unit, self._flow_unit
        q1max, q2max = self._flow_max()
        outlet = k2 * _root(h2)
        lo = max(0.0, h2 + _sq_inverse((outlet - q2max) / self._k1))
        hi = min(self._height, h2 + _sq_inverse(outlet / self._k1))
        if lo > hi:
            return [f'h2 = {h2:g}{lu} (h1 free): its outlet drains {outlet:.4g}{fu}, more than pump 2 gives '
                    f'({self._flow_max_text(2)}), and the pipe could make up the rest only from h1 >= {lo:.4g}{lu}, '
                    f'above the tank height {self._height:g}{lu}']
        # Q1 rises with h1 and Q1(hi) >= 0 (hi >= h2): feasible unless Q1(lo) is too large
        q1 = self._flows(lo, h2, l1, k2)[1]
        if q1 > q1max:
            return [f'h2 = {h2:g}{lu} (h1 free): pump 2 gives at most {self._flow_max_text(2)}, so tank 1 must '
                    f'stay at h1 >= {lo:.4g}{lu}, where pump 1 would need Q1 = {q1:.4g}{fu}, more than it gives '
                    f'({self._flow_max_text(1)}) (eq. 7.24, 7.25)']
        return []


class TanksBenchmark(_TwinTanks):
    """Chang's coupled tanks with level-dependent capacities (Khan 2003, eq. 7.17-7.19, §7.5.3).

    States and outputs ``h1, h2``; inputs the flows ``q1, q2`` in ``[0, flow_max]`` (clipped in
    ``f`` as well: a pump cannot pump backwards). Starts empty, ``x(0) = 0`` (Fig. 7.32 rises from
    0). No disturbance. Outputs are the levels clipped at 0 (see the module docstring).
    """

    name = 'tanks_benchmark'
    state_names = ('h1', 'h2')
    input_names = ('q1', 'q2')
    output_names = ('h1', 'h2')
    input_units = ('1', '1')                  # Chang's benchmark is dimensionless
    output_units = ('1', '1')

    def __init__(self, params: BenchmarkTanksParams | None = None):
        self.params = p = params or BenchmarkTanksParams()
        self._k1, self._k2, self._qmax = p.k1, p.k2, p.flow_max
        self._c1, self._a1, self._w1 = p.capacity1, p.capacity1_amplitude, p.capacity1_frequency
        self._c2, self._a2, self._w2 = p.capacity2, p.capacity2_amplitude, p.capacity2_frequency
        self._height = math.inf
        self._level_unit = self._flow_unit = ''

    def capacities(self, h1: Value, h2: Value) -> tuple[Value, Value]:
        """``(C1(h1), C2(h2))``, the cross-section areas at the levels."""
        sin = (Batch if is_batch(h1) else SingleRun).sin
        return self._c1 + self._a1 * sin(self._w1 * h1), self._c2 + self._a2 * sin(self._w2 * h2)

    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray) -> FloatArray:
        o = ops(x)
        x, u = o.entries(x), o.entries(u)
        h1, h2 = o.maximum(x[0], 0.0), o.maximum(x[1], 0.0)
        q1, q2 = o.clip(u[0], 0.0, self._qmax), o.clip(u[1], 0.0, self._qmax)
        pipe = self._k1 * _sq(h1 - h2)
        c1, c2 = self.capacities(h1, h2)
        return o.vector((q1 - pipe) / c1, (q2 + pipe - self._k2 * o.sqrt(h2)) / c2)

    def h(self, x: FloatArray) -> FloatArray:
        return np.maximum(x[:2], 0.0)

    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        return np.zeros(2), stack(self._qmax, self._qmax)

    def initial_state(self) -> FloatArray:
        return np.zeros(2)

    def _outlets(self, disturbance: FloatArray | None) -> tuple[float, float]:
        return 0.0, self._k2

    def _flow_max(self) -> tuple[float, float]:
        return self._qmax, self._qmax

    def _flow_max_text(self, pump: int) -> str:
        return f'flow_max = {self._qmax:g}'


class _Pump:
    """One pump of the rig: the digit sent to the D/A for an input, and the flow for a digit.

    Per run in a batch: ``gain`` and ``deadzone`` may be ``(B,)`` arrays (then the tables are
    ``(L, B)``), inputs and commands are ``(B,)``; the commands of a batch are whole numbers
    held as floats.
    """

    def __init__(self, gain: Value, deadzone: Value, table_lpm: tuple[float, ...], curve: str, flow_input: bool):
        self.gain, self.deadzone, self.linear, self.flow_input = gain, deadzone, curve == 'linear', flow_input
        measured = [LPM_TO_CM3S * q for q in table_lpm]
        flows = [minimum(gain * deadzone, measured[0]), *measured]
        top = flows[-1] + (flows[-1] - flows[-2]) * (DIGITS_MAX - PUMP_TABLE_DIGITS[-1]) / (
            PUMP_TABLE_DIGITS[-1] - PUMP_TABLE_DIGITS[-2])
        self.table_digits = stack(deadzone, *PUMP_TABLE_DIGITS, DIGITS_MAX)
        self.table_flows = stack(*flows, top)
        # the rig software's inverse of the table: from (0 flow, 0 digits) through the table
        self.inverse_flows = stack(0.0, *self.table_flows)
        self.inverse_digits = stack(0.0, *self.table_digits)
        self.flow_max = self.flow(DIGITS_MAX)

    def digit(self, u: Value) -> Value:
        """The integer command (0..255) for input ``u`` (a flow request, or a command in digits)."""
        if self.flow_input:
            u = u / self.gain if self.linear else _interp(u, self.inverse_flows, self.inverse_digits)
        if is_batch(u):
            return np.clip(np.floor(u + 0.5), 0.0, DIGITS_MAX)
        return min(max(math.floor(u + 0.5), 0), DIGITS_MAX)

    def flow(self, digit: Value, o: type[SingleRun] | type[Batch] | None = None) -> Value:
        """The pump's flow (cm^3/s) for an integer command (``o``: the operations, if known)."""
        flow = self.gain * digit if self.linear else _interp(digit, self.table_digits, self.table_flows)
        return (o.where if o else where)(digit <= self.deadzone, 0.0, flow)


def _interp(x: Value, xp: FloatArray, fp: FloatArray) -> Value:
    """``numpy.interp`` per run: ``xp``, ``fp`` of shape ``(L,)`` shared or ``(L, B)`` per run.

    Per-run tables use numpy's own formula, ``fp[j] + slope (x - xp[j])`` (ends held), so that
    a run gives what ``numpy.interp`` gives it alone.
    """
    if xp.ndim == 1 and fp.ndim == 1:
        return np.interp(x, xp, fp) if is_batch(x) else float(np.interp(x, xp, fp))
    size, runs = xp.shape[0], max(np.shape(x)[-1:] + xp.shape[1:] + fp.shape[1:])
    xp, fp = np.broadcast_to(xp.reshape(size, -1), (size, runs)), np.broadcast_to(fp.reshape(size, -1), (size, runs))
    x = np.broadcast_to(x, (runs,))
    cols = np.arange(runs)
    j = np.clip(np.sum(xp <= x, axis=0) - 1, 0, size - 2)
    x0, f0 = xp[j, cols], fp[j, cols]
    with np.errstate(all='ignore'):
        slope = (fp[j + 1, cols] - f0) / (xp[j + 1, cols] - x0)
        inside = slope * (x - x0) + f0
    return np.where(x < xp[0], fp[0], np.where(x >= xp[-1], fp[-1], inside))


class TanksRig(_TwinTanks):
    """The Leicester twin-tanks rig (Khan 2003, §7.6): eq. (7.35)-(7.36) plus pumps, leaks, overflow.

    ``A h1' = -k1 sq(h1 - h2) - leak1 k3 sqrt(h1) + q1``,
    ``A h2' =  k1 sq(h1 - h2) - (k2 + leak2 k3) sqrt(h2) + q2``.

    Pumps (§7.6.1, §7.6.5, Table 7.1). The D/A takes an integer command of 0..255 digits. Inputs
    (read-only ``input_units``): ``'flow'`` (default), inputs ``q1, q2`` are flow requests in
    cm^3/s, turned into the digit the rig's software would send by inverting the calibration and
    rounding to the nearest integer (so a request of 0, or any request below the dead zone, sends
    a command that gives no flow); ``'digits'``, inputs ``q1_digits, q2_digits`` are the commands,
    rounded to the nearest integer. Commands saturate at 255, requests at the flow of 255 digits.
    The flow of command ``n``:

    - zero for ``n <= deadzone`` (25 / 30 digits): the seed's pumps "do not respond to digital inputs
      less than 25 / 30", and on the rig a command held at 25 "means zero inflow" (§7.6.5);
    - ``pump_curve = 'linear'``: ``gain * n`` with 0.7913 / 0.9042 cm^3/s per digit (201.8 / 230.6
      cm^3/s at 255, the "200-230" of MODELS.md). The law is ``gain * n``, not
      ``gain * (n - deadzone)``: Table 7.1 has 20.8 / 40 cm^3/s at 40 digits, where ``gain * n``
      gives 31.7 / 36.2 and ``gain * (n - deadzone)`` 11.9 / 9.0; from 60 to 150 digits ``gain * n``
      is within 15 % of the table and ``gain * (n - deadzone)`` 13-57 % low (rms over the table:
      13.0 / 23.6 against 18.1 / 26.6 cm^3/s), so the gains are slopes of lines through the origin. The
      flow jumps from 0 to about 20 / 28 cm^3/s where the pump starts. Above 160 digits the
      measured curve bends over (Table 7.1: 141.7 / 140 cm^3/s at 225 digits) and the linear law
      overestimates by up to 45 %.
    - ``pump_curve = 'table'``: Table 7.1's points (l/min converted to cm^3/s) interpolated
      linearly, starting at the dead zone with the linear law's ``gain * deadzone`` (the table
      starts at 40 digits; capped at the flow measured there, so that the curve stays monotone)
      and extended to 255 digits along its last segment (149.7 / 146.0 cm^3/s).

    Pump lag (read-only ``pump_lag``, §7.6.5): the static flow ``qs`` above drives
    ``q'' = wn^2 (qs - q) - 2 zeta wn q'`` per pump and the tank receives ``max(q, 0)``; the states
    grow by ``pump1_flow, pump1_flow_rate, pump2_flow, pump2_flow_rate`` (start 0).

    Overflow: at or above ``height`` a level derivative is clipped at 0 (the water spills over the
    stand-pipe). Sensors (§7.6.1): outputs ``h1, h2`` in cm (clipped to ``[0, height]``) and
    ``h1_digits, h2_digits`` = 17.134 / 17.2543 digits/cm times them (continuous: the A/D
    quantisation is not modelled). Starts empty, levels 0.
    """

    name = 'tanks_rig'
    state_names = ('h1', 'h2')
    input_names = ('q1', 'q2')
    output_names = ('h1', 'h2', 'h1_digits', 'h2_digits')
    input_units = ('cm^3/s', 'cm^3/s')        # ('digits', 'digits') with input_units = 'digits'
    output_units = ('cm', 'cm', 'digits', 'digits')
    disturbance_names = ('leak1', 'leak2')

    def __init__(self, params: RigTanksParams | None = None):
        self.params = p = params or RigTanksParams()
        flow_input = p.input_units == 'flow'
        self._pumps = (_Pump(p.pump1_gain, p.pump1_deadzone, PUMP1_TABLE_LPM, p.pump_curve, flow_input),
                       _Pump(p.pump2_gain, p.pump2_deadzone, PUMP2_TABLE_LPM, p.pump_curve, flow_input))
        self.input_names = ('q1', 'q2') if flow_input else ('q1_digits', 'q2_digits')
        self.input_units = ('cm^3/s', 'cm^3/s') if flow_input else ('digits', 'digits')
        if p.pump_lag:
            self.state_names = ('h1', 'h2', 'pump1_flow', 'pump1_flow_rate', 'pump2_flow', 'pump2_flow_rate')
        self._lag = p.pump_lag
        self._wn2, self._zwn2 = p.pump_natural_frequency ** 2, 2.0 * p.pump_damping * p.pump_natural_frequency
        self._k1, self._k2, self._k3, self._area, self._height = p.k1, p.k2, p.k3, p.area, p.height
        self._sensor = stack(p.sensor1_gain, p.sensor2_gain)
        self._level_unit, self._flow_unit = ' cm', ' cm^3/s'
        upper = [pump.flow_max for pump in self._pumps] if flow_input else [DIGITS_MAX, DIGITS_MAX]
        self._limits = np.zeros(2), stack(*upper)

    def pump_flows(self, u: FloatArray) -> tuple[tuple[int, int], tuple[float, float]]:
        """The commands sent (digits) and the static pump flows (cm^3/s) for the input ``u``."""
        digits = (self._pumps[0].digit(u[0]), self._pumps[1].digit(u[1]))
        return digits, (self._pumps[0].flow(digits[0]), self._pumps[1].flow(digits[1]))

    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray) -> FloatArray:
        o = ops(x)
        x, u, d = o.entries(x), o.entries(u), o.entries(d)
        pump1, pump2 = self._pumps
        qs1, qs2 = pump1.flow(pump1.digit(u[0]), o), pump2.flow(pump2.digit(u[1]), o)
        if self._lag:
            q1, q2 = o.maximum(x[2], 0.0), o.maximum(x[4], 0.0)
        else:
            q1, q2 = qs1, qs2
        leak1, leak2 = o.clip(d[0], 0.0, 1.0), o.clip(d[1], 0.0, 1.0)
        h1, h2 = o.maximum(x[0], 0.0), o.maximum(x[1], 0.0)
        pipe = self._k1 * _sq(h1 - h2)
        dh1 = (q1 - pipe - leak1 * self._k3 * o.sqrt(h1)) / self._area
        dh2 = (q2 + pipe - (self._k2 + leak2 * self._k3) * o.sqrt(h2)) / self._area
        dh1 = o.where((x[0] >= self._height) & (dh1 > 0.0), 0.0, dh1)   # the overflow
        dh2 = o.where((x[1] >= self._height) & (dh2 > 0.0), 0.0, dh2)
        if not self._lag:
            return o.vector(dh1, dh2)
        wn2, zwn2 = self._wn2, self._zwn2
        return o.vector(dh1, dh2, x[3], wn2 * (qs1 - x[2]) - zwn2 * x[3], x[5], wn2 * (qs2 - x[4]) - zwn2 * x[5])

    def h(self, x: FloatArray) -> FloatArray:
        levels = np.clip(x[:2], 0.0, self._height)
        return np.concatenate((levels, column(self._sensor, levels) * levels))

    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        return self._limits[0].copy(), self._limits[1].copy()

    def initial_state(self) -> FloatArray:
        return np.zeros(len(self.state_names))

    def _setpoint_levels(self, setpoint: Mapping[str, float]) -> tuple[dict[str, float], list[str]]:
        levels, problems = super()._setpoint_levels(setpoint)
        for i, name in enumerate(('h1', 'h2')):
            digits = f'{name}_digits'
            if digits not in setpoint:
                continue
            h = float(setpoint[digits]) / self._sensor[i]
            if name in levels and not math.isclose(h, levels[name], rel_tol=1e-6, abs_tol=1e-9):
                problems.append(f'{name} = {levels[name]:g} cm and {digits} = {setpoint[digits]:g} '
                                f'({h:.4g} cm) ask for different levels')
            levels[name] = h
        return levels, problems

    def _outlets(self, disturbance: FloatArray | None) -> tuple[float, float]:
        leak1, leak2 = (0.0, 0.0) if disturbance is None else np.clip(np.asarray(disturbance, dtype=float), 0.0, 1.0)
        return float(leak1) * self._k3, self._k2 + float(leak2) * self._k3

    def _flow_max(self) -> tuple[float, float]:
        return self._pumps[0].flow_max, self._pumps[1].flow_max

    def _flow_max_text(self, pump: int) -> str:
        return f'{self._pumps[pump - 1].flow_max:.4g} cm^3/s at {DIGITS_MAX} digits'
