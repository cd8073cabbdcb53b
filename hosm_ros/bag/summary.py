"""The short story of a run, from its bag: set points reached, control effort, bookkeeping."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hosm_ros.bag.metrics import Timing, timing
from hosm_ros.bag.run_data import load, require_plant


@dataclass(frozen=True)
class Segment:
    """A stretch of one set point (or one ramp) under one controller, for one channel."""

    start: float
    end: float
    reference: float        # at the end of the segment
    final_error: float
    channel: str = ''       # the tracked output, when the controller has several channels
    ramp: bool = False


@dataclass
class RunSummary:
    path: Path
    plant: str = ''
    steps: int = 0
    sim_time: float = 0.0
    commands: int = 0
    peak_u: float = 0.0
    missed: int = 0
    late: int = 0
    rejected: int = 0
    segments: dict[str, list[Segment]] = field(default_factory=dict)
    events: list = field(default_factory=list)       # the supervisor's switches and faults
    timing: Timing | None = None                      # a realtime run's lateness (hosm_ros.bag.metrics)


def summarize(path: str | Path) -> RunSummary:
    """The summary of a run; a bag without plant state is a :class:`~hosm_ros.bag.run_data.NoRunData`."""
    run = load(path)
    p = require_plant(run, 'summarise')
    summary = RunSummary(Path(path), commands=len(run.commands))
    inputs = [np.max(np.abs(u)) for u in run.commands.values() if len(u)]
    if inputs:
        summary.peak_u = float(max(inputs))
    summary.plant, summary.steps, summary.sim_time = p.plant, int(p.step[-1]), float(p.t[-1])
    summary.missed, summary.late, summary.rejected = (int(v) for v in p.counters[-1])
    summary.events = [e for e in run.events if e.kind in ('switch', 'fault', 'refused')]
    summary.timing = timing(run)
    for name, c in run.controllers.items():
        n = c.reference.shape[1] if c.reference.ndim == 2 else 0
        summary.segments[name] = [
            Segment(float(c.t[sl.start]), float(c.t[sl.stop - 1]), float(c.reference[sl.stop - 1, i]),
                    float(c.error[sl.stop - 1, i]), c.channel_label(i) if n > 1 else '', c.is_ramp(sl))
            for sl in c.active_segments() for i in range(n)]
    return summary


def format_summary(s: RunSummary) -> str:
    lines = [f'{s.plant or "plant"}: {s.steps} steps, {s.sim_time:.3f} s of sim time, '
             f'{s.commands} commands, peak |u| = {s.peak_u:.4g}']
    if s.missed or s.late or s.rejected:
        lines.append(f'commands missed {s.missed}, late {s.late}, rejected {s.rejected}')
    if s.timing is not None and s.timing.recorded:
        t = s.timing
        lines.append(f'lateness of the states: p50 {t.lateness_p50 * 1e3:.3f} ms, p99 {t.lateness_p99 * 1e3:.3f} ms, '
                     f'max {t.lateness_max * 1e3:.3f} ms ({t.overruns} more than a period late)')
    for controller, segments in s.segments.items():
        lines.append(f'{controller}: tracking error at the end of each set point')
        for seg in segments:
            channel = f'{seg.channel:>8} ' if seg.channel else ''
            what = 'ramp to ' if seg.ramp else 'reference'
            lines.append(f'  {seg.start:7.3f} .. {seg.end:7.3f} s  {channel}{what} {seg.reference:10.5g}  '
                         f'error {seg.final_error:+.3e}')
    if s.events:
        lines.append('supervisor: switches and faults')
        for e in s.events:
            if e.kind == 'switch':
                lines.append(f'  {e.t:7.3f} s  step {e.step:>7}  {e.from_controller or "-"} -> {e.to_controller} '
                             f'({e.source}, {"bumpless" if e.bumpless else "not bumpless"}), bump {e.bump:.4g}')
            else:
                lines.append(f'  {e.t:7.3f} s  step {e.step:>7}  {e.kind}: {e.from_controller or e.to_controller}: '
                             f'{e.reason}')
    lines.append(f'bag: {s.path}')
    return '\n'.join(lines)
