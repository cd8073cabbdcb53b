"""Levant's robust exact differentiator, arbitrary order (ALGORITHMS.md §7).

For a signal ``f`` whose ``n``-th derivative is Lipschitz with constant ``L``
(``|f^(n+1)| <= L``), the recursive form (Levant 2003, *Higher-order sliding modes,
differentiation and output-feedback control*, IJC 76(9/10))::

    z0' = v0,       v0 = -lam_n L^(1/(n+1)) |z0 - f|^(n/(n+1)) sign(z0 - f) + z1
    z1' = v1,       v1 = -lam_(n-1) L^(1/n) |z1 - v0|^((n-1)/n) sign(z1 - v0) + z2
    ...
    z_(n-1)' = v_(n-1) = -lam_1 L^(1/2) |z_(n-1) - v_(n-2)|^(1/2) sign(...) + z_n
    z_n' = -lam_0 L sign(z_n - v_(n-1))

makes ``z_i = f^(i)`` after a finite transient. Gains (Levant 2003, for ``n <= 5``):
``lam_0..lam_5 = 1.1, 1.5, 2, 3, 5, 8``, the index counting from the *last* equation: order
``n`` uses ``lam_n`` in the ``z0`` equation down to ``lam_0 = 1.1`` in the ``z_n`` one. For
``n = 1`` this is ALGORITHMS.md's ``z0' = -1.5 L^(1/2) |z0 - f|^(1/2) sign(z0 - f) + z1,
z1' = -1.1 L sign(z0 - f)``: its ``l0 = 1.5, l1 = 1.1`` number the equations, the reverse of
``lam_i``. Order 2: ``2, 1.5, 1.1``; order 5: ``8, 5, 3, 2, 1.5, 1.1``.

Timing: ``update(f_k)``, ``f_k`` sampled at ``t_k``, returns ``(z0, ..., zn)`` at ``t_k``.

- ``explicit`` (default): the state is carried from ``t_(k-1)`` to ``t_k`` by ``substeps``
  explicit Euler steps of ``h = dt / substeps``, the input at each sub-step's start taken on
  the straight line from ``f_(k-1)`` to ``f_k``. With one sub-step this is Levant's discrete
  differentiator ``z(t_k) = z(t_(k-1)) + dt v(z(t_(k-1)), f(t_(k-1)))``, so the estimate of
  ``t_k`` uses ``f_k`` only when ``substeps > 1``. For ``n = 1`` the accuracy is
  ``|z1 - f'| = O(L dt)`` without noise (measured for ``f = sin t``, ``L = 2``: ``5.5e-3`` at
  ``dt = 1e-3``, ``5.8e-4`` at ``1e-4``, slope 0.98) and ``O(sqrt(L eps))`` with noise of
  magnitude ``eps`` (slope about 0.45 in ``eps``); the sign term keeps switching, so even a
  ramp leaves ``z1`` chattering by about ``lam_0 L dt``. For ``n >= 2`` plain Euler does not
  keep Levant's asymptotic accuracy ``O(L dt^(n+1-i))``: each ``z_i``, ``i >= 1``, lags by
  ``O(dt)`` (measured: ``z1`` error ``0.5 dt |f''|`` for every ``n``), so use ``taylor``.
- ``taylor``: Livne & Levant (2014), *Proper discretization of homogeneous
  differentiators*, Automatica 50(8): explicit, with the Taylor terms of the chain,
  ``z_i += h v_i + sum_(s=2..n-i) h^s / s! z_(i+s)``, which restores the accuracy
  ``O(L dt^(n+1-i))`` (measured slopes 2 and 3 for ``z1`` with ``n = 2, 3``). Same as
  ``explicit`` for ``n = 1``.
- ``implicit`` (order 1 only): backward Euler in the state with the input at each sub-step's
  end (``f_k`` at the last one), the set-valued ``Sgn(0) = [-1, 1]`` solved in closed form
  (the super-twisting structure, as in :mod:`hosm_ros.control.super_twisting`):
  with ``p = z0 - f + h z1``, if ``|p| <= h^2 lam_0 L`` then ``z0 = f``, ``z1 = z1 - p / h``;
  otherwise ``z = sqrt|z0 - f|`` solves ``z^2 + h lam_1 L^(1/2) z - (|p| - h^2 lam_0 L) = 0``
  and ``z1 -= h lam_0 L sign(p)``. No chattering: a ramp is differentiated exactly (to
  rounding) after a finite transient; on a smooth signal, once ``z0 = f``, ``z1`` is the
  backward difference (error ``0.5 dt |f''|``, ten times below ``explicit`` for ``sin t``);
  with noise it behaves like ``explicit``.

Cost per update (one sub-step, measured with timeit): about 0.6 us for ``n = 1`` (explicit or
implicit), 1.3 us (explicit) / 1.9 us (taylor) for ``n = 2``, 4.6 us for ``n = 5`` (taylor).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from plant_sim.arrays import Value, as_value
from plant_sim.schema import Constraint, Schema, param

#: Levant's gains ``lam_0 .. lam_5`` (``lam_0`` in the last equation).
LAMBDAS = (1.1, 1.5, 2.0, 3.0, 5.0, 8.0)
MAX_ORDER = 5
DISCRETISATIONS = ('explicit', 'taylor', 'implicit')


@dataclass(frozen=True)
class DifferentiatorSettings:
    """How a controller differentiates ``s`` for laws that need ``s'`` (names prefixed so
    that they cannot collide with a law's gains)."""

    differentiator_order: int = param(1, doc='order n: estimates f, f\', ..., f^(n)', min=1, max=MAX_ORDER)
    differentiator_L: float = param(1.0, unit='(f units)/s^(n+1)', doc='Lipschitz constant of f^(n), '
                                    'i.e. bound of |f^(n+1)|', min=0.0, min_exclusive=True, max=1e9)
    differentiator_substeps: int = param(1, doc='Euler sub-steps per sample', min=1, max=1000)
    differentiator_discretisation: str = param('explicit', doc='explicit Euler; taylor (explicit with Taylor '
                                               'terms, Livne & Levant 2014: use for order >= 2); implicit '
                                               '(order 1: no chattering)', choices=DISCRETISATIONS)

    CONSTRAINTS = (
        Constraint('differentiator_discretisation implicit needs differentiator_order 1',
                   lambda p: p['differentiator_discretisation'] != 'implicit' or p['differentiator_order'] == 1),
    )


