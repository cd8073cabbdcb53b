"""The start waits for its listeners, by count and by name, once and at most start_timeout."""

from hosm_ros.startgate import StartGate, node_names


def test_listeners_are_waited_for_at_the_start_only_and_at_most_start_timeout():
    gate = StartGate({'/plant/command': 2, '/supervisor/events': 1}, created_at=100.0)
    counts = {'/plant/command': 1, '/supervisor/events': 0}
    assert not gate.check(counts, 110.0, timeout=30.0) and not gate.open
    assert gate.check(counts, 131.0, timeout=30.0) and gate.opened_at == 131.0
    assert '/plant/command: 1 of 2' in gate.warning and '/supervisor/events: 0 of 1' in gate.warning
    assert 'after 30 s' in gate.warning and 'starting anyway' in gate.warning
    assert gate.check({'/plant/command': 0, '/supervisor/events': 0}, 132.0, 30.0), 'open for good'
    assert gate.warning == '', 'said once'
    forever = StartGate({'/plant/command': 1}, created_at=0.0)
    assert not forever.check({'/plant/command': 0}, 1e6, timeout=0.0), '0: wait for ever'
    assert forever.check({'/plant/command': 1}, 1e6, timeout=0.0) and forever.warning == ''


def test_a_viewer_that_listens_never_stands_in_for_a_named_reader():
    """Enough subscribers, but the recorder is not among them: the start waits for it."""
    gate = StartGate({'/plant/state': 2}, created_at=0.0, readers={'/plant/state': ['khan', 'recorder']})
    assert gate.named == ['/plant/state']
    viewer = {'/plant/state': {'khan', '/khan', 'foxglove_bridge', '/foxglove_bridge'}}
    assert not gate.check({'/plant/state': 2}, 1.0, 30.0, viewer)
    assert gate.missing({'/plant/state': 2}, viewer) == ['/plant/state: 2 of 2 (recorder not listening)']
    both = {'/plant/state': viewer['/plant/state'] | node_names('/', 'recorder')}
    assert not gate.check({'/plant/state': 1}, 2.0, 30.0, both), 'named, and the count still holds'
    assert gate.check({'/plant/state': 3}, 3.0, 30.0, both) and gate.warning == ''


def test_a_named_reader_that_never_comes_is_named_when_the_start_goes_on():
    gate = StartGate({'/plant/state': 1}, created_at=0.0, readers={'/plant/state': ['/lab/recorder']})
    present = {'/plant/state': node_names('/', 'recorder')}          # a recorder, not the one asked for
    assert not gate.check({'/plant/state': 1}, 10.0, 30.0, present)
    assert gate.check({'/plant/state': 1}, 31.0, 30.0, present)
    assert '(/lab/recorder not listening)' in gate.warning
    assert node_names('/lab', 'recorder') == {'recorder', '/lab/recorder'}


def test_an_observer_that_leaves_is_reported_once_and_never_closes_the_gate():
    gate = StartGate({'/plant/command': 2}, created_at=0.0)
    assert gate.losses({'/plant/command': 2}) == [], 'nothing to report before the start'
    assert gate.check({'/plant/command': 2}, 1.0, 30.0)
    assert gate.losses({'/plant/command': 2}) == []
    (lost,) = gate.losses({'/plant/command': 1})
    assert '/plant/command: 1 subscriber(s), 2 before' in lost and 'the run goes on' in lost
    assert gate.losses({'/plant/command': 1}) == [], 'each drop once'
    assert gate.losses({'/plant/command': 3}) == []          # a viewer joins
    assert len(gate.losses({'/plant/command': 2})) == 1      # ... and leaves
    assert gate.check({'/plant/command': 0}, 2.0, 30.0)
