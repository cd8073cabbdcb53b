"""The offline driver against python-control on one loop, and 1,000 runs of it (issue 14).

The loop: the identified DC motor (Khan 2003, eq. 7.1) under Khan's law with the
``motor_position`` scenario's gains, surface and position steps, for 5 s at 10 kHz (dt = 0.1 ms,
one RK4 step a period: the rate and integrator of issue 14's table, a choice of the bench, not
the scenario's 1 kHz).

1. **One run.** ``hosm_ros.offline.simulate`` on the scenario with the 10 kHz overrides, and the
   same loop in python-control (``control`` 0.10, pinned in bench/requirements.txt): the plant
   as a continuous ``nlsys`` built from the suite's own model (its ``f`` and ``limit_input``),
   sampled by one RK4 step of that ``nlsys``'s update function a period (python-control
   interconnects systems of one time base only, so a sampled law needs a sampled plant), the
   law as a discrete-time ``nlsys`` (state ``u2``, inputs ``theta``, ``omega`` and the
   reference), both joined by ``interconnect`` and run by ``input_output_response``; and the
   same functions as one discrete-time ``nlsys`` (python-control's faster form: no
   interconnection to resolve at each step); the ratio is against the faster. The law is
   written out here as a python-control user writes it (eq. 5.30, explicit Euler, as
   ``hosm_ros.control.khan`` documents); it is the benchmark's counterpart, not a form the
   suite uses. Accuracy: both against the same loop with the plant discretised exactly
   (``sample_system``, zero-order hold; the law is sampled, so that is the exact loop), as the
   largest position difference over the run and the final one; the runs are equally accurate
   when both differences are at RK4's level (the plant's h |lambda_max| = 0.014).
2. **1,000 runs.** The same loop with the plant's five identified constants drawn uniformly
   within +-10 % of eq. 7.1 (a spread chosen to stay near the thesis's identification; seeded,
   so every bench run draws the same), as ``hosm sweep`` runs them: in chunks of
   ``hosm_ros.sweep.runner.CHUNK`` runs (one ``simulate_batch`` each, figures of merit
   included) on 2 local processes; and, as the baseline of issue 14's table, one ``simulate`` per draw on 2
   processes, measured over ``--baseline-runs`` draws and scaled to 1,000.

Every figure is measured in the same run and printed with the load average (the machine's
other work slows both sides). Usage: python bench/bench_sweep.py [--baseline-runs 20]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from hosm_ros import offline
from hosm_ros.sweep import runner
from plant_sim.motor import DCMotor, MotorParams

SCENARIO = 'motor_position'
DT = 1e-4          # [s] 10 kHz (issue 14's table)
DURATION = 5.0     # [s]
RUNS = 1000
#: The bench's rate on the scenario's nodes (plant: one RK4 step a period), and its duration
#: (the plant's ``duration`` is what a sweep's run lasts: without it a run lasts the scenario's 6 s).
RATE = {'motor_plant': {'dt': DT, 'substeps': 1, 'integrator': 'rk4', 'duration': DURATION}, 'controller': {'dt': DT}}
#: The identified constants of eq. 7.1 varied over the 1,000 runs, and their spread.
VARIED = ('a22', 'a23', 'a32', 'a33', 'b3')
SPREAD = 0.10
SEED = 14


def scenario_loop() -> tuple[dict, tuple[np.ndarray, np.ndarray]]:
    """The scenario's controller parameters and reference schedule (times, values)."""
    scn = offline.load(SCENARIO, overrides=RATE)
    ctrl = {**scn.controllers[0].file_parameters(), **scn.controllers[0].parameters}
    return ctrl, (np.asarray(ctrl['reference_times'], float), np.asarray(ctrl['reference_values'], float))


