"""The academic examples of the thesis: cheap, exact plants for testing the control laws.

Source: M. K. Khan (2003), MODELS.md §5; equation numbers are the thesis's.

- :class:`DoubleIntegrator` (``double_integrator``): ``y'' = F(t, y) + G(t) u`` with
  ``F = f0 + a sin(y) + f_sin sin(t) + f_cos cos(t) + force`` and
  ``G = g0 + g_sin sin(t) + g_cos cos(t)`` (§2.5.4, §4.4, §5.3, eq. 5.31-5.33).
- :class:`LevantTest` (``levant_test``): ``s'' = f + u`` with the disturbance ``f`` driven by a
  switching rule (Example 5.1, eq. 5.36-5.37).
- :class:`UnderwaterVehicle` (``underwater_vehicle``): ``m x'' + c x'|x'| = u`` with a mass
  and drag that vary with ``|x'| t`` (eq. 5.38).
- :class:`JetAircraft` (``jet_aircraft``): ``x' = 0.5 (1 + x^2) w``, ``w' = u / J`` (eq. 5.41).
- :class:`TunnelDiode` (``tunnel_diode``): ``x1' = (-g(x1) + x2) / C``,
  ``x2' = (-x1 - R x2 + u) / L``, time in ns (eq. 5.43-5.44).
- :class:`Spacecraft` (``spacecraft``): ``J1 w1' = (J2 - J3) w2 w3 + u1`` and cyclic (eq. 6.26).
- :class:`TwoInput` (``two_input``): ``x1' = cos(x2) + sin(t) + u1``,
  ``x2' = x1 + sin(t) + u2`` (eq. 6.23).

The functions :func:`jet_drift_over_gain`, :func:`tunnel_diode_known_drift`,
:func:`tunnel_diode_drift_over_gain` and :func:`spacecraft_drift` give the parts of the
drift that the thesis's controllers compute from the measured output (state-dependent gains,
eq. 5.42; known drift fed back, eq. 5.45 and eq. 6.29).

Sampling: the thesis gives no sample time for these examples (only 0.1 ms for the
super-twisting study of §4.4). Recommended: ``dt = 1e-3`` (in the model's time unit: seconds,
nanoseconds for the tunnel diode) with RK4 and ``substeps = 1``. Measured along closed-loop
runs with the thesis's gains (Khan's law, §5.5 and §6.4), ``dt * |lambda_max|`` of the
Jacobian is 5e-4 (``DoubleIntegrator``, ``sin_y``), 0 (``LevantTest``: a nilpotent chain),
1.2e-4 (``JetAircraft``), 5e-4 (``TunnelDiode``), 5.6e-4 (``Spacecraft``), 7.9e-4
(``TwoInput``) and 0.024 (``UnderwaterVehicle``, 20 s): the last grows with ``t`` through
``d sin(|x'| t) / dx' = t cos(|x'| t)``, so use ``substeps = 2`` for runs much longer than
20 s at large speeds. ``f`` of ``LevantTest`` switches inside a step and the ``|x'|`` terms
are not smooth, so RK4 there is first order across a switch.

Every model serves a batch of runs too (:mod:`plant_sim.arrays`): ``f``, ``h``,
``input_limits`` and ``stopped`` take ``(n, B)`` states and parameters whose numeric fields
are ``(B,)`` arrays; ``setpoint_problems`` and ``stop_reason`` are for one run.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from plant_sim.arrays import Value, as_value, sign, stack
from plant_sim.batch import ops, sin
from plant_sim.model import FloatArray, Model
from plant_sim.schema import Constraint, param

# --------------------------------------------------------------------------- helpers


def _rate_of_held_problems(setpoint: Mapping[str, float], position: str, rate: str, unit: str = '') -> list[str]:
    """A position held at a set point does not move: its rate set point must be 0."""
    if position in setpoint and rate in setpoint and setpoint[rate] != 0.0:
        return [f'{rate} = {setpoint[rate]:g}{unit} != 0 while {position} = {setpoint[position]:g} is held: '
                f'a position that stays constant has zero rate']
    return []


def _limit_problem(what: str, needed: float, limit: float, name: str, why: str) -> list[str]:
    if abs(needed) > limit:
        return [f'{what} needs |{name}| = {abs(needed):.4g} > limit {limit:g}: {why}']
    return []


#: One period of the 2 pi-periodic terms in t, for worst cases over time.
_PHASES = np.linspace(0.0, 2.0 * math.pi, 721)

# --------------------------------------------------------------------------- double integrator

#: Coefficients of ``F`` and ``G`` when ``variant = custom``: ``y'' = u``.
_DOUBLE_INTEGRATOR_COEFFICIENTS = {'f0': 0.0, 'a': 0.0, 'f_sin': 0.0, 'f_cos': 0.0,
                                   'g0': 1.0, 'g_sin': 0.0, 'g_cos': 0.0}

#: The seed's variants: coefficients that differ from ``y'' = u``.
DOUBLE_INTEGRATOR_VARIANTS: dict[str, dict[str, float]] = {
    'custom': {},                                        # the coefficient parameters
    'sin_y': {'a': -0.25},                               # §2.5.4, eq. 2.33: y'' = u - 0.25 sin y
    'drift_1': {'f0': 1.0},                              # eq. 5.31: y'' = 1 + u
    'drift_2': {'f0': 2.0},                              # §4.4, Fig. 4.4(b), 5.10(b): f = 2
    'drift_2sin': {'f_sin': 2.0},                        # §4.4, Fig. 4.5, 5.10(c): f = 2 sin t
    'eq_5_32': {'f0': 1.0, 'g0': 2.0, 'g_sin': 1.0},     # y'' = 1 + (2 + sin t) u
    'eq_5_33': {'f_cos': 1.0, 'g0': 2.0, 'g_cos': 1.0},  # y'' = cos t + (2 + cos t) u
}


def _double_integrator_coefficients(values: Mapping[str, Any]) -> dict[str, Value]:
    if values['variant'] == 'custom':
        return {n: as_value(values[n]) for n in _DOUBLE_INTEGRATOR_COEFFICIENTS}
    return {**_DOUBLE_INTEGRATOR_COEFFICIENTS, **DOUBLE_INTEGRATOR_VARIANTS[values['variant']]}


def _gain_stays_positive(c: Mapping[str, float]) -> bool:
    return c['g0'] > abs(c['g_sin']) + abs(c['g_cos'])


class _Example(Model):
    """What the examples share: full-state outputs, a symmetric input limit, a fixed start.

    ``start`` is the documented initial state; ``limit`` names the params field that bounds
    every input (``|u_i| <= limit``).
    """

    start: tuple[float, ...]
    limit: str

    def h(self, x: FloatArray) -> FloatArray:
        return np.array(x, dtype=float)

    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        lim = stack(*[getattr(self.params, self.limit)] * len(self.input_names))
        return -lim, lim

    def initial_state(self) -> FloatArray:
        return np.array(self.start)


@dataclass(frozen=True)
class DoubleIntegratorParams:
    """``y'' = F(t, y) + G(t) u``, ``F = f0 + a sin(y) + f_sin sin(t) + f_cos cos(t)``,
    ``G = g0 + g_sin sin(t) + g_cos cos(t)``; defaults ``y'' = u`` (§4.4, §5.3).

    ``variant`` picks one of the seed's cases (:data:`DOUBLE_INTEGRATOR_VARIANTS`): ``sin_y``
    (a = -0.25, §2.5.4), ``drift_1`` / ``drift_2`` / ``drift_2sin`` (f = 1, 2, 2 sin t, §4.4
    and §5.3), ``eq_5_32`` (``1 + (2 + sin t) u``), ``eq_5_33`` (``cos t + (2 + cos t) u``).
    A named variant sets the coefficients itself and refuses other values of them; ``custom``
    (the default) uses the coefficient parameters, so ``f = 0`` is the default.

    Choice: ``u_max = 100`` (the thesis's examples have no input limit; 100 is far above the
    ``2 lambda - u0`` of any of its gains).
    """

    variant: str = param('custom', doc='seed case (custom: the coefficients below)',
                         choices=tuple(DOUBLE_INTEGRATOR_VARIANTS))
    f0: float = param(_DOUBLE_INTEGRATOR_COEFFICIENTS['f0'], doc='constant drift in F')
    a: float = param(_DOUBLE_INTEGRATOR_COEFFICIENTS['a'], doc='matched term a sin(y) in F')
    f_sin: float = param(_DOUBLE_INTEGRATOR_COEFFICIENTS['f_sin'], doc='f_sin sin(t) in F')
    f_cos: float = param(_DOUBLE_INTEGRATOR_COEFFICIENTS['f_cos'], doc='f_cos cos(t) in F')
    g0: float = param(_DOUBLE_INTEGRATOR_COEFFICIENTS['g0'], doc='constant part of the input gain G')
    g_sin: float = param(_DOUBLE_INTEGRATOR_COEFFICIENTS['g_sin'], doc='g_sin sin(t) in G')
    g_cos: float = param(_DOUBLE_INTEGRATOR_COEFFICIENTS['g_cos'], doc='g_cos cos(t) in G')
    u_max: float = param(100.0, doc='input limit (+-)', min=0.0, min_exclusive=True)

    CONSTRAINTS = (
        Constraint('variant other than custom keeps f0, a, f_sin, f_cos, g0, g_sin, g_cos at their defaults',
                   lambda p: p['variant'] == 'custom' or all(
                       p[n] == v for n, v in _DOUBLE_INTEGRATOR_COEFFICIENTS.items())),
        Constraint('g0 > |g_sin| + |g_cos| (G > 0 at every t, the sign the laws assume)',
                   lambda p: _gain_stays_positive(_double_integrator_coefficients(p)), hard=False),
    )

    def coefficients(self) -> dict[str, float]:
        """The coefficients in force: the variant's, or the parameters for ``custom``."""
        return _double_integrator_coefficients(self.__dict__)


