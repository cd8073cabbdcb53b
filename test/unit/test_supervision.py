"""The supervisor's rules, offline: its states and their transitions, requests, their step,
refusals, the start with a missing controller, stalls, run ids, the envelope."""

import itertools
import math

import pytest

from hosm_ros.supervision import (
    ACTIVATING, ACTIVE, CONTROLLER_TRANSITIONS, FAILED, FAULTED, FINISHED, HALTED, HANDING_OVER, LEAVE_RULES,
    MISSING, RUN_TRANSITIONS, RUNNING, STANDBY, STARTING, SUPERVISOR_SCHEMA, UNCONFIGURED, Board, ControllerState,
    EnvelopeMonitor, Handover, IllegalTransition, Request, Run, RunMembership, RunState, SwitchRefused,
    Verdict)


def answered(board, *names):
    for name in names:
        board.answering(name)
    return board


def test_the_first_controller_is_activated_at_step_0():
    board = answered(Board(['khan', 'pid'], 'pid', dt=1e-3), 'khan', 'pid')
    assert board.active == '' and board.due(0).target == 'pid' and board.due(0).source == 'start'
    board.done(0)
    assert board.switched('pid') == '' and board.states == {'khan': STANDBY, 'pid': ACTIVE}


def test_requests_take_effect_at_their_step_and_the_latest_due_wins():
    board = answered(Board(['a', 'b', 'c'], 'a', dt=1e-3), 'a', 'b', 'c')
    board.done(0)
    board.switched('a')
    assert board.step_of(0.5) == 500 and board.step_of(0.5004) == 501 and board.step_of(0.0) == 0
    board.request('b', 500, True, 'schedule')
    board.request('c', 700, False, 'service')
    assert board.due(499) is None
    assert board.due(500).target == 'b'
    board.done(500)
    assert board.due(800).target == 'c' and not board.due(800).bumpless


def test_refusals_say_why():
    board = Board(['a', 'b'], 'a', dt=1e-3)
    with pytest.raises(SwitchRefused, match="unknown controller 'z'"):
        board.request('z', 10, True, 'service')
    with pytest.raises(SwitchRefused, match='b is not ready'):
        board.request('b', 10, True, 'service')
    answered(board, 'b')
    board.fail('b')
    with pytest.raises(SwitchRefused, match='b has failed'):
        board.request('b', 10, True, 'parameter')
    assert board.answering('b') is FAILED and board.states['b'] is STANDBY   # it answers again
    assert board.answering('b') is None
    board.request('b', 10, True, 'parameter')
    board.miss('a')
    with pytest.raises(SwitchRefused, match='a is missing'):
        board.request('a', 10, True, 'parameter')


def test_a_failed_controller_loses_its_pending_requests():
    board = answered(Board(['a', 'b'], 'a', dt=1e-3), 'a', 'b')
    board.request('b', 10, True, 'schedule')
    dropped = board.fail('b')
    assert board.states['b'] is FAILED and [r.target for r in board.pending] == ['a']
    assert [(r.target, r.step) for r in dropped] == [('b', 10)]


def test_a_schedule_is_queued_before_anyone_answered():
    board = Board(['a', 'b'], 'a', dt=1e-3)
    board.schedule('b', 3000, True)
    assert [(r.target, r.source) for r in board.pending] == [('a', 'start'), ('b', 'schedule')]
    with pytest.raises(SwitchRefused, match='unknown controller'):
        board.schedule('x', 10, True)


def test_envelope_with_fraction_one_needs_consecutive_steps_outside():
    monitor = EnvelopeMonitor(1.0, 3, fraction=1.0)
    assert [monitor.update([v]) for v in (2.0, 2.0, 0.5, 2.0, 2.0)] == [None] * 5
    assert 'above the envelope 1 in 3 of the last 3 steps (peak 2)' in monitor.update([-2.0])
    assert EnvelopeMonitor(0.0, 3).update([1e9]) is None                      # off
    assert 'non-finite' in EnvelopeMonitor(1.0, 3).update([float('nan')])


def first_fault(monitor, samples):
    return next((k for k, v in enumerate(samples) if monitor.update([v])), None)


