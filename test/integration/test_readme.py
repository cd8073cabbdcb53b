"""The README's tour, run as its reader runs it, so that the README cannot drift from the code.

Every ``sh`` and ``python`` block of "A short tour" and the Python snippet under "Layout" are read
from README.md at run time and run in order, in one bash (the reader's terminal: ``source``,
``export``, variables and background jobs carry over from block to block), in a fresh folder that
looks like the clone (``.venv`` and ``params/`` linked in), on the test's own ROS domain. Each
command's output and exit status is kept; a command must succeed, or, when its comment says
``# refused: <reason>``, fail with that reason (``...`` stands for any text) and, for ``hosm param
set``, leave the old value. A Python block prints what its ``print(...)  # <number>`` comments say.

A command that ends in ``&`` is started as a background job and waited for: a ``hosm run`` job until
its node has logged and is in the ROS graph, a ``hosm launch`` job until its banner names the run's
domain and a probe there sees plant states (the banner tells the reader to export that domain to
reach the run; the shell does). Jobs left at the end are stopped as ``kill -INT`` would.

Where a block cannot run unchanged, an HTML comment right above it says how, with a reason:
``<!-- readme-test: skip (reason) -->``, ``keep VAR (reason)`` (the test's value of VAR stays),
``ctrl-c "command" (reason)`` (the command is interrupted once its plant runs: exit 130, the bag
named on its last line), ``stop jobs (reason)`` (the block's jobs are stopped after it) and
``use "placeholder" = "glob" (reason)`` (the placeholder is the newest path that matches). Blocks in
sections that are not this test's to annotate get theirs from :data:`PROPOSED` until the README
carries them.

Afterwards the by-hand recipe's bag is read with rosbags: its ``/plant/state`` starts at step 0 and
is contiguous, and its controller is the recipe's, answering with the reference set in the tour.
"""

from __future__ import annotations

import itertools
import math
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import yaml

from conftest import Probe

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / 'README.md'

#: The sections whose blocks are read: every block of the tour, the Python snippet of the layout.
SECTIONS: dict[str, tuple[str, ...] | None] = {'## A short tour': None, '## Layout': ('python',)}
#: The blocks the test knows how to run; any other block of the tour must say why it is skipped.
RUNNABLE = ('sh', 'python')
#: Annotations for blocks in the README's sections that are the lead's to edit, keyed by a line of
#: the block: the same words as a README comment, which takes precedence once it is there.
PROPOSED = {
    'hosm launch tanks_rig_leak --mode realtime':
        'ctrl-c "hosm launch tanks_rig_leak" (200 s of the rig in real time: stopped once its plant runs)',
    'hosm launch motor_switching --duration 600 &':
        'stop jobs (the next block opens the bag of this run: a reader stops the 600 s run first)',
    'hosm bag compare $B bags/other_run':
        'use "bags/other_run" = "bags/by_hand" (another run of the motor: the by-hand recipe\'s)',
    "with AnyReader([Path('bags/motor_position_...')]) as bag:":
        'use "bags/motor_position_..." = "bags/motor_position_*" (the tour\'s motor_position run)',
}
#: Bounds (wall clock, seconds): a foreground command, a job coming up, a job stopping.
COMMAND_TIMEOUT, READY_TIMEOUT, STOP_TIMEOUT = 120.0, 90.0, 30.0
DIRECTIVE = re.compile(r'''(?x)
    (?P<kind>skip|keep|ctrl-c|stop\ jobs|use)
    (?:\ (?P<args>[^(]*?))?
    \s*\((?P<reason>[^)]*\S[^)]*)\)\s*$''')


@dataclass
class Directive:
    kind: str
    args: list[str]
    reason: str


@dataclass
class Command:
    code: str
    comment: str = ''
    refused: str = ''          # the reason a '# refused: ...' comment claims

    @property
    def background(self) -> bool:
        return self.code.endswith('&') and not self.code.endswith('&&')


@dataclass
class Block:
    lang: str
    text: str
    line: int                  # README line of the opening fence
    directives: list[Directive] = field(default_factory=list)

    def where(self) -> str:
        return f'README.md:{self.line}'