class DoubleIntegrator(_Example):
    """``y'' = F(t, y) + G(t) u`` (MODELS.md §5). States and outputs ``y, dy``; input ``u``
    clipped to ``+-u_max``; disturbance ``force`` added to ``F``. Starts at ``(1, 0)``
    (choice: a unit error at rest; the seed does not state the starts of Figs. 5.1-5.10)."""

    name = 'double_integrator'
    state_names = ('y', 'dy')
    input_names = ('u',)
    output_names = ('y', 'dy')
    input_units = ('1',)                      # a normalised plant: no physical units
    output_units = ('1', '1')
    start = (1.0, 0.0)
    limit = 'u_max'
    disturbance_names = ('force',)

    def __init__(self, params: DoubleIntegratorParams | None = None):
        self.params = params or DoubleIntegratorParams()
        c = self.params.coefficients()
        self._c = (c['f0'], c['a'], c['f_sin'], c['f_cos'], c['g0'], c['g_sin'], c['g_cos'])

    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray) -> FloatArray:
        f0, a, f_sin, f_cos, g0, g_sin, g_cos = self._c
        st, ct = math.sin(t), math.cos(t)
        o = ops(x)
        drift = f0 + a * o.sin(x[0]) + f_sin * st + f_cos * ct + d[0]
        return o.vector(x[1], drift + (g0 + g_sin * st + g_cos * ct) * u[0])

    def setpoint_problems(self, setpoint: Mapping[str, float], disturbance: FloatArray | None = None) -> list[str]:
        problems = _rate_of_held_problems(setpoint, 'y', 'dy')
        if 'y' not in setpoint or problems:
            return problems
        f0, a, f_sin, f_cos, g0, g_sin, g_cos = self._c
        force = 0.0 if disturbance is None else float(disturbance[0])
        drift = f0 + a * math.sin(setpoint['y']) + force + f_sin * np.sin(_PHASES) + f_cos * np.cos(_PHASES)
        gain = g0 + g_sin * np.sin(_PHASES) + g_cos * np.cos(_PHASES)
        if np.any((gain <= 0.0) & (drift != 0.0)):
            return [f'holding y = {setpoint["y"]:g} needs u = -F/G, but the input gain G = g0 + g_sin sin t + '
                    f'g_cos cos t reaches {gain.min():.3g} <= 0 while the drift F is not 0']
        needed = float(np.max(np.abs(drift / gain)))
        return _limit_problem(f'holding y = {setpoint["y"]:g}', needed, self.params.u_max, 'u',
                              'G u must cancel the drift F in steady state (y\'\' = 0)')


