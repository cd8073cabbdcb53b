"""Issue 13's table: the lockstep closed loop's rate against a naive rclpy ping-pong.

Rows: the naive ping-pong (bench/pingpong.py, the baseline); ``motor_position`` without the
recorder (plant + controller) and with it; ``motor_switching`` (the demo: supervisor, two
controllers, recorder). Each scenario runs in the separate-process mode (``hosm launch``: a
process per node) and in the composed mode (``hosm launch --composed``: every node in one
process), when ``hosm launch --help`` offers it; otherwise the output says the composed rows
are left out. With ``--executors`` a row more: ``motor_position`` unrecorded with rclpy's
Python ``SingleThreadedExecutor`` (``HOSM_EXECUTOR=single``) instead of the C++ events
executor the nodes use.

The runs go in rounds: each round the ping-pong, then every case once, so that a change of the
machine's load (it is shared) falls on every row alike. A run's rate is the plant's own count,
steps over the wall time from its first step to its last (its final log line), so start-up,
discovery and shutdown are left out. Printed: min / median / max of the rounds, the median's
ratio to the ping-pong's median of the same command, the load average before and after.
Each run is on a ROS domain of its own (``hosm launch --domain auto``; the ping-pong claims
one as a launch does). Usage: ``python bench/bench_lockstep.py [--duration S] [--repeats N]
[--executors]``.
"""

from __future__ import annotations

import argparse
import os
import random
import re
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import pingpong   # bench/ is this script's folder

#: The plant's last line: ``run complete: N steps, ... (R steps/s); ...``.
RATE = re.compile(r'run complete: .*\(([0-9]+) steps/s\)')
SEPARATE, COMPOSED = 'separate processes', 'composed (one process)'


@dataclass(frozen=True)
class Case:
    """One row of the table: a scenario, how it is run, the ``hosm launch`` options that say so."""

    label: str
    scenario: str
    mode: str
    options: tuple[str, ...] = ()
    env: tuple[tuple[str, str], ...] = ()


def cases(composed: bool, executors: bool) -> list[Case]:
    """The table's rows, in the issue's order; composed ones only where ``--composed`` exists."""
    loops = [('motor_position, no recorder (plant + controller)', 'motor_position', ('--no-record',)),
             ('motor_position, recorded', 'motor_position', ()),
             ('motor_switching (supervisor, 2 controllers, recorder)', 'motor_switching', ())]
    rows = []
    for label, scenario, options in loops:
        rows.append(Case(label, scenario, SEPARATE, options))
        if composed:
            rows.append(Case(label, scenario, COMPOSED, (*options, '--composed')))
    if executors:
        rows.insert(1, Case('motor_position, no recorder, Python executor', 'motor_position', SEPARATE,
                            ('--no-record',), (('HOSM_EXECUTOR', 'single'),)))
    return rows


def hosm() -> str:
    return str(Path(sys.prefix) / 'bin' / 'hosm')


def offers_composed() -> bool:
    """Whether this ``hosm launch`` has the composed mode (being built when this bench was)."""
    helped = subprocess.run([hosm(), 'launch', '--help'], capture_output=True, text=True, timeout=60)
    return '--composed' in helped.stdout


def run(case: Case, duration: float) -> float:
    """The plant's steps per second in one lockstep run of ``case``."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randrange(1, 100)), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               FASTDDS_BUILTIN_TRANSPORTS='UDPv4', **dict(case.env))
    with tempfile.TemporaryDirectory() as tmp:
        args = [hosm(), 'launch', case.scenario, '--mode', 'lockstep', '--duration', f'{duration:g}',
                '--timeout', '300', '--bag', str(Path(tmp) / 'bag'), '--no-summary', *case.options]
        out = subprocess.run(args, env=env, capture_output=True, text=True, timeout=600, stdin=subprocess.DEVNULL)
    match = RATE.search(out.stdout + out.stderr)
    if out.returncode != 0 or not match:
        raise SystemExit(f'{case.label} ({case.mode}) failed ({out.returncode}):\n{(out.stdout + out.stderr)[-3000:]}')
    return float(match.group(1))


def spread(values: list[float]) -> str:
    low, mid, high = min(values), statistics.median(values), max(values)
    return f'{low:,.0f} / {mid:,.0f} / {high:,.0f}'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=5.0,
                        help='sim seconds of each run and wall seconds of each ping-pong (default 5)')
    parser.add_argument('--repeats', type=int, default=3, help='rounds: runs of each row (default 3)')
    parser.add_argument('--executors', action='store_true', help='add motor_position with the Python executor')
    args = parser.parse_args()
    if args.duration <= 0 or args.repeats < 1:
        parser.error('--duration must be > 0 and --repeats >= 1')
    composed = offers_composed()
    rows = cases(composed, args.executors)
    load_before, started = os.getloadavg(), time.monotonic()
    naive: list[float] = []
    rates: dict[Case, list[float]] = {case: [] for case in rows}
    for round_ in range(1, args.repeats + 1):
        naive.append(pingpong.measure(args.duration))
        print(f'round {round_}: ping-pong {naive[-1]:.0f} round trips/s', file=sys.stderr, flush=True)
        for case in rows:
            rates[case].append(run(case, args.duration))
            print(f'round {round_}: {case.label}, {case.mode}: {rates[case][-1]:.0f} steps/s', file=sys.stderr,
                  flush=True)
    load_after = os.getloadavg()
    base = statistics.median(naive)
    print(f'lockstep, dt = 1 ms, {args.duration:g} s of sim time a run ({args.duration:g} s of ping-pong), '
          f'{args.repeats} rounds, {os.cpu_count()} cores, {time.monotonic() - started:.0f} s; load average '
          f'(1, 5, 15 min) before {", ".join(f"{v:.2f}" for v in load_before)}, '
          f'after {", ".join(f"{v:.2f}" for v in load_after)}')
    if not composed:
        print('composed mode: rows left out (hosm launch --help does not offer --composed)')
    print()
    print('| loop | mode | steps/s (min / median / max) | x naive ping-pong (medians) |')
    print('| --- | --- | --- | --- |')
    print(f'| naive rclpy ping-pong (bench/pingpong.py) | two processes | {spread(naive)} round trips/s | 1 |')
    for case in rows:
        print(f'| {case.label} | {case.mode} | {spread(rates[case])} | {statistics.median(rates[case]) / base:.2f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
