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
import math
import os
import pstats
import random
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import bench_lockstep   # bench/ is this script's folder
import pingpong

#: The node callbacks whose cost per step is reported (cProfile's cumulative time).
CALLBACKS = ('_on_state', '_compute', '_on_command', '_publish_state', '_on_status', '_try_forward', '_forward',
             '_on_message', '_tick', '_answer_waiting', 'step')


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
    params, rec = run.parameters()
    params['recorder'] = rec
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


def _alternating(cases: dict[str, Callable[[], object]], n: int, rounds: int = 5) -> dict[str, float]:
    """Microseconds of CPU a call of each case, the least of ``rounds`` rounds of ``n`` calls each,
    the cases taking turns (so that a load that comes and goes falls on all of them alike)."""
    best = dict.fromkeys(cases, math.inf)
    for _ in range(rounds):
        for name, case in cases.items():
            start = time.process_time()
            for _ in range(n):
                case()
            best[name] = min(best[name], 1e6 * (time.process_time() - start) / n)
    return best


def levers(n: int = 3000) -> list[tuple[str, float, float, bool]]:
    """The per-step pieces of issue 13 changed here, before (as the nodes did it until then,
    rebuilt here) and after (the nodes' own code), each with the serialization a publish does:
    (piece, us before, us after, the serialized bytes are the same)."""
    import rclpy
    from rclpy.serialization import deserialize_message, serialize_message

    from hosm_msgs.msg import ControlCommand, ControllerStatus, PlantState
    from hosm_ros.control.controller import Controller
    from hosm_ros.nodes.controller import ControllerNode
    from hosm_ros.nodes.supervisor import SupervisorNode

    rclpy.init(args=[])
    try:
        node = ControllerNode('lever_controller', cli_args=['--ros-args', '-p', 'u0:=[0.21]', '-p', 'lam:=[0.294]',
                                                            '-p', 'reference:=[1.0]'])
        supervisor = SupervisorNode('lever_supervisor', cli_args=['--ros-args', '-p', 'controllers:=[a]'])
    except BaseException:
        rclpy.try_shutdown()
        raise
    state = PlantState(plant='motor', mode='lockstep', run_id='bench', step=7, output_names=['theta', 'omega'],
                       output=[0.1, 0.2], input_names=['voltage'], input=[0.0])
    state.header.stamp.nanosec = 7_000_000
    node.get_logger().set_level(50)   # the law warns of nothing here; keep the output clean
    controller: Controller = node.controller
    result = controller.step(0.007, state.output, state.output_names)
    sent: dict[str, list[bytes]] = {'old': [], 'new': []}

    def old_compute() -> None:   # hosm_ros/nodes/controller.py before issue 13
        command = ControlCommand(header=state.header, step=state.step, controller=node.get_name(),
                                 run_id=state.run_id, input_names=list(state.input_names), input=list(result.u))
        status = ControllerStatus()
        status.header.stamp = state.header.stamp
        status.step, status.controller, status.algorithm = state.step, node.get_name(), node.settings.algorithm
        status.run_id, status.active, status.channels = state.run_id, True, controller.tracked_outputs
        status.reference, status.error = list(result.reference), list(result.error)
        status.sliding_variable, status.command = list(result.s), list(result.u)
        internal = controller.internal()
        status.internal_names, status.internal = list(internal), list(internal.values())
        status.advisories = node._advisories
        sent['old'] = [serialize_message(command), serialize_message(status)]

    def new_compute() -> None:   # the node's own code, its publishers replaced by serialization
        node._command_pub.publish = lambda m: sent['new'].append(serialize_message(m))
        node._status_pub.publish = node._command_pub.publish
        sent['new'] = []
        node._active = True
        node._publish(state, result)

    command = deserialize_message(serialize_message(ControlCommand(
        header=state.header, step=7, controller='a', run_id='bench', input_names=['voltage'], input=[0.5])),
        ControlCommand)
    supervisor.runs.run_id = 'bench'
    forwarded: dict[str, bytes] = {}

    def old_forward() -> None:   # hosm_ros/nodes/supervisor.py before issue 13
        forwarded['old'] = serialize_message(ControlCommand(
            header=command.header, step=7, controller=command.controller, run_id=supervisor.runs.run_id or '',
            input_names=list(command.input_names), input=list(command.input)))

    def new_forward() -> None:
        supervisor._plant_pub.publish = lambda m: forwarded.__setitem__('new', serialize_message(m))
        supervisor._forward(command, 7)

    try:
        times = _alternating({'old compute': old_compute, 'new compute': new_compute,
                              'old forward': old_forward, 'new forward': new_forward}, n)
    finally:
        node.destroy_node()
        supervisor.destroy_node()
        rclpy.try_shutdown()
    rows = [('controller: command + status, serialized', times['old compute'], times['new compute'],
             sent['old'] == sent['new']),
            ('supervisor: forwarded command, serialized', times['old forward'], times['new forward'],
             forwarded['old'] == forwarded['new'])]
    return rows + [recorder_lever(n)]


