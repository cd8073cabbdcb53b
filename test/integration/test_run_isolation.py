"""Nodes started by hand: a run is driven only by its own nodes, observers never hold the loop,
and a lockstep run whose commands stop coming ends by itself with the reason."""

from __future__ import annotations

import signal

import pytest

from conftest import assert_clean_exit, executable

pytestmark = pytest.mark.ros

STEPS = 1500   # 1.5 s of sim time at 1 ms


def plant_args(*extra: str) -> list[str]:
    """A motor plant that waits for its controller and the test's probe before step 0 (by name
    too: the other run's controller listening must not stand in for the probe)."""
    return [executable('motor_plant'), '--ros-args', '-p', f'duration:={STEPS * 1e-3:g}',
            '-p', 'required_subscribers:=2', '-p', 'required_readers:=[controller, probe]', *extra]


def controller_args(reference: float, *extra: str) -> list[str]:
    return [executable('controller'), '--ros-args', '-p', 'use_sim_time:=true',
            '-p', f'reference:=[{reference}]', '-p', 'u0:=[0.21]', '-p', 'lam:=[0.294]', '-p', 'k:=[0.41]',
            '-p', 'W:=[0.1]', '-p', 'surfaces:=["5*e + omega"]', *extra]


def trajectory(states) -> dict[int, tuple]:
    """State and applied input at every step received (a state published again counts once)."""
    return {m.step: (tuple(m.state), tuple(m.input)) for m in states}


def same_as_alone(run: dict[int, tuple], alone: dict[int, tuple]) -> None:
    """Every step of ``run`` is the step of the run alone: a foreign command at any step would
    change every state after it. (The probe may miss messages on a loaded machine, so steps it
    did not get are not compared; it must have most of them, up to near the end.)"""
    common = sorted(set(run) & set(alone))
    assert len(common) > 0.5 * STEPS and common[-1] >= 0.9 * STEPS, f'{len(common)} steps compared'
    differ = [k for k in common if run[k] != alone[k]]
    assert not differ, f'run A left its solo trajectory from step {differ[0]}'


def by_run(states) -> dict[str, list]:
    runs: dict[str, list] = {}
    for msg in states:
        runs.setdefault(msg.run_id, []).append(msg)
    return runs


def finished(states, run_id: str | None = None) -> bool:
    return any(m.final and (run_id is None or m.run_id == run_id) for m in states)


def test_a_second_run_by_hand_on_the_same_topics_never_drives_the_first(spawn, probe):
    """Two by-hand runs, same names, same domain: each plant is driven by its own controller
    only, run A records what it records alone, and the plants and controllers say so loudly."""
    from hosm_msgs.msg import PlantState
    states = probe.collect(PlantState, '/plant/state')
    solo = [spawn(plant_args(), 'solo_plant'), spawn(controller_args(2.0), 'solo_controller')]
    probe.spin_until(lambda: finished(states), 60, 'the solo run to end')
    assert_clean_exit(solo[0], solo[0].wait())   # a plant ends by itself at its duration
    assert_clean_exit(solo[1], solo[1].stop())
    alone = trajectory([m for m in states if m.step < STEPS])
    states.clear()

    endless = ('-p', 'duration:=0.0')   # both runs go on until the checks are done
    a = [spawn(plant_args(*endless), 'plant_a'), spawn(controller_args(2.0), 'controller_a')]
    probe.spin_until(lambda: any(m.step >= 200 for m in states), 60, 'run A to be under way')
    (run_a,) = by_run(states)
    b = [spawn(plant_args(*endless), 'plant_b'), spawn(controller_args(-2.0), 'controller_b')]
    logs = {proc.name: proc for proc in a + b}

    def both_ran_and_said_so() -> bool:
        runs = by_run(states)
        return (len(runs) == 2 and all(max(m.step for m in msgs) >= STEPS for msgs in runs.values())
                and all('another plant publishes on /plant/state' in logs[p].stderr for p in ('plant_a', 'plant_b'))
                and 'of another run' in logs['controller_a'].stderr)
    probe.spin_until(both_ran_and_said_so, 90, 'both runs to pass step 1500 and report each other')
    for proc in b + a:
        assert_clean_exit(proc, proc.stop())
    runs = by_run(states)
    same_as_alone(trajectory([m for m in runs[run_a] if m.step < STEPS]), alone)
    (run_b,) = set(runs) - {run_a}
    late_b = [m for m in runs[run_b] if m.step >= STEPS - 100]      # settled at the reference from then on
    assert late_b and max(abs(m.output[0] + 2.0) for m in late_b) < 0.05, 'run B tracked its own reference'
    assert 'of another run' in logs['plant_a'].stderr + logs['plant_b'].stderr, 'a foreign command was refused'


def test_a_lockstep_run_whose_commands_stop_ends_with_the_reason(spawn, probe):
    from hosm_msgs.msg import PlantState
    states = probe.collect(PlantState, '/plant/state')
    plant = spawn(plant_args('-p', 'stall_timeout:=2.0'), 'plant')
    controller = spawn(controller_args(2.0), 'controller')
    probe.spin_until(lambda: any(m.step >= 100 for m in states), 60, 'the loop to run')
    controller.send(signal.SIGSTOP)   # alive for DDS, silent: the plant waits in vain
    try:
        code = plant.wait(timeout=30)
    finally:
        controller.send(signal.SIGCONT)
    assert code == 3, plant.stderr[-2000:]
    assert 'stalled: no command for step' in plant.stderr
    probe.spin_until(lambda: finished(states), 10, 'the final state')
    last = max(states, key=lambda m: (m.step, m.final))
    assert last.final and last.step < STEPS, 'the state it stalled at, marked final'
    assert_clean_exit(controller, controller.stop())


def test_an_observer_that_leaves_mid_run_does_not_hold_the_loop(spawn, probe, tmp_path):
    """The plant and controller wait for the recorder at the start, then never again."""
    from hosm_msgs.msg import PlantState
    states = probe.collect(PlantState, '/plant/state')
    # plant/state: controller, recorder, probe; plant/command: plant and recorder
    plant = spawn(plant_args('-p', 'required_subscribers:=3'), 'plant')
    controller = spawn(controller_args(2.0, '-p', 'required_subscribers:=2'), 'controller')
    recorder = spawn([executable('recorder'), '--ros-args', '-p', f'output:={tmp_path / "bag"}'], 'recorder')
    probe.spin_until(lambda: any(m.step >= 300 for m in states), 60, 'the recorded run to be under way')
    assert_clean_exit(recorder, recorder.stop())
    probe.spin_until(lambda: finished(states), 60, 'the run to end without its recorder')
    assert max(m.step for m in states) == STEPS
    assert_clean_exit(plant, plant.wait())
    assert_clean_exit(controller, controller.stop())


def test_a_subscriber_that_never_comes_delays_the_start_only_up_to_start_timeout(spawn, probe):
    from hosm_msgs.msg import PlantState
    states = probe.collect(PlantState, '/plant/state')
    plant = spawn(plant_args('-p', 'required_subscribers:=5', '-p', 'start_timeout:=2.0'), 'plant')
    controller = spawn(controller_args(2.0), 'controller')
    probe.spin_until(lambda: finished(states), 60, 'the run to start without the missing subscribers and end')
    assert max(m.step for m in states) == STEPS
    assert_clean_exit(plant, plant.wait())
    assert 'starting anyway' in plant.stderr
    assert_clean_exit(controller, controller.stop())
