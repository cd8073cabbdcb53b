"""``hosm launch <scenario>``: start a scenario's nodes as processes, run, stop, report.

The recorder is started with the other nodes; the plant waits until every controller and the
recorder listen before step 0, so nothing of the run is missed. The run ends when the plant
has integrated ``duration`` seconds of sim time (or on Ctrl-C / SIGTERM, or a wall-clock
``--timeout``): plant and controllers are stopped first, then the recorder, which finalises
the bag. A node that dies before the end stops the run with an error.
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

import yaml

from hosm_ros import scenario as scenario_mod
from hosm_ros.bag.selection import TopicSelection
from hosm_ros.cli.run import executables


def add_parser(verbs: argparse._SubParsersAction) -> None:
    p = verbs.add_parser('launch', help='run a scenario from params/scenarios and record it')
    p.add_argument('scenario', help='scenario name (params/scenarios/<name>.yaml) or a path')
    p.add_argument('--bag', help='bag directory to create (default: <bag-dir>/<scenario>_<time>)')
    p.add_argument('--bag-dir', default='bags', help='folder for bags (default: ./bags)')
    p.add_argument('--timeout', type=float, default=0.0, help='wall-clock limit in s (0: none)')
    p.add_argument('--duration', type=float, help='override the scenario\'s sim duration (s)')
    p.add_argument('--mode', choices=('lockstep', 'realtime'), help='override the scenario\'s mode')
    p.add_argument('--set', action='append', default=[], metavar='NODE:NAME=VALUE',
                   help='override a node parameter, e.g. controller:u0=0.3 (repeatable)')
    p.add_argument('--no-record', action='store_true', help='run without the recorder (no bag)')
    p.add_argument('--no-summary', action='store_true', help='do not print the run summary')
    p.set_defaults(func=main)


def params_dir() -> Path:
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory('hosm_ros')) / 'params'


def _overrides(items: list[str]) -> dict[str, dict[str, object]]:
    result: dict[str, dict[str, object]] = {}
    for item in items:
        node, sep, rest = item.partition(':')
        name, eq, value = rest.partition('=')
        if not sep or not eq or not node or not name:
            raise SystemExit(f'--set takes NODE:NAME=VALUE, not {item!r}')
        result.setdefault(node, {})[name] = yaml.safe_load(value)
    return result


class _QuotingDumper(yaml.SafeDumper):
    """Quotes every string: rcl's parameter parser reads bare ``N``, ``y``, ``on`` as booleans."""


_QuotingDumper.add_representer(str, lambda dumper, data: dumper.represent_scalar('tag:yaml.org,2002:str', data,
                                                                              style='"'))


