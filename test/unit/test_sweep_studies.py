"""The thesis's two studies as small sweeps: what each claims, asserted on a few runs.

- Khan 2003 §5.4 (eq. 5.31, y'' = 1 + u, F/G = 1; scenario ``khan_regions``): inside the
  sufficient region of eq. 5.35, ``lambda > u0 > sup F/G``, every run converges; with
  ``u0 < F/G`` or ``lambda < u0`` none does; at ``lambda = u0`` the output keeps oscillating at
  about its initial amplitude (§5.4.3: "a constant peak value that is dependent upon the initial
  states").
- Khan 2003 §4.5.3 (scenario ``ic_engine_st_tuned``, super-twisting W = 6, lambda = 2): the
  inertia, the spark advance, the air-fuel ratio and the manifold's RT/V each varied within
  +-20 % of nominal ("up to 20% from their nominal values", Fig. 4.12): every draw tracks the
  300 -> 450 -> 300 rad/s steps.

Thresholds, all choices with their reasons: converged means ``sup |y|`` over the last 2 s of
the 20 s run below 0.05 (5 % of the initial error; the sampled law's own residual at 1 ms is
about ``lambda dt / k`` = 0.002-0.004, ALGORITHMS.md §8); not converged means that ``sup`` above
0.5 (half the initial error). The engine's band: ``|N - N_ref|`` within 3 rad/s (1 % of the
300 rad/s set point) from 2 s after each step, and the ripple below 1 rad/s peak to peak over
the last 2 s of each set point after the first step (the scenario's description: "a ripple
well under 1 rad/s").
"""

from __future__ import annotations

import numpy as np
import pytest

from hosm_ros import offline

#: sup |y| over the last TAIL seconds: converged below CONVERGED, not converged above DIVERGED.
TAIL = 2.0
CONVERGED = 0.05
DIVERGED = 0.5
#: The engine: the band from SETTLE s after each step and the ripple limit at the set points.
SETTLE = 2.0
BAND = 3.0
RIPPLE = 1.0
SCALES = ('inertia_scale', 'spark_scale', 'afr_scale', 'manifold_scale')


def batch(name: str, overrides: list[dict]) -> list[offline.OfflineRun]:
    """The runs of ``overrides`` stepped as one batch, each as a single run's result."""
    result = offline.simulate_batch(name, overrides)
    return [result.run(i) for i in range(len(overrides))]


def tail_peak(run: offline.OfflineRun) -> float:
    y = run.output('y')
    if run.stop_reason or not np.all(np.isfinite(y)):
        return np.inf
    return float(np.max(np.abs(y[run.t >= run.t[-1] - TAIL])))


def khan(u0: float, lam: float) -> dict:
    return {'controller': {'u0': [u0], 'lam': [lam]}}


@pytest.fixture(scope='module')
def regions() -> dict[tuple[float, float], float]:
    points = [(1.5, 2.5), (2.0, 3.0), (1.2, 2.0), (2.0, 4.0),       # lambda > u0 > F/G = 1
              (0.5, 2.0), (0.7, 3.0),                                # u0 < F/G
              (2.0, 1.5), (3.0, 2.0),                                # lambda < u0
              (1.5, 1.5), (2.5, 2.5)]                                # lambda = u0
    runs = batch('khan_regions', [khan(*p) for p in points])
    return {p: tail_peak(r) for p, r in zip(points, runs)}


def test_inside_the_sufficient_region_of_eq_5_35_every_run_converges(regions):
    inside = {p: v for p, v in regions.items() if p[1] > p[0] > 1.0}
    assert len(inside) == 4
    assert all(v < CONVERGED for v in inside.values()), inside


def test_below_the_drift_bound_or_with_lambda_below_u0_no_run_converges(regions):
    outside = {p: v for p, v in regions.items() if p[0] < 1.0 or p[1] < p[0]}
    assert len(outside) == 4
    assert all(v > DIVERGED for v in outside.values()), outside


def test_lambda_equal_to_u0_oscillates_at_about_the_initial_amplitude(regions):
    marginal = {p: v for p, v in regions.items() if p[0] == p[1]}
    assert marginal and all(DIVERGED < v < 2.0 for v in marginal.values()), marginal


def engine_figures(run: offline.OfflineRun) -> tuple[float, float]:
    """``sup |N - N_ref|`` from SETTLE s after each reference change, and the largest ripple
    (peak to peak of N) over the last 2 s of each set point after the first change."""
    assert run.stop_reason is None, run.stop_reason
    t, n, ref = run.t, run.output('N'), run.reference[:, 0]
    changes = t[1:][np.diff(ref) != 0]
    settled = np.ones_like(t, dtype=bool)
    for tc in changes:
        settled &= ~((t >= tc) & (t < tc + SETTLE))
    ends = [*changes[1:], t[-1] + (t[1] - t[0])]
    ripple = max(np.ptp(n[(t >= te - 2.0) & (t < te)]) for te in ends)
    return float(np.max(np.abs(n - ref)[settled & (t >= SETTLE)])), float(ripple)


def test_engine_tracks_the_steps_within_the_band_over_20_percent_parameter_variations():
    rng = np.random.default_rng(45)
    draws = [dict(zip(SCALES, row)) for row in rng.uniform(0.8, 1.2, size=(6, len(SCALES)))]
    corners = [dict.fromkeys(SCALES, 0.8), dict.fromkeys(SCALES, 1.2),
               dict(zip(SCALES, (1.2, 0.8, 1.2, 0.8))), dict(zip(SCALES, (0.8, 1.2, 0.8, 1.2)))]
    overrides = [{'engine_plant': {k: float(v) for k, v in d.items()}} for d in [{}, *corners, *draws]]
    figures = [engine_figures(r) for r in batch('ic_engine_st_tuned', overrides)]
    assert all(err < BAND and ripple < RIPPLE for err, ripple in figures), figures
    # the variations do change the loop: the error is not the nominal one in every run
    assert len({round(err, 6) for err, _ in figures}) > 1
