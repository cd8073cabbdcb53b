"""Fixed-step integrators for a sampled plant: the input is held over each control period."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from plant_sim.model import FloatArray

RightHandSide = Callable[[float, FloatArray], FloatArray]


def _substep(dt: float, substeps: int) -> float:
    if substeps < 1:
        msg = f'substeps must be >= 1, got {substeps}'
        raise ValueError(msg)
    return dt / substeps


def rk4(rhs: RightHandSide, t: float, x: FloatArray, dt: float, substeps: int = 1) -> FloatArray:
    """Advance ``x' = rhs(t, x)`` from ``t`` by ``dt`` with classical Runge-Kutta 4.

    The interval is split into ``substeps`` equal steps; the caller holds the input constant
    (zero-order hold) inside ``rhs``. Local error O(h^5) per sub-step, h = dt / substeps.
    """
    h = _substep(dt, substeps)
    x = np.array(x, dtype=float)
    for i in range(substeps):
        ti = t + i * h
        k1 = rhs(ti, x)
        k2 = rhs(ti + 0.5 * h, x + 0.5 * h * k1)
        k3 = rhs(ti + 0.5 * h, x + 0.5 * h * k2)
        k4 = rhs(ti + h, x + h * k3)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def euler(rhs: RightHandSide, t: float, x: FloatArray, dt: float, substeps: int = 1) -> FloatArray:
    """Explicit Euler with ``substeps`` sub-steps (for comparison and very cheap models)."""
    h = _substep(dt, substeps)
    x = np.array(x, dtype=float)
    for i in range(substeps):
        x = x + h * rhs(t + i * h, x)
    return x


INTEGRATORS: dict[str, Callable[..., FloatArray]] = {'rk4': rk4, 'euler': euler}
