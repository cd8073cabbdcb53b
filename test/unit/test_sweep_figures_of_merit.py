"""hosm sweep's row of figures on runs whose answers are known: a first-order decay and its variants."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hosm_ros.offline import OfflineRun
from hosm_ros.sweep.figures_of_merit import S_FRACTION, SETTLED_SHARE, run_figures
from plant_sim.closed_loop import Trajectory

DT, TAU, STEPS = 0.01, 0.5, 400
LIMITS = (np.array([-0.8]), np.array([0.8]))


def decay(s_after: float | None = None, reason: str | None = None, steps: int = STEPS) -> OfflineRun:
    """y = exp(-t/tau) towards the set point 0 (a step of -1 from y = 1), u = -y, s = y (or
    ``s_after`` once settled); a ``distance`` state that grows as 2 t."""
    t = np.arange(steps) * DT
    y = np.exp(-t / TAU)
    s = y.copy()
    if s_after is not None:
        s[y <= 0.02] = s_after
    x = np.stack([y, 2 * t], axis=1)
    traj = Trajectory(t, x, y[:, None], -y[:, None], s[:, None], ('y',), ('y', 'distance'))
    return OfflineRun(traj, np.zeros((steps, 1)), reason)


def test_a_settling_decay_has_its_analytic_figures_and_converges():
    row = run_figures(decay(), ('y',), DT, LIMITS, ('y',), STEPS)
    assert row['y.settling_time'] == pytest.approx(TAU * math.log(50), abs=DT)   # |y| <= 2 % of the step
    assert row['y.iae'] == pytest.approx(DT * np.exp(-np.arange(STEPS) * DT / TAU).sum(), rel=1e-12)
    assert row['y.iae'] == pytest.approx(TAU, rel=0.02)   # the integral of exp(-t/tau)
    assert row['y.overshoot_percent'] == 0.0
    assert row['y.sup_s_after_convergence'] <= 0.02
    assert row['y.saturated_samples'] == int(np.sum(np.exp(-np.arange(STEPS) * DT / TAU) >= 0.8))
    assert row['y.converged'] is True and row['converged'] is True
    assert row['end_reason'] == 'duration' and row['steps'] == STEPS


def test_a_sliding_variable_left_large_after_settling_is_not_converged():
    assert run_figures(decay(s_after=0.5 * S_FRACTION), ('y',), DT, LIMITS, ('y',), STEPS)['converged'] is True
    row = run_figures(decay(s_after=2 * S_FRACTION), ('y',), DT, LIMITS, ('y',), STEPS)
    assert row['y.sup_s_after_convergence'] == pytest.approx(2 * S_FRACTION)
    assert row['converged'] is False


def test_a_non_finite_end_or_a_short_run_is_not_converged_a_model_stop_is():
    cut = run_figures(decay(reason='step 300: non-finite command [nan]', steps=300), ('y',), DT, LIMITS, ('y',),
                      STEPS)
    assert cut['converged'] is False and cut['end_reason'].startswith('step 300: non-finite')
    short = run_figures(decay(steps=150), ('y',), DT, LIMITS, ('y',), STEPS)   # ends before y settles (1.96 s)
    assert math.isnan(short['y.settling_time']) and short['converged'] is False
    assert short['end_reason'] == 'ended early'
    stop = run_figures(decay(reason='vehicle stopped: v < 1 m/s', steps=300), ('y',), DT, LIMITS,
                       ('y', 'distance'), STEPS)
    assert stop['converged'] is True
    assert stop['stopping_distance'] == pytest.approx(2 * 299 * DT)
    assert stop['stopping_time'] == pytest.approx(300 * DT)
    assert math.isnan(run_figures(decay(), ('y',), DT, LIMITS, ('y', 'distance'), STEPS)['stopping_time'])


def test_an_oscillation_passing_through_the_band_at_the_end_is_not_converged():
    """Settled only for the last few samples (a settling time there) is an oscillation, not a
    settled step; settled over the last SETTLED_SHARE of the run is."""
    t = np.arange(STEPS) * DT
    for settled_for, converged in ((3, False), (int(1.2 * SETTLED_SHARE * STEPS), True)):
        y = np.where(t < DT, 1.0, 0.5 * np.cos(2 * np.pi * t))   # a step of -1 that never settles...
        y[-settled_for:] = 0.0                                   # ...but ends within the band
        traj = Trajectory(t, y[:, None], y[:, None], -y[:, None], y[:, None] * 1e-3, ('y',), ('y',))
        row = run_figures(OfflineRun(traj, np.zeros((STEPS, 1)), None), ('y',), DT, LIMITS, ('y',), STEPS)
        assert math.isfinite(row['y.settling_time'])
        assert row['converged'] is converged, settled_for