def parse_directive(text: str, where: str) -> Directive:
    """One ``readme-test:`` comment: a known kind, its quoted arguments, a reason in parentheses."""
    m = DIRECTIVE.match(text.strip())
    assert m, f'{where}: readme-test comment {text.strip()!r} is not "<kind> [args] (reason)"'
    args = shlex.split(m['args'] or '')
    return Directive(m['kind'], [a for a in args if a != '='], m['reason'].strip())


def tour_blocks(markdown: str) -> list[Block]:
    """The fenced blocks of :data:`SECTIONS` in README order, each with its ``readme-test`` comments."""
    lines = markdown.splitlines()
    blocks: list[Block] = []
    section: tuple[str, ...] | None = ()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith('## '):
            section = SECTIONS.get(line.strip(), ())
        if line.startswith('```'):
            lang, start = line[3:].strip(), i
            i += 1
            while not lines[i].startswith('```'):
                i += 1
            if section is None or lang in section:
                block = Block(lang, '\n'.join(lines[start + 1:i]) + '\n', start + 1)
                above = start - 1
                while above >= 0 and (m := re.fullmatch(r'\s*<!--\s*readme-test:(.*)-->\s*', lines[above])):
                    block.directives.insert(0, parse_directive(m[1], block.where()))
                    above -= 1
                blocks.append(block)
        i += 1
    return blocks


def apply_proposed(blocks: list[Block]) -> None:
    """Give a block without README comments its :data:`PROPOSED` one; every entry must still fit a block."""
    for line, words in PROPOSED.items():
        owners = [b for b in blocks if line in b.text.splitlines() or any(
            l.split('#')[0].strip() == line for l in b.text.splitlines())]
        assert len(owners) == 1, f'PROPOSED entry {line!r} fits {len(owners)} README blocks: update it'
        if not owners[0].directives:
            owners[0].directives.append(parse_directive(words, owners[0].where()))


def split_comment(line: str) -> tuple[str, str]:
    """A shell line's code and its trailing ``#`` comment (a ``#`` outside quotes after a blank)."""
    quote = ''
    for i, ch in enumerate(line):
        if quote:
            quote = '' if ch == quote else quote
        elif ch in '\'"':
            quote = ch
        elif ch == '#' and (i == 0 or line[i - 1].isspace()):
            return line[:i].rstrip(), line[i + 1:].strip()
    return line.rstrip(), ''


def shell_commands(text: str) -> list[Command]:
    """The commands of a shell block; a comment line ``# refused: ...`` belongs to the command above."""
    commands: list[Command] = []
    for line in text.splitlines():
        code, comment = split_comment(line)
        if code:
            commands.append(Command(code, comment))
        elif commands and not commands[-1].comment and comment:
            commands[-1].comment = comment
    for c in commands:
        if m := re.match(r'refused:\s*(.*)', c.comment):
            c.refused = m[1]
    return commands


def claim_pattern(claim: str) -> re.Pattern[str]:
    """The reason a ``refused:`` comment claims, up to its first ';', with ``...`` as any text."""
    head = claim.split(';')[0].replace('(...)', '...')
    pieces = [p.strip() for p in head.split('...') if p.strip()]
    return re.compile('.*?'.join(re.escape(p) for p in pieces), re.S)


def proc_state(pid: int) -> tuple[str, int] | None:
    """A process's state letter and session id from /proc, or None when it is gone."""
    try:
        text = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return None
    fields = text.rsplit(')', 1)[1].split()
    return fields[0], int(fields[3])


def alive(pid: int) -> bool:
    state = proc_state(pid)
    return state is not None and state[0] not in 'ZX'


@dataclass
class Result:
    code: str
    returncode: int
    stdout: str
    stderr: str

    def output(self) -> str:
        return self.stdout + self.stderr


@dataclass
class Job:
    code: str
    pid: int
    out: Path
    err: Path

    def output(self) -> str:
        """What the job wrote so far ('' before its shell made its files: a loaded machine may
        start it after the test first looks)."""
        return ''.join(p.read_text(errors='replace') for p in (self.out, self.err) if p.exists())


