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

from plant_sim import delay
from plant_sim.delay import DelayLine
from plant_sim.integrators import INTEGRATORS, linear_map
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

    A batch (``runs = B``, :mod:`plant_sim.arrays` for the shapes): ``x`` is ``(n, B)`` (an
    ``x0`` of shape ``(n,)`` starts every run there), ``step`` takes ``u`` ``(m, B)`` and ``d``
    ``(nd, B)`` (``(m,)``, ``(nd,)`` are given to every run), ``measure()`` gives ``(ny, B)``.
    ``settings.seed`` may be a ``(B,)`` array of seeds: run ``i``'s noise is exactly the noise
    of a single run with seed ``seed[i]`` (:class:`_NoiseStreams`; one seed for every run gives
    every run that seed's noise). A linear model (:meth:`Model.linear_system`) is stepped by the
    matrix the integrator makes of it (:class:`_LinearStep`), made once for the model and
    settings in force. ``dt``, ``substeps`` and ``integrator`` are shared by the runs;
    the model may hold per-run parameters. A model with a past needs a batch delay line from
    :mod:`plant_sim.delay` (``batch_line``); without it such a model is refused.
    """

    def __init__(self, model: Model, settings: SimulationSettings | None = None,
                 x0: Sequence[float] | FloatArray | None = None, runs: int | None = None):
        self.model = model
        self.settings = settings or SimulationSettings()
        self.runs = runs
        self.k = 0
        n = len(model.state_names)
        self.x = np.array(model.initial_state() if x0 is None else x0, dtype=float)
        span = getattr(model, 'history_span', 0.0)
        self.past = None
        self._linear: tuple[Model, SimulationSettings, _LinearStep | None] | None = None
        if runs is None:
            self._rng = np.random.default_rng(self.settings.seed)
            if self.x.shape != (n,):
                msg = f'{model.name}: x0 needs {len(model.state_names)} entries {model.state_names}'
                raise ModelError(msg)
            self.u = np.zeros(len(model.input_names))
            self.d = model.zero_disturbance()
            if span:
                rate, value = model.history_sample(self.x)
                self.past = DelayLine(span, model.history_origin, value, self.t, rate)
        else:
            self._start_batch(runs, span)
        self._y = self._measure()

    def _start_batch(self, runs: int, span: float) -> None:
        model, s = self.model, self.settings
        if not (isinstance(runs, (int, np.integer)) and runs >= 1):
            msg = f'{model.name}: runs must be a positive number of runs, got {runs!r}'
            raise ModelError(msg)
        for name in ('dt', 'substeps', 'integrator'):
            if isinstance(getattr(s, name), np.ndarray):
                msg = f'{model.name}: {name} is shared by every run of a batch; it cannot vary over the runs'
                raise ModelError(msg)
        self.x = self._per_run(self.x, len(model.state_names), 'x0', model.state_names)
        self.u = np.zeros((len(model.input_names), runs))
        self.d = self._per_run(model.zero_disturbance(), len(model.disturbance_names), 'd', model.disturbance_names)
        self._noise = _NoiseStreams(s.seed, runs)
        if span:
            batch_line = getattr(delay, 'batch_line', None)
            if batch_line is None:
                msg = (f'{model.name}: a model that reads its past (history_span {span:g}) cannot run as a '
                       f'batch yet: plant_sim.delay has no batch delay line')
                raise ModelError(msg)
            rate, value = model.history_sample(self.x)
            self.past = batch_line(span, self._per_run(np.asarray(model.history_origin, dtype=float)),
                                   self._per_run(value), self.t, self._per_run(rate))

    def _per_run(self, value: Sequence[float] | FloatArray, size: int | None = None, what: str = '',
                 names: tuple[str, ...] = ()) -> FloatArray:
        """``value`` with one entry (or column) per run: a shared ``(size,)`` vector is repeated;
        without ``size``, a per-run number (a float repeated, or ``(B,)``)."""
        value = np.asarray(value, dtype=float)
        runs = self.runs
        if size is None:
            return np.array(np.broadcast_to(value, (runs,)))
        if value.shape == (size,):
            return np.repeat(value[:, None], runs, axis=1)
        if value.shape != (size, runs):
            msg = f'{self.model.name}: {what} needs {size} entries {names} or ({size}, {runs}), got shape {value.shape}'
            raise ModelError(msg)
        return value.copy()

    @property
    def t(self) -> float:
        return self.k * self.settings.dt

    def configure(self, settings: SimulationSettings) -> None:
        """Change sub-steps, integrator or noise level between steps (dt and seed are fixed)."""
        self.settings = settings

    def step(self, u: Sequence[float] | FloatArray, d: Sequence[float] | FloatArray | None = None, *,
             limited: bool = False) -> None:
        """Hold ``u`` (clipped to the limits) and disturbances ``d`` over one period. ``limited``:
        one run's ``u`` is already what :meth:`Model.limit_input` made of it (the plant node
        checks each command with it before holding it), so it is not clipped twice."""
        if self.runs is None:
            self.u = u if limited else self.model.limit_input(u)
            if d is not None:
                self.d = np.asarray(d, dtype=float)
            self._advance()
            return
        model = self.model
        with np.errstate(all='ignore'):   # a failing run may spread NaN in its own column only
            u = np.asarray(u, dtype=float)
            self.u = model.limit_input(self._per_run(u, len(model.input_names), 'u', model.input_names)
                                       if u.ndim == 1 else u)
            if d is not None:   # a (nd, B) array held as given, as one run's (nd,) is
                d = np.asarray(d, dtype=float)
                self.d = d if d.shape == self.d.shape else self._per_run(
                    d, len(model.disturbance_names), 'd', model.disturbance_names)
            self._advance()

    def _advance(self) -> None:
        u_held, d_held, model, past = self.u, self.d, self.model, self.past
        linear = self._linear_step()
        if linear is not None:
            self.x = linear.step(self.x, u_held, d_held)
        else:
            if past is None:
                def rhs(t: float, x: FloatArray) -> FloatArray:
                    return model.f(t, x, u_held, d_held)
            else:
                def rhs(t: float, x: FloatArray) -> FloatArray:
                    return model.f(t, x, u_held, d_held, past)
            s = self.settings
            self.x = INTEGRATORS[s.integrator](rhs, self.t, self.x, s.dt, s.substeps)
        self.k += 1
        if past is not None:
            past.advance(self.t, *model.history_sample(self.x))
        self._y = self._measure()

    def _linear_step(self) -> _LinearStep | None:
        """The step of a linear model (:meth:`Model.linear_system`) for the model and settings in
        force, made again when either is replaced (a plant node's new parameters or settings)."""
        made = self._linear
        if made is None or made[0] is not self.model or made[1] is not self.settings:
            system = self.model.linear_system() if self.past is None else None
            step = None if system is None else _LinearStep(*system, self.settings, self.runs)
            made = self._linear = (self.model, self.settings, step)
        return made[2]

    def measure(self) -> FloatArray:
        """Measured outputs at the current step (noise included)."""
        return self._y

    def _measure(self) -> FloatArray:
        y = self.model.h(self.x)
        std = self.settings.noise_std
        if self.runs is not None:
            return self._measure_batch(y, std)
        if std:
            if len(std) != y.size:
                msg = f'{self.model.name}: noise_std needs {y.size} entries {self.model.output_names}'
                raise ModelError(msg)
            y = y + self._rng.normal(0.0, 1.0, y.size) * np.asarray(std)
        return y

    def _measure_batch(self, y: FloatArray, std: Sequence[float] | FloatArray) -> FloatArray:
        if std.__class__ is tuple and not std:   # no noise (the default): no array made each step
            return y
        std = np.asarray(std, dtype=float)
        if not std.size:
            return y
        ny = y.shape[0]
        if std.shape[0] != ny or std.ndim > 2:
            msg = f'{self.model.name}: noise_std needs {ny} entries {self.model.output_names}'
            raise ModelError(msg)
        return y + self._noise.draw(ny) * (std[:, None] if std.ndim == 1 else std)


class _LinearStep:
    """One period of a linear model: ``x <- phi x + gamma [u; d]``, ``[phi | gamma]`` the map the
    settings' integrator makes of ``(a, g)`` (:func:`plant_sim.integrators.linear_map`).

    Each new state is the sum of the map's entries times ``z = [x; u; d]`` taken in column
    order, one product at a time, for one run (on Python floats) as for a batch (on ``(B,)``
    rows): the same operations in the same order, so a run of a batch equals its single run
    bit for bit. A batch whose ``a`` or ``g`` varies over the runs has one map per run, each
    made as its single run makes it.
    """

    def __init__(self, a: FloatArray, g: FloatArray, settings: SimulationSettings, runs: int | None):
        integrator = INTEGRATORS[settings.integrator]
        a, g = np.asarray(a, dtype=float), np.asarray(g, dtype=float)
        if a.ndim == 2 and g.ndim == 2:
            self._map = linear_map(integrator, a, g, settings.dt, settings.substeps)
        else:
            b = a.shape[2] if a.ndim == 3 else g.shape[2]
            a = np.broadcast_to(a if a.ndim == 3 else a[..., None], (*a.shape[:2], b))
            g = np.broadcast_to(g if g.ndim == 3 else g[..., None], (*g.shape[:2], b))
            self._map = np.stack([linear_map(integrator, a[..., j], g[..., j], settings.dt, settings.substeps)
                                  for j in range(b)], axis=-1)
        self._rows = self._map.tolist() if runs is None else None   # one run's map on Python floats
        if runs is not None:   # column-major: each column's products are one contiguous (n, B) block
            n, columns = self._map.shape[:2]
            self._z = np.empty((columns, 1, runs))
            self._terms = np.empty((columns, n, runs))
            self._columns = np.ascontiguousarray((self._map if self._map.ndim == 3 else self._map[..., None])
                                                 .transpose(1, 0, 2))

    def step(self, x: FloatArray, u: FloatArray, d: FloatArray) -> FloatArray:
        """The state a period after ``x`` with ``u`` and ``d`` held: ``(n,)``, or ``(n, B)``."""
        if x.ndim == 1:
            z = [*x.tolist(), *np.asarray(u, dtype=float).tolist(), *np.asarray(d, dtype=float).tolist()]
            out = []
            for row in self._rows:
                total = row[0] * z[0]
                for j in range(1, len(z)):
                    total += row[j] * z[j]
                out.append(total)
            return np.array(out)
        z, terms = self._z, self._terms
        n, m = x.shape[0], u.shape[0]
        z[:n, 0], z[n:n + m, 0], z[n + m:, 0] = x, u, d
        np.multiply(self._columns, z, out=terms)
        new = terms[0].copy()
        for j in range(1, len(terms)):
            new += terms[j]
        return new


class _NoiseStreams:
    """The measurement noise of a batch: run ``i`` sees the stream of ``default_rng(seed[i])``.

    A single run draws ``normal(0, 1, ny)`` once per step; numpy's generators give the same
    numbers for ``normal(0, 1, (K, ny))`` as for K such draws, so each distinct seed draws a
    block of :attr:`BLOCK` steps at a time and every run with that seed reads its rows: the
    same numbers as the single run, at one generator call per seed and block.
    """

    #: Most steps of noise drawn at once per seed (a choice: amortises the per-call cost) ...
    BLOCK = 1024
    #: ... and most numbers held at once (a choice: 16 MB), so that many seeds draw shorter blocks.
    HELD = 2 ** 21

    def __init__(self, seed: int | Sequence[int] | np.ndarray, runs: int):
        seeds = np.asarray(seed)
        if seeds.ndim == 0:
            seeds = np.full(runs, seeds)
        if seeds.shape != (runs,):
            msg = f'seed needs one entry per run ({runs}), got shape {seeds.shape}'
            raise ModelError(msg)
        if not np.all(np.isfinite(seeds.astype(float))) or np.any(seeds != np.round(seeds)) or np.any(seeds < 0):
            msg = f'seeds must be whole numbers >= 0, got {seeds[:5].tolist()}'
            raise ModelError(msg)
        unique, self._which = np.unique(seeds.astype(np.int64), return_inverse=True)
        self._generators = [np.random.default_rng(int(s)) for s in unique]
        self._block: np.ndarray | None = None
        self._row = 0

    def draw(self, ny: int) -> np.ndarray:
        """The next step's standard normal noise, ``(ny, B)``."""
        if self._block is None or self._row == self._block.shape[1]:
            steps = max(1, min(self.BLOCK, self.HELD // (len(self._generators) * ny)))
            self._block = np.stack([g.normal(0.0, 1.0, (steps, ny)) for g in self._generators])
            self._row = 0
        row = self._block[:, self._row, :]   # (seeds, ny)
        self._row += 1
        return row[self._which].T
