"""Figures of merit of a control run, per segment (one controller, one set point).

The functions take sampled signals (the control loop's own samples, held between them) and
need no ROS; :func:`segments` cuts a recorded :class:`~hosm_ros.bag.run_data.Run` into the
stretches they apply to.

What a segment starts with decides which figures it has (``Metrics.kind``):

- ``set point``: the reference steps (or the run starts): the step-response figures (rise,
  settling, overshoot, sup |s| after convergence) and the error integrals;
- ``switch``: a controller takes over with the set point unchanged, usually an output at
  rest: there is no step to respond to (an overshoot in % of a step of nearly zero would be
  noise divided by noise), so the segment gets the figures of a takeover instead: the
  ``bump`` (jump of ``u`` at the first step of the new controller), the error integrals,
  chattering, and sup |s| over the whole segment;
- ``ramp``: the reference moves on every sample: the error integrals and chattering.

Definitions (``e = y - r``, ``Delta = r - y(t0)`` the size of the step, integrals as sums
over samples times the sample time, as the signals are held):

- rise time: from the first 10 % to the first 90 % crossing of ``Delta``;
- settling time: from ``t0`` until ``|e|`` stays within ``band`` (2 %) of ``|Delta|``;
- overshoot: largest excursion beyond ``r`` in the direction of the step, in % of ``|Delta|``;
- steady-state error: mean of ``e`` over the last ``tail`` (10 %) of the segment;
- IAE, ISE, ITAE: ``sum |e| dt``, ``sum e^2 dt``, ``sum (t - t0) |e| dt``;
- control energy: ``sum u^2 dt``;
- chattering: total variation of ``u`` per second, and the share of the power of ``u``
  (mean removed) above ``hf_cutoff`` Hz;
- sup |s| after convergence: the largest ``|s|`` once settled (a switch segment: over all of it);
- bump (switch segments): ``|u(k0) - u(k0 - 1)|``, the new controller's first command against
  the command that drove the plant in the step before;
- saturated samples: steps where the applied input differs from the commanded one.

A realtime run also gets its :class:`Timing` (:func:`timing`), from the plant's states: the
command counters of the last state (missed, late, rejected) and the percentiles of
``PlantState.lateness`` (the wall-clock seconds by which each state was published after it was
due) over the states from step 1 on (state 0 is published before the wall clock starts; its
lateness is 0 by definition), with the count of states more than one period late (``overruns``:
the next state was due before this one went out). Percentiles are numpy's default (linear
interpolation between the order statistics).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from hosm_ros.bag.run_data import PlantTrace, Run

NAN = float('nan')


@dataclass(frozen=True)
class Metrics:
    controller: str
    algorithm: str
    start: float
    end: float
    reference: float
    step_size: float
    rise_time: float
    settling_time: float
    overshoot_percent: float
    steady_state_error: float
    iae: float
    ise: float
    itae: float
    control_energy: float
    chattering_tv_per_s: float
    chattering_hf_fraction: float
    sup_s_after_convergence: float
    saturated_samples: int
    channel: str = ''
    kind: str = 'set point'       # what the segment starts with: set point | switch | ramp
    bump: float = NAN

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


def rise_time(t: np.ndarray, y: np.ndarray, y0: float, r: float) -> float:
    delta = r - y0
    if delta == 0:
        return NAN
    progress = (y - y0) / delta
    lo, hi = np.nonzero(progress >= 0.1)[0], np.nonzero(progress >= 0.9)[0]
    if not len(lo) or not len(hi):
        return NAN
    return float(t[hi[0]] - t[lo[0]])


def settling_time(t: np.ndarray, y: np.ndarray, y0: float, r: float, band: float = 0.02) -> float:
    """Time from ``t[0]`` after which ``|y - r|`` stays within ``band |r - y0|`` (NaN: never)."""
    tol = band * abs(r - y0)
    outside = np.nonzero(np.abs(y - r) > tol)[0]
    if not len(outside):
        return 0.0
    last = outside[-1]
    if last + 1 >= len(t):
        return NAN
    return float(t[last + 1] - t[0])


def overshoot_percent(y: np.ndarray, y0: float, r: float) -> float:
    delta = r - y0
    if delta == 0:
        return NAN
    return float(max(0.0, np.max(np.sign(delta) * (y - r))) / abs(delta) * 100.0)


def total_variation_per_second(u: np.ndarray, duration: float) -> float:
    return float(np.sum(np.abs(np.diff(u))) / duration) if duration > 0 else NAN


def high_frequency_fraction(u: np.ndarray, dt: float, cutoff: float) -> float:
    """Share of the power of ``u - mean(u)`` at frequencies above ``cutoff`` Hz."""
    x = np.asarray(u, dtype=float) - np.mean(u)
    power = np.abs(np.fft.rfft(x)) ** 2
    total = power.sum()
    if total == 0:
        return 0.0
    freqs = np.fft.rfftfreq(len(x), dt)
    return float(power[freqs > cutoff].sum() / total)


def segment_metrics(t: np.ndarray, y: np.ndarray, r: float | np.ndarray, u: np.ndarray, s: np.ndarray, dt: float,
                    y0: float | None = None, applied: np.ndarray | None = None,
                    controller: str = '', algorithm: str = '', band: float = 0.02,
                    tail: float = 0.1, hf_cutoff: float | None = 50.0, channel: str = '',
                    switch: bool = False, u_before: float | None = None) -> Metrics:
    """Metrics of one segment; ``y`` the tracked output, ``y0`` its value before the step.
    ``hf_cutoff`` None: the high-frequency share is not computed (NaN; its FFT is most of the
    cost of a segment, and a sweep reports the whole run's only).

    ``r`` is the set point, or the reference at every sample of a ramp: then the error
    integrals follow the ramp and the step-response figures (rise, settling, overshoot, and
    with them sup|s| after convergence) are not defined. ``switch``: the segment starts at a
    takeover with the set point unchanged: no step-response figures, sup |s| over the whole
    segment, and the bump ``|u[0] - u_before|``.
    """
    y0 = float(y[0] if y0 is None else y0)
    ramp = np.ndim(r) > 0
    e = y - r
    r = float(np.asarray(r)[-1]) if ramp else float(r)
    tau = t - t[0]
    duration = len(t) * dt
    step = not ramp and not switch
    settle = settling_time(t, y, y0, r, band) if step else NAN
    n_tail = max(1, int(round(tail * len(t))))
    if switch:
        settled = np.arange(len(t))
    else:
        settled = np.nonzero(tau >= settle)[0] if math.isfinite(settle) else np.array([], dtype=int)
    saturated = 0
    if applied is not None:
        saturated = int(np.sum(np.abs(applied - u) > 1e-12 * np.maximum(1.0, np.abs(u))))
    return Metrics(
        controller=controller, algorithm=algorithm, start=float(t[0]), end=float(t[-1]), reference=float(r),
        step_size=float(r - y0) if step else NAN, rise_time=rise_time(t, y, y0, r) if step else NAN,
        settling_time=settle, overshoot_percent=overshoot_percent(y, y0, r) if step else NAN,
        steady_state_error=float(np.mean(e[-n_tail:])),
        iae=float(np.sum(np.abs(e)) * dt), ise=float(np.sum(e * e) * dt), itae=float(np.sum(tau * np.abs(e)) * dt),
        control_energy=float(np.sum(u * u) * dt), chattering_tv_per_s=total_variation_per_second(u, duration),
        chattering_hf_fraction=NAN if hf_cutoff is None else high_frequency_fraction(u, dt, hf_cutoff),
        sup_s_after_convergence=float(np.max(np.abs(s[settled]))) if len(settled) else NAN,
        saturated_samples=saturated, channel=channel, kind='ramp' if ramp else 'switch' if switch else 'set point',
        bump=float(abs(u[0] - u_before)) if switch and u_before is not None else NAN)


def starts_at_switch(c, start: int) -> bool:
    """Whether the segment of ``c`` (a ControllerTrace) from sample ``start`` begins at a takeover
    with the set point unchanged (in standby the sample before, tracking the same reference)."""
    return start > 0 and not bool(c.active[start - 1]) and bool(np.all(c.reference[start] == c.reference[start - 1]))


def segments(run: Run, band: float = 0.02, hf_cutoff: float | None = 50.0, dt: float | None = None) -> list[Metrics]:
    """Cut a run where the active controller or its set point changes; metrics of each piece
    and each channel. ``dt``: the sample time when the caller knows it (default: the run's,
    :attr:`Run.dt`, the median of its time steps); ``hf_cutoff`` None: see :func:`segment_metrics`."""
    dt = run.dt if dt is None else dt
    out: list[Metrics] = []
    plant = run.plant
    row_of_step = {int(k): j for j, k in enumerate(plant.step)} if plant is not None else {}
    for name, c in run.controllers.items():
        n = c.reference.shape[1] if c.reference.ndim == 2 else 0
        for sl in c.active_segments():
            start = sl.start
            rows = None
            if plant is not None and plant.applied.shape[1]:
                rows = [row_of_step.get(int(k) + 1) for k in c.step[sl]]
                if any(j is None for j in rows):
                    rows = None
            # a takeover from another controller; the start of the run (no command before) is a step
            before = run.commands.get(int(c.step[start]) - 1)
            switch = not c.is_ramp(sl) and starts_at_switch(c, start) and before is not None
            for i in range(n):
                y = c.error[sl, i] + c.reference[sl, i]
                y0 = float(c.error[start - 1, i] + c.reference[start - 1, i]) if start > 0 else float(y[0])
                r = c.reference[sl, i] if c.is_ramp(sl) else float(c.reference[start, i])
                applied = plant.applied[rows, i] if rows is not None and i < plant.applied.shape[1] else None
                u_before = float(before[i]) if before is not None and i < len(before) else None
                out.append(segment_metrics(c.t[sl], y, r, c.command[sl, i], c.s[sl, i], dt, y0, applied, name,
                                           c.algorithm, band, hf_cutoff=hf_cutoff,
                                           channel=c.channel_label(i) if n > 1 else '', switch=switch,
                                           u_before=u_before))
    return sorted(out, key=lambda m: (m.start, m.controller, m.channel))


COLUMNS = [('bump', 'bump |du|'), ('rise_time', 'rise [s]'), ('settling_time', 'settle [s]'),
           ('overshoot_percent', 'overshoot [%]'),
           ('steady_state_error', 'ss error'), ('iae', 'IAE'), ('ise', 'ISE'), ('itae', 'ITAE'),
           ('control_energy', 'u^2 dt'), ('chattering_tv_per_s', 'TV(u)/s'),
           ('chattering_hf_fraction', 'HF share'), ('sup_s_after_convergence', 'sup|s|'),
           ('saturated_samples', 'saturated')]


def format_table(rows: list[Metrics], title: str = '') -> str:
    head = f'{"segment":<34}{"starts at":>11}' + ''.join(f'{label:>14}' for _, label in COLUMNS)
    lines = [title] if title else []
    lines.append(head)
    for m in rows:
        channel = f'[{m.channel}]' if m.channel else ''
        name = f'{m.controller}{channel} {m.start:.3f}-{m.end:.3f}s r={m.reference:.4g}'
        cells = ''.join(f'{fmt(getattr(m, key)):>14}' for key, _ in COLUMNS)
        lines.append(f'{name:<34}{m.kind:>11}{cells}')
    if any(m.kind == 'switch' for m in rows):
        lines.append('a segment that starts at a switch has no step to respond to: bump, error integrals, '
                     'chattering and sup|s| over the segment instead of rise, settling and overshoot')
    return '\n'.join(lines)


def fmt(value: object) -> str:
    if isinstance(value, int):
        return str(value)
    v = float(value)  # type: ignore[arg-type]
    return '-' if math.isnan(v) else f'{v:.4g}'


#: The lateness percentiles a :class:`Timing` reports.
LATENESS_PERCENTILES = (50, 90, 99)


@dataclass(frozen=True)
class Timing:
    """How a realtime run kept the wall clock, from its plant's states (seconds)."""

    states: int                 # states after the loop closed (step >= 1), the percentiles' sample
    dt: float
    commands_missed: int        # periods whose command had not come by their due time
    commands_late: int          # commands that came after their period had passed
    commands_rejected: int
    overruns: int               # states published more than one period after they were due
    lateness_p50: float
    lateness_p90: float
    lateness_p99: float
    lateness_max: float

    @property
    def recorded(self) -> bool:
        """Whether the bag holds the lateness (bags from before the field do not)."""
        return not math.isnan(self.lateness_max)

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


def timing(run: Run) -> Timing | None:
    """The :class:`Timing` of a realtime run; None for a lockstep run or one without plant states.

    A bag recorded before ``PlantState.lateness`` existed has NaN lateness (the reader's
    placeholder): the counters are reported, the percentiles are NaN and ``recorded`` is False.
    """
    plant = run.plant
    if plant is None or not len(plant.step) or plant.mode != 'realtime':
        return None
    return plant_timing(plant, run.dt)


def plant_timing(plant: PlantTrace, dt: float) -> Timing:
    """:class:`Timing` of a realtime plant trace with sample time ``dt``."""
    lateness = np.asarray(plant.lateness, dtype=float)
    if len(lateness) != len(plant.step):        # a trace built without it
        lateness = np.full(len(plant.step), NAN)
    lateness = lateness[np.asarray(plant.step) >= 1]
    missed, late, rejected = (int(v) for v in plant.counters[-1])
    if len(lateness) and np.all(np.isfinite(lateness)):
        p50, p90, p99 = (float(v) for v in np.percentile(lateness, LATENESS_PERCENTILES))
        worst, overruns = float(np.max(lateness)), int(np.count_nonzero(lateness > dt))
    else:
        p50 = p90 = p99 = worst = NAN
        overruns = 0
    return Timing(len(lateness), dt, missed, late, rejected, overruns, p50, p90, p99, worst)


def format_timing(t: Timing) -> str:
    """One paragraph: the counters and the lateness percentiles in milliseconds."""
    counts = (f'realtime, {t.states} states at dt = {t.dt * 1e3:g} ms: commands missed {t.commands_missed}, '
              f'late {t.commands_late}, rejected {t.commands_rejected}')
    if not t.states:
        return counts + '\nlateness: no state after step 0 (the loop never closed)'
    if not t.recorded:
        return counts + '\nlateness: not in this bag (its PlantState has no lateness field: recorded before it existed)'
    ms = ', '.join(f'p{q} {v * 1e3:.3f}' for q, v in zip(LATENESS_PERCENTILES,
                                                          (t.lateness_p50, t.lateness_p90, t.lateness_p99)))
    return (counts + f'\nlateness [ms] (state published after it was due): {ms}, max {t.lateness_max * 1e3:.3f}; '
            f'{t.overruns} states more than a period late')