class TourShell:
    """One bash, the reader's terminal, with job control (a job per process group, as Ctrl-C and
    ``kill %n`` expect); each command's output and status go to files that the test reads."""

    def __init__(self, folder: Path, env: dict[str, str]):
        self.folder = folder
        self.logs = folder / '.tour'
        self.logs.mkdir()
        self._n = itertools.count()
        self._log = (self.logs / 'shell.log').open('w')
        self.proc = subprocess.Popen(['bash', '--norc', '--noprofile'], stdin=subprocess.PIPE, stdout=self._log,
                                     stderr=subprocess.STDOUT, cwd=folder, env=env, text=True,
                                     start_new_session=True)
        self.jobs: list[Job] = []
        self._send('set -m -o pipefail')

    def _send(self, text: str) -> None:
        assert self.proc.poll() is None, f'the tour shell ended ({self.proc.returncode})'
        self.proc.stdin.write(text + '\n')
        self.proc.stdin.flush()

    def _files(self) -> tuple[Path, Path, Path]:
        n = next(self._n)
        return self.logs / f'{n}.out', self.logs / f'{n}.err', self.logs / f'{n}.status'

    def _status(self, path: Path, timeout: float, what: str) -> int:
        deadline = time.monotonic() + timeout
        while not (path.exists() and path.read_text().endswith('\n')):
            if self.proc.poll() is not None:
                pytest.fail(f'the tour shell ended ({self.proc.returncode}) during {what}')
            if time.monotonic() > deadline:
                pytest.fail(f'{what!r} did not finish within {timeout:g} s')
            time.sleep(0.05)
        return int(path.read_text())

    def run(self, code: str, timeout: float = COMMAND_TIMEOUT) -> Result:
        """A foreground command in the shell itself (so ``source``, ``export``, ``B=...`` last)."""
        out, err, status = self._files()
        self._send(f'{{ {code}\n}} > {shlex.quote(str(out))} 2> {shlex.quote(str(err))} < /dev/null; '
                   f'echo $? > {shlex.quote(str(status))}')
        rc = self._status(status, timeout, code)
        return Result(code, rc, out.read_text(errors='replace'), err.read_text(errors='replace'))

    def value(self, expression: str) -> str:
        return self.run(f'printf %s "{expression}"').stdout

    def start(self, code: str) -> Job:
        """A background job (``code`` without its ``&``), its pid as the shell's ``$!``."""
        out, err, status = self._files()
        self._send(f'{code} > {shlex.quote(str(out))} 2> {shlex.quote(str(err))} < /dev/null &\n'
                   f'echo $! > {shlex.quote(str(status))}')
        job = Job(code, self._status(status, 10.0, f'starting {code}'), out, err)
        self.jobs.append(job)
        return job

    def stop(self, job: Job, sig: int = signal.SIGINT) -> int | None:
        """Stop a job as ``kill -INT %n`` does and collect its status (None: it had already been
        waited for by the tour itself)."""
        if not alive(job.pid):
            return None
        os.killpg(job.pid, sig)
        _, _, status = self._files()
        self._send(f'wait {job.pid}; echo $? > {shlex.quote(str(status))}')
        return self._status(status, STOP_TIMEOUT, f'stopping {job.code}')

    def close(self) -> None:
        """End the shell and anything of its session still running (a command that hung)."""
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        for entry in Path('/proc').iterdir():
            if entry.name.isdigit() and (state := proc_state(int(entry.name))) and state[1] == self.proc.pid:
                os.kill(int(entry.name), signal.SIGKILL)
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self._log.close()


def node_name(code: str) -> str:
    """The node a ``hosm run [package] executable`` command starts: its ``__node`` remapping, else the
    executable's name (the name every hosm_ros node has by default)."""
    if m := re.search(r'__node:=(\S+)', code):
        return m[1]
    words = shlex.split(code)[2:]
    words = words[:words.index('--ros-args')] if '--ros-args' in words else words
    return [w for w in words if not w.startswith('-')][-1]