# --------------------------------------------------------------------------- Levant's test


@dataclass(frozen=True)
class LevantTestParams:
    """Example 5.1 (eq. 5.36-5.37): ``mu = 0.1``, ``F = 0.5`` (``f_max``), ``g = 1``.

    Choice: ``u_max = 100`` (no limit in the seed; its gains give ``|u| <= 2 lambda - u0 = 11``).
    """

    mu: float = param(0.1, doc='mu: rate of f while s ds < 0 and |f| <= f_max',
                      min=0.0, min_exclusive=True)
    f_max: float = param(0.5, doc='F: beyond |f| > f_max, f returns at rate 1', min=0.0, min_exclusive=True)
    u_max: float = param(100.0, doc='input limit (+-)', min=0.0, min_exclusive=True)


class LevantTest(_Example):
    """Levant's test plant (Khan 2003, Example 5.1): ``s'' = f + u`` with the disturbance
    ``f`` as a third state::

        f' = -sign(f)          if |f| > F
           = -mu sign(s')      if s s' < 0 and |f| <= F
           = 0                 otherwise

    Outputs ``s, ds, f``. Starts at ``(s, s', f) = (0, 5, 0)`` (the seed's first case; the seed
    does not give ``f(0)``: 0 is the choice, the middle of ``|f| <= F``). The second case
    ``(0, 0.001, 0)`` is set through the plant node's ``initial_state``.
    """

    name = 'levant_test'
    state_names = ('s', 'ds', 'f')
    input_names = ('u',)
    output_names = ('s', 'ds', 'f')
    input_units = ('1',)                      # a normalised plant: no physical units
    output_units = ('1', '1', '1')
    start = (0.0, 5.0, 0.0)
    limit = 'u_max'

    def __init__(self, params: LevantTestParams | None = None):
        self.params = params or LevantTestParams()

    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray) -> FloatArray:
        o = ops(x)
        s, ds, dist = o.entries(x)
        rate = o.where(abs(dist) > self.params.f_max, -sign(dist), o.where(s * ds < 0.0, -self.params.mu * sign(ds), 0.0))
        return o.vector(ds, dist + o.entries(u)[0], rate)

    def setpoint_problems(self, setpoint: Mapping[str, float], disturbance: FloatArray | None = None) -> list[str]:
        problems = _rate_of_held_problems(setpoint, 's', 'ds')
        if 'f' in setpoint:
            problems.append(f'f = {setpoint["f"]:g} cannot be set: f is the test\'s own disturbance, driven by '
                            f'its switching rule (eq. 5.37), and the input u does not enter its equation')
        if 's' in setpoint:
            problems += _limit_problem(f'holding s = {setpoint["s"]:g}', self.params.f_max, self.params.u_max, 'u',
                                       'u = -f must cancel a disturbance that ranges over |f| <= F')
        return problems


# --------------------------------------------------------------------------- underwater vehicle


@dataclass(frozen=True)
class UnderwaterVehicleParams:
    """``m x'' + c x'|x'| = u`` with ``m = m0 + m1 sin(|x'| t)``, ``c = c0 + c1 sin(|x'| t)``
    (eq. 5.38; Slotine and Li's vehicle): ``m0 = 3, m1 = 1.5, c0 = 1.2, c1 = 0.2`` (§5.5.1).

    Units: the seed gives none; SI is assumed (m, kg, kg/m, N). Choice: ``force_max = 20 N``,
    above the ``2 lambda - u0 = 13`` that the seed's gains can ask for (Fig. 5.15 stays
    within +-10) and enough to hold 3.7 m/s against the largest drag (the seed assumes
    ``|x'| < 1``).
    """

    mass: float = param(3.0, unit='kg', doc='m0: mean mass', min=0.0, min_exclusive=True)
    mass_variation: float = param(1.5, unit='kg', doc='m1: amplitude of m = m0 + m1 sin(|dx| t)')
    drag: float = param(1.2, unit='kg/m', doc='c0: mean drag coefficient', min=0.0)
    drag_variation: float = param(0.2, unit='kg/m', doc='c1: amplitude of c = c0 + c1 sin(|dx| t)')
    force_max: float = param(20.0, unit='N', doc='propeller force limit (+-)', min=0.0, min_exclusive=True)

    CONSTRAINTS = (
        Constraint('mass > |mass_variation| (a positive mass)', lambda p: p['mass'] > abs(p['mass_variation'])),
        Constraint('drag >= |drag_variation| (drag never pushes)', lambda p: p['drag'] >= abs(p['drag_variation'])),
    )


