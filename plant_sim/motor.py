"""DC servo motor: the identified Feedback MS150 Mk2 model of the thesis and a physical one.

Source: M. K. Khan (2003), §7.2.1, eq. (7.1); calibrations from Fig. 7.11 and Fig. 7.18.

Both models serve one run and a batch of runs (:mod:`plant_sim.arrays`): their parameters may
be ``(B,)`` arrays (:func:`plant_sim.batch.stack_params`), states ``(3, B)``.
"""

from __future__ import annotations

from dataclasses import dataclass
import numpy as np

from plant_sim.arrays import stack
from plant_sim.batch import ops
from plant_sim.model import FloatArray, Model
from plant_sim.schema import Constraint, param


@dataclass(frozen=True)
class MotorParams:
    """Identified linear model ``x' = A x + b u + e_omega * load_gain * load_torque``.

    ``A = [[0, a12, 0], [0, a22, a23], [0, a32, a33]]``, ``b = [0, 0, b3]`` (eq. 7.1), in the
    units of the identification: ``theta`` in potentiometer volts, ``omega`` in
    tachogenerator volts, ``u`` in volts. Static gains: ``omega/u = 26.76``,
    ``theta'/u = 49.95`` per volt.

    Choices (not in the thesis), documented here and made parameters:

    - ``voltage_limit = 10 V``: the +-10 V D/A range of the rig's dSPACE board.
    - ``load_gain = 0.5 (V/s) / (N mm)``: how the eddy-current brake's torque (60 N mm at
      686 rpm in the rig, §7.4.4) decelerates the tachogenerator voltage. With it 60 N mm is
      about a quarter of the drive the thesis's gains deliver.
    """

    a12: float = param(1.8665, unit='1/s', doc='A[0,1]: theta rate per tacho volt')
    a22: float = param(-2.0652, unit='1/s', doc='A[1,1]: speed damping')
    a23: float = param(25.989, unit='V/(s A)', doc='A[1,2]: current to speed')
    a32: float = param(-63.5268, unit='A/(s V)', doc='A[2,1]: back-emf')
    a33: float = param(-141.0943, unit='1/s', doc='A[2,2]: armature R/L')
    b3: float = param(2000.0, unit='A/(s V)', doc='b[2]: voltage to current rate')
    voltage_limit: float = param(10.0, unit='V', doc='armature voltage limit (+-)', min=0.0, min_exclusive=True)
    load_gain: float = param(0.5, unit='V/(s N mm)', doc='speed deceleration per N mm of load torque', min=0.0)
    deg_per_volt: float = param(33.8836, unit='deg/V', doc='position calibration (Fig. 7.11)')
    deg_offset: float = param(39.5011, unit='deg', doc='position calibration offset')
    rpm_per_volt: float = param(352.03, unit='rpm/V', doc='speed calibration (Fig. 7.18)')
    rpm_offset: float = param(-9.8518, unit='rpm', doc='speed calibration offset')

    CONSTRAINTS = (Constraint('a33 < 0 (stable armature)', lambda p: p['a33'] < 0),)

    def matrices(self) -> tuple[FloatArray, FloatArray]:
        """``(A, b)`` of eq. (7.1): ``(3, 3)`` and ``(3,)``, or ``(3, 3, B)`` and ``(3, B)`` when
        entries vary over a batch of runs (:func:`plant_sim.batch.stack_params`)."""
        entries = stack(0.0, self.a12, 0.0, 0.0, self.a22, self.a23, 0.0, self.a32, self.a33)
        return entries.reshape(3, 3, *entries.shape[1:]), stack(0.0, 0.0, self.b3)


