"""One row of figures of merit per offline run, from :mod:`hosm_ros.bag.metrics`.

The run's arrays are put into the trace a bag gives (:class:`~hosm_ros.bag.run_data.ControllerTrace`:
the controller always active, its commands the applied input) and cut into segments by
:func:`hosm_ros.bag.metrics.segments`, exactly as ``hosm bag metrics`` cuts a recorded run;
each channel's segments are then summed up in one row:

- ``settling_time``, ``rise_time``, ``overshoot_percent``, ``sup_s_after_convergence``: the
  largest over the channel's set-point segments (the worst step of the run; NaN when one
  never settles);
- ``iae``, ``ise``, ``itae``, ``control_energy``: the sums over the segments (``itae`` from
  each segment's start, as ``hosm bag metrics`` gives them);
- ``steady_state_error``: of the last segment;
- ``chattering_tv_per_s``, ``chattering_hf_fraction``: of the whole run's input
  (:func:`~hosm_ros.bag.metrics.total_variation_per_second`, :func:`~hosm_ros.bag.metrics.high_frequency_fraction`);
- ``saturated_samples``: steps whose applied input sits at the plant's input limit (the
  offline run records the applied input, not the command; an applied input at the limit is
  a clipped command, but for a command that is exactly the limit);
- ``converged`` (a choice, stated here): the run ended normally (its duration, or a stop of
  the model such as the ABS's vehicle at rest; not a non-finite command), and on every
  channel every set-point step settled within the band (2 % of the step, as
  :func:`~hosm_ros.bag.metrics.settling_time`) and stayed there over at least the last
  ``SETTLED_SHARE`` of its segment, with sup |s| after convergence finite and at most
  ``S_FRACTION`` of the largest |s| of the run. A step of size 0 (the output already at
  the set point) and a ramp have no settling and are not judged.

A model with a ``distance`` state (the ABS) adds ``stopping_distance`` (the distance at the
last sample) and ``stopping_time`` (the sim time the model stopped, NaN if it did not).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hosm_ros.bag import metrics
from hosm_ros.bag.run_data import ControllerTrace, Run

#: Converged: sup |s| after convergence at most this share of the largest |s| of the run (a
#: choice: a sliding variable still at a tenth of its peak once the output settled is not
#: in a sliding mode; a real sliding mode is orders of magnitude below).
S_FRACTION = 0.1
#: Converged: a step's output stayed within the band over at least this share of its segment
#: at the end (a choice: the tail over which the steady-state error is taken; a growing
#: oscillation whose last few samples happen to pass through the band has a settling time
#: there, and is not settled).
SETTLED_SHARE = 0.1
#: The figures of a channel, in the table's order.
CHANNEL_FIGURES = ('converged', 'settling_time', 'rise_time', 'overshoot_percent', 'steady_state_error', 'iae',
                   'ise', 'itae', 'control_energy', 'chattering_tv_per_s', 'chattering_hf_fraction',
                   'sup_s_after_convergence', 'saturated_samples')
#: A model state that makes the stopping distance and time figures (the ABS's).
DISTANCE_STATE = 'distance'
#: End reasons of a run that did not end normally (the offline driver's words).
ABNORMAL = ('non-finite',)


def _nanmax(values: Sequence[float]) -> float:
    """The largest of ``values``; NaN when one is NaN (a step that never settled) or none."""
    if not values or any(math.isnan(v) for v in values):
        return math.nan
    return float(max(values))


def channel_figures(segments: Sequence[metrics.Metrics], u: np.ndarray, dt: float, at_limit: np.ndarray,
                    s_peak: float, ended_normally: bool, hf_cutoff: float = 50.0) -> dict[str, float | bool | int]:
    """One channel's figures from its segments (see the module docstring)."""
    steps = [m for m in segments if m.kind == 'set point' and m.step_size != 0]
    sup_s = _nanmax([m.sup_s_after_convergence for m in steps]) if steps else math.nan
    settled = all(math.isfinite(m.settling_time) and m.settling_time <= (1 - SETTLED_SHARE) * (m.end - m.start)
                  and math.isfinite(m.sup_s_after_convergence) and m.sup_s_after_convergence <= S_FRACTION * s_peak
                  for m in steps)
    duration = len(u) * dt
    return {
        'converged': bool(ended_normally and len(u) > 0 and settled),
        'settling_time': _nanmax([m.settling_time for m in steps]) if steps else math.nan,
        'rise_time': _nanmax([m.rise_time for m in steps]) if steps else math.nan,
        'overshoot_percent': _nanmax([m.overshoot_percent for m in steps]) if steps else math.nan,
        'steady_state_error': segments[-1].steady_state_error if segments else math.nan,
        'iae': float(sum(m.iae for m in segments)) if segments else math.nan,
        'ise': float(sum(m.ise for m in segments)) if segments else math.nan,
        'itae': float(sum(m.itae for m in segments)) if segments else math.nan,
        'control_energy': float(sum(m.control_energy for m in segments)) if segments else math.nan,
        'chattering_tv_per_s': metrics.total_variation_per_second(u, duration) if len(u) > 1 else math.nan,
        'chattering_hf_fraction': metrics.high_frequency_fraction(u, dt, hf_cutoff) if len(u) > 1 else math.nan,
        'sup_s_after_convergence': sup_s,
        'saturated_samples': int(np.sum(at_limit)),
    }