class UnderwaterVehicle(_Example):
    """Underwater vehicle (Khan 2003, eq. 5.38): states and outputs ``x`` (m), ``dx`` (m/s),
    input ``force`` (N). Starts at ``[0.5, 0]`` (§5.5.1)."""

    name = 'underwater_vehicle'
    state_names = ('x', 'dx')
    input_names = ('force',)
    output_names = ('x', 'dx')
    input_units = ('N',)
    output_units = ('m', 'm/s')
    start = (0.5, 0.0)
    limit = 'force_max'

    def __init__(self, params: UnderwaterVehicleParams | None = None):
        self.params = params or UnderwaterVehicleParams()
        p = self.params
        self._m = (p.mass, p.mass_variation, p.drag, p.drag_variation)

    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray) -> FloatArray:
        m0, m1, c0, c1 = self._m
        v, o = x[1], ops(x)
        phase = o.sin(abs(v) * t)
        return o.vector(v, (u[0] - (c0 + c1 * phase) * v * abs(v)) / (m0 + m1 * phase))

    def setpoint_problems(self, setpoint: Mapping[str, float], disturbance: FloatArray | None = None) -> list[str]:
        problems = _rate_of_held_problems(setpoint, 'x', 'dx', ' m/s')
        if 'dx' in setpoint and not problems:
            v = setpoint['dx']
            p = self.params
            problems += _limit_problem(f'holding dx = {v:g} m/s', (p.drag + abs(p.drag_variation)) * v * v,
                                       p.force_max, 'force', 'the propeller must balance the drag c dx|dx|, '
                                       'and c reaches c0 + |c1| as sin(|dx| t) sweeps')
        return problems


# --------------------------------------------------------------------------- jet aircraft


@dataclass(frozen=True)
class JetAircraftParams:
    """Single-axis jet-controlled aircraft (eq. 5.41): ``J = 70 kg m^2`` (§5.5.2).

    Choices: ``torque_max = 100 N m`` (the seed's gains ``lambda = 4 u0``, ``u0 <= 2 + 3.6``
    need at most ``2 lambda - u0 = 7 u0 = 40 N m``); ``x_max = 100``: the run stops beyond it,
    at ``theta = 2 atan(100) = 178.9 deg``, next to the singularity of the Cayley-Rodrigues
    parameter at 180 deg.
    """

    inertia: float = param(70.0, unit='kg m^2', doc='J: moment of inertia about the main axis',
                           min=0.0, min_exclusive=True)
    torque_max: float = param(100.0, unit='N m', doc='jet torque limit (+-)', min=0.0, min_exclusive=True)
    x_max: float = param(100.0, doc='|x| beyond which the run stops (theta near 180 deg)',
                         min=0.0, min_exclusive=True)


def jet_drift_over_gain(x: float | FloatArray, params: JetAircraftParams | None = None,
                        rate_bound: float = 0.2) -> float | FloatArray:
    """Bound of ``|F| / G`` for the jet aircraft's output ``y = x - X`` (eq. 5.42).

    With ``x' = 0.5 (1 + x^2) w`` and ``w' = u / J``::

        y'' = x x' w + 0.5 (1 + x^2) w' = 0.5 x (1 + x^2) w^2 + 0.5 (1 + x^2) u / J

    so ``G = (1 + x^2) / (2 J)`` and ``F = 0.5 x (1 + x^2) w^2``. ``w`` is not measured; in
    terms of the output rate, ``w = 2 y' / (1 + x^2)`` and ``F = 2 x y'^2 / (1 + x^2)``. With
    the seed's bound ``|y'| <= rate_bound = 0.2`` (§5.5.2)::

        |F| / G <= 4 J rate_bound^2 |x| / (1 + x^2)^2 = 0.16 J |x| / (1 + x^2)^2

    a function of the measured ``x = y + X`` only; its largest value is ``0.16 J * 0.325 = 3.64``
    at ``x = 1/sqrt(3)``. The seed's gain is ``u0 = 2 + F/G(y)``.
    """
    inertia = (params or JetAircraftParams()).inertia
    return 4.0 * inertia * rate_bound**2 * np.abs(x) / (1.0 + x * x) ** 2