class DCMotor(Model):
    """The identified MS150 Mk2 servo motor (Khan 2003, eq. 7.1).

    States ``theta`` (pot V), ``omega`` (tacho V), ``current`` (A); input ``voltage`` (V),
    clipped to ``+-voltage_limit``; disturbance ``load_torque`` (N mm, on the speed equation).
    Outputs: ``theta`` and ``omega`` in model units, and ``theta_deg`` / ``speed_rpm`` through
    the rig's calibrations (offsets included). Starts at rest: ``x(0) = 0``.
    """

    name = 'motor'
    state_names = ('theta', 'omega', 'current')
    input_names = ('voltage',)
    output_names = ('theta', 'omega', 'theta_deg', 'speed_rpm')
    input_units = ('V',)
    output_units = ('V', 'V', 'deg', 'rpm')    # theta: potentiometer volts, omega: tachometer volts
    disturbance_names = ('load_torque',)

    def __init__(self, params: MotorParams | None = None):
        self.params = params or MotorParams()
        self._a, self._b = self.params.matrices()

    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray) -> FloatArray:
        p = self.params
        if x.ndim == 1:
            # one run: the three rows of eq. (7.1) (A has five non-zeros) on Python floats, in
            # the batch's order of operations (a run of a batch equals its single run bit for
            # bit): 1.5 us a call against 5.2 us for the matrix product A x + b u + e d
            _, omega, current = x.tolist()
            volts, load = float(u[0]), float(d[0])
            return np.array((p.a12 * omega, p.a22 * omega + p.a23 * current - p.load_gain * load,
                             p.a32 * omega + p.a33 * current + p.b3 * volts))
        # a batch: the same rows in place on (B,) rows with per-run or shared constants: a third
        # of the per-run matrix product's cost
        omega, current = x[1], x[2]
        dx = np.empty(x.shape)
        np.multiply(p.a12, omega, out=dx[0])
        speed, amps = dx[1], dx[2]
        np.multiply(p.a22, omega, out=speed)
        speed += p.a23 * current
        speed -= p.load_gain * d[0]
        np.multiply(p.a32, omega, out=amps)
        amps += p.a33 * current
        amps += p.b3 * u[0]
        return dx

    def linear_system(self) -> tuple[FloatArray, FloatArray]:
        """``(A, [b | e])`` of eq. (7.1): the load torque's column ``e = [0, -load_gain, 0]``."""
        p = self.params
        g = stack(0.0, 0.0, 0.0, -p.load_gain, p.b3, 0.0)
        return self._a, g.reshape(3, 2, *g.shape[1:])

    def h(self, x: FloatArray) -> FloatArray:
        p = self.params
        if x.ndim == 1:   # one run on Python floats (numpy's scalars cost several times more), as f
            theta, omega, _ = x.tolist()
            return np.array((theta, omega, p.deg_per_volt * theta + p.deg_offset, p.rpm_per_volt * omega + p.rpm_offset))
        return ops(x).vector(x[0], x[1], p.deg_per_volt * x[0] + p.deg_offset, p.rpm_per_volt * x[1] + p.rpm_offset)

    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        lim = self.params.voltage_limit    # (1,) bounds, (1, B) when the limit varies over a batch
        return np.array([-lim]), np.array([lim])

    def initial_state(self) -> FloatArray:
        return np.zeros(3)

    def dc_gain(self) -> FloatArray:
        """Steady ``d/dt`` of the states per volt: ``[theta', omega, current]`` (theta ramps; one run)."""
        a, b = self._a[1:, 1:], self._b[1:]
        omega_i = -np.linalg.solve(a, b)
        return np.array([self.params.a12 * omega_i[0], omega_i[0], omega_i[1]])


@dataclass(frozen=True)
class PhysicalMotorParams:
    """A permanent-magnet DC motor from its physical constants.

    ``J omega' = kt i - b omega - tau_l``, ``L i' = u - R i - ke omega``, ``theta' = omega``.
    Defaults: Quanser QUBE-Servo 2 (Rm = 8.4 Ohm, kt = km = 0.042, Jeq = 2.1e-5 kg m^2,
    Lm = 1.16 mH, +-10 V amplifier); viscous friction ``b = 1e-6 N m s/rad`` is a choice
    (the QUBE's is small and not published).
    """

    resistance: float = param(8.4, unit='Ohm', doc='armature resistance R', min=0.0, min_exclusive=True)
    inductance: float = param(1.16e-3, unit='H', doc='armature inductance L', min=0.0, min_exclusive=True)
    torque_constant: float = param(0.042, unit='N m/A', doc='kt', min=0.0, min_exclusive=True)
    emf_constant: float = param(0.042, unit='V s/rad', doc='ke', min=0.0, min_exclusive=True)
    inertia: float = param(2.1e-5, unit='kg m^2', doc='rotor + load inertia J', min=0.0, min_exclusive=True)
    friction: float = param(1e-6, unit='N m s/rad', doc='viscous friction b', min=0.0)
    voltage_limit: float = param(10.0, unit='V', doc='voltage limit (+-)', min=0.0, min_exclusive=True)


class PhysicalMotor(Model):
    """DC motor from physical constants; SI units (rad, rad/s, A, V, N m)."""

    name = 'motor_physical'
    state_names = ('theta', 'omega', 'current')
    input_names = ('voltage',)
    output_names = ('theta', 'omega', 'theta_deg', 'speed_rpm')
    input_units = ('V',)
    output_units = ('rad', 'rad/s', 'deg', 'rpm')
    disturbance_names = ('load_torque',)

    def __init__(self, params: PhysicalMotorParams | None = None):
        self.params = params or PhysicalMotorParams()

    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray) -> FloatArray:
        p = self.params
        _, omega, current = x
        return ops(x).vector(
            omega,
            (p.torque_constant * current - p.friction * omega - d[0]) / p.inertia,
            (u[0] - p.resistance * current - p.emf_constant * omega) / p.inductance,
        )

    def linear_system(self) -> tuple[FloatArray, FloatArray]:
        """``(A, [b | e])`` of the equations above, ``x = (theta, omega, i)``, ``[u; tau_l]``."""
        p = self.params
        inertia, inductance = p.inertia, p.inductance
        a = stack(0.0, 1.0, 0.0, 0.0, -p.friction / inertia, p.torque_constant / inertia,
                  0.0, -p.emf_constant / inductance, -p.resistance / inductance)
        g = stack(0.0, 0.0, 0.0, -1.0 / inertia, 1.0 / inductance, 0.0)
        return a.reshape(3, 3, *a.shape[1:]), g.reshape(3, 2, *g.shape[1:])

    def h(self, x: FloatArray) -> FloatArray:
        return ops(x).vector(x[0], x[1], np.degrees(x[0]), x[1] * 30.0 / np.pi)

    def input_limits(self) -> tuple[FloatArray, FloatArray]:
        lim = self.params.voltage_limit
        return np.array([-lim]), np.array([lim])

    def initial_state(self) -> FloatArray:
        return np.zeros(3)
