"""Anti-lock braking: the quarter-vehicle model of Khan (2003) §5.6 with tyre-road friction curves.

States ``x1 = v / Rw`` (vehicle speed over wheel radius, rad/s), ``x2`` wheel angular speed
(rad/s), ``x3`` brake torque (N m) and ``distance`` (m travelled since t = 0). Input
``brake_torque`` demand ``u`` (N m). Slip ``lam = (x2 - x1) / x1`` (eq. 5.47), negative when
braking. With braking signs (``mu < 0`` when ``lam < 0``), MODELS.md §4::

    Mv Rw x1' =  Nw Nv mu(lam) - Fa(v),            Fa = ca v |v|, v = Rw x1
    Jw x2'    = -Rw Nv mu(lam) - Bw x2 - x3 sat(x2 / w_lock)
    tau_b x3' = -x3 + Kb u,                        u in [0, Tmax / Kb], so x3 stays in [0, Tmax]
    distance' =  v

``sat`` clips to [-1, 1]. Nv is the normal load of one wheel and ``Nw Nv`` that of the vehicle
(Table 5.1: ``Mv = 1000 kg, Nv = 2287 N, Rw = 0.31 m, Nw = 4, Jw = 0.65 kg m^2``).

Road models (``mu`` dimensionless):

- ``seed``: the thesis's curve ``mu = 2 mu_p lam_p lam / (lam_p^2 + lam^2)``, ``lam_p = -0.175``,
  ``mu_p = -0.5`` (Table 5.1); its peak is ``(lam_p, mu_p)``.
- Burckhardt ``mu = sign(lam) (c1 (1 - exp(-c2 |lam|)) - c3 |lam|)`` with the presets of
  Kiencke & Nielsen (*Automotive Control Systems*) listed in MODELS.md §4: dry asphalt, wet
  asphalt, dry concrete, snow, ice. Peak ``lam* = -ln(c1 c2 / c3) / c2`` (dry asphalt: -0.170,
  ``mu* = -1.170``). Ice has ``c3 = 0`` and no peak: its "peak" is the slip where
  ``|mu| = 0.99 c1`` (``lam = -ln(100) / c2 = -0.015``); on ice a locked wheel brakes as well as
  ABS does (``mu(-1) = -c1``).

The road is the disturbance ``d[0]``: the index of the road in :data:`ROAD_NAMES`
(``dry_asphalt, wet_asphalt, dry_concrete, snow, ice, seed``: the Burckhardt presets in the
order of MODELS.md, then the thesis's curve), so a scenario can schedule
dry -> wet -> ice. Without a disturbance the road is dry asphalt (index 0); plant nodes
take the road at ``t = 0`` and its schedule as the parameters ``road``, ``road_times`` and
``road_values``.

Choices (MODELS.md §4, found to work by an independent simulation; all parameters):
``Bw = 0.05 N m s``, ``ca = 0.37 N s^2/m^2`` (``0.5 rho Cd A`` with ``rho = 1.2 kg/m^3`` and
``Cd A = 0.62 m^2``), ``tau_b = 0.02 s`` (0.01-0.05 also works), ``Kb = 1`` (``u`` is a torque
demand in N m), ``Tmax = 2000 N m``, ``v0 = 20 m/s`` with the wheel rolling freely
(``x2 = x1``) and no brake torque; the run ends when ``v < v_stop = 1 m/s``. Choices of this
module:

- Brake as Coulomb friction regularised below ``w_lock = 0.5 rad/s`` (``lock_speed``): a
  brake cannot turn a wheel backwards. The road torque ``-Rw Nv mu`` is >= 0 while braking, so
  the locked wheel rests at ``x2 = w_lock Rw Nv |mu| / x3`` (0.13 rad/s, a 4 cm/s creep, on dry
  asphalt at full torque) instead of 0. ``x2 >= 0`` holds with RK4 because the linear decay in
  the regularised band never crosses zero, provided a sub-step cannot jump over the band:
  ``h (Tmax + Rw Nv |mu*|) / Jw < w_lock``, i.e. ``h < 1.1e-4 s``. The exact "hold at 0" would
  need a state projection, which a fixed-step integrator of ``f`` cannot do.
- Slip at standstill: ``lam = (x2 - x1) / max(x1, v_guard / Rw)`` with ``v_guard = 0.5 m/s``
  (``slip_guard_speed``, <= ``v_stop`` so that it does not act during a run). Below it the
  friction force fades linearly with the speeds, so the vehicle settles at rest without
  reversing and without NaN.
- ``mu`` is not an output: ``h(x)`` has no ``d``, and the road in force is known to whoever
  schedules it; :func:`friction` gives ``mu`` for a road and a slip.

Figures of merit: :func:`ideal_stopping_distance` (``(v0^2 - v_end^2) / (2 g_eff |mu*|)``,
``g_eff = Nw Nv / Mv = 9.15 m/s^2``, drag excluded) and :func:`locked_wheel_stop` (full brake
torque from ``v0``, drag included). From 20 m/s to ``v_end = v_stop = 1 m/s`` the ideal distances
are 18.6 m (dry asphalt) and 43.6 m (seed curve), and the locked-wheel stops 28.1 m and 122.0 m
(MODELS.md: 18.6, 43.6, 28.2, 122 m). On ice the locked wheel (377.8 m) beats the 0.99-rule
"ideal" (440.6 m).

Sampling: ``dt = Ts = 1e-4 s`` (MODELS.md) with RK4 ``substeps = 4``. The stiffest mode is the
wheel near zero slip: ``|lambda| = (Rw Nv / Jw + Nw Nv / (Mv Rw)) mu'(0) / x1``, i.e.
``1.05e4 / v`` (1/s, v in m/s) on dry asphalt, the steepest curve (``mu'(0) = c1 c2 - c3 = 30.2``):
5.2e2 1/s at 20 m/s, 1.05e4 1/s at ``v_stop = 1 m/s`` and 2.1e4 1/s at the slip guard speed
0.5 m/s, where it stops growing. The regularised brake adds ``x3 / (Jw w_lock) <= 6.2e3 1/s`` (to
the wheel mode once both speeds are near zero: 2.7e4 1/s at standstill) and the actuator
``1/tau_b = 50 1/s``. With ``h = dt / substeps = 2.5e-5 s``, ``h |lambda| <= 0.26`` down to
``v_stop`` and ``<= 0.68`` at standstill (numerical Jacobian over the slip range [-1, 0], every
road, brake off and full), well inside RK4's stability limit 2.79; ``substeps = 2`` is still
stable (0.52 at ``v_stop``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from plant_sim.arrays import Value, is_batch, stack
from plant_sim.batch import ops
from plant_sim.model import FloatArray, Model, ModelError
from plant_sim.schema import Constraint, param


@dataclass(frozen=True)
class Burckhardt:
    """Burckhardt curve ``mu = sign(lam) (c1 (1 - exp(-c2 |lam|)) - c3 |lam|)``."""

    c1: float
    c2: float
    c3: float

    def __call__(self, lam: float) -> float:
        a = abs(lam)
        m = -self.c1 * math.expm1(-self.c2 * a) - self.c3 * a   # expm1: exact slope at tiny slips
        return m if lam >= 0.0 else -m

    def curve(self, lam: FloatArray) -> FloatArray:
        a = np.abs(lam)
        return np.sign(lam) * (-self.c1 * np.expm1(-self.c2 * a) - self.c3 * a)

    def peak(self) -> tuple[float, float]:
        """Braking peak ``(lam*, mu*)``; for ``c3 = 0`` the slip where ``|mu| = 0.99 c1``."""
        if self.c3 == 0.0:
            lam = -math.log(100.0) / self.c2
        else:
            lam = -math.log(self.c1 * self.c2 / self.c3) / self.c2
        return lam, self(lam)


@dataclass(frozen=True)
class SeedCurve:
    """The thesis's curve ``mu = 2 mu_p lam_p lam / (lam_p^2 + lam^2)`` (§5.6, Table 5.1)."""

    lam_p: float
    mu_p: float

    def __call__(self, lam: float) -> float:
        return 2.0 * self.mu_p * self.lam_p * lam / (self.lam_p * self.lam_p + lam * lam)

    def curve(self, lam: FloatArray) -> FloatArray:
        lam = np.asarray(lam, dtype=float)
        return 2.0 * self.mu_p * self.lam_p * lam / (self.lam_p ** 2 + lam ** 2)

    def peak(self) -> tuple[float, float]:
        return self.lam_p, self.mu_p