class JetAircraft(_Example):
    """Single-axis jet-controlled aircraft (Khan 2003, eq. 5.41)::

        x' = 0.5 (1 + x^2) w,    w' = u / J

    ``x = tan(theta / 2)`` is the Cayley-Rodrigues attitude parameter, ``w`` (rad/s) the main
    axis rate, ``u`` (N m) the jet torque. Outputs ``x``, ``w`` and ``theta = 2 atan(x)`` (rad).
    The seed's set point is ``x = 1.5`` (§5.5.2); every attitude with ``w = 0`` is a steady
    state with ``u = 0``. Starts at rest at ``x = 1.6`` (the seed's text gives no start; the
    axis of Fig. 5.16(a) tops at 1.6 and the rate of Fig. 5.16(b) dips to -0.08 rad/s, which is
    what the seed's controller does from ``(1.6, 0)``; from ``x = 0`` the rate exceeds the
    seed's bound ``|y'| <= 0.2`` and the same gains overshoot through the singularity).
    """

    name = 'jet_aircraft'
    state_names = ('x', 'w')
    input_names = ('torque',)
    output_names = ('x', 'w', 'theta')
    input_units = ('N m',)
    output_units = ('1', 'rad/s', 'rad')       # x = tan(theta/2) is a number
    start = (1.6, 0.0)
    limit = 'torque_max'

    def __init__(self, params: JetAircraftParams | None = None):
        self.params = params or JetAircraftParams()
        self._inv_j = 1.0 / self.params.inertia

    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray) -> FloatArray:
        return ops(x).vector(0.5 * (1.0 + x[0] * x[0]) * x[1], u[0] * self._inv_j)

    def h(self, x: FloatArray) -> FloatArray:
        o = ops(x)
        return o.vector(x[0], x[1], 2.0 * o.atan(x[0]))

    def stopped(self, x: FloatArray) -> bool | FloatArray:
        return ops(x).where(abs(x[0]) <= self.params.x_max, False, True)    # NaN is not within x_max

    def stop_reason(self, x: FloatArray) -> str | None:
        if not self.stopped(x):
            return None
        return (f'|x| = {abs(x[0]):.4g} > x_max = {self.params.x_max:g}: the attitude theta = 2 atan(x) is '
                f'within {180.0 - math.degrees(2.0 * math.atan(self.params.x_max)):.2g} deg of the '
                f'Cayley-Rodrigues singularity at 180 deg')

    def setpoint_problems(self, setpoint: Mapping[str, float], disturbance: FloatArray | None = None) -> list[str]:
        problems = []
        if setpoint.get('w', 0.0) != 0.0:
            w = setpoint['w']
            problems.append(f'w = {w:g} rad/s != 0 cannot be held: the attitude keeps turning, and '
                            f'x = tan(theta/2) reaches infinity (theta = 180 deg) within 2 pi/|w| = '
                            f'{2.0 * math.pi / abs(w):.3g} s')
        x = setpoint.get('x')
        if 'theta' in setpoint:
            theta = setpoint['theta']
            if not abs(theta) < math.pi:
                return [*problems, f'theta = {theta:g} rad is outside (-pi, pi): x = tan(theta/2) has no '
                                   f'finite value there']
            if x is None:
                x = math.tan(0.5 * theta)
            elif abs(2.0 * math.atan(x) - theta) > 1e-9:
                problems.append(f'x = {x:g} means theta = 2 atan(x) = {2.0 * math.atan(x):.6g} rad, '
                                f'not {theta:g}')
        if x is not None and abs(x) > self.params.x_max:
            problems.append(f'x = {x:g} is beyond x_max = {self.params.x_max:g}, next to the Cayley-Rodrigues '
                            f'singularity at theta = 180 deg where the run stops')
        return problems


# --------------------------------------------------------------------------- tunnel diode

#: Khalil's tunnel diode characteristic ``h(v) = sum c_i v^i`` (mA, v in V), lowest order first
#: (H. K. Khalil, *Nonlinear Systems*, 3rd ed., §1.2.2, Fig. 1.2).
KHALIL_DIODE = (0.0, 17.76, -103.79, 229.62, -226.31, 83.72)

_KHALIL = np.polynomial.Polynomial(KHALIL_DIODE)


def _khalil_current(v: Value) -> Value:
    """:data:`KHALIL_DIODE` at ``v`` per run by Horner's rule (fast inside ``f``)."""
    c0, c1, c2, c3, c4, c5 = KHALIL_DIODE
    return c0 + v * (c1 + v * (c2 + v * (c3 + v * (c4 + v * c5))))


#: Diode characteristics: ``(g, g')`` on arrays and ``g`` per run (a float, or ``(B,)``).
_DIODES: dict[str, tuple[Callable[[Any], Any], Callable[[Any], Any], Callable[[Value], Value]]] = {
    'sin': (np.sin, np.cos, sin),
    'khalil': (_KHALIL, _KHALIL.deriv(), _khalil_current),
}


@dataclass(frozen=True)
class TunnelDiodeParams:
    """Tunnel diode circuit (§5.5.3; Khalil's *Nonlinear Systems*): ``R = 1.5 kOhm``,
    ``C = 2 pF``, ``L = 5 uH``, with time in ns, currents in mA and voltages in V, so that
    ``1/C = 0.5 V/(mA ns)``, ``1/L = 0.2 mA/(V ns)`` and ``R = 1.5 V/mA`` (eq. 5.43).

    ``characteristic`` is the diode current ``g(x1)``: ``sin`` (eq. 5.44, the seed's choice) or
    ``khalil`` (the quintic :data:`KHALIL_DIODE` of Khalil's example, three equilibria for
    ``E = 1.2 V``). Choice: ``voltage_limit = 50 V``, above the ``2 lambda - u0 = 7 u0 <= 42 V``
    of the seed's gains (``u0 = |5 cos y - 3| + 2 <= 10``) plus the known-drift feedback.
    """

    characteristic: str = param('sin', doc='diode current g(x1): sin (eq. 5.44) or khalil (quintic)',
                                choices=tuple(_DIODES))
    resistance: float = param(1.5, unit='kOhm', doc='R: series resistance', min=0.0)
    capacitance: float = param(2.0, unit='pF', doc='C: diode capacitance', min=0.0, min_exclusive=True)
    inductance: float = param(5.0, unit='uH', doc='L: series inductance', min=0.0, min_exclusive=True)
    voltage_limit: float = param(50.0, unit='V', doc='source voltage E limit (+-)', min=0.0, min_exclusive=True)