class Tour:
    """The tour's run: the shell, the probes on the domains it meets, every command's result."""

    def __init__(self, shell: TourShell, probe: Probe, domain: int, kept: dict[str, str]):
        self.shell = shell
        self.kept = kept                      # the test's values of the variables a block keeps
        self.probes = {domain: probe}
        self.own_probes: list[Probe] = []
        self.results: list[Result] = []
        self.stopped: dict[str, int | None] = {}

    def probe(self, domain: int) -> Probe:
        if domain not in self.probes:
            self.probes[domain] = Probe(domain)
            self.own_probes.append(self.probes[domain])
        return self.probes[domain]

    def domain(self) -> int:
        return int(self.shell.value('${ROS_DOMAIN_ID:-0}'))

    # --- waiting for jobs ---------------------------------------------------------------------

    def await_node(self, job: Job) -> None:
        """A ``hosm run`` job is up: its node has logged and is in the graph of the shell's domain."""
        name, probe = node_name(job.code), self.probe(self.domain())

        def up() -> bool:
            assert alive(job.pid), f'{job.code} ended early:\n{job.output()[-3000:]}'
            return f'[{name}]:' in job.output() and name in probe.node.get_node_names()
        probe.spin_until(up, READY_TIMEOUT, f'node {name} of {job.code!r}')

    def await_launch(self, job: Job) -> int:
        """A ``hosm launch`` job runs: its banner names the run's domain and a probe there sees
        plant states (taken after the recorder said it records, so the probe starts nothing). The
        run's domain is returned."""
        deadline = time.monotonic() + READY_TIMEOUT

        def said(pattern: str) -> re.Match[str]:
            while not (m := re.search(pattern, job.output())):
                assert alive(job.pid), f'{job.code} ended early:\n{job.output()[-3000:]}'
                assert time.monotonic() < deadline, f'{job.code}: no {pattern!r} within {READY_TIMEOUT:g} s'
                time.sleep(0.05)
            return m
        domain = int(said(r'hosm launch: run \S+ on ROS_DOMAIN_ID=(\d+)')[1])
        said(r'\[recorder\]: recording to ')
        from hosm_msgs.msg import PlantState
        probe = self.probe(domain)
        states = probe.collect(PlantState, '/plant/state')
        probe.spin_until(lambda: bool(states) or not alive(job.pid), max(deadline - time.monotonic(), 1.0),
                         f'plant states of {job.code!r}')
        assert states, f'{job.code} ended before its plant ran:\n{job.output()[-3000:]}'
        return domain

    def start_job(self, code: str) -> Job:
        job = self.shell.start(code)
        words = shlex.split(code)
        if words[:2] == ['hosm', 'run']:
            self.await_node(job)
        elif words[:2] == ['hosm', 'launch']:
            domain = self.await_launch(job)
            if domain != self.domain():
                # the banner's advice to the reader: 'export it to reach the run with hosm param / ros2'
                assert f'ROS_DOMAIN_ID={domain}: export it' in job.output(), job.output()[-2000:]
                self.shell.run(f'export ROS_DOMAIN_ID={domain}')
        return job

    def stop_job(self, job: Job, expected: tuple[int, ...] = (0, 130)) -> None:
        """Stop a job as Ctrl-C would; it ends with an expected status and without a traceback."""
        code = self.shell.stop(job)
        self.stopped[job.code] = code
        assert code is None or code in expected, f'{job.code} ended with {code}:\n{job.output()[-3000:]}'
        assert 'Traceback' not in job.output(), job.output()[-3000:]

    # --- running blocks -----------------------------------------------------------------------

    def run_block(self, block: Block) -> None:
        kinds = {d.kind: d for d in block.directives}
        text = block.text
        for use in (d for d in block.directives if d.kind == 'use'):
            placeholder, pattern = use.args
            assert placeholder in text, f'{block.where()}: placeholder {placeholder!r} is not in the block'
            matches = sorted(self.shell.folder.glob(pattern))
            assert matches, f'{block.where()}: nothing matches {pattern!r} for {placeholder!r}'
            text = text.replace(placeholder, str(matches[-1].relative_to(self.shell.folder)))
        if block.lang == 'python':
            self.run_python(block, text)
        else:
            interrupt = kinds['ctrl-c'].args[0] if 'ctrl-c' in kinds else None
            jobs = [self.run_command(c, interrupt) for c in shell_commands(text)]
            if 'stop jobs' in kinds:
                for job in filter(None, jobs):
                    self.stop_job(job, expected=(130,) if job.code.startswith('hosm launch') else (0, 130))
        for keep in (d for d in block.directives if d.kind == 'keep'):
            for name in keep.args:
                self.shell.run(f'export {name}={shlex.quote(self.kept[name])}')

    def run_command(self, command: Command, interrupt: str | None) -> Job | None:
        if command.background:
            return self.start_job(command.code[:-1].rstrip())
        if interrupt and command.code.startswith(interrupt):
            self.interrupt(command)
            return None
        before = self.param_value(command) if command.refused else None
        result = self.shell.run(command.code)
        self.results.append(result)
        assert 'Traceback' not in result.output(), f'{command.code}:\n{result.output()[-3000:]}'
        if command.refused:
            assert result.returncode != 0, f'{command.code} was not refused:\n{result.output()}'
            assert claim_pattern(command.refused).search(result.output()), (
                f'{command.code}: the README says "refused: {command.refused}", it said:\n{result.output()}')
            if before is not None:
                assert self.param_value(command) == before, f'{command.code} changed the value it refused'
        else:
            assert result.returncode == 0, f'{command.code} exited {result.returncode}:\n{result.output()[-3000:]}'
        return None

    def param_value(self, command: Command) -> str | None:
        """For ``hosm param set <node> <name> ...``: the value ``hosm param get`` reads now."""
        words = shlex.split(command.code)
        if words[:3] != ['hosm', 'param', 'set']:
            return None
        got = self.shell.run(f'hosm param get {shlex.quote(words[3])} {shlex.quote(words[4])}')
        assert got.returncode == 0, got.output()
        return got.stdout

    def interrupt(self, command: Command) -> None:
        """Run a long launch until its plant runs, then Ctrl-C: exit 130, the bag on its last line."""
        job = self.shell.start(command.code)
        self.await_launch(job)
        self.stop_job(job, expected=(130,))
        last = job.out.read_text().strip().splitlines()[-1]
        assert last.startswith('hosm launch: ') and 'bag' in last, last

    def run_python(self, block: Block, text: str) -> None:
        """A Python block as a file run by the shell's ``python``; ``print(...)  # <number>`` holds."""
        script = self.shell.logs / f'block_{block.line}.py'
        script.write_text(text)
        result = self.shell.run(f'python {shlex.quote(str(script))}')
        self.results.append(result)
        assert result.returncode == 0, f'{block.where()}:\n{result.output()[-3000:]}'
        prints = [split_comment(l)[1] for l in text.splitlines() if l.lstrip().startswith('print(')]
        printed = result.stdout.splitlines()
        assert len(printed) >= len(prints), result.stdout
        for comment, line in zip(prints, printed):
            if m := re.match(r'([-+]?\d+\.(\d+))\b', comment):
                assert math.isclose(round(float(line), len(m[2])), float(m[1])), (
                    f'{block.where()}: printed {line}, the comment says {m[1]}')

    def close(self) -> None:
        """Stop every job still running (each one, whatever another one did), then the probes."""
        problems = []
        try:
            for job in self.shell.jobs:
                try:
                    if alive(job.pid):
                        self.stop_job(job)
                    assert 'Traceback' not in job.output(), f'{job.code}:\n{job.output()[-3000:]}'
                except (AssertionError, pytest.fail.Exception) as exc:
                    problems.append(str(exc))
        finally:
            for probe in self.own_probes:
                probe.close()
        assert not problems, '\n'.join(problems)


