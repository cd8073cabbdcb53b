"""A realtime run's lateness as the bag tools report it: read from the states, percentiles of what
the states say, lockstep runs without timing, and bags recorded before the field still read."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from hosm_ros.bag.metrics import LATENESS_PERCENTILES, format_timing, timing
from hosm_ros.bag.run_data import load
from hosm_ros.bag.summary import format_summary, summarize
from hosm_ros.bag.typestore import share_dir, typestore_with
from hosm_ros.bag.writer import BagWriter, QosInfo
from unit.test_bag_reports import hosm_bag

STATE = 'hosm_msgs/msg/PlantState'
STATUS = 'hosm_msgs/msg/ControllerStatus'
RELIABLE = QosInfo(history=1, depth=1000, reliability=1, durability=2, deadline_ns=0, lifespan_ns=0,
                   liveliness=1, liveliness_lease_ns=0)
DT = 1e-3
STEPS = 400


def _header(store, k: int):
    ns = round(k * DT * 1e9)
    t = store.types['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)
    return store.types['std_msgs/msg/Header'](stamp=t, frame_id='')


def _state(store, k: int, mode: str, missed: int, late: int, lateness: float | None):
    fields = dict(header=_header(store, k), step=k, plant='motor', mode=mode, run_id='unit', final=k == STEPS,
                  state_names=['theta'], state=np.array([0.001 * k]), output_names=['theta'],
                  output=np.array([0.001 * k]), input_names=['voltage'], input=np.array([0.1]),
                  disturbance_names=[], disturbance=np.array([]), commands_missed=missed, commands_late=late,
                  commands_rejected=0)
    if lateness is not None:
        fields['lateness'] = lateness
    return store.types[STATE](**fields)


def _status(store, k: int):
    return store.types[STATUS](
        header=_header(store, k), step=k, controller='controller', algorithm='khan', run_id='unit', active=True,
        channels=['theta'], reference=np.array([1.0]), error=np.array([0.001 * k - 1.0]),
        sliding_variable=np.array([0.0]), command=np.array([0.1]), internal_names=[], internal=np.array([]),
        advisories=[])


def old_store():
    """A typestore whose PlantState is the definition without ``lateness`` (bags before the field)."""
    text = (share_dir('hosm_msgs') / 'msg' / 'PlantState.msg').read_text(encoding='utf-8')
    lines = [line for line in text.splitlines() if not line.startswith('float64 lateness')]
    old = '\n'.join(lines)
    assert 'lateness ' not in '\n'.join(line.split('#')[0] for line in lines)
    store = get_typestore(Stores.ROS2_KILTED)
    store.register(get_types_from_msg(old, STATE))
    return store, old


def write_run(path: Path, mode: str, lateness: np.ndarray | None, missed_at: set[int] = frozenset()) -> list:
    """A bag of a plant and one controller; ``lateness[k]`` for state k (None: a bag of the old
    definition); the states written, as built."""
    if lateness is None:
        store, definition = old_store()
    else:
        store, definition = typestore_with([STATE, STATUS]), None
    status_store = typestore_with([STATUS])
    writer = BagWriter(path, 'mcap', 'none')
    writer.add_topic('/plant/state', STATE, [RELIABLE], msgdef=definition)
    writer.add_topic('/controller/status', STATUS, [RELIABLE])
    states, missed, late = [], 0, 0
    for k in range(STEPS + 1):
        if k in missed_at:
            missed += 1
            late += k % 2           # some of the missing commands came later, some never
        msg = _state(store, k, mode, missed, late, None if lateness is None else float(lateness[k]))
        states.append(msg)
        writer.write('/plant/state', round(k * DT * 1e9), bytes(store.serialize_cdr(msg, STATE)))
        if k < STEPS:
            writer.write('/controller/status', round(k * DT * 1e9),
                         bytes(status_store.serialize_cdr(_status(status_store, k), STATUS)))
    writer.close()
    return states


def realtime_lateness(seed: int = 3) -> np.ndarray:
    """Lateness as a loaded machine makes it: mostly tens of microseconds, a tail of whole periods."""
    rng = np.random.default_rng(seed)
    lateness = rng.exponential(60e-6, STEPS + 1)
    lateness[rng.choice(np.arange(1, STEPS + 1), 6, replace=False)] = rng.uniform(1.1 * DT, 4 * DT, 6)
    lateness[0] = 0.0
    return lateness


def test_realtime_percentiles_are_those_of_the_states(tmp_path):
    lateness = realtime_lateness()
    missed_at = {17, 18, 100, 250, 251, 252}
    states = write_run(tmp_path / 'rt', 'realtime', lateness, missed_at)
    t = timing(load(tmp_path / 'rt'))
    assert t is not None and t.recorded
    # what the states say, computed here from the messages as written
    after_start = np.array([s.lateness for s in states if s.step >= 1])
    assert t.states == len(after_start) == STEPS
    want = np.percentile(after_start, LATENESS_PERCENTILES)
    got = (t.lateness_p50, t.lateness_p90, t.lateness_p99)
    assert got == pytest.approx(tuple(want), rel=1e-12, abs=0)
    assert t.lateness_max == after_start.max()
    assert t.lateness_p50 <= t.lateness_p90 <= t.lateness_p99 <= t.lateness_max
    assert t.overruns == int(np.sum(after_start > t.dt)) == 6
    assert t.dt == pytest.approx(DT, rel=1e-9)
    assert (t.commands_missed, t.commands_late) == (states[-1].commands_missed, states[-1].commands_late)
    assert t.commands_late <= t.commands_missed == len(missed_at)
    text = format_timing(t)
    assert f'commands missed {len(missed_at)}' in text and f'p99 {t.lateness_p99 * 1e3:.3f}' in text
    assert 'lateness of the states: p50' in format_summary(summarize(tmp_path / 'rt'))


def test_a_lockstep_run_has_no_timing(tmp_path):
    write_run(tmp_path / 'ls', 'lockstep', np.zeros(STEPS + 1))
    run = load(tmp_path / 'ls')
    assert run.plant.mode == 'lockstep' and np.all(run.plant.lateness == 0.0)
    assert timing(run) is None
    assert 'lateness' not in format_summary(summarize(tmp_path / 'ls'))


def test_a_bag_from_before_the_lateness_field_still_reads(tmp_path):
    states = write_run(tmp_path / 'old', 'realtime', None, {5, 6})
    assert not hasattr(states[0], 'lateness')
    run = load(tmp_path / 'old')
    assert len(run.plant.step) == STEPS + 1 and np.all(np.isnan(run.plant.lateness))
    t = timing(run)
    assert t is not None and not t.recorded and t.commands_missed == 2
    assert all(math.isnan(v) for v in (t.lateness_p50, t.lateness_p90, t.lateness_p99, t.lateness_max))
    assert 'not in this bag' in format_timing(t)
    assert 'commands missed 2' in format_summary(summarize(tmp_path / 'old'))


def test_hosm_bag_metrics_prints_and_writes_the_timing(tmp_path):
    write_run(tmp_path / 'rt', 'realtime', realtime_lateness(5), {40})
    code, out, err = hosm_bag('metrics', str(tmp_path / 'rt'), '--csv', str(tmp_path / 'rt.csv'))
    assert code == 0, err
    t = timing(load(tmp_path / 'rt'))
    assert f'p50 {t.lateness_p50 * 1e3:.3f}, p90 {t.lateness_p90 * 1e3:.3f}, p99 {t.lateness_p99 * 1e3:.3f}' in out
    rows = list(csv.DictReader((tmp_path / 'rt.csv').open()))
    assert rows and all(float(r['lateness_p99']) == t.lateness_p99 and int(r['commands_missed']) == 1 for r in rows)
    # a lockstep run: the segment table as it was, no timing
    write_run(tmp_path / 'ls', 'lockstep', np.zeros(STEPS + 1))
    code, out, err = hosm_bag('metrics', str(tmp_path / 'ls'), '--csv', str(tmp_path / 'ls.csv'))
    assert code == 0, err
    assert 'lateness' not in out and 'lateness_p50' not in (tmp_path / 'ls.csv').read_text()