def tunnel_diode_known_drift(y: float | FloatArray, params: TunnelDiodeParams | None = None) -> float | FloatArray:
    """The part of ``y''`` that depends on the measured ``y = x1`` only (eq. 5.45).

    With ``x1' = (-g(x1) + x2) / C`` and ``x2' = (-x1 - R x2 + u) / L``, ``x2 = C y' + g(y)``::

        y'' = (-g'(y) y' + x2') / C
            = -(y + R g(y)) / (C L)  -  (g'(y) / C + R / L) y'  +  u / (C L)

    For the seed's values (``C L = 10``, ``g = sin``): ``y'' = -0.1 (y + 1.5 sin y)
    - 0.1 (5 cos y + 3) y' + 0.1 u``. This function returns the first term,
    ``-(y + R g(y)) / (C L)``; a controller cancels it with ``u = y + R g(y) + ...``, which is
    also the steady input that holds ``y``.

    The seed's ``0.1 (y - 1.5 sin y)`` comes from eq. 5.43 as it is printed,
    ``x1' = -0.5 g(x1) - 0.5 x2``, ``x2' = -0.2 x1 - 0.3 x2 + 0.2 u``: there ``x2 = -2 y' - sin y``
    and ``y'' = -0.5 cos(y) y' - 0.5 x2' = 0.1 (y - 1.5 sin y) - 0.1 (5 cos y + 3) y' - 0.1 u``,
    with a negative gain ``G = -0.1``. MODELS.md's equations (Khalil's circuit, where the
    inductor current charges the diode's capacitance, ``C x1' = -g(x1) + x2``) are used here,
    hence the other sign. Neither form gives the seed's bound ``|5 cos y - 3|``: both give
    ``|5 cos y + 3| |y'|`` (see :func:`tunnel_diode_drift_over_gain`).
    """
    p = params or TunnelDiodeParams()
    g = _DIODES[p.characteristic][0]
    return -(y + p.resistance * g(y)) / (p.capacitance * p.inductance)


def tunnel_diode_drift_over_gain(y: float | FloatArray, params: TunnelDiodeParams | None = None,
                                 rate_bound: float = 1.0) -> float | FloatArray:
    """Bound of ``|F| / G`` of the unknown part ``-(g'(y)/C + R/L) y'`` of ``y''``, for
    ``|y'| <= rate_bound`` (the seed assumes 1): ``|L g'(y) + R C| rate_bound``, which is
    ``|5 cos y + 3|`` for the seed's values (see :func:`tunnel_diode_known_drift`)."""
    p = params or TunnelDiodeParams()
    slope = _DIODES[p.characteristic][1]
    return np.abs(p.inductance * slope(y) + p.resistance * p.capacitance) * rate_bound


class TunnelDiode(_Example):
    """Tunnel diode circuit (Khan 2003, eq. 5.43-5.44), time in ns::

        x1' = 0.5 (-g(x1) + x2),    x2' = 0.2 (-x1 - 1.5 x2 + u),    g(x1) = sin(x1)

    ``x1`` (V) is the voltage across the diode, ``x2`` (mA) the inductor current, ``u = E``
    (V) the source voltage. The controlled output is ``x1``; ``x2`` is an output too (Fig. 5.19b).
    Steady states for a constant ``E``: ``x2 = g(x1)``, ``x1 + R g(x1) = E``.

    The seed's control task is ``x1 -> 0`` (§5.5.3; with ``g = sin`` the origin is an
    equilibrium for ``E = 0``). It gives no start; choice ``x(0) = (0.5, 0)``: under the seed's
    controller ``x1`` then stays within [-0.05, 0.5] V and ``x2`` within [-0.95, 0.5] mA, inside
    the axes of Fig. 5.19 ([-0.2, 0.6] V and [-1.5, 0.5] mA).
    """

    name = 'tunnel_diode'
    state_names = ('x1', 'x2')
    input_names = ('voltage',)
    output_names = ('x1', 'x2')
    input_units = ('V',)
    output_units = ('V', 'mA')
    time_unit = 'ns'
    start = (0.5, 0.0)
    limit = 'voltage_limit'

    def __init__(self, params: TunnelDiodeParams | None = None):
        self.params = params or TunnelDiodeParams()
        p = self.params
        self._g, _, self._g_scalar = _DIODES[p.characteristic]
        self._rates = (1.0 / p.capacitance, 1.0 / p.inductance, p.resistance)

    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray) -> FloatArray:
        inv_c, inv_l, r = self._rates
        return ops(x).vector(inv_c * (x[1] - self._g_scalar(x[0])), inv_l * (u[0] - x[0] - r * x[1]))

    def equilibria(self, voltage: float) -> FloatArray:
        """The steady states ``(x1, x2)`` for a constant source voltage, one per row.

        ``x1 + R g(x1) = E``: for ``g = sin`` the roots lie in ``|x1 - E| <= R``, which is
        scanned for sign changes and refined by bisection; for ``khalil`` the polynomial's
        real roots.
        """
        p = self.params
        if p.characteristic == 'khalil':
            roots = (_KHALIL * p.resistance + np.polynomial.Polynomial([-voltage, 1.0])).roots()
            x1 = np.sort(roots[np.abs(roots.imag) < 1e-9].real)
        else:
            grid = np.linspace(voltage - p.resistance - 1e-9, voltage + p.resistance + 1e-9, 4001)
            residual = grid + p.resistance * np.sin(grid) - voltage
            brackets = np.flatnonzero(residual[:-1] * residual[1:] < 0.0)
            x1 = np.sort(np.concatenate([grid[residual == 0.0], [
                _bisect(lambda v: v + p.resistance * math.sin(v) - voltage, grid[i], grid[i + 1]) for i in brackets]]))
        return np.column_stack([x1, self._g(x1)]) if x1.size else np.zeros((0, 2))

    def setpoint_problems(self, setpoint: Mapping[str, float], disturbance: FloatArray | None = None) -> list[str]:
        p = self.params
        g = self._g
        if 'x1' in setpoint:
            v = setpoint['x1']
            current = float(g(v))
            if 'x2' in setpoint and abs(setpoint['x2'] - current) > 1e-9:
                return [f'x2 = {setpoint["x2"]:g} mA cannot go with x1 = {v:g} V: in a steady state the '
                        f'capacitor carries no current, so x2 equals the diode current g(x1) = {current:.4g} mA']
            return _limit_problem(f'holding x1 = {v:g} V', v + p.resistance * current, p.voltage_limit, 'E',
                                  'the source must supply x1 + R g(x1) in steady state')
        if 'x2' in setpoint:
            current = setpoint['x2']
            voltages = _diode_voltages(p.characteristic, current, -p.resistance * current)
            if voltages.size == 0:
                return [f'x2 = {current:g} mA cannot be held: in a steady state x2 equals the diode current '
                        f'g(x1) = sin(x1), which never exceeds 1 mA in magnitude']
            needed = float(np.min(np.abs(voltages + p.resistance * current)))
            return _limit_problem(f'holding x2 = {current:g} mA', needed, p.voltage_limit, 'E',
                                  'the source must supply x1 + R x2 at a diode voltage x1 with g(x1) = x2')
        return []