def read_bag(path: Path) -> dict[str, list]:
    """Every message of a bag by topic, decoded with rosbags (the definitions are in the bag)."""
    from rosbags.highlevel import AnyReader
    topics: dict[str, list] = {}
    with AnyReader([path]) as bag:
        for conn, _, raw in bag.messages():
            topics.setdefault(conn.topic, []).append(bag.deserialize(raw, conn.msgtype))
    return topics


def check_by_hand_bag(folder: Path, blocks: list[Block]) -> int:
    """The by-hand recipe's bag holds the run from step 0, every step once, driven by the recipe's
    controller, which took the tour's new reference at one step and kept it. Returns the steps."""
    recipe = next(b for b in blocks if 'hosm run recorder' in b.text)
    bag_path = folder / re.search(r'-p output:=(\S+)', recipe.text)[1]
    controller = next(c.code for c in shell_commands(recipe.text) if c.code.startswith('hosm run controller'))
    params = yaml.safe_load((folder / re.search(r'--params-file (\S+)', controller)[1]).read_text())
    expected = next(iter(params.values()))['ros__parameters']
    new_reference = float(next(re.search(r'hosm param set /controller reference (\S+)', b.text)[1]
                               for b in blocks if 'hosm param set /controller reference' in b.text))

    topics = read_bag(bag_path)
    states = topics['/plant/state']
    steps = [s.step for s in states]
    assert steps[0] == 0, f'{bag_path.name}: /plant/state starts at step {steps[0]}'
    assert steps == list(range(len(steps))), f'{bag_path.name}: /plant/state is not contiguous'
    run_ids = {s.run_id for s in states}
    assert len(run_ids) == 1 and len(steps) > 100, (run_ids, len(steps))

    statuses = topics['/controller/status']
    assert {(s.controller, s.algorithm, s.run_id) for s in statuses} == {
        ('controller', expected['algorithm'], *run_ids)}
    assert [s.step for s in statuses] == steps[:len(statuses)] and len(statuses) >= len(steps) - 1
    commands = topics['/plant/command']
    assert {c.controller for c in commands} == {'controller'} and {c.run_id for c in commands} == run_ids

    # the reference: the parameter file's, then from one step on the one the tour set
    references = [s.reference[0] for s in statuses]
    first_new = next(i for i, r in enumerate(references) if math.isclose(r, new_reference))
    assert all(math.isclose(r, expected['reference'][0]) for r in references[:first_new])
    assert all(math.isclose(r, new_reference) for r in references[first_new:])
    return len(steps)