#: Friction curves by road name (MODELS.md §4); the order is that of the ``road`` disturbance.
ROADS: dict[str, Burckhardt | SeedCurve] = {
    'dry_asphalt': Burckhardt(1.2801, 23.99, 0.52),
    'wet_asphalt': Burckhardt(0.857, 33.822, 0.347),
    'dry_concrete': Burckhardt(1.1973, 25.168, 0.5373),
    'snow': Burckhardt(0.1946, 94.129, 0.0646),
    'ice': Burckhardt(0.05, 306.39, 0.0),
    'seed': SeedCurve(-0.175, -0.5),
}
ROAD_NAMES: tuple[str, ...] = tuple(ROADS)


def _road(road: str) -> Burckhardt | SeedCurve:
    try:
        return ROADS[road]
    except KeyError:
        msg = f'unknown road {road!r}; roads: {", ".join(ROAD_NAMES)}'
        raise ModelError(msg) from None


def friction(road: str, lam: float | FloatArray) -> float | FloatArray:
    """Adhesion coefficient ``mu(lam)`` of ``road`` (negative when braking); vectorised."""
    curve = _road(road)
    return curve(float(lam)) if np.ndim(lam) == 0 else curve.curve(np.asarray(lam, dtype=float))


def peak_slip(road: str) -> tuple[float, float]:
    """``(lam*, mu*)``: the braking slip of largest |mu| of ``road`` (ice: ``|mu| = 0.99 c1``)."""
    return _road(road).peak()