def reference(t: np.ndarray, times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The piecewise-constant reference at each sample (the last switching time at or before t)."""
    i = np.searchsorted(times, t + 1e-9 * DT, side='right') - 1
    return np.where(i >= 0, values[np.maximum(i, 0)], 0.0)


#: The python-control forms of the loop: two systems joined by ``interconnect`` (the plant
#: sampled by RK4), the same as one discrete-time system (python-control's fastest form: no
#: interconnection to resolve each step), and the exact reference (the ZOH-sampled plant).
FORMS = ('interconnect', 'one system', 'exact')


def python_control_loop(form: str = 'interconnect'):
    """The motor + Khan loop as python-control systems in one of ``FORMS``."""
    import control as ct

    ctrl, _ = scenario_loop()
    u0, lam, k, w = (float(ctrl[n][0]) for n in ('u0', 'lam', 'k', 'W'))
    s1 = 5.0   # the scenario's surface 5*e + omega
    model = DCMotor(MotorParams())
    zero_d = model.zero_disturbance()
    plant_ct = ct.nlsys(lambda t, x, u, p: model.f(t, x, model.limit_input(u), zero_d),
                        lambda t, x, u, p: x[:2], states=3, inputs=['v'], outputs=['theta', 'omega'],
                        name='motor')
    f = plant_ct.updfcn

    def rk4(t, x, u, p):
        k1 = f(t, x, u, p)
        k2 = f(t + DT / 2, x + DT / 2 * k1, u, p)
        k3 = f(t + DT / 2, x + DT / 2 * k2, u, p)
        k4 = f(t + DT, x + DT * k3, u, p)
        return x + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def law_output(t, u2, y, p):
        return np.array([-lam * np.sign(s1 * (y[0] - y[2]) + y[1]) + u2[0]])

    def law_update(t, u2, y, p):
        sign_s = np.sign(s1 * (y[0] - y[2]) + y[1])
        u = -lam * sign_s + u2[0]
        return u2 + DT * (-k * u if abs(u) > u0 else -w * sign_s)

    if form == 'one system':
        def update(t, x, r, p):
            y = np.array([x[0], x[1], r[0]])
            return np.concatenate([rk4(t, x[:3], law_output(t, x[3:], y, p), p), law_update(t, x[3:], y, p)])

        return ct.nlsys(update, lambda t, x, r, p: np.array([x[0], law_output(t, x[3:], [x[0], x[1], r[0]], p)[0]]),
                        states=4, inputs=['r'], outputs=['theta', 'v'], dt=DT, name='loop')
    if form == 'exact':
        a, b = model.params.matrices()
        lin = ct.ss(a, b[:, None], np.eye(3)[:2], np.zeros((2, 1)), inputs=['v'], outputs=['theta', 'omega'])
        plant = ct.sample_system(lin, DT, 'zoh', name='motor')
    else:
        plant = ct.nlsys(rk4, plant_ct.outfcn, states=3, inputs=['v'], outputs=['theta', 'omega'],
                         dt=DT, name='motor')
    law = ct.nlsys(law_update, law_output, states=['u2'], inputs=['theta', 'omega', 'r'], outputs=['v'],
                   dt=DT, name='khan')
    return ct.interconnect([plant, law], inplist=['r'], inputs=['r'], outlist=['motor.theta', 'khan.v'],
                           outputs=['theta', 'v'], dt=DT)


def run_python_control(form: str = 'interconnect') -> tuple[float, np.ndarray]:
    """Wall time of python-control's run (building excluded) and its theta samples."""
    import control as ct

    loop = python_control_loop(form)
    _, (times, values) = scenario_loop()
    t = np.arange(round(DURATION / DT) + 1) * DT
    start = time.perf_counter()
    resp = ct.input_output_response(loop, t, reference(t, times, values), X0=np.zeros(4))
    return time.perf_counter() - start, np.asarray(resp.outputs[0])[:-1]


def at_rate(plant_values: dict | None = None) -> dict:
    """The bench's overrides: its rate, and ``plant_values`` on the motor's node."""
    return {**RATE, 'motor_plant': {**RATE['motor_plant'], **(plant_values or {})}}


def run_offline(plant_values: dict | None = None) -> tuple[float, np.ndarray]:
    start = time.perf_counter()
    run = offline.simulate(SCENARIO, duration=DURATION, overrides=at_rate(plant_values))
    return time.perf_counter() - start, run.output('theta')


def draws() -> list[dict]:
    """The 1,000 draws of the motor's values: each of ``VARIED`` within +-SPREAD of eq. 7.1, seeded."""
    rng = np.random.default_rng(SEED)
    nominal = MotorParams()
    scale = rng.uniform(1 - SPREAD, 1 + SPREAD, size=(RUNS, len(VARIED)))
    return [{name: float(getattr(nominal, name) * c) for name, c in zip(VARIED, row)} for row in scale]


def _one(plant_values: dict) -> float:
    return run_offline(plant_values)[0]


def load_average() -> str:
    return ' '.join(f'{v:.2f}' for v in os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--baseline-runs', type=int, default=20,
                        help='draws run one simulate each on 2 processes, scaled to 1,000 (default 20)')
    args = parser.parse_args(argv)
    print(f'motor + Khan, {DURATION:g} s at {1 / DT / 1e3:g} kHz, RK4; load average {load_average()}')

    t_exact, theta_exact = run_python_control('exact')
    rows = [('hosm_ros.offline.simulate', *run_offline())]
    rows += [(f'python-control, {form}', *run_python_control(form)) for form in FORMS[:2]]
    print(f'{"single run":<44}{"wall s":>9}{"max |d theta| V":>18}{"final |d theta| V":>20}')
    for label, wall, theta in rows:
        steps = min(len(theta_exact), len(theta))
        err = np.abs(theta[:steps] - theta_exact[:steps])
        print(f'{label:<44}{wall:>9.3f}{err.max():>18.2e}{err[-1]:>20.2e}')
    print(f'(accuracy against the exact ZOH-sampled loop, run by python-control in {t_exact:.3f} s)')
    fastest = min(wall for _, wall, _ in rows[1:])
    print(f'python-control (its faster form) / simulate: {fastest / rows[0][1]:.2f}x  (issue 14 asks >= 20x)')

    runs = draws()
    print(f'\n{RUNS} runs, {", ".join(VARIED)} within +-{SPREAD:.0%} of eq. 7.1; load average {load_average()}')
    work = [runner.Chunk(SCENARIO, None, RATE, tuple((i, at_rate(r)) for i, r in enumerate(part, j)))
            for j in range(0, RUNS, runner.CHUNK) for part in [runs[j:j + runner.CHUNK]]]
    start = time.perf_counter()
    rows = runner.run_local(work, workers=2)
    batch_time = time.perf_counter() - start
    done = sum(row['end_reason'] == 'duration' for row in rows)
    print(f'{"hosm sweep (batches of " + str(runner.CHUNK) + ", 2 processes)":<44}{batch_time:>9.2f} s  '
          f'({done}/{RUNS} ran the whole 5 s, {sum(row["converged"] for row in rows)} converged; '
          f'issue 14 asks < 10 s)')
    n = max(2, args.baseline_runs)
    start = time.perf_counter()
    with ProcessPoolExecutor(2) as pool:
        list(pool.map(_one, runs[:n]))
    per_draw = (time.perf_counter() - start) * RUNS / n
    print(f'{"one simulate per draw, 2 processes":<44}{per_draw:>9.1f} s  (measured over {n} draws, scaled)')
    print(f'per-draw runs / batch: {per_draw / batch_time:.1f}x')
    print(f'load average {load_average()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
