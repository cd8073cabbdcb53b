"""Lockstep across two hosts (two network namespaces joined by a veth pair) beside one host.

In one command, each round: the naive rclpy ping-pong on one host (bench/pingpong.py, the
baseline of every figure of issue 13) and across the pair (ping in one namespace, pong in the
other, found through ROS_STATIC_PEERS); then the scenario (motor_switching by default:
supervisor, two controllers, recorder) in lockstep on one host, and split with the plant on
one host and every other node on the other, found through static peers and through multicast
(hosm_ros.netns.split_run: the parameters hosm launch gives). Each run's rate is the plant's
own (steps over the wall time from step 0 to the last step, from its final log line). Prints
steps (round trips) per second, the ratio to the one-host ping-pong of the same round and the
load average; with --repeat N the min / median / max of the N rounds. Needs root and
iproute2 (namespaces). Usage: python bench/bench_across_hosts.py [--duration S] [--repeat N]
[--scenario NAME]
"""

from __future__ import annotations

import argparse
import math
import os
import random
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import pingpong   # bench/ is this script's folder

from hosm_ros import domain as domain_mod
from hosm_ros import netns
from hosm_ros.environment import prepare

RATE = re.compile(r'run complete: .*\(([0-9]+) steps/s\)')


def ros_env(domain: int) -> dict[str, str]:
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                FASTDDS_BUILTIN_TRANSPORTS='UDPv4', PYTHONUNBUFFERED='1')


def pingpong_across(pair: netns.NamespacePair, seconds: float, env: dict[str, str]) -> float:
    """Round trips per second of the naive ping-pong with ping on ``pair.first``, pong on ``pair.second``."""
    state, command = pingpong._sizes()
    me = [sys.executable, pingpong.__file__]
    pong = subprocess.Popen(pair.second.command(me + ['pong', str(seconds), str(command)]),
                            env=netns.discovery_environment(env, pair.second, pair.first, 'static_peers'))
    try:
        ping = subprocess.run(pair.first.command(me + ['ping', str(seconds), str(state)]),
                              env=netns.discovery_environment(env, pair.first, pair.second, 'static_peers'),
                              capture_output=True, text=True, timeout=seconds + 60)
    finally:
        pong.wait(timeout=30)
    if ping.returncode != 0:
        raise SystemExit(f'ping-pong across the namespaces failed:\n{ping.stderr[-2000:]}')
    return float(ping.stdout.split()[0])


def scenario_rate(scenario: str, duration: float, env: dict[str, str], pair: netns.NamespacePair | None,
                  discovery: str, folder: Path) -> float:
    """The plant's steps per second in one lockstep run of ``scenario``; NaN, said on stderr
    with the plant's last lines, when the run failed (a starved machine can stall a run: the
    round's other rows are still measured)."""
    run = netns.split_run(scenario, folder / 'bag', env, pair, discovery, duration=duration)
    run.start()
    outcome = run.complete(120.0 + duration / 1e-3 / 20.0)   # start-up, then 20 steps/s (seen at load 25)
    match = RATE.search(outcome.logs.get(run.scenario.plant.name, ''))
    if not outcome.ok or outcome.problems or not match:
        plant = outcome.logs.get(run.scenario.plant.name, '').strip().splitlines()[-3:]
        print(f'bench_across_hosts: {scenario} ({"one host" if pair is None else discovery}) failed: {outcome.why}; '
              'the plant said:\n  ' + '\n  '.join(plant), file=sys.stderr, flush=True)
        return math.nan
    return float(match.group(1))


def one_round(scenario: str, duration: float, pair: netns.NamespacePair) -> dict[str, float]:
    """Every row's rate, measured now, each run on a ROS domain of its own on this host."""
    claim = domain_mod.claim_free(random.randrange(1, 100))
    try:
        env = ros_env(claim.domain)
        with tempfile.TemporaryDirectory() as tmp:
            rates = {'ping-pong, one host': pingpong.measure(duration, claim.domain),
                     'ping-pong, across (static peers)': pingpong_across(pair, duration, env)}
            for label, where, discovery in (('one host', None, 'static_peers'),
                                            ('across (static peers)', pair, 'static_peers'),
                                            ('across (multicast)', pair, 'multicast')):
                folder = Path(tmp) / label.replace(' ', '_')
                rates[f'{scenario}, {label}'] = scenario_rate(scenario, duration, env, where, discovery, folder)
    finally:
        claim.release()
    return rates


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=5.0, help='sim seconds of each run, s of each ping-pong')
    parser.add_argument('--repeat', type=int, default=1, help='rounds (min / median / max when more than one)')
    parser.add_argument('--scenario', default='motor_switching')
    args = parser.parse_args()
    reason = netns.unavailable()
    if reason:
        raise SystemExit(f'bench_across_hosts: {reason}')
    prepare()
    load = [os.getloadavg()[0]]
    rounds = []
    with netns.namespace_pair() as pair:
        for _ in range(max(args.repeat, 1)):
            rounds.append(one_round(args.scenario, args.duration, pair))
            load.append(os.getloadavg()[0])
    print(f'lockstep, dt = 1 ms, {args.duration:g} s of sim time (ping-pong: {args.duration:g} s), '
          f'{os.cpu_count()} cores, load average {min(load):.2f}..{max(load):.2f}, {len(rounds)} round(s); '
          f'two hosts = two network namespaces joined by a veth pair ({pair.subnet}), plant on one, every other '
          'node on the other')
    ratios = {label: [r[label] / r['ping-pong, one host'] for r in rounds] for label in rounds[0]}
    spread = ' (min / median / max)' if len(rounds) > 1 else ''
    print(f'{"":<40}{"steps/s" + spread:>30}{"x ping-pong (one host)" + spread:>44}')
    for label in rounds[0]:
        rates = [r[label] for r in rounds]
        print(f'{label:<40}{_spread(rates, "{:.0f}"):>30}{_spread(ratios[label], "{:.2f}"):>44}')
    return 0


def _spread(values: list[float], form: str) -> str:
    """One value, or min / median / max of several; failed runs (NaN) left out and counted."""
    kept = [v for v in values if not math.isnan(v)]
    failed = f' ({len(values) - len(kept)} failed)' if len(kept) < len(values) else ''
    if not kept:
        return 'failed'
    if len(values) == 1:
        return form.format(kept[0])
    return ' / '.join(form.format(v) for v in (min(kept), statistics.median(kept), max(kept))) + failed


if __name__ == '__main__':
    sys.exit(main())