def test_envelope_catches_a_divergence_and_a_limit_cycle_but_not_a_reaching_transient():
    steps = 200
    # divergence: outside from the first step on, a fault after half the window
    assert first_fault(EnvelopeMonitor(1.0, steps), [1.0 + 0.01 * (k + 1) for k in range(1000)]) == steps // 2 - 1
    # a limit cycle of amplitude 2 about 0 (|s| > 1 two thirds of the time), period 40 steps
    cycle = [2.0 * math.sin(2 * math.pi * k / 40) for k in range(1000)]
    k = first_fault(EnvelopeMonitor(1.0, steps), cycle)
    assert k is not None and steps // 2 <= k <= steps
    # ... which consecutive counting never sees: |s| dips below the envelope every half period
    assert first_fault(EnvelopeMonitor(1.0, steps, fraction=1.0), cycle) is None
    # one of amplitude 1.2: outside 37 % of the time, below the 50 % asked
    assert first_fault(EnvelopeMonitor(1.0, steps), [1.2 * math.sin(2 * math.pi * k / 40) for k in range(1000)]) \
        is None
    # reaching from s = 10 with a time constant of 20 steps, then chattering at 0.1
    reaching = [max(10.0 * math.exp(-k / 20), 0.1 * (-1) ** k) for k in range(1000)]
    assert first_fault(EnvelopeMonitor(1.0, steps), reaching) is None


def test_schema_refuses_an_inconsistent_schedule():
    values = {**SUPERVISOR_SCHEMA.defaults(), 'controllers': ('a', 'b'), 'active_controller': 'a'}
    assert SUPERVISOR_SCHEMA.validate(values) == []
    assert SUPERVISOR_SCHEMA.validate({**values, 'schedule_times': (1.0,), 'schedule_controllers': ()})
    assert 'among controllers' in SUPERVISOR_SCHEMA.validate(
        {**values, 'schedule_times': (1.0,), 'schedule_controllers': ('x',)})[0]
    assert 'fallback_controller' in SUPERVISOR_SCHEMA.validate({**values, 'fallback_controller': 'x'})[0]
    assert SUPERVISOR_SCHEMA.validate({**values, 'active_controller': ''}) == []          # the first
    assert 'active_controller' in SUPERVISOR_SCHEMA.validate({**values, 'active_controller': 'x'})[0]


# -- the state machines ---------------------------------------------------------------------
def test_the_controller_transition_table_is_the_only_way_to_change_a_controllers_state():
    for old, new in itertools.product(ControllerState, repeat=2):
        board = Board(['a'], 'a', dt=1e-3)
        board.states['a'] = old
        if (old, new) in CONTROLLER_TRANSITIONS:
            board.set('a', new)
            assert board.states['a'] is new
        else:
            with pytest.raises(IllegalTransition, match=f'a: {old.value} -> {new.value}'):
                board.set('a', new)
            assert board.states['a'] is old
    # in particular: nobody takes over without answering, a failed or missing one answers first
    assert (UNCONFIGURED, ACTIVE) not in CONTROLLER_TRANSITIONS
    assert (MISSING, ACTIVE) not in CONTROLLER_TRANSITIONS and (FAILED, ACTIVE) not in CONTROLLER_TRANSITIONS


def reachable(table, start):
    seen, todo = {start}, [start]
    while todo:
        state = todo.pop()
        for old, new in table:
            if old is state and new not in seen:
                seen.add(new)
                todo.append(new)
    return seen


def test_every_state_is_reachable_and_every_run_can_end():
    assert reachable(CONTROLLER_TRANSITIONS, UNCONFIGURED) == set(ControllerState)
    assert reachable(RUN_TRANSITIONS, STARTING) == set(RunState)
    for state in RunState:
        exits = {new for old, new in RUN_TRANSITIONS if old is state}
        if state in (FINISHED, FAULTED):
            assert not exits, f'{state} is final'
        else:
            assert FINISHED in reachable(RUN_TRANSITIONS, state), state


def test_the_run_transition_table_is_the_only_way_to_change_the_runs_state():
    for old, new in itertools.product(RunState, repeat=2):
        run = Run(0.0)
        run.state = old
        if (old, new) in RUN_TRANSITIONS:
            run.to(new, 1.0)
            assert run.state is new and run.since == 1.0
        else:
            with pytest.raises(IllegalTransition, match=f'run: {old.value} -> {new.value}'):
                run.to(new, 1.0)
            assert run.state is old and run.since == 0.0
    # the first command is forwarded only after an activation: STARTING never jumps to RUNNING
    assert (STARTING, RUNNING) not in RUN_TRANSITIONS and (STARTING, HANDING_OVER) not in RUN_TRANSITIONS


