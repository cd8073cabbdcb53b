"""Real time at 1 kHz: missed and late commands and the lateness of the states, per mode and priority.

Runs ``hosm launch motor_switching --mode realtime`` (plant, two supervised controllers, the
supervisor, the recorder; dt = 1 ms, or ``--dt``) for ``--duration`` seconds of sim time (the goal is
60 s) as separate processes and composed in one process (``--composed``), each without and with
``--rt-priority`` (SCHED_FIFO where permitted), and prints, from each run's bag
(:func:`hosm_ros.bag.metrics.timing`), the commands missed and late, the states more than a
period late and the lateness percentiles (p50, p99, max). The naive rclpy ping-pong
(bench/pingpong.py) and the lockstep rate of ``motor_position --no-record`` are measured in the
same command, with the load average: on a shared machine only ratios and figures taken
together compare from one run to the next.

``--wakeup`` also measures how a bare 1 kHz loop keeps its deadlines in one process (no
messages): an rclpy timer on the steady clock spun by the events executor against a thread
that sleeps until each absolute deadline (what the plant's stepping thread does), each without
and with SCHED_FIFO. Lateness there is the wake-up time minus ``start + k dt``; an rclpy timer
that skips periods falls behind by whole periods.

Usage: ``python bench/bench_realtime.py [--duration S] [--priorities 0 N] [--modes separate composed]
[--dt S] [--wakeup]``.
"""

from __future__ import annotations

import argparse
import os
import random
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pingpong   # bench/ is this script's folder

DT = 1e-3
#: The nodes of motor_switching that have a step (the supervisor takes the plant's).
STEPPED = ('motor_plant', 'khan', 'pid')
#: The plant's last line: ``run complete: N steps, ... (R steps/s); ...``.
RATE = re.compile(r'run complete: .*\(([0-9]+) steps/s\)')


def hosm() -> str:
    return str(Path(sys.prefix) / 'bin' / 'hosm')


def ros_env(domain: int) -> dict[str, str]:
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                FASTDDS_BUILTIN_TRANSPORTS='UDPv4')


def lockstep_rate(duration: float, domain: int) -> float:
    """The plant's steps per second of ``hosm launch motor_position --no-record`` in lockstep."""
    args = [hosm(), 'launch', 'motor_position', '--mode', 'lockstep', '--duration', f'{duration:g}',
            '--timeout', '300', '--no-record', '--no-summary']
    out = subprocess.run(args, env=ros_env(domain), capture_output=True, text=True, timeout=600,
                         stdin=subprocess.DEVNULL)
    match = RATE.search(out.stdout + out.stderr)
    if out.returncode != 0 or not match:
        raise SystemExit(f'lockstep run failed ({out.returncode}):\n{(out.stdout + out.stderr)[-3000:]}')
    return float(match.group(1))


def launch_realtime(duration: float, domain: int, composed: bool, priority: int, bag: Path, dt: float) -> str:
    """One realtime run of motor_switching at step ``dt``; the launcher's output."""
    env = ros_env(domain)
    args = [hosm(), 'launch', 'motor_switching', '--mode', 'realtime', '--duration', str(duration),
            '--timeout', str(120 + 3 * duration), '--bag', str(bag), '--no-summary']
    if dt != DT:
        args += [option for node in STEPPED for option in ('--set', f'{node}:dt={dt:g}')]
    if composed:
        args.append('--composed')
    if priority:
        args += ['--rt-priority', str(priority)]
    out = subprocess.run(args, env=env, capture_output=True, text=True, timeout=300 + 4 * duration,
                         stdin=subprocess.DEVNULL)
    if out.returncode != 0:
        raise SystemExit(f'realtime run failed (composed={composed}, priority={priority}):\n{out.stderr[-2000:]}')
    return out.stdout + out.stderr


def realtime_row(duration: float, domain: int, composed: bool, priority: int, dt: float) -> dict[str, object]:
    from hosm_ros.bag.metrics import timing
    from hosm_ros.bag.run_data import load
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'bag'
        text = launch_realtime(duration, domain, composed, priority, bag, dt)
        t = timing(load(bag))
    applied = 'real-time priority: SCHED_FIFO' in text
    return {'mode': 'composed' if composed else 'separate', 'priority': priority if applied or not priority
            else f'{priority} (refused)', 'timing': t}


