"""``hosm launch <scenario>``: start a scenario's nodes as processes, run, stop, report.

The recorder is started with the other nodes; the plant waits until every controller and the
recorder listen before step 0, so nothing of the run is missed. The run ends when the plant
has integrated ``duration`` seconds of sim time (or on Ctrl-C / SIGTERM, or a wall-clock
``--timeout``, by default derived from the scenario): plant and controllers are stopped
first, then the recorder, which finalises the bag. A node that dies before the end stops the
run with an error; a recorder that cannot start ends it at once (no bag).

Isolation: the run gets a ROS domain no one else on this machine uses (``--domain auto``,
see :mod:`hosm_ros.domain`) and a run id that every node but the recorder is given, so a
plant takes commands only from its own run even when two runs share a domain.

A SIGINT or SIGTERM at any instant ends the run without a traceback, with exit code 130 or
143; the last line then says where the bag is and that it is readable, or that there is none.
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import json
import os
import re
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from datetime import datetime
from pathlib import Path

import yaml

from hosm_ros import domain as domain_mod
from hosm_ros import realtime
from hosm_ros import scenario as scenario_mod
from hosm_ros.bag.selection import TopicSelection
from hosm_ros.cli import overrides as overrides_mod
from hosm_ros.cli.errors import CliError, fail, unknown
from hosm_ros.cli.run import PackageNotFound, executables

VERB = 'launch'
#: Wall seconds between the plant's progress lines when the launcher runs on a terminal.
PROGRESS_PERIOD = 5.0


def add_parser(verbs: argparse._SubParsersAction) -> None:
    p = verbs.add_parser(VERB, help='run a scenario from params/scenarios and record it',
                         description='Start the nodes of a scenario, run it, stop it and report; every '
                                     'argument is checked before anything starts.')
    arg = p.add_argument('scenario', nargs='?',
                         help='scenario name (params/scenarios/<name>.yaml) or a path; hosm launch --list lists them')
    arg.completer = scenario_completer
    p.add_argument('--list', action='store_true',
                   help='list the scenarios, one line each (name, plant model, description), and exit')
    arg = p.add_argument('--bag', help='bag directory to create (default: <bag-dir>/<scenario>_<time>)')
    arg.completer = _directories_completer()
    arg = p.add_argument('--bag-dir', default='bags', help='folder for bags (default: ./bags)')
    arg.completer = _directories_completer()
    p.add_argument('--timeout', type=float, default=None,
                   help='wall-clock limit in s (default: derived from the scenario; 0: none)')
    p.add_argument('--domain', default='auto', metavar='auto|env|N',
                   help='ROS_DOMAIN_ID of the run: auto (default) the environment\'s if no one else on this '
                        'machine uses it, else the next free one in 0..101; env the environment\'s as is; '
                        'N that domain, even if in use')
    p.add_argument('--duration', type=float, help='override the scenario\'s sim duration (s)')
    p.add_argument('--mode', choices=('lockstep', 'realtime'), help='override the scenario\'s mode')
    p.add_argument('--set', action='append', default=[], metavar='NODE:NAME=VALUE',
                   help='override a node parameter, e.g. controller:u0=0.3 (repeatable); VALUE is read as YAML, '
                        'nothing after = is the empty string')
    p.add_argument('--no-record', action='store_true', help='run without the recorder (no bag)')
    p.add_argument('--no-summary', action='store_true', help='do not print the run summary')
    p.add_argument('--composed', action='store_true',
                   help='every node of the run (recorder included) in one process, one executor: the same nodes, '
                        'names, parameters and topics, a faster loop (ros2 run hosm_ros container)')
    p.add_argument('--rt-priority', type=int, metavar='N',
                   help=f'ask for SCHED_FIFO at priority N ({realtime.LOWEST}-{realtime.HIGHEST}) for every node '
                        f'process ({realtime.PRIORITY_ENV}); where not permitted a node says so and runs normally')
    p.set_defaults(func=main, usage_error=p.error)


def add_scenarios_parser(verbs: argparse._SubParsersAction) -> None:
    """``hosm scenarios``: the same list as ``hosm launch --list``."""
    p = verbs.add_parser('scenarios', help='list the scenarios hosm launch runs (as hosm launch --list)',
                         description='List the scenarios of params/scenarios: name, plant model, description.')
    p.set_defaults(func=lambda args: list_scenarios())


def _directories_completer():
    """argcomplete's completer of folder names (bags are folders), or None without argcomplete."""
    try:
        from argcomplete.completers import DirectoriesCompleter
    except ImportError:
        return None
    return DirectoriesCompleter()