def test_a_handover_is_recognised_by_identity_and_a_retry_keeps_the_run_activating():
    run = Run(0.0)
    first = Handover(Request('a', 0, False, 'start'), state='state 0')
    run.to(ACTIVATING, 1.0, first)
    again = first.again()
    run.retry(again, 2.0)
    assert run.state is ACTIVATING and run.since == 2.0 and again.attempt == 2
    assert run.current(again) and not run.current(first), 'an answer to the first attempt is stale'
    run.to(HANDING_OVER, 3.0, again)
    with pytest.raises(IllegalTransition):
        run.retry(again.again(), 4.0)
    run.to(RUNNING, 4.0)
    assert run.handover is None and not run.ended
    run.to(FINISHED, 5.0)
    assert run.ended


def test_a_refused_switch_leaves_the_run_where_it_stands():
    assert Run.settled(started=False, active='') is STARTING     # the next controller is tried
    assert Run.settled(started=True, active='a') is RUNNING      # a goes on
    assert Run.settled(started=True, active='') is HALTED        # after a fault, nobody in charge


# -- the start ----------------------------------------------------------------------------
def test_the_run_starts_with_the_first_controller_else_the_fallback_else_the_first_ready():
    board = Board(['khan', 'pid', 'st'], 'khan', dt=1e-3)
    assert board.start_candidate('pid') is None, 'nobody has answered yet'
    answered(board, 'st')
    assert board.start_candidate('pid') == 'st' and board.start_candidate('') == 'st'
    answered(board, 'pid')
    assert board.start_candidate('pid') == 'pid', 'the fallback before the order of controllers'
    assert board.start_candidate('') == 'pid', 'without a fallback: the first ready in controllers order'
    answered(board, 'khan')
    assert board.start_candidate('st') == 'khan', 'the first controller when it is ready'
    assert board.start_candidate('st', exclude={'khan'}) == 'st'


def test_a_controller_missing_at_the_start_is_not_waited_for_and_the_next_one_starts():
    board = Board(['khan', 'pid', 'st'], 'khan', dt=1e-3)
    answered(board, 'pid')
    assert board.awaited(lockstep=True) == ['khan', 'pid', 'st'], 'unconfigured ones are waited for'
    assert board.unanswered_at_start() == ['khan', 'st']
    # command_timeout has passed
    dropped = [r for name in board.unanswered_at_start() for r in board.miss(name)]
    assert [(r.target, r.source) for r in dropped] == [('khan', 'start')]
    assert board.states == {'khan': MISSING, 'pid': STANDBY, 'st': MISSING}
    assert board.awaited(lockstep=True) == ['pid'] and board.awaited(lockstep=False) == []
    assert board.due(0) is None and board.start_candidate('') == 'pid'
    board.request('pid', 0, False, 'fault')
    run = Run(0.0)
    run.to(ACTIVATING, 1.0, Handover(board.due(0), state='state 0'))
    board.done(0)
    assert board.switched('pid') == ''
    run.to(HANDING_OVER, 1.1)
    run.to(RUNNING, 1.1)
    # khan comes up late: standby, so it can be switched to; st stays missing
    assert board.answering('khan') is MISSING and board.states['khan'] is STANDBY
    board.request('khan', 500, True, 'service')
    assert board.active == 'pid' and board.awaited(lockstep=True) == ['khan']


def test_without_endpoints_a_controller_is_missing_after_command_timeout_with_them_after_start_timeout():
    from hosm_ros.supervision import DISCOVERY_GRACE
    board = answered(Board(['khan', 'pid', 'st'], 'khan', dt=1e-3), 'st')
    up = {'khan', 'st'}.__contains__          # khan's process is there (waiting for its observers, or stopped)
    assert board.missing_at_start(0.5, up, command_timeout=1.0, start_timeout=30.0) == []
    assert board.missing_at_start(1.5, up, command_timeout=1.0, start_timeout=30.0) == [], \
        'endpoints may not be discovered yet: at least DISCOVERY_GRACE'
    assert board.missing_at_start(DISCOVERY_GRACE + 0.5, up, command_timeout=1.0, start_timeout=30.0) == ['pid']
    assert board.missing_at_start(29.0, up, command_timeout=1.0, start_timeout=30.0) == ['pid']
    assert board.missing_at_start(31.0, up, command_timeout=1.0, start_timeout=30.0) == ['khan', 'pid']
    assert board.missing_at_start(1e6, up, command_timeout=1.0, start_timeout=0.0) == ['pid'], '0: for ever'
    assert board.missing_at_start(3.0, up, command_timeout=5.0, start_timeout=2.0) == [], \
        'never sooner than command_timeout'