def _bisect(fun: Callable[[float], float], lo: float, hi: float) -> float:
    flo = fun(lo)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        fmid = fun(mid)
        if (fmid < 0.0) == (flo < 0.0):
            lo, flo = mid, fmid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _diode_voltages(characteristic: str, current: float, near: float) -> FloatArray:
    """Diode voltages ``v`` with ``g(v) = current``: all of them for the quintic, the ones of
    each branch of ``asin`` nearest to ``near`` for ``sin``; empty when there is none."""
    if characteristic == 'khalil':
        roots = (_KHALIL - current).roots()
        return roots[np.abs(roots.imag) < 1e-9].real
    if abs(current) > 1.0:
        return np.zeros(0)
    bases = np.array([math.asin(current), math.pi - math.asin(current)])
    return bases + 2.0 * math.pi * np.round((near - bases) / (2.0 * math.pi))


# --------------------------------------------------------------------------- spacecraft


@dataclass(frozen=True)
class SpacecraftParams:
    """Rigid spacecraft (eq. 6.26): principal moments ``J = [2500, 6500, 8500] kg m^2`` (§6.4).

    Choice: ``torque_max = 20 kN m`` per axis. The seed's input is an angular acceleration
    (its Fig. 6.4 stays within +-1 rad/s^2), i.e. torques up to ``J_i`` N m; Khan's law with
    the seed's gains (dynamic form) asks up to 5-9 kN m from :meth:`Spacecraft.initial_state`.
    """

    j1: float = param(2500.0, unit='kg m^2', doc='J1: moment of inertia about axis 1', min=0.0, min_exclusive=True)
    j2: float = param(6500.0, unit='kg m^2', doc='J2: moment of inertia about axis 2', min=0.0, min_exclusive=True)
    j3: float = param(8500.0, unit='kg m^2', doc='J3: moment of inertia about axis 3', min=0.0, min_exclusive=True)
    torque_max: float = param(20000.0, unit='N m', doc='torque limit per axis (+-)', min=0.0, min_exclusive=True)

    CONSTRAINTS = (
        Constraint('j1, j2, j3 satisfy the triangle inequality (a rigid body: each moment <= sum of the others)',
                   lambda p: 2.0 * max(p['j1'], p['j2'], p['j3']) <= p['j1'] + p['j2'] + p['j3'], hard=False),
    )

    def euler_coefficients(self) -> FloatArray:
        """``a = [(J2 - J3)/J1, (J3 - J1)/J2, (J1 - J2)/J3]`` (eq. 6.27)."""
        return np.array([(self.j2 - self.j3) / self.j1, (self.j3 - self.j1) / self.j2,
                         (self.j1 - self.j2) / self.j3])


def spacecraft_drift(w: FloatArray, params: SpacecraftParams | None = None) -> FloatArray:
    """The known drift of eq. 6.26, ``[(J2 - J3) w2 w3 / J1, (J3 - J1) w3 w1 / J2,
    (J1 - J2) w1 w2 / J3]`` (rad/s^2), from measured rates ``w`` (first axis of size 3).

    A controller that commands ``u_i = J_i (z_i - drift_i(w))`` leaves ``w_i' = z_i``: fed
    back this way (MODELS.md §5, eq. 6.29) the channels decouple into integrators.
    """
    a = (params or SpacecraftParams()).euler_coefficients()
    w = np.asarray(w, dtype=float)
    return np.array([a[0] * w[1] * w[2], a[1] * w[2] * w[0], a[2] * w[0] * w[1]])