@dataclass(frozen=True)
class AbsParams:
    """Quarter-vehicle braking model; Table 5.1 of Khan (2003) and the choices of MODELS.md §4."""

    vehicle_mass: float = param(1000.0, unit='kg', doc='Mv, vehicle mass (Table 5.1)', min=0.0, min_exclusive=True)
    wheel_load: float = param(2287.0, unit='N', doc='Nv, normal load on one wheel (Table 5.1)',
                              min=0.0, min_exclusive=True)
    wheel_radius: float = param(0.31, unit='m', doc='Rw, wheel radius (Table 5.1)', min=0.0, min_exclusive=True)
    wheel_count: int = param(4, doc='Nw, number of wheels (Table 5.1)', min=1)
    wheel_inertia: float = param(0.65, unit='kg m^2', doc='Jw, wheel inertia (Table 5.1)', min=0.0, min_exclusive=True)
    bearing_friction: float = param(0.05, unit='N m s', doc='Bw, viscous wheel bearing friction (MODELS.md choice)',
                                    min=0.0)
    drag_coefficient: float = param(0.37, unit='N s^2/m^2', doc='ca, aerodynamic drag Fa = ca v|v| (MODELS.md choice)',
                                    min=0.0)
    brake_time_constant: float = param(0.02, unit='s', doc='tau_b, brake actuator lag (MODELS.md choice)',
                                       min=0.0, min_exclusive=True)
    brake_gain: float = param(1.0, doc='Kb, brake torque per unit of demand (MODELS.md choice)',
                              min=0.0, min_exclusive=True)
    max_brake_torque: float = param(2000.0, unit='N m', doc='Tmax, largest brake torque (MODELS.md choice)',
                                    min=0.0, min_exclusive=True)
    initial_speed: float = param(20.0, unit='m/s', doc='v0, speed at t = 0, wheel rolling freely (MODELS.md)',
                                 min=0.0, min_exclusive=True)
    stop_speed: float = param(1.0, unit='m/s', doc='v_stop, the run ends below this speed (MODELS.md)',
                              min=0.0, min_exclusive=True)
    lock_speed: float = param(0.5, unit='rad/s', doc='w_lock, wheel speed below which the brake torque fades '
                              'linearly (regularised Coulomb friction: no backward turning)', min=0.0,
                              min_exclusive=True)
    slip_guard_speed: float = param(0.5, unit='m/s', doc='v_guard, slip = (x2 - x1) / max(x1, v_guard / Rw) '
                                    'at standstill', min=0.0, min_exclusive=True)

    CONSTRAINTS = (
        Constraint('slip_guard_speed <= stop_speed (exact slip during a run)',
                   lambda p: p['slip_guard_speed'] <= p['stop_speed']),
        Constraint('stop_speed < initial_speed', lambda p: p['stop_speed'] < p['initial_speed']),
    )

    @property
    def g_eff(self) -> float:
        """``Nw Nv / Mv`` (m/s^2): the deceleration per unit of |mu|, drag excluded."""
        return self.wheel_count * self.wheel_load / self.vehicle_mass


