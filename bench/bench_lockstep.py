"""Lockstep closed-loop throughput between separate processes over DDS.

Runs the motor_position scenario (plant, controller and, optionally, the recorder as three
processes) for a few seconds of sim time with each executor, then motor_switching (plant, two
supervised controllers, the supervisor, the recorder), each recorded run also with a recorder
that leaves out plant/signals (the plant then does not publish it), and prints plant steps per
second of wall clock, as ratios to the first row (the Python SingleThreadedExecutor without
recording) and to a naive rclpy ping-pong measured in the same run (bench/pingpong.py).
Each run gets its own ROS_DOMAIN_ID. Usage: python bench/bench_lockstep.py [sim_s]
"""

from __future__ import annotations

import os
import random
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import pingpong   # bench/ is this script's folder


def hosm() -> str:
    return str(Path(sys.prefix) / 'bin' / 'hosm')


def run(executor: str, record: bool, duration: float, domain: int, scenario: str = 'motor_position',
        *options: str) -> float:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               FASTDDS_BUILTIN_TRANSPORTS='UDPv4', HOSM_EXECUTOR=executor)
    with tempfile.TemporaryDirectory() as tmp:
        args = [hosm(), 'launch', scenario, '--duration', str(duration), '--timeout', '300',
                '--bag', str(Path(tmp) / 'bag'), '--no-summary']
        if not record:
            args.append('--no-record')
        args += options
        out = subprocess.run(args, env=env, capture_output=True, text=True, timeout=600)
    match = re.search(r'\(([0-9]+) steps/s\)', out.stdout + out.stderr)
    if out.returncode != 0 or not match:
        raise SystemExit(f'run failed ({executor}, record={record}):\n{out.stderr[-2000:]}')
    return float(match.group(1))


def main() -> int:
    duration = float(sys.argv[1]) if len(sys.argv) > 1 else 5.0
    domain = random.randrange(1, 150)
    rows = []
    # the plant publishes plant/signals only while somebody listens: a recorder that leaves the
    # topic out shows what the named signals cost the loop
    unnamed = ('--set', 'recorder:exclude_regex=/plant/signals')
    cases = [('motor_position', 'single', 'no', ()), ('motor_position', 'events', 'no', ()),
             ('motor_position', 'single', 'yes', ()), ('motor_position', 'events', 'yes', ()),
             ('motor_position', 'events', 'unnamed', unnamed),
             ('motor_switching', 'events', 'yes', ()), ('motor_switching', 'events', 'unnamed', unnamed)]
    naive = pingpong.measure(duration, domain + len(cases))
    for i, (scenario, executor, record, options) in enumerate(cases):
        rate = run(executor, record != 'no', duration, domain + i, scenario, *options)
        rows.append((scenario, executor, record, rate))
    base = rows[0][3]
    print(f'lockstep, dt = 1 ms, {duration:g} s of sim time, {os.cpu_count()} cores, load average '
          f'{os.getloadavg()[0]:.2f}; recorder "unnamed": everything but plant/signals')
    print(f'naive rclpy ping-pong (bench/pingpong.py): {naive:.0f} round trips/s')
    print(f'{"scenario":<17}{"executor":<10}{"recorder":<10}{"steps/s":>10}{"x real time":>13}{"ratio":>8}'
          f'{"x ping-pong":>13}')
    for scenario, executor, record, rate in rows:
        print(f'{scenario:<17}{executor:<10}{record:<10}{rate:>10.0f}{rate / 1000:>13.2f}{rate / base:>8.2f}'
              f'{rate / naive:>13.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
