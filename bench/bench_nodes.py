"""The per-step CPU cost of the suite's nodes, with every node of a scenario in one process.

The nodes of a scenario (``motor_switching`` by default: the plant, two supervised controllers,
the supervisor and the recorder) are created in one rclpy process, each with its own
``--params-file`` (the parameters ``hosm launch`` gives it, :meth:`Run.start`), added to one
executor (:func:`hosm_ros.nodes.common.make_executor`) and spun until the plant finishes. In one
process the transport is shared memory within a participant, so what is left is the Python cost
of the nodes' callbacks. It prints the plant's steps per second of wall clock and, with
``--profile``, cProfile's cumulative time per step of each node callback (``_on_state``,
``_compute``, ``_on_command``, ``_on_message``, ...) and the top functions by own time.

``--lockstep`` also runs ``hosm launch motor_position`` (recorded and not) and
``motor_switching`` as separate processes and the naive ping-pong (bench/pingpong.py) in the
same command, and prints every rate as a ratio to the ping-pong, with the load average: on a
shared machine only such ratios compare from one run to the next.

Usage: ``python bench/bench_nodes.py [--scenario NAME] [--duration S] [--profile] [--lockstep]``.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import random
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import bench_lockstep   # bench/ is this script's folder
import pingpong

#: The node callbacks whose cost per step is reported (cProfile's cumulative time).
CALLBACKS = ('_on_state', '_compute', '_on_command', '_publish_state', '_on_status', '_try_forward', '_forward',
             '_on_message', '_tick', '_answer_waiting', 'step')


def node_parameters(scn, run) -> dict[str, dict]:
    """Each node's parameters as :meth:`hosm_ros.cli.launch.Run.start` gives them (recorded run)."""
    from hosm_ros.cli.launch import recorder_selection
    rec = run.recorder_parameters()
    selection = recorder_selection(rec)
    clock = rec.get('timestamps', 'sim') == 'sim' or selection.selects('/clock')
    params = {node.name: {**node.file_parameters(), **node.parameters,
                          **scn.node_parameters(node, selection.selects, clock), **run.overrides.get(node.name, {})}
              for node in scn.nodes}
    mirror = scn.plant_mirror(params[scn.plant.name])
    for node in scn.nodes:
        if node.role == 'controller':
            params[node.name] = {**mirror, **params[node.name]}
        params[node.name]['run_id'] = run.run_id
    if scn.supervisor is not None:
        params[scn.supervisor.name]['dt'] = float(params[scn.plant.name].get('dt', 1e-3))
    params['recorder'] = rec
    return params


def make_node(executable: str, name: str, params_file: str):
    """The node class of ``executable`` with its own name and parameter file."""
    from hosm_ros.nodes.controller import ControllerNode
    from hosm_ros.nodes.plant import PlantNode
    from hosm_ros.nodes.recorder import RecorderNode
    from hosm_ros.nodes.supervisor import SupervisorNode
    from hosm_ros.scenario import PLANT_EXECUTABLES
    kwargs = {'cli_args': ['--ros-args', '--params-file', params_file]}
    if executable in PLANT_EXECUTABLES:
        return PlantNode(PLANT_EXECUTABLES[executable], name, **kwargs)
    classes = {'controller': ControllerNode, 'supervisor': SupervisorNode, 'recorder': RecorderNode}
    return classes[executable](name, **kwargs)


@dataclass(frozen=True)
class Measured:
    """One run in this process: plant steps, wall and CPU seconds (every thread of the
    process: the nodes' Python and the middleware's threads), the profile if asked for."""

    steps: int
    wall: float
    cpu: float
    stats: pstats.Stats | None