class AntilockBrake(Model):
    """Quarter-vehicle ABS plant (Khan 2003, §5.6, eq. 5.46-5.47; MODELS.md §4).

    States ``x1 = v/Rw`` (rad/s), ``x2`` wheel speed (rad/s), ``x3`` brake torque (N m),
    ``distance`` (m). Input ``brake_torque`` demand (N m) in ``[0, Tmax/Kb]``. Disturbance
    ``road``: index into :data:`ROAD_NAMES`. Outputs ``slip``, ``speed`` (m/s), ``wheel_speed``
    (``x2 Rw``, m/s), ``brake_torque`` (N m), ``distance`` (m).

    A batch of runs (:mod:`plant_sim.arrays`): the numeric parameters may be ``(B,)`` arrays
    (:func:`plant_sim.batch.stack_params`), each run may be on its own road, and
    :meth:`stopped` says which runs have stopped.
    """

    name = 'abs'
    state_names = ('x1', 'x2', 'x3', 'distance')
    input_names = ('brake_torque',)
    output_names = ('slip', 'speed', 'wheel_speed', 'brake_torque', 'distance')
    input_units = ('N m',)
    output_units = ('1', 'm/s', 'm/s', 'N m', 'm')
    disturbance_names = ('road',)
    disturbance_levels = {'road': ROAD_NAMES}

    def __init__(self, params: AbsParams | None = None):
        self.params = p = params or AbsParams()
        self._curves: dict[float, Callable[[float], float]] = {float(i): ROADS[n] for i, n in enumerate(ROAD_NAMES)}
        self._rw = p.wheel_radius
        self._x1_guard = p.slip_guard_speed / p.wheel_radius
        self._mass_force = p.wheel_count * p.wheel_load / (p.vehicle_mass * p.wheel_radius)
        self._drag = p.drag_coefficient / (p.vehicle_mass * p.wheel_radius)   # times v|v|, gives x1'
        self._road_torque = p.wheel_radius * p.wheel_load / p.wheel_inertia
        self._bearing = p.bearing_friction / p.wheel_inertia
        self._brake = 1.0 / p.wheel_inertia
        self._lock = 1.0 / p.lock_speed
        self._gain = p.brake_gain
        self._tau = p.brake_time_constant

    def _curve(self, level: float) -> Callable[[float], float]:
        curve = self._curves.get(level)
        if curve is None:
            msg = f'abs: road index {level} is not one of 0..{len(ROAD_NAMES) - 1} ({", ".join(ROAD_NAMES)})'
            raise ModelError(msg)
        return curve

    def _friction(self, level: Value, lam: Value) -> Value:
        """``mu(lam)`` on the road of index ``level``, per run (a batch's runs may be on different roads)."""
        if not is_batch(level):
            curve = self._curve(level)
            return curve.curve(lam) if is_batch(lam) else curve(lam)
        first = level[0]
        # every run on one road, the usual batch: counted rather than np.all (2 us against 5.5 a
        # call at B = 3 to 1000; f runs 16 times a step, so it was a tenth of a batch's cost)
        if not np.count_nonzero(level != first):
            return self._curve(first).curve(lam)
        mu = np.empty(np.shape(lam))
        known = np.zeros(level.shape, dtype=bool)
        for index, curve in self._curves.items():
            runs = level == index
            if runs.any():
                mu[runs] = curve.curve(lam[runs])
                known |= runs
        if not known.all():
            self._curve(level[~known][0])   # refuses it by name
        return mu

    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray) -> FloatArray:
        o = ops(x)
        x1, x2, x3 = o.entries(x)[:3]
        mu = self._friction(d[0], (x2 - x1) / o.maximum(x1, self._x1_guard))
        v = self._rw * x1
        grip = o.clip(x2 * self._lock, -1.0, 1.0)
        return o.vector(
            self._mass_force * mu - self._drag * v * abs(v),
            -self._road_torque * mu - self._bearing * x2 - self._brake * x3 * grip,
            (self._gain * u[0] - x3) / self._tau,
            v,
        )

    def h(self, x: FloatArray) -> FloatArray:
        o, x1 = ops(x), x[0]
        return o.vector((x[1] - x1) / o.maximum(x1, self._x1_guard), self._rw * x1, self._rw * x[1], x[2], x[3])

    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        return np.array([0.0]), np.array([self.params.max_brake_torque / self.params.brake_gain])

    def initial_state(self) -> FloatArray:
        w = self.params.initial_speed / self._rw
        return stack(w, w, 0.0, 0.0)

    def road_at(self, disturbance: FloatArray | None) -> str:
        """Name of the road that ``disturbance`` selects (default: dry asphalt)."""
        if disturbance is None:
            return ROAD_NAMES[0]
        level = float(np.asarray(disturbance, dtype=float)[0])
        self._curve(level)
        return ROAD_NAMES[int(level)]

    def setpoint_problems(self, setpoint: Mapping[str, float], disturbance: FloatArray | None = None) -> list[str]:
        """Refuse a slip that is not negative or lies beyond the road's peak, and unholdable speeds/torques."""
        p = self.params
        problems = []
        if 'slip' in setpoint:
            lam = setpoint['slip']
            road = self.road_at(disturbance)
            lam_star, mu_star = peak_slip(road)
            if lam >= 0.0:
                problems.append(f'slip = {lam:g} is not negative: a brake only makes the wheel slower than the '
                                f'vehicle, lam = (x2 - x1)/x1 < 0 (eq. 5.47)')
            elif lam < lam_star:
                mu = friction(road, lam)
                why = (f'there |mu| = {abs(mu):.4g} has fallen, so more brake torque lowers the braking force '
                       f'and the wheel runs into lock' if abs(mu) < abs(mu_star) else
                       f'{road} has no peak: beyond lam* dmu/dlam is under 1 % of its value at zero slip, so '
                       f'the brake torque barely sets the slip and more slip gains under 1 % of force; a locked '
                       f'wheel brakes as well')
                problems.append(f'slip = {lam:g} is beyond the peak of {road}: lam* = {lam_star:.3f} '
                                f'(mu* = {mu_star:.4g}); {why}')
        if 'brake_torque' in setpoint:
            torque = setpoint['brake_torque']
            if not 0.0 <= torque <= p.max_brake_torque:
                problems.append(f'brake_torque = {torque:g} N m is outside [0, Tmax = {p.max_brake_torque:g}] N m')
        for name in ('speed', 'wheel_speed'):
            if setpoint.get(name, 0.0) > 0.0:
                problems.append(f'{name} = {setpoint[name]:g} m/s cannot be held: the quarter vehicle has no drive '
                                f'torque, drag and the brake only slow it down')
        return problems

    def stopped(self, x: FloatArray) -> bool | NDArray[np.bool_]:
        """Whether the vehicle is below ``stop_speed``, per run (:meth:`stop_reason` says so for one run)."""
        below = self._rw * x[0] < self.params.stop_speed
        return below if is_batch(below) else bool(below)

    def stop_reason(self, x: FloatArray) -> str | None:
        v = self._rw * x[0]
        if v < self.params.stop_speed:
            digits = 2
            while round(v, digits) >= self.params.stop_speed and digits < 9:   # so that v reads below v_stop
                digits += 1
            return f'vehicle stopped: v = {v:.{digits}f} m/s < {self.params.stop_speed:g} m/s after {x[3]:.1f} m'
        return None