def recorder_lever(n: int) -> tuple[str, float, float, bool]:
    """BagWriter.write of a motor PlantState's size: mcap's add_message against the appender."""
    from hosm_ros.bag.writer import BagWriter
    data = bytes(range(256)) + bytes(80)
    with tempfile.TemporaryDirectory() as tmp:
        bags = {}
        for name in ('old', 'new'):
            bags[name] = BagWriter(Path(tmp) / name, compression='zstd')
            bags[name].add_topic('/plant/state', 'hosm_msgs/msg/PlantState')
        bags['old']._file._appender = None
        stamps = {'old': 0, 'new': 0}

        def write(name: str) -> None:
            stamps[name] += 1_000_000
            bags[name].write('/plant/state', stamps[name], data)

        times = _alternating({'old': lambda: write('old'), 'new': lambda: write('new')}, 8 * n)
        for bag in bags.values():
            bag.close()
    return 'recorder: one message written (zstd)', times['old'], times['new'], True


def lockstep_rates(duration: float) -> list[tuple[str, float]]:
    """Separate processes (hosm launch), the rows of issue 13's table (bench/bench_lockstep.py)."""
    return [(case.label, bench_lockstep.run(case, duration)) for case in bench_lockstep.cases(False, False)]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--scenario', default='motor_switching')
    p.add_argument('--duration', type=float, default=3.0, help='sim seconds (dt = 1 ms: 1000 steps a second)')
    p.add_argument('--profile', action='store_true', help='cProfile the spin: cost per step of each callback')
    p.add_argument('--top', type=int, default=25, help='functions listed by own time (with --profile)')
    p.add_argument('--save', help='write the profile to this file (pstats format, for print_callees)')
    p.add_argument('--lockstep', action='store_true', help='also the separate-process lockstep rates')
    p.add_argument('--levers', action='store_true', help='only the changed pieces of a step, before and after, '
                   'in this process (CPU time, least of 5 alternating rounds): little affected by the load')
    args = p.parse_args()
    if args.levers:
        from hosm_ros.environment import prepare
        prepare()
        print(f'{"piece of a step":<46}{"before us":>10}{"after us":>10}{"ratio":>7}  same bytes  '
              f'(load average {os.getloadavg()[0]:.2f})')
        for name, before, after, same in levers():
            print(f'{name:<46}{before:>10.1f}{after:>10.1f}{before / after:>7.2f}  {same}')
        return 0
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.randrange(150, 230)))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('FASTDDS_BUILTIN_TRANSPORTS', 'UDPv4')
    naive = pingpong.measure(min(args.duration, 5.0))
    with tempfile.TemporaryDirectory() as tmp:
        m = one_process(args.scenario, args.duration, args.profile, Path(tmp) / 'bag')
    rows = [(f'{args.scenario}, one process{", profiled" if m.stats else ""}', m.steps / m.wall)]
    if args.lockstep:
        rows += lockstep_rates(args.duration)
    print(f'lockstep, dt = 1 ms, {args.duration:g} s of sim time, {os.cpu_count()} cores, load average '
          f'{os.getloadavg()[0]:.2f}')
    print(f'naive rclpy ping-pong (bench/pingpong.py): {naive:.0f} round trips/s')
    print(f'{"run":<56}{"steps/s":>10}{"x ping-pong":>13}{"us/step":>10}')
    for name, r in rows:
        print(f'{name:<56}{r:>10.0f}{r / naive:>13.2f}{1e6 / r:>10.0f}')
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