def at_limits(u: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Samples x inputs: whether each applied input sits at its lower or upper limit."""
    lower = np.broadcast_to(np.asarray(lower, dtype=float), u.shape[1:])
    upper = np.broadcast_to(np.asarray(upper, dtype=float), u.shape[1:])
    return (u <= lower) | (u >= upper)


def run_figures(run, tracked: Sequence[str], dt: float, limits: tuple[np.ndarray, np.ndarray],
                state_names: Sequence[str], end_steps: int, band: float = 0.02,
                hf_cutoff: float = 50.0) -> dict[str, object]:
    """The figures of one :class:`~hosm_ros.offline.OfflineRun`, channel columns ``<output>.<figure>``.

    ``tracked``: the output each channel tracks; ``limits``: the run's input limits;
    ``end_steps``: the steps of the full duration (a run with fewer ended early).
    """
    t = np.asarray(run.t, dtype=float)
    k = len(t)
    n = len(tracked)
    reference = np.asarray(run.reference, dtype=float).reshape(k, n)
    s = np.asarray(run.s, dtype=float).reshape(k, n)
    u = np.asarray(run.u, dtype=float).reshape(k, -1)
    error = np.stack([run.output(name) for name in tracked], axis=1) - reference if k else reference
    trace = ControllerTrace(topic='', name='controller', algorithm='', t=t, step=np.arange(k),
                            active=np.ones(k, dtype=bool), reference=reference, error=error, s=s,
                            command=u[:, :n], channels=tuple(tracked))
    # the segments' own high-frequency shares are not among the figures (the whole run's is): not computed
    segs = metrics.segments(Run(Path(''), None, {'controller': trace}), band=band, hf_cutoff=None, dt=dt) if k else []
    reason = run.stop_reason
    ended_normally = reason is None or not any(word in reason for word in ABNORMAL)
    at_limit = at_limits(u, *limits) if k else np.zeros((0, u.shape[1]), dtype=bool)
    row: dict[str, object] = {}
    for i, name in enumerate(tracked):
        label = trace.channel_label(i) if n > 1 else ''
        mine = [m for m in segs if m.channel == label]
        s_peak = float(np.max(np.abs(s[:, i]))) if k else math.nan
        figures = channel_figures(mine, u[:, i] if i < u.shape[1] else np.zeros(k), dt,
                                  at_limit[:, i] if i < at_limit.shape[1] else np.zeros(k, dtype=bool),
                                  s_peak, ended_normally, hf_cutoff)
        row.update({f'{name}.{key}': value for key, value in figures.items()})
    row['converged'] = all(bool(row[f'{name}.converged']) for name in tracked)
    if DISTANCE_STATE in state_names:
        row['stopping_distance'] = float(run.state(DISTANCE_STATE)[-1]) if k else math.nan
        stopped = reason is not None and ended_normally and k < end_steps
        row['stopping_time'] = float(t[-1] + dt) if stopped and k else math.nan
    row['steps'] = k
    row['end_reason'] = reason if reason is not None else ('duration' if k >= end_steps else 'ended early')
    return row