def ideal_stopping_distance(params: AbsParams, road: str, v0: float, v_end: float = 0.0) -> float:
    """``(v0^2 - v_end^2) / (2 g_eff |mu*|)`` (m): braking at the peak all the way, drag excluded."""
    return (v0 * v0 - v_end * v_end) / (2.0 * params.g_eff * abs(peak_slip(road)[1]))


class BrakingStop(NamedTuple):
    """Where and when a braking run reached ``stop_speed``."""

    distance: float
    duration: float


def locked_wheel_stop(params: AbsParams, road: str, max_time: float = 120.0) -> BrakingStop:
    """Brake with full torque (demand ``Tmax / Kb``) from ``initial_speed`` on ``road`` until ``v = stop_speed``.

    The wheel locks within about 0.1 s and then slides; drag is included. Integrated with
    scipy's LSODA (stiff, adaptive: the regularised locked wheel is stiff and the slide slow),
    ``rtol = 1e-8``, ending on the event ``v = stop_speed``.
    """
    model = AntilockBrake(params)
    _road(road)
    u = np.array([params.max_brake_torque / params.brake_gain])
    d = np.array([float(ROAD_NAMES.index(road))])

    def stopped(t: float, x: FloatArray) -> float:
        return params.wheel_radius * x[0] - params.stop_speed

    stopped.terminal = True   # type: ignore[attr-defined]
    stopped.direction = -1.0  # type: ignore[attr-defined]
    from scipy.integrate import solve_ivp  # scipy loads in 0.5 s: only when a figure of merit is asked for
    sol = solve_ivp(lambda t, x: model.f(t, x, u, d), (0.0, max_time), model.initial_state(), method='LSODA',
                    rtol=1e-8, atol=1e-8, events=stopped)
    if not sol.t_events[0].size:
        msg = f'abs: no stop within {max_time:g} s on {road}'
        raise ModelError(msg)
    return BrakingStop(float(sol.y_events[0][0][3]), float(sol.t_events[0][0]))
