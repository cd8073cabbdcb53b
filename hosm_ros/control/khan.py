"""Khan's output-feedback 2-sliding law, direct form (Khan 2003, §5.3, eq. 5.30).

For ``y'' = F + G u`` with ``|F| <= F_max``, ``0 < G_min <= G <= G_max`` and only ``y``
measured::

    u   = u1 + u2
    u1  = -lambda * sign(y)
    u2' = -k * u          if |u| > u0
        = -W * sign(y)    otherwise

Sufficient conditions (eq. 5.35): ``lambda > u0 > sup(F/G)``, ``k > 0``, ``W > 0``. Once
sliding, ``|u2| <= lambda - u0`` and ``u0 <= |u| <= 2 lambda - u0``.

Discretisation: explicit Euler with sample time ``Ts``, the output held between samples::

    u[k]    = -lambda sign(y[k]) + u2[k]
    u2[k+1] = u2[k] + Ts * (-k u[k] if |u[k]| > u0 else -W sign(y[k]))

The law is not homogeneous (near the origin ``u2' = -k u`` acts as a linear filter), so its
real-sliding accuracy is first order in ``Ts``; see the accuracy tests.

One run or a batch (``plant_sim.arrays``): ``y`` is a float or an array ``(B,)`` of one sample
per run, the gains' numeric fields floats or ``(B,)`` arrays; ``u2`` starts as the float 0 and
becomes ``(B,)`` at the first batch step. The branch on ``|u| > u0`` is taken per run, so a NaN
in one run's ``y`` stays in that run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hosm_ros.control.law import GAIN_BOUND, SampledLaw
from plant_sim.arrays import as_value, sign, where
from plant_sim.schema import Constraint, Schema, param


@dataclass(frozen=True)
class KhanGains:
    """Gains of Khan's law. The motor's thesis values are the defaults (§7.2.4)."""

    u0: float = param(0.21, unit='u', doc='u0: minimum |u| once sliding; must exceed sup F/G',
                      min=0.0, min_exclusive=True)
    lam: float = param(0.294, unit='u', doc='lambda: relay gain of u1 = -lambda sign(y)',
                       min=0.0, min_exclusive=True)
    k: float = param(0.41, unit='1/s', doc='k: leak of u2 while |u| > u0 (damping)',
                     min=0.0, min_exclusive=True)
    W: float = param(0.1, unit='u/s', doc='W: rate of u2 while |u| <= u0',
                     min=0.0, min_exclusive=True)
    allow_nonconvergent: bool = param(False, doc='accept lambda <= u0 (reproduces the '
                                      'non-convergent cases of §5.4)')

    CONSTRAINTS = (
        Constraint('lam > u0 (eq. 5.35; set allow_nonconvergent to study lam <= u0)',
                   lambda p: p['allow_nonconvergent'] or p['lam'] > p['u0']),
    )


class KhanLaw(SampledLaw):
    """Khan's 2-sliding law on one channel (direct form), stepped every ``dt`` seconds.

    Internal state: ``u2``, the integrated part of the control. ``step(y)`` returns ``u``
    for the sample ``y`` and advances ``u2`` to the next sample.
    """

    name = 'khan'
    Gains = KhanGains
    schema = Schema.from_dataclass(KhanGains, bound=GAIN_BOUND)
    internal_names = ('u2',)
    needs_derivative = False   # output feedback: y only

    def reset(self) -> None:
        self.u2 = 0.0

    def internal(self) -> tuple[float, ...]:
        return (self.u2,)

    def takeover(self, u_now: float, y: float, dy: float = math.nan) -> None:
        """Set ``u2`` so that the next output for measurement ``y`` equals ``u_now``."""
        self.u2 = as_value(u_now) + self.gains.lam * sign(as_value(y))

    def step(self, y: float, dy: float = math.nan) -> float:
        g = self.gains
        sign_y = sign(y)
        u = -g.lam * sign_y + self.u2
        rate = where(abs(u) > g.u0, -g.k * u, -g.W * sign_y)
        self.u2 = self.u2 + self.dt * rate
        return u
