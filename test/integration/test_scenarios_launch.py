"""Every scenario in params/scenarios starts with hosm launch and records a readable bag, every
other one composed (all its nodes in one process)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from conftest import HosmRun, launch_env
from hosm_ros import scenario

pytestmark = pytest.mark.ros

PARAMS = Path(__file__).resolve().parents[2] / 'params'
SCENARIOS = sorted(p.stem for p in (PARAMS / 'scenarios').glob('*.yaml'))
STEPS = 300      # enough to see the loop closed, short enough for every scenario
#: Launches under way at once (a choice): a launch spends most of its wall time waiting (nodes'
#: start-up, discovery, the lockstep ping-pong, the recorder's close), so on 2 cores a few overlap;
#: each is on a ROS domain of its own (``--domain auto``) with its own run id, and in lockstep a
#: slower machine changes no message of a run.
AHEAD = 3
#: s a launch may take, from its start (its own --timeout is 90 s wall clock, then it stops its nodes).
LIMIT = 150.0
#: The scenarios launched with --composed: every other one, so that both modes run on every kind of
#: plant (a choice: running each scenario in both modes would double this module's time).
COMPOSED = frozenset(SCENARIOS[1::2])


def duration(name: str) -> float:
    scn = scenario.load(PARAMS / 'scenarios' / f'{name}.yaml', PARAMS)
    dt = float({**scn.plant.file_parameters(), **scn.plant.parameters}.get('dt', 1e-3))
    return min(scn.duration, STEPS * dt)


class Launches:
    """The launch of each scenario of this session's tests, started up to :data:`AHEAD` at a time in
    the order the tests run: a test's launch is under way while the tests before it check theirs."""

    def __init__(self, names: list[str], folder: Path):
        self.names = names
        self.folder = folder
        self.runs: dict[str, HosmRun] = {}

    def result(self, name: str):
        """The finished launch of ``name`` and its bag; the next ones are started first."""
        at = self.names.index(name)
        for other in self.names[at:at + AHEAD]:
            if other not in self.runs:
                self.runs[other] = HosmRun(['launch', other, '--duration', f'{duration(other):g}',
                                            '--bag', str(self.folder / other), '--timeout', '90',
                                            *(['--composed'] if other in COMPOSED else [])], launch_env())
        return self.runs[name].result(LIMIT), self.folder / name

    def close(self) -> None:
        for run in self.runs.values():
            run.kill()


@pytest.fixture(scope='module')
def launches(request, tmp_path_factory):
    here = request.node
    names = [item.callspec.params['name'] for item in request.session.items
             if item.module is here.obj and hasattr(item, 'callspec')]
    runs = Launches(names, tmp_path_factory.mktemp('scenarios'))
    yield runs
    runs.close()


@pytest.mark.parametrize('name', SCENARIOS)
def test_scenario_runs_and_records(launches, name):
    result, bag = launches.result(name)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert 'Traceback' not in result.stdout + result.stderr
    assert ('composed, ' in result.stdout.splitlines()[0]) is (name in COMPOSED), result.stdout.splitlines()[0]
    with AnyReader([bag]) as reader:
        topics = {c.topic for c in reader.connections}
        scn = scenario.load(PARAMS / 'scenarios' / f'{name}.yaml', PARAMS)
        expected = {'/plant/state', '/plant/signals', '/plant/command', '/clock',
                    *(f'/{c.name}/status' for c in scn.controllers)}
        if scn.supervisor is not None:
            expected |= {'/supervisor/status', '/supervisor/events'}
        assert expected <= topics, topics
        conns = [c for c in reader.connections if c.topic in ('/plant/state', '/plant/command', '/plant/signals')]
        states, commands, signals = [], [], []
        for conn, _, raw in reader.messages(conns):
            msg = reader.deserialize(raw, conn.msgtype)
            {'/plant/state': states, '/plant/command': commands, '/plant/signals': signals}[conn.topic].append(msg)
    assert states[-1].final, "the run ended at its duration"
    assert sorted({s.step for s in states}) == list(range(states[-1].step + 1))
    # every state by name as well, from step 0: each field is the same number as its array element
    by_step = {m.step: m for m in signals}
    assert sorted(by_step) == sorted({s.step for s in states}) and len(by_step) == len(signals)
    for state in states:
        named = by_step[state.step]
        for group in ('state', 'output', 'input', 'disturbance'):
            for name, value in zip(getattr(state, f'{group}_names'), getattr(state, group)):
                assert getattr(named, f'{group}_{name.lower()}') == value or math.isnan(value)
    assert {c.step for c in commands} == set(range(states[-1].step))
    assert all(len(c.input) == len(states[0].input_names) and all(map(math.isfinite, c.input)) for c in commands)
    assert f'bag: {bag}' in result.stdout