def params_dir() -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        return Path(get_package_share_directory('hosm_ros')) / 'params'
    except (PackageNotFoundError, ValueError, OSError):
        fail(VERB, "package 'hosm_ros' not found in the ament index; run `make setup` first")


def scenario_names(pdir: Path) -> list[str]:
    """Names of the scenarios in ``pdir/scenarios``."""
    return sorted(p.stem for p in (pdir / 'scenarios').glob('*.yaml'))


def scenario_completer(prefix: str, parsed_args: argparse.Namespace, **kwargs: object) -> list[str]:
    """Completion of a scenario: its name (a path completes as the shell's files do)."""
    try:
        return scenario_names(params_dir())
    except CliError:
        return []


def find_scenario(name_or_path: str, pdir: Path) -> Path:
    """The scenario file; an unknown name is one line with the close matches (not every name)."""
    candidate = Path(name_or_path)
    looks_like_path = candidate.suffix in ('.yaml', '.yml') or len(candidate.parts) > 1
    if looks_like_path and not candidate.is_file():
        fail(VERB, f'no scenario file {name_or_path}')
    if not looks_like_path and not (pdir / 'scenarios' / f'{name_or_path}.yaml').is_file():
        fail(VERB, unknown('scenario', name_or_path, scenario_names(pdir), show_all=False)
             + '; hosm launch --list lists them')
    return scenario_mod.find(name_or_path, pdir)


def _first_sentence(text: str, width: int = 110) -> str:
    """A description on one line: its first sentence, cut at a word to ``width`` characters."""
    line = ' '.join(text.split())
    end = re.search(r'\.\s(?=[A-Z])', line)   # not at 'eq. 5.41'
    line = line if end is None else line[:end.start() + 1]
    return line if len(line) <= width else line[:width - 3].rsplit(' ', 1)[0] + '...'


def scenario_row(path: Path, pdir: Path) -> tuple[str, str, str]:
    """``(name, plant model, one-line description)`` of a scenario, or why it cannot be loaded."""
    try:
        scn = scenario_mod.load(path, pdir)
    except scenario_mod.ScenarioError as exc:
        return path.stem, '?', f'cannot be loaded: {exc}'
    plant = {**scn.plant.file_parameters(), **scn.plant.parameters}
    model = str(plant.get('model') or scenario_mod.PLANT_EXECUTABLES.get(scn.plant.executable, scn.plant.executable))
    return scn.name, model, _first_sentence(scn.description) or '(no description)'


def list_scenarios() -> int:
    """``hosm launch --list``: one line per scenario (name, plant model, description), in columns."""
    pdir = params_dir()
    rows = [scenario_row(path, pdir) for path in sorted((pdir / 'scenarios').glob('*.yaml'))]
    widths = [max((len(row[i]) for row in rows), default=0) for i in (0, 1)]
    for name, model, description in rows:
        print(f'{name:<{widths[0]}}  {model:<{widths[1]}}  {description}')
    return 0


def _overrides(items: list[str]) -> dict[str, dict[str, object]]:
    try:
        return overrides_mod.parse(items)
    except overrides_mod.OverrideError as exc:
        fail(VERB, str(exc))


def recorder_selection(rec: dict[str, object]) -> TopicSelection:
    """The topics the recorder takes with these parameters; a bad topic or pattern is a user error."""
    try:
        return TopicSelection.build(list(rec.get('topics', []) or []), str(rec.get('topic_regex', '')),
                                    str(rec.get('exclude_regex', '')))
    except (ValueError, TypeError) as exc:
        fail(VERB, f'recorder: {exc}')


class _QuotingDumper(yaml.SafeDumper):
    """Quotes every string: rcl's parameter parser reads bare ``N``, ``y``, ``on`` as booleans.
    Writes a value given to several nodes in full each time: rcl refuses YAML aliases."""

    def ignore_aliases(self, data: object) -> bool:
        return True


_QuotingDumper.add_representer(str, lambda dumper, data: dumper.represent_scalar('tag:yaml.org,2002:str', data,
                                                                              style='"'))


