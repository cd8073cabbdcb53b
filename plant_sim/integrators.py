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
    half, sixth = 0.5 * h, h / 6.0
    x = np.array(x, dtype=float)
    # The stages and the weighted sum in two buffers, in place: the operations of
    # ``x + (h / 6) (k1 + 2 k2 + 2 k3 + k4)`` in the same order (the same numbers bit for bit)
    # without a temporary array each (a batch's (n, B) arrays make those count). ``rhs`` gets
    # the stage buffer, overwritten for the next stage, so it must not keep or return it; its
    # results are new arrays, as before (k1 is read after the second call).
    stage, total = np.empty_like(x), np.empty_like(x)
    for i in range(substeps):
        ti = t + i * h
        k1 = rhs(ti, x)
        np.multiply(half, k1, out=stage)
        stage += x
        k2 = rhs(ti + 0.5 * h, stage)
        np.multiply(2.0, k2, out=total)
        total += k1
        np.multiply(half, k2, out=stage)
        stage += x
        k3 = rhs(ti + 0.5 * h, stage)
        np.multiply(2.0, k3, out=stage)
        total += stage
        np.multiply(h, k3, out=stage)
        stage += x
        total += rhs(ti + h, stage)
        total *= sixth
        x += total
    return x


def euler(rhs: RightHandSide, t: float, x: FloatArray, dt: float, substeps: int = 1) -> FloatArray:
    """Explicit Euler with ``substeps`` sub-steps (for comparison and very cheap models)."""
    h = _substep(dt, substeps)
    x = np.array(x, dtype=float)
    for i in range(substeps):
        x = x + h * rhs(t + i * h, x)
    return x


INTEGRATORS: dict[str, Callable[..., FloatArray]] = {'rk4': rk4, 'euler': euler}


def linear_map(integrator: Callable[..., FloatArray], a: FloatArray, g: FloatArray, dt: float,
               substeps: int = 1) -> FloatArray:
    """``[phi | gamma]``, ``(n, n + k)``: the step ``integrator`` makes of ``x' = a x + g w`` over
    ``dt`` with ``w`` held, ``x(t + dt) = phi x(t) + gamma w``.

    The integrators here are linear in ``x`` and ``w`` for a linear right-hand side, so their
    step is a matrix whatever their stages and sub-steps: the step of the system augmented with
    ``w' = 0``, taken from the identity (column j: the step of the j-th unit vector). ``a`` is
    ``(n, n)``, ``g`` ``(n, k)``; time-invariant (the stages' times are not read).
    """
    a, g = np.asarray(a, dtype=float), np.asarray(g, dtype=float)
    n, k = a.shape[0], g.shape[1]
    augmented = np.zeros((n + k, n + k))
    augmented[:n, :n] = a
    augmented[:n, n:] = g
    step = integrator(lambda t, z: augmented @ z, 0.0, np.eye(n + k), dt, substeps)
    return step[:n]