def test_a_stall_fails_the_active_controller_and_in_lockstep_the_silent_standby_ones():
    board = answered(Board(['a', 'b', 'c', 'd'], 'a', dt=1e-3), 'a', 'b', 'c', 'd')
    board.switched('a')
    board.fail('d')
    assert board.overdue(['a', 'b', 'd'], lockstep=True) == ['a', 'b'], 'a failed one is not failed again'
    assert board.overdue(['a', 'b', 'd'], lockstep=False) == ['a'], 'in realtime a standby may lag'
    assert board.overdue(['b', 'c'], lockstep=False) == []
    fresh = Board(['a', 'b'], 'a', dt=1e-3)
    assert fresh.overdue(['a', 'b'], lockstep=True) == [], 'unconfigured ones are missing, not failed'
    assert board.active == 'a'
    board.fail('a')
    assert board.active == '', 'a failed controller is not in charge'


# -- run ids ----------------------------------------------------------------------------
def test_the_supervisor_adopts_the_run_of_the_first_plant_at_step_0_and_reports_others_once():
    runs = RunMembership('')
    assert runs.controller_message('r1', '/khan/command') is Verdict.UNDECIDED and runs.report == ''
    assert runs.plant_state('r0', 7, '/plant/state') is Verdict.FOREIGN, 'a plant past step 0 is driven already'
    assert 'already at step 7' in runs.report and 'ROS_DOMAIN_ID' in runs.report
    assert runs.plant_state('r1', 0, '/plant/state') is Verdict.OURS and runs.run_id == 'r1'
    assert runs.plant_state('r1', 5, '/plant/state') is Verdict.OURS
    assert runs.controller_message('r1', '/khan/command') is Verdict.OURS
    assert runs.plant_state('r2', 0, '/plant/state') is Verdict.FOREIGN, 'adopted once only'
    assert runs.report == ('a plant of another run (id r2) publishes on /plant/state: ignored (this supervisor '
                           'follows run r1); give each run its own ROS_DOMAIN_ID')
    assert runs.controller_message('r2', '/khan/command') is Verdict.FOREIGN and runs.report == '', \
        'once per foreign run'
    assert runs.controller_message('r3', '/pid/status') is Verdict.FOREIGN
    assert 'a controller of another run (id r3) publishes on /pid/status: ignored' in runs.report
    assert runs.controller_message('', '/pid/status') is Verdict.FOREIGN and '(id (none))' in runs.report
    assert runs.ignored == 5


def test_nodes_that_stamp_no_run_id_are_one_run_and_a_given_run_id_is_never_replaced():
    unstamped = RunMembership('')
    assert unstamped.plant_state('', 0, '/plant/state') is Verdict.OURS and unstamped.known
    assert unstamped.controller_message('', '/khan/command') is Verdict.OURS
    assert unstamped.controller_message('x', '/khan/command') is Verdict.FOREIGN
    given = RunMembership('mine')
    assert given.controller_message('mine', '/khan/command') is Verdict.OURS, 'known from the start'
    assert given.plant_state('theirs', 0, '/plant/state') is Verdict.FOREIGN and given.run_id == 'mine'


def test_schema_has_the_start_timeout_and_a_read_only_run_id():
    assert SUPERVISOR_SCHEMA.specs['start_timeout'].default == 30.0
    assert SUPERVISOR_SCHEMA.specs['run_id'].read_only and SUPERVISOR_SCHEMA.specs['run_id'].default == ''
    values = {**SUPERVISOR_SCHEMA.defaults(), 'controllers': ('a',)}
    assert 'start_timeout must be >= 0' in SUPERVISOR_SCHEMA.validate({**values, 'start_timeout': -1.0})[0]


# -- joining and leaving ------------------------------------------------------------------
def running_board(*names, active='a'):
    """A board whose run has started with ``active`` in charge, every other one standby."""
    board = answered(Board(list(names), active, dt=1e-3), *names)
    board.done(0)
    board.switched(active)
    return board


def test_a_joiner_is_unconfigured_and_not_waited_for_until_it_answers_a_state():
    board = running_board('a', 'b')
    joined, left = board.change(['a', 'b', 'c'])
    assert joined == ['c'] and left == {} and board.states['c'] is UNCONFIGURED
    assert board.awaited(lockstep=True) == ['b'], 'a joiner that has not answered cannot stall the run'
    assert board.unanswered_at_start() == [], 'nor is it ever declared missing'
    assert board.missing_at_start(1e6, lambda name: False, command_timeout=1.0, start_timeout=30.0) == []
    assert board.overdue(['b', 'c'], lockstep=True) == ['b'], 'nor failed for not answering'
    with pytest.raises(SwitchRefused, match='c is not ready'):
        board.request('c', 10, True, 'parameter')
    assert board.answering('c') is UNCONFIGURED and board.states['c'] is STANDBY and not board.joining
    assert board.awaited(lockstep=True) == ['b', 'c'], 'once it has answered it counts like the others'
    board.request('c', 10, True, 'parameter')
    board.done(10)
    assert board.switched('c') == 'a' and board.active == 'c'
    with pytest.raises(ValueError, match='supervised already'):
        board.join('a')