def one_process(scenario: str, duration: float, profile: bool, bag: Path) -> Measured:
    """Run ``scenario`` with every node in this process, from the plant's first step to its last."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from hosm_ros import scenario as scenario_mod
    from hosm_ros.cli.launch import Run, find_scenario, params_dir
    from hosm_ros.environment import prepare
    from hosm_ros.nodes.common import make_executor

    prepare()   # the ament prefix (params_dir) and the DDS defaults
    pdir = params_dir()
    scn = scenario_mod.load(find_scenario(scenario, pdir), pdir)
    run = Run(scn, bag, {scn.plant.name: {'duration': duration}}, run_id=f'{scenario}-bench')
    params = node_parameters(scn, run)
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    try:
        specs = [('recorder', 'recorder'), *((n.executable, n.name) for n in scn.nodes)]
        nodes = {name: make_node(exe, name, run.command(Path(exe), name, params[name])[-1]) for exe, name in specs}
        plant = nodes[scn.plant.name]
        executor = make_executor()
        for node in nodes.values():
            executor.add_node(node)
        profiler = cProfile.Profile() if profile else None
        deadline = time.monotonic() + 120 + 20 * duration
        while not plant.started and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        start, cpu, k0 = time.monotonic(), time.process_time(), plant.sim.k
        if profiler:
            profiler.enable()
        while plant._finished_at is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        if profiler:
            profiler.disable()
        wall, cpu, steps = time.monotonic() - start, time.process_time() - cpu, plant.sim.k - k0
        if plant._finished_at is None:
            raise SystemExit(f'{scenario}: the plant did not finish in time ({plant.sim.k} steps)')
        nodes['recorder'].on_stop(executor)
        for node in nodes.values():
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return Measured(steps, wall, cpu, pstats.Stats(profiler) if profiler else None)


def callback_costs(stats: pstats.Stats, steps: int) -> list[tuple[str, float, int]]:
    """(node module.callback, microseconds of cumulative time per plant step, calls per step)."""
    rows = []
    for (path, _line, func), (_cc, calls, _tt, cum, _callers) in stats.stats.items():
        module = Path(path).stem
        if func in CALLBACKS and ('hosm_ros' in path or 'plant_sim' in path):
            rows.append((f'{Path(path).parent.name}/{module}.{func}', 1e6 * cum / steps, calls / steps))
    return sorted(rows, key=lambda r: -r[1])


def lockstep_rates(duration: float) -> list[tuple[str, float]]:
    """Separate processes (hosm launch), EventsExecutor: the rates of the issue's table."""
    domain = random.randrange(1, 150)
    cases = [('motor_position', False), ('motor_position', True), ('motor_switching', True)]
    return [(f'{scenario} {"recorded" if record else "unrecorded"}',
             bench_lockstep.run('events', record, duration, domain + i, scenario)) for i, (scenario, record) in
            enumerate(cases)]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--scenario', default='motor_switching')
    p.add_argument('--duration', type=float, default=3.0, help='sim seconds (dt = 1 ms: 1000 steps a second)')
    p.add_argument('--profile', action='store_true', help='cProfile the spin: cost per step of each callback')
    p.add_argument('--top', type=int, default=25, help='functions listed by own time (with --profile)')
    p.add_argument('--save', help='write the profile to this file (pstats format, for print_callees)')
    p.add_argument('--lockstep', action='store_true', help='also the separate-process lockstep rates')
    args = p.parse_args()
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.randrange(150, 230)))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('FASTDDS_BUILTIN_TRANSPORTS', 'UDPv4')
    naive = pingpong.measure(min(args.duration, 5.0), random.randrange(230, 232))
    with tempfile.TemporaryDirectory() as tmp:
        m = one_process(args.scenario, args.duration, args.profile, Path(tmp) / 'bag')
    rows = [(f'{args.scenario}, one process{", profiled" if m.stats else ""}', m.steps / m.wall)]
    if args.lockstep:
        rows += lockstep_rates(args.duration)
    print(f'lockstep, dt = 1 ms, {args.duration:g} s of sim time, {os.cpu_count()} cores, load average '
          f'{os.getloadavg()[0]:.2f}')
    print(f'naive rclpy ping-pong (bench/pingpong.py): {naive:.0f} round trips/s')
    print(f'{"run":<44}{"steps/s":>10}{"x ping-pong":>13}{"us/step":>10}')
    for name, r in rows:
        print(f'{name:<44}{r:>10.0f}{r / naive:>13.2f}{1e6 / r:>10.0f}')
    print(f'one process: {1e6 * m.cpu / m.steps:.0f} us of CPU per step (all threads; less sensitive to the '
          'load than the rate)')
    if m.stats is not None and args.save:
        m.stats.dump_stats(args.save)
    if m.stats is not None:
        print(f'\ncumulative time per plant step of each callback ({m.steps} steps, profiler overhead included)')
        for name, us, calls in callback_costs(m.stats, m.steps):
            print(f'  {name:<48}{us:>9.1f} us{calls:>8.2f} calls/step')
        print(f'\ntop {args.top} functions by own time')
        m.stats.sort_stats('tottime').print_stats(args.top)
    return 0


if __name__ == '__main__':
    sys.exit(main())
