"""A sampled plant: a model, a fixed-step integrator, a zero-order hold and measurement noise."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from plant_sim.integrators import INTEGRATORS
from plant_sim.model import FloatArray, Model, ModelError
from plant_sim.schema import Constraint, param


@dataclass(frozen=True)
class SimulationSettings:
    """How a plant is sampled and integrated; the same for every model."""

    dt: float = param(1e-3, unit='s', doc='control period Ts (one plant step)', min=0.0,
                      min_exclusive=True, read_only=True)
    substeps: int = param(2, doc='integrator sub-steps per control period', min=1, max=10000)
    integrator: str = param('rk4', doc='fixed-step integrator', choices=tuple(INTEGRATORS))
    noise_std: tuple[float, ...] = param([], unit='output units',
                                         doc='measurement noise std per output (empty: none)', min=0.0)
    seed: int = param(0, doc='seed of the measurement noise', min=0, read_only=True)

    CONSTRAINTS = (Constraint('dt / substeps >= 1e-9 s', lambda p: p['dt'] / p['substeps'] >= 1e-9),)


class Simulation:
    """Steps ``model`` by one control period at a time with the input held constant.

    ``k`` counts steps, ``t = k dt`` is simulation time. ``measure()`` returns the outputs of
    the current state with noise drawn once per step from a generator seeded with ``seed``,
    so two runs with the same settings give the same measurements.
    """

    def __init__(self, model: Model, settings: SimulationSettings | None = None,
                 x0: Sequence[float] | None = None):
        self.model = model
        self.settings = settings or SimulationSettings()
        self._rng = np.random.default_rng(self.settings.seed)
        self.k = 0
        self.x = np.array(model.initial_state() if x0 is None else x0, dtype=float)
        if self.x.shape != (len(model.state_names),):
            msg = f'{model.name}: x0 needs {len(model.state_names)} entries {model.state_names}'
            raise ModelError(msg)
        self.u = np.zeros(len(model.input_names))
        self.d = model.zero_disturbance()
        self._y = self._measure()

    @property
    def t(self) -> float:
        return self.k * self.settings.dt

    def configure(self, settings: SimulationSettings) -> None:
        """Change sub-steps, integrator or noise level between steps (dt and seed are fixed)."""
        self.settings = settings

    def step(self, u: Sequence[float] | FloatArray, d: Sequence[float] | FloatArray | None = None) -> None:
        """Hold ``u`` (clipped to the limits) and disturbances ``d`` over one period."""
        self.u = self.model.limit_input(u)
        if d is not None:
            self.d = np.asarray(d, dtype=float)
        u_held, d_held, model = self.u, self.d, self.model
        s = self.settings
        self.x = INTEGRATORS[s.integrator](lambda t, x: model.f(t, x, u_held, d_held),
                                           self.t, self.x, s.dt, s.substeps)
        self.k += 1
        self._y = self._measure()

    def measure(self) -> FloatArray:
        """Measured outputs at the current step (noise included)."""
        return self._y

    def _measure(self) -> FloatArray:
        y = self.model.h(self.x)
        std = self.settings.noise_std
        if std:
            if len(std) != y.size:
                msg = f'{self.model.name}: noise_std needs {y.size} entries {self.model.output_names}'
                raise ModelError(msg)
            y = y + self._rng.normal(0.0, 1.0, y.size) * np.asarray(std)
        return y