#: The recorder's exit code when it cannot start (bad output path): nothing was recorded.
RECORDER_CANNOT_START = 2
#: Wall seconds the container of a composed run may take to stop every node: what the separate
#: mode gives the nodes (15 s) and then the recorder (15 s), one after the other.
CONTAINER_STOP_BOUND = 30.0


def _terminate_with_parent() -> None:
    """In the child before exec: SIGTERM when the launcher dies (Linux PR_SET_PDEATHSIG)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # not Linux: the launcher still stops its nodes on SIGINT/SIGTERM


class Report:
    """A container's ``--report`` file, read again only when it has changed (every node of the
    run polls it several times per turn of :meth:`Run.wait`)."""

    def __init__(self, path: Path):
        self.path = path
        self._seen: tuple[int, int] | None = None
        self._ends: dict = {}

    def ends(self) -> dict:
        from hosm_ros.nodes.container import read_report
        try:
            st = self.path.stat()
        except OSError:
            return {}
        seen = (st.st_mtime_ns, st.st_size)
        if seen != self._seen:
            self._seen, self._ends = seen, read_report(self.path)
        return self._ends


class ComposedNode:
    """A node of the run's container, seen as :meth:`Run.wait` sees a node process: ``poll()``
    is its exit code once the container's report file says it ended by itself (its configuration
    refused, or it finished); a node the container stopped has not ended by itself. The plant's
    end is also the container's (it exits with the plant's code) when the container ended
    without a word of the plant."""

    def __init__(self, container: subprocess.Popen[bytes], report: Report, name: str, is_plant: bool):
        self.container, self.report, self.name, self.is_plant = container, report, name, is_plant

    @property
    def returncode(self) -> int | None:
        return self.poll()

    def poll(self) -> int | None:
        from hosm_ros.nodes.common import STOPPED
        end = self.report.ends().get(self.name)
        if end is None:
            return self.container.poll() if self.is_plant else None
        return None if end.how == STOPPED else end.code


class Run:
    """The processes of one scenario run.

    ``env`` is the nodes' environment (the run's ROS domain), ``run_id`` the name every node
    but the recorder is given, ``stop_requested`` tells whether a signal asked to stop (the
    start then spawns no further node); ``composed``: every node in one ``container`` process.
    """

    def __init__(self, scn: scenario_mod.Scenario, bag: Path, overrides: dict[str, dict[str, object]],
                 env: dict[str, str] | None = None, run_id: str = '',
                 stop_requested: Callable[[], bool] = lambda: False, composed: bool = False):
        self.scenario = scn
        self.bag = bag
        self.overrides = overrides
        self.env = env
        self.run_id = run_id
        self.stop_requested = stop_requested
        self.composed = composed
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        #: what ended of the run, by node name: the node processes, or the container's nodes
        self.nodes: dict[str, subprocess.Popen[bytes] | ComposedNode] = {}
        self.recorder_failed = False
        self.workdir = Path(tempfile.mkdtemp(prefix='hosm_launch_'))
        #: composed: the container's report of each node's end (its --report file)
        self.report = Report(self.workdir / 'ends.txt')

    def params_file(self, sections: dict[str, dict[str, object]]) -> Path:
        """One parameter file holding everything each node (section) is given.

        One file, not a chain of --params-file: rcl silently keeps the first value when two
        files give a parameter different types, which would hide a bad --set.
        """
        run_file = self.workdir / f'{"_".join(sections) if len(sections) == 1 else "container"}.yaml'
        run_file.write_text(yaml.dump({name: {'ros__parameters': params} for name, params in sections.items()},
                                      Dumper=_QuotingDumper), encoding='utf-8')
        return run_file

    def command(self, exe: Path, name: str, params: dict[str, object]) -> list[str]:
        """The node's command line with its parameter file."""
        return [str(exe), '--ros-args', '-r', f'__node:={name}', '--params-file', str(self.params_file({name: params}))]

    def container_command(self, exe: Path, nodes: dict[str, tuple[str, dict[str, object]]]) -> list[str]:
        """The container's command line: ``nodes`` maps each name to its executable and parameters."""
        members = [arg for name, (executable, _) in nodes.items() for arg in ('--node', f'{name}={executable}')]
        run_file = self.params_file({name: params for name, (_, params) in nodes.items()})
        return [str(exe), *members, '--report', str(self.report.path), '--ros-args', '--params-file', str(run_file)]

    def parameters(self) -> tuple[dict[str, dict[str, object]], dict[str, object] | None]:
        """What :meth:`start` gives each node of the scenario (by node name) and the recorder
        (None when the scenario records nothing): the files, the scenario's values, the
        ``--set`` overrides, the run id, the plant's mirror on the controllers."""
        scn = self.scenario
        record = scn.record.get('enabled', True)
        rec = self.recorder_parameters() if record else {}
        if record:
            selection = recorder_selection(rec)
            recorded, clock = selection.selects, rec.get('timestamps', 'sim') == 'sim' or selection.selects('/clock')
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
            params[node.name]['run_id'] = self.run_id
        if sys.stdout.isatty():
            # a run long enough to wait for says how far it is; nothing of that in logs and pipes
            params[scn.plant.name].setdefault('progress_period', PROGRESS_PERIOD)
        if record:
            # the bag says how the run was configured: every node's parameters as it was given them
            rec['custom_data'] = [*rec['custom_data'], *(
                f'parameters.{name}={json.dumps(values, sort_keys=True, separators=(",", ":"))}'
                for name, values in params.items())]
        return params, (rec if record else None)

    def start(self) -> None:
        """Start the run's processes (through :meth:`spawn`): every node, the recorder first,
        or one container of them all (``composed``)."""
        exes = executables()   # checked by check_run before the banner
        scn = self.scenario
        params, rec = self.parameters()
        if self.composed:
            nodes = {**({'recorder': ('recorder', rec)} if rec is not None else {}),
                     **{node.name: (node.executable, params[node.name]) for node in scn.nodes}}
            self.spawn('container', self.container_command(exes['container'], nodes))
            if 'container' in self.procs:
                self.nodes = {name: ComposedNode(self.procs['container'], self.report, name, name == scn.plant.name)
                              for name in nodes}
            return
        if rec is not None:
            self.spawn('recorder', self.command(exes['recorder'], 'recorder', rec))
        for node in scn.nodes:
            self.spawn(node.name, self.command(exes[node.executable], node.name, params[node.name]))
        self.nodes = dict(self.procs)

    def recorder_parameters(self) -> dict[str, object]:
        """What the recorder is given: the scenario's record settings, then the --set overrides."""
        scn = self.scenario
        custom = [f'scenario={scn.name}', f'plant={scn.plant.name}',
                  f'controllers={",".join(n.name for n in scn.controllers)}', f'mode={scn.mode}',
                  f'run_id={self.run_id}']
        rec = {'output': str(self.bag), 'custom_data': custom, 'storage': scn.record.get('storage', 'mcap'),
               'compression': scn.record.get('compression', 'none'), 'topics': list(scn.record.get('topics') or [])}
        if not rec['topics']:
            rec.pop('topics')
        rec.update(self.overrides.get('recorder', {}))
        return rec

    def spawn(self, name: str, cmd: list[str]) -> None:
        """Start process ``name`` with ``cmd`` into :attr:`procs` (a subclass may start it
        elsewhere: in a network namespace, or not at all, keeping the command)."""
        # Own session: a terminal's Ctrl-C reaches only the launcher, which stops the
        # nodes in order (recorder last) so the bag gets everything. Should the launcher
        # itself be killed, each node gets SIGTERM instead of running on as an orphan.
        if self.stop_requested():
            return   # a signal arrived during the start: start nothing more
        self.procs[name] = subprocess.Popen(cmd, env=self.env, start_new_session=True,
                                            preexec_fn=_terminate_with_parent)

    def wait(self, timeout: float) -> tuple[bool, str]:
        """Until the plant finishes, a node dies, the timeout passes or a stop is requested."""
        if self.stop_requested() or self.scenario.plant.name not in self.nodes:
            return False, 'interrupted'
        plant = self.nodes[self.scenario.plant.name]
        start = time.monotonic()
        reported: set[str] = set()
        supervised = {n.name for n in self.scenario.controllers} if self.scenario.supervisor else set()
        while True:
            if self.stop_requested():
                return False, 'interrupted'
            if self.nodes.get('recorder') is not None and self.nodes['recorder'].poll() == RECORDER_CANNOT_START:
                self.recorder_failed = True   # it said why; the plant would wait for it forever
                return False, 'the recorder could not start'
            code = plant.poll()
            if code is not None:
                return code == 0, 'plant finished' if code == 0 else f'plant exited with code {code}'
            for name, proc in self.nodes.items():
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
            container = self.procs.get('container') if self.composed else None
            if container is not None and container.poll() is not None:
                return False, f'the container exited with code {container.returncode}'
            if timeout and time.monotonic() - start > timeout:
                return False, f'timed out after {timeout:g} s wall clock'
            time.sleep(0.02)

    def stop(self) -> list[str]:
        """Stop every node (recorder last); report the ones that did not exit cleanly.

        SIGTERM, not SIGINT: a node stops on either the same way, but one still in Python's
        own start-up (before its handlers) ends silently on SIGTERM, on SIGINT with a traceback.
        """
        if self.composed:
            return self._stop_container()
        problems = []
        order = [n for n in self.procs if n != 'recorder'] + (['recorder'] if 'recorder' in self.procs else [])
        for group in ([n for n in order if n != 'recorder'], ['recorder']):
            group = [n for n in group if n in self.procs]
            for name in group:
                if self.procs[name].poll() is None:
                    self.procs[name].send_signal(signal.SIGTERM)
            for name in group:
                proc = self.procs[name]
                try:
                    proc.wait(timeout=15.0)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                    problems.append(f'{name} did not stop within 15 s and was killed')
                if proc.returncode not in (0, -signal.SIGINT, -signal.SIGTERM) and not (
                        name == 'recorder' and self.recorder_failed):
                    problems.append(f'{name} exited with code {proc.returncode}')
        shutil.rmtree(self.workdir, ignore_errors=True)
        return problems

    def _stop_container(self) -> list[str]:
        """Stop the container (which stops its nodes, the recorder last); report as :meth:`stop`
        does, each node by the code the container reported for it."""
        problems = []
        proc = self.procs.get('container')
        if proc is not None:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=CONTAINER_STOP_BOUND)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
                problems.append(f'the container did not stop within {CONTAINER_STOP_BOUND:g} s and was killed')
            ends = self.report.ends()
            problems += [f'{name} exited with code {end.code}' for name, end in ends.items()
                         if end.code != 0 and not (name == 'recorder' and self.recorder_failed)]
            if proc.returncode not in (0, -signal.SIGINT, -signal.SIGTERM) and not problems:
                problems.append(f'the container exited with code {proc.returncode}')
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


