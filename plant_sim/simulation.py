"""A sampled plant: a model, a fixed-step integrator, a zero-order hold and measurement noise.

A model whose right-hand side reads the past of one of its signals (the spark-ignition
engine's torque from the air charge of an earlier stroke, :class:`plant_sim.engine.ICEngine`
with ``torque_model`` ``delayed`` or ``sampled``) says so with a positive ``history_span``;
the simulation then keeps that past in a :class:`DelayLine`, which is state of the
simulation, not of the model: the model's ``f(t, x, u, d, past)`` stays a function of its
arguments and its state vector is unchanged. The past is indexed by a key that integrates a
positive rate of the model (the crank angle, of the speed ``N``). The protocol
(:class:`HistoryModel`):

- ``history_span``: how far back, in the units of the key, ``f`` reads (0 or absent: no past);
- ``history_origin``: the key at ``x(0)``;
- ``history_sample(x) -> (rate, value)``: the key's rate and the delayed signal at state
  ``x``, recorded at ``x(0)`` and after every step;
- ``f(t, x, u, d, past)``: the right-hand side, given the :class:`DelayLine` read-only; it
  finds the key at its own ``(t, x)`` with :meth:`DelayLine.key_at`.

The line holds one sample per control period, so ``f`` may read keys up to the last sample:
a delay longer than one period (the engine's 180 deg of crank against ``N dt``) reads only
the recorded past. Before ``x(0)`` the line holds the value at ``x(0)`` (the plant ran there
before the run). Everything is plain arithmetic on the samples, so the same settings give a
bit-identical trajectory; a new :class:`Simulation` starts a new line.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from plant_sim.delay import DelayLine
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


class HistoryModel(Protocol):
    """A model whose right-hand side reads the past of one of its signals (see the module)."""

    history_span: float
    history_origin: float

    def history_sample(self, x: FloatArray) -> tuple[float, float]: ...

    def f(self, t: float, x: FloatArray, u: FloatArray, d: FloatArray,
          past: DelayLine | None = None) -> FloatArray: ...


class Simulation:
    """Steps ``model`` by one control period at a time with the input held constant.

    ``k`` counts steps, ``t = k dt`` is simulation time. ``measure()`` returns the outputs of
    the current state with noise drawn once per step from a generator seeded with ``seed``,
    so two runs with the same settings give the same measurements. A model with a positive
    ``history_span`` (:class:`HistoryModel`) gets a :class:`DelayLine`, ``past``, started at
    ``x(0)`` and extended after every step; every other model is stepped as before.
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
        span = getattr(model, 'history_span', 0.0)
        self.past = None
        if span:
            rate, value = model.history_sample(self.x)
            self.past = DelayLine(span, model.history_origin, value, self.t, rate)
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
        u_held, d_held, model, past = self.u, self.d, self.model, self.past
        s = self.settings
        if past is None:
            def rhs(t: float, x: FloatArray) -> FloatArray:
                return model.f(t, x, u_held, d_held)
        else:
            def rhs(t: float, x: FloatArray) -> FloatArray:
                return model.f(t, x, u_held, d_held, past)
        self.x = INTEGRATORS[s.integrator](rhs, self.t, self.x, s.dt, s.substeps)
        self.k += 1
        if past is not None:
            past.advance(self.t, *model.history_sample(self.x))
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