class Spacecraft(_Example):
    """Rigid spacecraft, MIMO (Khan 2003, Example 6.2, eq. 6.26)::

        J1 w1' = (J2 - J3) w2 w3 + u1    and cyclic

    States and outputs ``w1, w2, w3`` (rad/s, body rates about the principal axes); inputs
    ``u1, u2, u3`` (N m). Each rate has relative degree 1; the seed (§6.4) runs one Khan law
    per axis on ``v = u'`` (dynamic form: the chattering of Fig. 6.5 stays in ``v``), with
    state-dependent ``u0_i = |a_i| (|w_j| + |w_k|)`` from ``|w'| <= 1``. With ``u = 0`` the
    kinetic energy ``sum J w^2 / 2`` and the angular momentum ``|J w|`` are conserved. The seed's
    text gives no initial rates and the OCR of its Fig. 6.3 keeps only tick labels, the largest
    being 0.4, 0.5 and 0.6 rad/s for ``w1``, ``w2``, ``w3``; choice ``w(0) = (0.4, 0.5, 0.6)``.
    """

    name = 'spacecraft'
    state_names = ('w1', 'w2', 'w3')
    input_names = ('u1', 'u2', 'u3')
    output_names = ('w1', 'w2', 'w3')
    input_units = ('N m', 'N m', 'N m')
    output_units = ('rad/s', 'rad/s', 'rad/s')
    start = (0.4, 0.5, 0.6)
    limit = 'torque_max'

    def __init__(self, params: SpacecraftParams | None = None):
        self.params = params or SpacecraftParams()
        p = self.params
        self._a = tuple(as_value(v) for v in p.euler_coefficients())
        self._inv_j = (1.0 / p.j1, 1.0 / p.j2, 1.0 / p.j3)

    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray) -> FloatArray:
        a1, a2, a3 = self._a
        b1, b2, b3 = self._inv_j
        w1, w2, w3 = x
        return ops(x).vector(a1 * w2 * w3 + b1 * u[0], a2 * w3 * w1 + b2 * u[1], a3 * w1 * w2 + b3 * u[2])

    def setpoint_problems(self, setpoint: Mapping[str, float], disturbance: FloatArray | None = None) -> list[str]:
        p = self.params
        inertia = (p.j1, p.j2, p.j3)
        problems = []
        for i in range(3):
            j, k = (i + 1) % 3, (i + 2) % 3
            names = (f'w{i + 1}', f'w{j + 1}', f'w{k + 1}')
            if not all(n in setpoint for n in names):
                continue   # a free rate can settle at 0, where axis i needs no torque
            torque = (inertia[k] - inertia[j]) * setpoint[names[1]] * setpoint[names[2]]
            problems += _limit_problem(f'holding {names[1]} = {setpoint[names[1]]:g} and {names[2]} = '
                                       f'{setpoint[names[2]]:g} rad/s', torque, p.torque_max, f'u{i + 1}',
                                       f'u{i + 1} must cancel the gyroscopic torque (J{j + 1} - J{k + 1}) '
                                       f'{names[1]} {names[2]} to keep {names[0]} constant')
        return problems


# --------------------------------------------------------------------------- two-input example


@dataclass(frozen=True)
class TwoInputParams:
    """Example 6.1 (eq. 6.23): no physical parameters. Choice: ``u_max = 10`` per input; the
    steady inputs are ``-(1 + sin t)`` and ``-sin t`` (§6.4) and the seed's Fig. 6.2 stays
    within +-4."""

    u_max: float = param(10.0, doc='input limit per channel (+-)', min=0.0, min_exclusive=True)


class TwoInput(_Example):
    """Two-input example (Khan 2003, Example 6.1, eq. 6.23)::

        x1' = cos(x2) + sin(t) + u1,    x2' = x1 + sin(t) + u2

    States and outputs ``x1, x2``; inputs ``u1, u2``. At the origin the inputs are
    ``u1 = -(1 + sin t)``, ``u2 = -sin t``. Each output has relative degree 1; the seed (§6.4)
    differentiates once and runs one Khan law per channel on ``v = u'`` (dynamic form), so that
    ``u`` is continuous. The seed gives no start (the OCR of Fig. 6.1 keeps only a tick at
    -0.5); choice ``x(0) = (0.5, -0.5)``, where ``|x1'| < 2`` and ``|x2'| < 3`` (the seed's bounds)
    hold for small inputs.
    """

    name = 'two_input'
    state_names = ('x1', 'x2')
    input_names = ('u1', 'u2')
    output_names = ('x1', 'x2')
    input_units = ('1', '1')                  # a normalised plant: no physical units
    output_units = ('1', '1')
    start = (0.5, -0.5)
    limit = 'u_max'

    def __init__(self, params: TwoInputParams | None = None):
        self.params = params or TwoInputParams()

    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray) -> FloatArray:
        st = math.sin(t)
        o = ops(x)
        return o.vector(o.cos(x[1]) + st + u[0], x[0] + st + u[1])

    def setpoint_problems(self, setpoint: Mapping[str, float], disturbance: FloatArray | None = None) -> list[str]:
        lim = self.params.u_max
        problems = []
        if 'x1' in setpoint:
            # u1 = -cos(x2) - sin t; a free x2 can sit where cos(x2) = 0
            cos_x2 = abs(math.cos(setpoint['x2'])) if 'x2' in setpoint else 0.0
            problems += _limit_problem(f'holding x1 = {setpoint["x1"]:g}', cos_x2 + 1.0, lim, 'u1',
                                       'u1 = -cos(x2) - sin(t) must cancel the drift of x1 at every t')
        if 'x2' in setpoint:
            # u2 = -x1 - sin t; a free x1 can sit at 0
            x1 = abs(setpoint['x1']) if 'x1' in setpoint else 0.0
            problems += _limit_problem(f'holding x2 = {setpoint["x2"]:g}', x1 + 1.0, lim, 'u2',
                                       'u2 = -x1 - sin(t) must cancel the drift of x2 at every t')
        return problems