class _Interrupted(BaseException):
    """Raised by a signal during work that may be cut short (the summary)."""


class Signals:
    """The launcher's SIGINT and SIGTERM: recorded, acted upon where it is safe, no traceback.

    From the handlers' installation to the end of the launch a signal only asks to stop;
    the start spawns no further node, the wait returns, the nodes are stopped in order.
    Only inside :meth:`interruptible` (reading the bag for the summary) does it cut the work.
    """

    def __init__(self) -> None:
        self.received: int | None = None
        self._cutting = False
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum: int, frame: object) -> None:
        self.received = self.received or signum
        if self._cutting:
            self._cutting = False   # at most once: the handler of the cut must not be cut
            raise _Interrupted

    def requested(self) -> bool:
        return self.received is not None

    def interruptible(self, work: Callable[[], None]) -> bool:
        """Do ``work``, which a signal ends at once; whether it completed."""
        try:
            self._cutting = True
            try:
                work()
            finally:
                self._cutting = False
        except _Interrupted:
            return False
        return True

    def exit_code(self, code: int) -> int:
        """128 + the signal's number (130 SIGINT, 143 SIGTERM) once one arrived, else ``code``."""
        return 128 + self.received if self.received else code


def default_timeout(scn: scenario_mod.Scenario, overrides: dict[str, dict[str, object]]) -> float:
    """A wall-clock bound no healthy run reaches: 60 s of start and stop plus the run itself
    at its slowest healthy pace (lockstep: 200 steps/s; realtime: twice the sim duration)."""
    if scn.mode == 'realtime':
        return 60.0 + 2.0 * scn.duration
    plant = {**scn.plant.file_parameters(), **scn.plant.parameters, **overrides.get(scn.plant.name, {})}
    dt = plant.get('dt', 1e-3)
    dt = float(dt) if isinstance(dt, (int, float)) and not isinstance(dt, bool) and dt > 0 else 1e-3
    return 60.0 + scn.duration / dt / 200.0


