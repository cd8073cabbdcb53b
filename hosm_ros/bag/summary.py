"""The short story of a run, from its bag: set points reached, control effort, bookkeeping."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from hosm_ros.bag.reader import info, messages

PLANT_STATE = 'hosm_msgs/msg/PlantState'
CONTROLLER_STATUS = 'hosm_msgs/msg/ControllerStatus'
CONTROL_COMMAND = 'hosm_msgs/msg/ControlCommand'


@dataclass(frozen=True)
class Segment:
    """A stretch of constant reference on one channel."""

    start: float
    end: float
    reference: float
    final_error: float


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


def summarize(path: str | Path) -> RunSummary:
    bag = info(path)
    by_type = {t.msgtype: [] for t in bag.topics}
    for t in bag.topics:
        by_type[t.msgtype].append(t.name)
    summary = RunSummary(Path(path))
    wanted = [*by_type.get(PLANT_STATE, []), *by_type.get(CONTROLLER_STATUS, []), *by_type.get(CONTROL_COMMAND, [])]
    open_segments: dict[str, list[float]] = {}
    for topic, _, msg in messages(path, wanted):
        if topic in by_type.get(PLANT_STATE, []):
            summary.plant = msg.plant
            summary.steps = max(summary.steps, int(msg.step))
            summary.sim_time = max(summary.sim_time, msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
            summary.missed, summary.late, summary.rejected = (
                int(msg.commands_missed), int(msg.commands_late), int(msg.commands_rejected))
        elif topic in by_type.get(CONTROL_COMMAND, []):
            summary.commands += 1
            if len(msg.input):
                summary.peak_u = max(summary.peak_u, float(max(abs(v) for v in msg.input)))
        elif len(msg.reference) and len(msg.error):
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            ref, err = float(msg.reference[0]), float(msg.error[0])
            current = open_segments.get(msg.controller)
            if current is None or current[2] != ref:
                if current is not None:
                    summary.segments.setdefault(msg.controller, []).append(Segment(*current))
                current = [t, t, ref, err]
                open_segments[msg.controller] = current
            current[1], current[3] = t, err
    for controller, current in open_segments.items():
        summary.segments.setdefault(controller, []).append(Segment(*current))
    return summary


def format_summary(s: RunSummary) -> str:
    lines = [f'{s.plant or "plant"}: {s.steps} steps, {s.sim_time:.3f} s of sim time, '
             f'{s.commands} commands, peak |u| = {s.peak_u:.4g}']
    if s.missed or s.late or s.rejected:
        lines.append(f'commands missed {s.missed}, late {s.late}, rejected {s.rejected}')
    for controller, segments in s.segments.items():
        lines.append(f'{controller}: tracking error at the end of each set point')
        for seg in segments:
            lines.append(f'  {seg.start:7.3f} .. {seg.end:7.3f} s  reference {seg.reference:10.5g}  '
                         f'error {seg.final_error:+.3e}')
    lines.append(f'bag: {s.path}')
    return '\n'.join(lines)
