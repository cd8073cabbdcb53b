"""PID with a filtered derivative and anti-windup: the baseline of ALGORITHMS.md §6.

Sign convention. Like every law of the suite, the PID acts on the channel's input ``y`` (the
sliding variable times the control direction) so that more ``u`` lowers ``y``: its error is
``e = -y``. For ``y = e_tracked = y_tracked - r`` (surface ``"e"``) it is the standard PID on
the tracking error ``r - y_tracked``::

    u = kp e + ki int(e) + kd e'  =  -(kp y + ki int(y) + kd y')

Derivative (``derivative``):

- ``filtered`` (default): ``e'`` through the first-order filter ``D(s) = s / (tf s + 1)``,
  discretised by backward Euler (unconditionally stable, and ``tf = 0`` gives the raw
  backward difference)::

      d[k] = (tf d[k-1] + e[k] - e[k-1]) / (tf + dt)

  On the first sample after :meth:`PID.reset` there is no previous ``e``: ``d = 0`` (no
  derivative kick).
- ``measured``: ``e' = -dy`` with the ``dy`` the controller passes (measured, or a
  differentiator's estimate). When ``dy`` is NaN (not available) the filtered difference is
  used for that sample; the filter runs on every sample, so switching is smooth.

Integral, explicit Euler with the output held over the sample. The state is the integral
*term* ``I = ki int(e)`` in units of ``u``, so a change of ``ki`` between samples does not
make the output jump. With ``v = kp e + I + kd d`` the unlimited output and
``u = clip(v, output_min, output_max)`` the output (no clamp when both limits are 0):

- ``back_calculation`` (default; Astrom & Hagglund): ``I[k+1] = I[k] + dt (ki e[k] +
  (u[k] - v[k]) / Tt)``; ``Tt = tt``, or when ``tt = 0`` the rule of thumb
  ``Tt = sqrt(Ti Td)`` (``Ti = kp/ki``, ``Td = kd/kp``), ``Tt = Ti`` without derivative,
  ``Tt = dt`` without proportional action; never below ``dt`` (explicit Euler stays
  monotone).
- ``clamping`` (conditional integration): ``I[k+1] = I[k] + dt ki e[k]`` unless the output
  is limited and the increment would push it further into the limit.
- ``none``: ``I`` integrates ``ki e`` regardless (the output is still clamped: the
  integrator winds up; kept to show what anti-windup buys).

The PID's own limits ``output_min``/``output_max`` are distinct from the controller's command
limits ``u_min``/``u_max``: give the PID the same range (minus any feedforward) so that the
anti-windup sees the saturation the actuator applies.

Bumpless takeover: :meth:`PID.takeover` sets the derivative filter to the derivative
(``-dy`` when ``dy`` is given, else 0: the filter state is made consistent with it) and
``I`` so that the next ``step(y, dy)`` returns ``u_now`` exactly (when ``u_now`` is within
the PID's own limits; otherwise the clamped value).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hosm_ros.control.law import GAIN_BOUND, SampledLaw
from plant_sim.arrays import Value, as_value, is_batch, isfinite, maximum, where
from plant_sim.schema import Constraint, Schema, param


def _limits_ordered(p) -> bool:
    return p['output_min'] < p['output_max'] or p['output_min'] == p['output_max'] == 0.0


@dataclass(frozen=True)
class PIDGains:
    """Gains of the PID baseline (see the module for signs and discretisation)."""

    kp: float = param(1.0, unit='u/y', doc='proportional gain: u = -(kp y + ki int y + kd dy/dt)', min=0.0)
    ki: float = param(0.0, unit='u/(y s)', doc='integral gain', min=0.0)
    kd: float = param(0.0, unit='u s/y', doc='derivative gain', min=0.0)
    tf: float = param(0.0, unit='s', doc='time constant of the derivative filter s/(tf s + 1); 0: raw backward '
                      'difference', min=0.0)
    derivative: str = param('filtered', doc='filtered: difference of y through the tf filter; measured: the dy '
                            'the controller passes (filtered difference while it is NaN)',
                            choices=('filtered', 'measured'))
    output_min: float = param(0.0, unit='u', doc="lower limit of the PID's own output (both limits 0: none)")
    output_max: float = param(0.0, unit='u', doc="upper limit of the PID's own output (both limits 0: none)")
    anti_windup: str = param('back_calculation', doc='integrator protection when the output is limited: '
                             'back_calculation (tracking time tt), clamping (conditional integration) or none',
                             choices=('back_calculation', 'clamping', 'none'))
    tt: float = param(0.0, unit='s', doc='tracking time constant of back-calculation; 0: sqrt(Ti Td), or Ti '
                      'without derivative', min=0.0)

    CONSTRAINTS = (
        Constraint('output_min < output_max (or both 0: no limit)', _limits_ordered),
    )


class PID(SampledLaw):
    """PID on one channel, ``u = -(kp y + ki int y + kd y')`` (see the module).

    Internal state: ``integral`` (the integral term ``I``, in units of ``u``),
    ``derivative`` (the filtered ``e'``) and ``previous_error`` (``e`` of the last sample,
    NaN after a reset).
    """

    name = 'pid'
    Gains = PIDGains
    schema = Schema.from_dataclass(PIDGains, bound=GAIN_BOUND)
    internal_names = ('integral', 'derivative', 'previous_error')
    #: False for the default ``derivative = filtered``; instances with ``derivative = measured``
    #: set their own attribute to True (and fall back to the filtered difference on NaN).
    needs_derivative = False

    def set_gains(self, gains: PIDGains) -> None:
        """Change gains between samples; the state carries over (the integral term too).
        Numeric gains may be arrays ``(B,)``, one value per run of a batch."""
        super().set_gains(gains)
        self.needs_derivative = gains.derivative == 'measured'
        self._kp, self._ki, self._kd = as_value(gains.kp), as_value(gains.ki), as_value(gains.kd)
        self._tf = as_value(gains.tf)
        self._measured = self.needs_derivative
        free = (gains.output_min == 0.0) & (gains.output_max == 0.0)    # both 0: no limit
        self._lo = where(free, -math.inf, as_value(gains.output_min))
        self._hi = where(free, math.inf, as_value(gains.output_max))
        self._limited = not bool(free.all() if is_batch(free) else free)
        self._limits_vary = is_batch(self._lo) or is_batch(self._hi)
        self._float_limits = not self._limits_vary
        self._aw = ('none', 'clamping', 'back_calculation').index(gains.anti_windup)
        self._inv_tt = 1.0 / maximum(self.tracking_time(), self.dt)

    def tracking_time(self) -> Value:
        """The back-calculation time constant ``Tt`` in use (before the ``>= dt`` floor)."""
        g = self.gains
        no_pi = (g.kp <= 0) | (g.ki <= 0)
        kp, ki = where(no_pi, 1.0, g.kp), where(no_pi, 1.0, g.ki)    # 1: placeholders where there is no PI
        ti = kp / ki
        root = ti * where(g.kd > 0, g.kd, 0.0) / kp
        rule = where(g.kd > 0, np.sqrt(root) if is_batch(root) else math.sqrt(root), ti)
        return where(g.tt > 0, g.tt, where(no_pi, self.dt, rule))

    def reset(self) -> None:
        self.integral = 0.0
        self.d = 0.0
        self.e_prev = math.nan

    def internal(self) -> tuple[float, ...]:
        return (self.integral, self.d, self.e_prev)

    def takeover(self, u_now: Value, y: Value, dy: Value = math.nan) -> None:
        """Set the state so that the next ``step(y, dy)`` returns ``u_now`` (within the limits)."""
        e = -as_value(y)
        de = where(isfinite(dy), -as_value(dy), 0.0)
        # the filter's next value is de: d[k] = (tf de + e - (e - dt de)) / (tf + dt) = de
        self.d = de
        self.e_prev = e - self.dt * de
        self.integral = as_value(u_now) - self._kp * e - self._kd * de

    def step(self, y: Value, dy: Value = math.nan) -> Value:
        e = -y
        prev = self.e_prev
        known = prev == prev    # a previous sample exists (not NaN)
        d = (self._tf * self.d + e - prev) / (self._tf + self.dt)
        if known.__class__ is bool or not isinstance(known, np.ndarray):    # a float first, without a call
            self.d = d = d if known else 0.0
        else:
            self.d = d = np.where(known, d, 0.0)
        self.e_prev = e
        if self._measured:
            given = dy == dy
            if given.__class__ is bool or not isinstance(given, np.ndarray):
                d = -dy if given else d
            else:
                d = np.where(given, -dy, d)
        v = self._kp * e + self.integral + self._kd * d
        if v.__class__ is float and self._float_limits:    # a float first, without a call
            u = self._lo if v < self._lo else (self._hi if v > self._hi else v)
        elif self._limited and (self._limits_vary or isinstance(v, np.ndarray)):
            u = np.where(v < self._lo, self._lo, np.where(v > self._hi, self._hi, v))
        elif self._limited:
            u = self._lo if v < self._lo else (self._hi if v > self._hi else v)
        else:
            u = v
        rate = self._ki * e
        if self._aw == 2:
            rate = rate + (u - v) * self._inv_tt
        elif self._aw == 1:     # hold while the increment would push further into the limit
            held = u != v
            if held.__class__ is bool or not isinstance(held, np.ndarray):
                if held and rate * (u - v) < 0.0:
                    rate = 0.0
            else:
                rate = np.where(held & (rate * (u - v) < 0.0), 0.0, rate)
        self.integral = self.integral + self.dt * rate
        return u