def test_blocks_are_run_or_say_why():
    """Every block of the tour is run, or its README comment (or PROPOSED entry) says why not."""
    blocks = tour_blocks(README.read_text())
    apply_proposed(blocks)
    assert len(blocks) >= 8 and any(b.lang == 'python' for b in blocks), [b.where() for b in blocks]
    for block in blocks:
        for d in block.directives:
            assert d.reason, f'{block.where()}: {d.kind} without a reason'
        assert block.lang in RUNNABLE or any(d.kind == 'skip' for d in block.directives), (
            f'{block.where()}: a {block.lang or "plain"} block the test cannot run: mark it skip (reason)')


def test_claim_patterns_fail_on_other_reasons():
    """The refused-reason check can fail: another reason, or the pieces out of order, do not match."""
    claim = 'lam > u0 (...) is violated (...); old value kept'
    assert claim_pattern(claim).search('Setting lam failed: lam > u0 (eq. 5.35) is violated (u0=0.21)')
    assert not claim_pattern(claim).search('Setting lam failed: lam out of range')
    assert not claim_pattern(claim).search('is violated: lam > u0')
    assert shell_commands('hosm param set /c r "[1, 2]"\n# refused: a ... b\n')[0].refused == 'a ... b'
    assert split_comment('echo "a # b"  # c') == ('echo "a # b"', 'c')
    assert parse_directive('use "a ..." = "b*" (why)', 'here').args == ['a ...', 'b*']
    for unsaid in ('skip', 'skip ()', 'stop jobs', 'run faster (why)'):
        with pytest.raises(AssertionError):
            parse_directive(unsaid, 'here')


@pytest.mark.ros
def test_readme_tour(ros_env, probe, tmp_path):
    """The tour in order, as a reader runs it, then the by-hand recipe's bag from step 0."""
    started = time.monotonic()
    blocks = tour_blocks(README.read_text())
    apply_proposed(blocks)
    folder = tmp_path / 'clone'
    folder.mkdir()
    (folder / '.venv').symlink_to(Path(sys.prefix))
    (folder / 'params').symlink_to(ROOT / 'params')
    env = dict(ros_env)
    env.pop('VIRTUAL_ENV', None)

    shell = TourShell(folder, env)
    tour = Tour(shell, probe, int(ros_env['ROS_DOMAIN_ID']), kept=env)
    ran, skipped = [], []
    try:
        for block in blocks:
            if skip := next((d for d in block.directives if d.kind == 'skip'), None):
                skipped.append((block.where(), skip.reason))
                continue
            assert block.lang in RUNNABLE, f'{block.where()}: a {block.lang or "plain"} block: mark it skip (reason)'
            began = time.monotonic()
            tour.run_block(block)
            ran.append(f'{block.where()} {time.monotonic() - began:.1f} s')
        hosm = Path(shell.value('$(command -v hosm)'))
        assert hosm.resolve() == (Path(sys.prefix) / 'bin' / 'hosm').resolve(), hosm
        assert shell.value('$ROS_DOMAIN_ID') != '', 'ROS_DOMAIN_ID lost'
    finally:
        tour.close()
        shell.close()

    steps = check_by_hand_bag(folder, blocks)
    print(f'README tour: {len(ran)} blocks run ({", ".join(ran)}), {len(skipped)} skipped {skipped}, '
          f'{len(tour.results)} commands, by-hand bag {steps} steps from 0, {time.monotonic() - started:.1f} s wall')
