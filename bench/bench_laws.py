"""Per-step cost of every control law, no ROS: the law alone and the whole controller step.

Each law is stepped on an alternating sliding variable (and its derivative, for laws that need
one) with its default gains; the controller step adds the reference, the surface expression,
the output stage and, for laws that need ds/dt, Levant's differentiator (a law that serves
every channel of a plant together is measured on its scenario's controller). Prints microseconds
per step (best of 5 repeats) and the ratio to Khan's law alone, the baseline measured in the
same run. Usage: python bench/bench_laws.py
"""

from __future__ import annotations

import sys
import timeit

from hosm_ros import offline
from hosm_ros import scenario as scenario_mod
from hosm_ros.control import LAWS, Controller

N = 20000
#: Laws that serve every channel of one plant together (the mean value engine's three): their
#: controller step is measured on the scenario they come from, at the plant's first outputs.
SCENARIO_OF = {'mvem_dsm': 'mvem_dsm_tracking'}


def per_step(stmt, number: int = N) -> float:
    return min(timeit.repeat(stmt, number=number, repeat=5)) / number * 1e6


def law_cost(name: str) -> float:
    law = LAWS[name](dt=1e-3)
    ys = [0.3, -0.2, 0.1, -0.05] * (N // 4)
    it = iter(ys * 6)
    return per_step(lambda: law.step(next(it), 0.1))


def scenario_controller_cost(scenario: str) -> float:
    folder = offline.params_dir()
    sim, c, _ = offline.build(scenario_mod.load(scenario_mod.find(scenario, folder), folder))
    y, names = sim.measure(), sim.model.output_names
    return per_step(lambda: c.step(0.5, y, names))


def controller_cost(name: str) -> float:
    if name in SCENARIO_OF:
        return scenario_controller_cost(SCENARIO_OF[name])
    c = Controller(name, {'tracked_outputs': ['y'], 'surfaces': ['e'], 'surface_derivatives': ['dy']})
    names = ('y', 'dy')
    ys = [[0.3, 0.1], [-0.2, -0.1]] * (N // 2)
    it = iter(ys * 6)
    return per_step(lambda: c.step(0.5, next(it), names))


def main() -> int:
    rows = {name: (law_cost(name), controller_cost(name)) for name in LAWS}
    base = rows['khan'][0]
    print(f'{"law":<16}{"law us":>9}{"ratio":>8}{"controller us":>15}{"ratio":>8}')
    for name, (law, ctrl) in rows.items():
        print(f'{name:<16}{law:>9.2f}{law / base:>8.1f}{ctrl:>15.2f}{ctrl / base:>8.1f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