def _terminate_with_parent() -> None:
    """In the child before exec: SIGTERM when the launcher dies (Linux PR_SET_PDEATHSIG)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # not Linux: the launcher still stops its nodes on SIGINT/SIGTERM


class Run:
    """The processes of one scenario run."""

    def __init__(self, scn: scenario_mod.Scenario, bag: Path, overrides: dict[str, dict[str, object]]):
        self.scenario = scn
        self.bag = bag
        self.overrides = overrides
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.workdir = Path(tempfile.mkdtemp(prefix='hosm_launch_'))

    def command(self, exe: Path, name: str, params: dict[str, object]) -> list[str]:
        """The node's command line with one parameter file holding everything it is given.

        One file, not a chain of --params-file: rcl silently keeps the first value when two
        files give a parameter different types, which would hide a bad --set.
        """
        run_file = self.workdir / f'{name}.yaml'
        run_file.write_text(yaml.dump({name: {'ros__parameters': params}}, Dumper=_QuotingDumper), encoding='utf-8')
        return [str(exe), '--ros-args', '-r', f'__node:={name}', '--params-file', str(run_file)]

    def start(self) -> None:
        exes = executables()
        scn = self.scenario
        for node in scn.nodes:
            if node.executable not in exes:
                raise SystemExit(f'scenario {scn.name}: no executable {node.executable!r} in hosm_ros')
        unknown = set(self.overrides) - {n.name for n in scn.nodes} - {'recorder'}
        if unknown:
            raise SystemExit(f'--set names unknown node(s) {", ".join(sorted(unknown))}')
        if scn.record.get('enabled', True):
            custom = [f'scenario={scn.name}', f'plant={scn.plant.name}',
                      f'controllers={",".join(n.name for n in scn.controllers)}', f'mode={scn.mode}']
            rec = {'output': str(self.bag), 'custom_data': custom,
                   'storage': scn.record.get('storage', 'mcap'),
                   'compression': scn.record.get('compression', 'none'),
                   'topics': list(scn.record.get('topics') or [])}
            if not rec['topics']:
                rec.pop('topics')
            rec.update(self.overrides.get('recorder', {}))
            try:
                selection = TopicSelection.build(rec.get('topics', []), str(rec.get('topic_regex', '')),
                                                 str(rec.get('exclude_regex', '')))
            except ValueError as exc:
                raise SystemExit(f'recorder: {exc}') from exc
            recorded, clock = selection.selects, rec.get('timestamps', 'sim') == 'sim' or selection.selects('/clock')
            self._spawn('recorder', self.command(exes['recorder'], 'recorder', rec))
        else:
            recorded, clock = (lambda topic: False), False
        params = {node.name: {**node.file_parameters(), **node.parameters,
                              **scn.node_parameters(node, recorded, clock), **self.overrides.get(node.name, {})}
                  for node in scn.nodes}
        mirror = scn.plant_mirror(params[scn.plant.name])
        sup = scn.supervisor
        if sup is not None and 'dt' not in self.overrides.get(sup.name, {}):
            params[sup.name]['dt'] = float(params[scn.plant.name].get('dt', 1e-3))   # with the plant's overrides
        for node in scn.nodes:
            if node.role == 'controller':
                params[node.name] = {**mirror, **params[node.name]}
            self._spawn(node.name, self.command(exes[node.executable], node.name, params[node.name]))

    def _spawn(self, name: str, cmd: list[str]) -> None:
        # Own session: a terminal's Ctrl-C reaches only the launcher, which stops the
        # nodes in order (recorder last) so the bag gets everything. Should the launcher
        # itself be killed, each node gets SIGTERM instead of running on as an orphan.
        self.procs[name] = subprocess.Popen(cmd, start_new_session=True, preexec_fn=_terminate_with_parent)

    def wait(self, timeout: float, stop: dict[str, bool]) -> tuple[bool, str]:
        """Until the plant finishes, a node dies, the timeout passes or a stop is requested."""
        plant = self.procs[self.scenario.plant.name]
        start = time.monotonic()
        reported: set[str] = set()
        supervised = {n.name for n in self.scenario.controllers} if self.scenario.supervisor else set()
        while True:
            if stop['requested']:
                return False, 'interrupted'
            code = plant.poll()
            if code is not None:
                return code == 0, 'plant finished' if code == 0 else f'plant exited with code {code}'
            for name, proc in self.procs.items():
                if proc is plant or proc.poll() is None:
                    continue
                if name == 'recorder' or name in supervised:
                    # A recorder that cannot write (full disk) does not stop the experiment, nor does
                    # a supervised controller's death: the supervisor falls back.
                    if name not in reported:
                        reported.add(name)
                        what = 'unrecorded' if name == 'recorder' else 'under the supervisor'
                        print(f'hosm launch: {name} stopped (code {proc.returncode}); the run goes on {what}',
                              file=sys.stderr, flush=True)
                    continue
                return False, f'{name} exited early with code {proc.returncode}'
            if timeout and time.monotonic() - start > timeout:
                return False, f'timed out after {timeout:g} s wall clock'
            time.sleep(0.02)

    def stop(self) -> list[str]:
        """Stop every node (recorder last); report the ones that did not exit cleanly."""
        problems = []
        order = [n for n in self.procs if n != 'recorder'] + (['recorder'] if 'recorder' in self.procs else [])
        for group in ([n for n in order if n != 'recorder'], ['recorder']):
            group = [n for n in group if n in self.procs]
            for name in group:
                if self.procs[name].poll() is None:
                    self.procs[name].send_signal(signal.SIGINT)
            for name in group:
                proc = self.procs[name]
                try:
                    proc.wait(timeout=15.0)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                    problems.append(f'{name} did not stop within 15 s and was killed')
                if proc.returncode not in (0, -signal.SIGINT):
                    problems.append(f'{name} exited with code {proc.returncode}')
        shutil.rmtree(self.workdir, ignore_errors=True)
        return problems


def _bag_report(bag: Path, summary: bool) -> str:
    """The run's summary from its bag, or one line saying why there is none (never a traceback).

    A run that stopped before step 0 (a plant that failed at start, an early Ctrl-C) leaves a
    bag without plant state; a recorder that never started leaves no bag at all.
    """
    from hosm_ros.bag.run_data import NoRunData
    from hosm_ros.bag.summary import format_summary, summarize
    from hosm_ros.bag.writer import BagError
    if not bag.exists():
        return f'bag: none was written at {bag}'
    if not summary:
        return f'bag: {bag}'
    try:
        return format_summary(summarize(bag))
    except NoRunData as exc:
        return f'no summary: {exc}\nbag: {bag}'
    except BagError as exc:
        return f'bag: {bag} cannot be read: {exc}'


def main(args: argparse.Namespace) -> int:
    pdir = params_dir()
    try:
        scn = scenario_mod.load(scenario_mod.find(args.scenario, pdir), pdir)
    except scenario_mod.ScenarioError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    if args.duration is not None and not args.duration > 0:
        print('error: --duration must be > 0', file=sys.stderr)
        return 2
    record = {**scn.record, 'enabled': False} if args.no_record else scn.record
    scn = dataclasses.replace(scn, duration=args.duration or scn.duration, record=record, mode=args.mode or scn.mode)
    bag = Path(args.bag) if args.bag else Path(args.bag_dir) / f'{scn.name}_{datetime.now():%Y%m%d_%H%M%S}'
    if not args.bag and bag.resolve().parent != Path(args.bag_dir).resolve():
        # scenario.load refuses such names already; the bag folder is never made anywhere else
        print(f'error: scenario {scn.path}: name: {scn.name!r} would put the bag outside {args.bag_dir}',
              file=sys.stderr)
        return 2
    from hosm_ros.bag.writer import BagError, check_output
    try:
        check_output(bag)
    except BagError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    bag.parent.mkdir(parents=True, exist_ok=True)
    stop = {'requested': False}

    def request_stop(signum: int, frame: object) -> None:
        stop['requested'] = True

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    print(f'hosm launch: {scn.name} ({scn.mode}, {scn.duration:g} s sim time), bag {bag}', flush=True)
    run = Run(scn, bag, _overrides(args.set))
    wall = time.monotonic()
    try:
        run.start()
        ok, why = run.wait(args.timeout, stop)
    finally:
        problems = run.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    wall = time.monotonic() - wall
    print(f'hosm launch: {why} after {wall:.1f} s wall clock', flush=True)
    for problem in problems:
        print(f'hosm launch: {problem}', file=sys.stderr)
    if scn.record.get('enabled', True):
        print(_bag_report(bag, summary=not args.no_summary))
    if why == 'interrupted':
        return 130
    return 0 if ok and not problems else 1