DIFFERENTIATOR_SCHEMA = Schema.from_dataclass(DifferentiatorSettings)


class LevantDifferentiator:
    """Levant's differentiator of order ``order`` for samples every ``dt`` seconds."""

    schema = DIFFERENTIATOR_SCHEMA
    Settings = DifferentiatorSettings

    def __init__(self, order: int = 1, L: float = 1.0, dt: float = 1e-3, substeps: int = 1,
                 discretisation: str = 'explicit'):
        reasons = DIFFERENTIATOR_SCHEMA.validate({
            'differentiator_order': order, 'differentiator_L': L, 'differentiator_substeps': substeps,
            'differentiator_discretisation': discretisation})
        if not dt > 0:
            reasons.append(f'sample time must be > 0, got {dt}')
        if reasons:
            raise ValueError('; '.join(reasons))
        self.order, self.L, self.dt, self.substeps = int(order), float(L), float(dt), int(substeps)
        self.discretisation = discretisation
        n = self.order
        #: gain of equation i (z_i): lam_(n-i) L^(1/(n+1-i)), and its exponent (n-i)/(n+1-i)
        self.gains = tuple(LAMBDAS[n - i] * self.L ** (1.0 / (n + 1 - i)) for i in range(n + 1))
        self.exponents = tuple((n - i) / (n + 1 - i) for i in range(n + 1))
        self._h = self.dt / self.substeps
        h = self._h
        #: Taylor coefficients h^s / s! for s = 2..n (``taylor`` only)
        self._taylor = tuple(h ** s / math.factorial(s) for s in range(2, n + 1)) \
            if discretisation == 'taylor' else ()
        self.z = [0.0] * (n + 1)
        self._f_prev = math.nan

    @classmethod
    def from_settings(cls, settings: DifferentiatorSettings, dt: float) -> LevantDifferentiator:
        return cls(settings.differentiator_order, settings.differentiator_L, dt, settings.differentiator_substeps,
                   settings.differentiator_discretisation)

    def reset(self, value: Value | None = None, derivatives: Sequence[Value] = ()) -> None:
        """Start again. With ``value``, the state is ``z0 = value``, ``z1.. = derivatives``
        (zeros if not given) at the time of the previous sample, taken as ``f = value``, and
        the next update advances by ``dt``; without, the next sample initialises ``z0``.
        ``value`` and the derivatives may be arrays ``(B,)``, one entry per run of a batch."""
        self.z = [0.0] * (self.order + 1)
        if value is None:
            self._f_prev = math.nan
            return
        self.z[0] = self._f_prev = as_value(value)
        for i, d in enumerate(derivatives[:self.order]):
            self.z[i + 1] = as_value(d)

    @property
    def derivative(self) -> Value:
        """The current estimate of ``f'``."""
        return self.z[1]

    @property
    def estimates(self) -> tuple[Value, ...]:
        return tuple(self.z)

    def update(self, f_sample: Value) -> tuple[Value, ...]:
        """Take the sample at ``t_k``; return ``(z0, ..., zn)`` at ``t_k``.

        ``f_sample`` is a float (one run) or an array ``(B,)`` (a batch, the estimates then
        ``(B,)`` each). A float NaN sample makes the next one initialise ``z0`` again; in a
        batch a NaN stays in its run (whose estimates are NaN from then on)."""
        f = f_sample if f_sample.__class__ is not float and isinstance(f_sample, np.ndarray) else float(f_sample)
        f_prev = self._f_prev
        self._f_prev = f
        if (f_prev.__class__ is float or not isinstance(f_prev, np.ndarray)) and f_prev != f_prev:   # first sample
            self.z[0] = f
            if f.__class__ is not float:      # a batch: every estimate per run from the start
                self.z = [v if isinstance(v, np.ndarray) else np.full(f.shape, v) for v in self.z]
            return tuple(self.z)
        m = self.substeps
        if self.discretisation == 'implicit':
            for j in range(1, m + 1):
                self._implicit_step(f_prev + (f - f_prev) * j / m)
        else:
            step = self._euler_1 if self.order == 1 else self._chain
            for j in range(m):
                step(f_prev + (f - f_prev) * j / m)
        return tuple(self.z)

    def _euler_1(self, f: Value) -> None:
        z, h = self.z, self._h
        e = z[0] - f
        if e.__class__ is not float and isinstance(e, np.ndarray):
            sg, root = np.sign(e), np.sqrt(abs(e))
        else:
            sg, root = (1.0 if e > 0 else (-1.0 if e < 0 else 0.0)), math.sqrt(abs(e))
        z[0] = z[0] + h * (z[1] - self.gains[0] * root * sg)
        z[1] = z[1] - h * self.gains[1] * sg

    def _chain(self, f: Value) -> None:
        z, h, k, p, n, c = self.z, self._h, self.gains, self.exponents, self.order, self._taylor
        target = f
        rates = []
        for i in range(n):
            e = z[i] - target
            v = z[i + 1] - k[i] * abs(e) ** p[i] * (1.0 * (e > 0) - (e < 0))
            rates.append(v)
            target = v
        e = z[n] - target
        rates.append(-k[n] * (1.0 * (e > 0) - (e < 0)))
        if c:   # Taylor terms from the old state, then the Euler part
            for i in range(n - 1):
                rates[i] = rates[i] + sum(c[s] * z[i + s + 2] for s in range(n - i - 1)) / h
        for i in range(n + 1):
            z[i] = z[i] + h * rates[i]

    def _implicit_step(self, f: Value) -> None:
        z, h = self.z, self._h
        a, c = self.gains
        p = z[0] - f + h * z[1]
        band = h * h * c
        inside = abs(p) <= band
        batch = inside.__class__ is not bool and isinstance(inside, np.ndarray)
        if not batch and inside:
            z[1] = z[1] - p / h
            z[0] = f
            return
        q = abs(p) - band
        if batch:    # each run beyond the band or within it
            q = np.maximum(q, 0.0)
            sigma = np.sign(p)
            r = 2.0 * q / (h * a + np.sqrt(h * h * a * a + 4.0 * q))
            z[1] = np.where(inside, z[1] - p / h, z[1] - h * c * sigma)
            z[0] = np.where(inside, f, f + sigma * r * r)
            return
        sigma = 1.0 if p > 0 else -1.0
        r = 2.0 * q / (h * a + math.sqrt(h * h * a * a + 4.0 * q))
        z[1] = z[1] - h * c * sigma
        z[0] = f + sigma * r * r