def claim_domain(choice: str) -> tuple[domain_mod.DomainClaim, list[str]]:
    """The run's ROS domain for ``--domain`` auto|env|N, and what the banner says of it."""
    notes: list[str] = []
    if choice == 'auto':
        wanted = domain_mod.environment_domain(os.environ)
        claim = domain_mod.claim_free(wanted)
        if claim.domain != wanted:
            notes.append(f'domain {wanted} is in use on this machine ({claim.passed_over}); this run uses '
                         f'ROS_DOMAIN_ID={claim.domain}: export it to reach the run with hosm param / ros2')
    elif choice == 'env':
        claim = domain_mod.claim_forced(domain_mod.environment_domain(os.environ), warn=False)
    else:
        try:
            forced = int(choice)
        except ValueError:
            raise domain_mod.DomainError(f'--domain takes auto, env or a domain id, not {choice!r}') from None
        claim = domain_mod.claim_forced(forced)
        if claim.conflict:
            notes.append(f'warning: ROS_DOMAIN_ID={forced} is in use on this machine ({claim.conflict}); '
                         'the run goes on there, its nodes take only their own run\'s messages')
    return claim, notes


def node_environment(claim: domain_mod.DomainClaim) -> tuple[dict[str, str], list[str]]:
    """The nodes' environment: the run's domain; discovery on this host unless the user chose."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(claim.domain))
    notes = []
    if not env.get('ROS_AUTOMATIC_DISCOVERY_RANGE'):
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        notes.append('ROS_AUTOMATIC_DISCOVERY_RANGE is unset: the nodes discover on this host only '
                     '(LOCALHOST); export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST to reach them')
    return env, notes


def bag_outcome(bag: Path) -> str:
    """The last line of a launch: where the bag is and that it reads, or that there is none."""
    from hosm_ros.bag.reader import info
    from hosm_ros.bag.writer import BagError
    if not bag.exists():
        return 'hosm launch: no bag was written'
    try:
        messages = info(bag).message_count
    except BagError as exc:
        return f'hosm launch: the bag {bag} cannot be read: {exc}'
    return f'hosm launch: the bag {bag} is complete and readable ({messages} messages)'


def main(args: argparse.Namespace) -> int:
    if args.list:
        return list_scenarios()
    if args.scenario is None:
        args.usage_error('the following arguments are required: scenario (or --list)')
    # The handlers stay to the end: once the last line is out, a signal has nothing left to stop.
    return _launch(args, Signals())


def check_arguments(args: argparse.Namespace) -> tuple[scenario_mod.Scenario, Path, dict[str, dict[str, object]]]:
    """Every argument, checked before anything is printed or started: the scenario, the
    figures, the bag, each --set (node, form, parameter name) and the executables the run needs.
    A problem is a one-line :class:`CliError`."""
    pdir = params_dir()
    try:
        scn = scenario_mod.load(find_scenario(args.scenario, pdir), pdir)
    except scenario_mod.ScenarioError as exc:
        fail(VERB, str(exc))
    if args.duration is not None and not args.duration > 0:
        fail(VERB, f'--duration must be > 0, not {args.duration:g}')
    if args.timeout is not None and not args.timeout >= 0:
        fail(VERB, f'--timeout must be >= 0 (0: none), not {args.timeout:g}')
    record = {**scn.record, 'enabled': False} if args.no_record else scn.record
    scn = dataclasses.replace(scn, duration=args.duration or scn.duration, record=record, mode=args.mode or scn.mode)
    bag = Path(args.bag) if args.bag else Path(args.bag_dir) / f'{scn.name}_{datetime.now():%Y%m%d_%H%M%S}'
    if not args.bag and bag.resolve().parent != Path(args.bag_dir).resolve():
        # scenario.load refuses such names already; the bag folder is never made anywhere else
        fail(VERB, f'scenario {scn.path}: name: {scn.name!r} would put the bag outside {args.bag_dir}')
    from hosm_ros.bag.writer import BagError, check_output
    try:
        check_output(bag)
    except BagError as exc:
        fail(VERB, str(exc))
    overrides = _overrides(args.set)
    recording = scn.record.get('enabled', True)
    try:
        overrides_mod.check(scn, overrides, recording)
    except overrides_mod.OverrideError as exc:
        fail(VERB, str(exc))
    if recording:
        recorder_selection({'topics': list(scn.record.get('topics') or []), **overrides.get('recorder', {})})
    if args.rt_priority is not None:
        try:
            realtime.requested({realtime.PRIORITY_ENV: str(args.rt_priority)})
        except realtime.PriorityError:
            fail(VERB, f'--rt-priority must be an integer in {realtime.LOWEST}..{realtime.HIGHEST} (0: off), '
                       f'not {args.rt_priority}')
    _check_executables(scn, args.composed)
    return scn, bag, overrides


def _check_executables(scn: scenario_mod.Scenario, composed: bool = False) -> None:
    """Each node's executable (and the recorder's, and the container of a composed run) is
    installed in hosm_ros; a composed run's nodes are ones the container can create."""
    try:
        exes = executables()
    except PackageNotFound as exc:
        fail(VERB, str(exc))
    needed = [n.executable for n in scn.nodes] + (['recorder'] if scn.record.get('enabled', True) else [])
    if composed:
        from hosm_ros.nodes.container import NODE_CLASSES
        for exe in needed:
            if exe not in NODE_CLASSES:
                fail(VERB, f'scenario {scn.name}: {exe} cannot run in a container (--composed); '
                           f'it runs {", ".join(sorted(NODE_CLASSES))}')
        needed.append('container')
    for exe in needed:
        if exe not in exes:
            fail(VERB, f'scenario {scn.name}: ' + unknown('executable', exe, exes, ' in hosm_ros'))