def test_leave_rules_cover_every_state_and_keep_only_the_active_one():
    assert set(LEAVE_RULES) == set(ControllerState)
    assert [s for s, reason in LEAVE_RULES.items() if reason] == [ACTIVE]
    for state in ControllerState:
        board = running_board('a', 'b', 'x', active='b')
        board.states['b'], board.states['x'] = STANDBY, state      # x in each state (b standby beside it)
        reason = board.leave_refusal('x', fallback='')
        assert (reason is None) is (state is not ACTIVE), (state, reason)
    assert running_board('a', 'b').leave_refusal('a', '') == \
        'a cannot leave: it is the active controller: switch to another one first'


def test_a_standby_missing_failed_or_unconfigured_controller_leaves_and_is_waited_for_no_more():
    board = running_board('a', 'b', 'c', 'd')
    board.fail('c')
    board.change(['a', 'b', 'c', 'd', 'e'])
    assert board.awaited(lockstep=True) == ['b', 'd']
    joined, left = board.change(['a', 'd'])
    assert joined == [] and left == {'b': STANDBY, 'c': FAILED, 'e': UNCONFIGURED}
    assert list(board.states) == ['a', 'd'] and board.awaited(lockstep=True) == ['d'] and not board.joining
    assert board.leave_refusal('b', '') == 'b is not supervised (controllers: a, d)'
    board.change(['d', 'a'])
    assert list(board.states) == ['d', 'a'], 'the board follows the order of controllers'


def test_removing_the_active_the_fallback_a_switch_target_or_every_controller_is_refused_with_the_reason():
    board = running_board('a', 'b', 'c', 'd')
    assert board.change_refusals(['b', 'c', 'd'], fallback='b') == [
        'a cannot leave: it is the active controller: switch to another one first']
    assert board.change_refusals(['a', 'c', 'd'], fallback='b') == [
        'b cannot leave: it is the fallback_controller: choose another fallback first']
    assert board.change_refusals(['a', 'b', 'd'], fallback='b', switching={'c', 'a'}) == [
        'c cannot leave: a switch to or from it is under way: remove it once the switch is done']
    board.request('d', 700, True, 'service')
    assert board.change_refusals(['a', 'b', 'c'], fallback='b') == [
        'd cannot leave: a switch to it is due at step 700 (service): remove it once that is done']
    assert board.change_refusals([], fallback='') == [
        'controllers cannot be empty: one controller at least stays supervised']
    assert len(board.change_refusals(['c'], fallback='b')) == 3, 'each reason is given'
    assert board.change_refusals(['a', 'b', 'c', 'd', 'e'], fallback='b') == [], 'joining is always allowed'
    before = dict(board.states)
    with pytest.raises(SwitchRefused, match='active controller'):
        board.leave('a')
    assert board.states == before, 'a refused leave changes nothing'


def test_before_the_start_the_controller_to_start_with_stays_and_a_joiner_may_start_the_run():
    board = Board(['a', 'b'], 'a', dt=1e-3)
    assert board.change_refusals(['b'], fallback='') == [
        'a cannot leave: the run starts with it: remove it once that is done']
    board.change(['a', 'b', 'c'])
    assert board.awaited(lockstep=True) == ['a', 'b'], 'the start waits for the first ones, not the joiner'
    board.answering('c')
    assert board.start_candidate('') == 'c', 'a joiner that answered is a candidate like any other'


def test_schema_takes_a_live_list_of_controllers_each_named_once():
    spec = SUPERVISOR_SCHEMA.specs['controllers']
    assert not spec.read_only and 'joins' in spec.doc
    values = {**SUPERVISOR_SCHEMA.defaults(), 'controllers': ('a', 'b', 'a')}
    assert 'controllers names each controller once' in SUPERVISOR_SCHEMA.validate(values)[0]
    for bad in ('', '2nd', 'smc ctl', 'ns/smc', 'smc-2'):
        (reason,) = SUPERVISOR_SCHEMA.validate({**values, 'controllers': ('a', bad)})
        assert 'controllers are node names' in reason, bad
    assert SUPERVISOR_SCHEMA.validate({**values, 'controllers': ('khan', 'super_twisting_2', '_x')}) == []