# -- the bare wake-up loop (--wakeup) ----------------------------------------------------------
def _wakeup_role(how: str, priority: int, seconds: float) -> int:
    """In a process of its own: a 1 kHz loop of ``how`` (timer | thread); prints p50 p99 max in ms."""
    import threading

    import numpy as np
    if priority:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.experimental import EventsExecutor
    rclpy.init()
    node = rclpy.create_node('wakeup')
    n, late = int(seconds / DT), []
    executor = EventsExecutor()
    executor.add_node(node)
    if how == 'timer':
        first: list[float] = []

        def tick() -> None:
            now = time.monotonic()
            if not first:
                first.append(now)
            else:
                late.append(now - (first[0] + len(late) * DT + DT))
        node.create_timer(DT, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        deadline = time.monotonic() + 3 * seconds
        while len(late) < n and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    else:
        def loop() -> None:
            start = time.monotonic() + 0.01
            for k in range(n):
                due = start + k * DT
                wait = due - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                late.append(time.monotonic() - due)
        stepper = threading.Thread(target=loop)
        stepper.start()
        while stepper.is_alive():
            executor.spin_once(timeout_sec=0.05)
    a = np.array(late)
    print(f'{len(a)} {np.percentile(a, 50) * 1e3:.4f} {np.percentile(a, 99) * 1e3:.4f} {a.max() * 1e3:.4f}')
    return 0


def wakeup(seconds: float, priority: int, domain: int) -> list[tuple[str, int, str]]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    rows = []
    for how in ('timer', 'thread'):
        for prio in sorted({0, priority}):
            out = subprocess.run([sys.executable, __file__, '--wakeup-role', how, str(prio), str(seconds)],
                                 env=env, capture_output=True, text=True, timeout=60 + 4 * seconds)
            rows.append((how, prio, out.stdout.strip() if out.returncode == 0 else f'failed: {out.stderr[-300:]}'))
    return rows


def ms(value: float) -> str:
    return f'{value * 1e3:.3f}'


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == '--wakeup-role':
        return _wakeup_role(sys.argv[2], int(sys.argv[3]), float(sys.argv[4]))
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--duration', type=float, default=60.0, help='sim seconds of each realtime run (60)')
    p.add_argument('--priorities', type=int, nargs='+', default=[0, 50],
                   help='SCHED_FIFO priorities to run each mode at, 0: none (0 50)')
    p.add_argument('--modes', nargs='+', default=['separate', 'composed'], choices=['separate', 'composed'])
    p.add_argument('--dt', type=float, default=DT, help='the step of plant and controllers, s (0.001)')
    p.add_argument('--wakeup', action='store_true', help='also the bare 1 kHz wake-up loop, timer vs thread')
    args = p.parse_args()
    domain = random.randrange(1, 150)
    naive = pingpong.measure(5.0, domain)
    lockstep = lockstep_rate(5.0, domain + 1)
    rows = [realtime_row(args.duration, domain + 2 + i, mode == 'composed', prio, args.dt)
            for i, (mode, prio) in enumerate((m, q) for m in args.modes for q in args.priorities)]
    print(f'realtime motor_switching, dt = {args.dt * 1e3:g} ms, {args.duration:g} s; {os.cpu_count()} cores, load average '
          f'{os.getloadavg()[0]:.2f} (1 min) at the end')
    print(f'naive rclpy ping-pong (bench/pingpong.py): {naive:.0f} round trips/s; lockstep motor_position '
          f'--no-record: {lockstep:.0f} steps/s = {lockstep / naive:.2f} x ping-pong')
    print(f'{"mode":<10}{"priority":>14}{"states":>8}{"missed":>8}{"late":>7}{"overruns":>10}'
          f'{"p50 [ms]":>10}{"p90 [ms]":>10}{"p99 [ms]":>10}{"max [ms]":>10}')
    for row in rows:
        t = row['timing']
        print(f'{row["mode"]:<10}{str(row["priority"]):>14}{t.states:>8}{t.commands_missed:>8}{t.commands_late:>7}'
              f'{t.overruns:>10}{ms(t.lateness_p50):>10}{ms(t.lateness_p90):>10}{ms(t.lateness_p99):>10}'
              f'{ms(t.lateness_max):>10}')
    if args.wakeup:
        print('bare 1 kHz loop in one process, 5 s (lateness of each wake-up, ms): how, SCHED_FIFO priority, '
              'wake-ups, p50, p99, max')
        for how, prio, text in wakeup(5.0, max(args.priorities), domain + 10):
            print(f'  {how:<7}{prio:>4}  {text}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