def _launch(args: argparse.Namespace, signals: Signals) -> int:
    """Check, claim a domain, start, wait, stop, report; a signal at any point ends it cleanly."""
    scn, bag, overrides = check_arguments(args)
    try:
        claim, domain_notes = claim_domain(args.domain)
    except (domain_mod.DomainError, OSError) as exc:
        fail(VERB, str(exc))
    try:
        return _run(args, signals, scn, bag, overrides, claim, domain_notes)
    finally:
        claim.release()


def _run(args: argparse.Namespace, signals: Signals, scn: scenario_mod.Scenario, bag: Path,
         overrides: dict[str, dict[str, object]], claim: domain_mod.DomainClaim, notes: list[str]) -> int:
    """The run on its claimed domain, from the banner to the last line."""
    recording = scn.record.get('enabled', True)
    if signals.requested():
        print('hosm launch: stopped before the run started; no bag was written', flush=True)
        return signals.exit_code(1)
    try:
        bag.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        fail(VERB, f'cannot create the folder of bag {bag}: {exc.strerror}')
    env, env_notes = node_environment(claim)
    timeout = default_timeout(scn, overrides) if args.timeout is None else args.timeout
    run_id = f'{scn.name}-{secrets.token_hex(4)}'
    how = f'{scn.mode}, composed' if args.composed else scn.mode
    print(f'hosm launch: {scn.name} ({how}, {scn.duration:g} s sim time), bag {bag if recording else "none"}')
    limit = f'{timeout:.0f} s wall clock' if timeout else 'none'
    print(f'hosm launch: run {run_id} on ROS_DOMAIN_ID={claim.domain}, time-out {limit}')
    for note in notes + env_notes:
        print(f'hosm launch: {note}', file=sys.stderr if note.startswith('warning') else sys.stdout)
    sys.stdout.flush()
    if args.rt_priority is not None:
        env[realtime.PRIORITY_ENV] = str(args.rt_priority)
    run = Run(scn, bag, overrides, env, run_id, signals.requested, composed=args.composed)
    wall = time.monotonic()
    try:
        run.start()
        ok, why = run.wait(timeout)
    finally:
        problems = run.stop()
    wall = time.monotonic() - wall
    print(f'hosm launch: {why} after {wall:.1f} s wall clock', flush=True)
    for problem in problems:
        print(f'hosm launch: {problem}', file=sys.stderr, flush=True)
    if run.recorder_failed:
        print(bag_outcome(bag), flush=True)
        return RECORDER_CANNOT_START
    if recording and (bag.exists() or not signals.requested()):   # a signal cuts it short; the last line comes
        signals.interruptible(lambda: print(_bag_report(bag, summary=not args.no_summary), flush=True))
    if signals.requested():
        print(bag_outcome(bag) if recording else 'hosm launch: no bag was written (recording is off)', flush=True)
    return signals.exit_code(0 if ok and not problems else 1)
