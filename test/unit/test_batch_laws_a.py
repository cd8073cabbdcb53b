"""Batch form of Khan's law, the first-order laws and the second-order laws (contract rule 7).

A batch of runs with different gains and inputs, stepped together, gives every run what the
same law gives that run alone (to 1e-12; in fact bit for bit), and a NaN in one run's input
never reaches another run.
"""

from __future__ import annotations

import math
from dataclasses import fields, replace

import numpy as np
import pytest

from hosm_ros.control import KhanLaw

B = 6
K = 500
DT = 1e-3


def stacked(gains):
    """One gains instance for the batch: every numeric field that differs over the runs
    becomes an array ``(B,)`` (what ``plant_sim.batch.stack_params`` gives)."""
    varying = {}
    for f in fields(gains[0]):
        values = [getattr(g, f.name) for g in gains]
        if any(v != values[0] for v in values):
            assert all(isinstance(v, float) for v in values), f'{f.name} differs but is not numeric'
            varying[f.name] = np.array(values)
    return replace(gains[0], **varying)


def inputs(seed, nan_run=2, nan_at=(150, 151, 320)):
    """Random ``y`` and ``dy`` sequences ``(K, B)``: smooth and rough runs, exact zeros,
    repeated samples (zero increments), sign changes, and NaN in one run only."""
    rng = np.random.default_rng(seed)
    t = np.arange(K) * DT
    y = np.empty((K, B))
    y[:, 0] = 0.3 * np.cos(40 * t) * np.exp(-2 * t)
    y[:, 1] = rng.normal(0, 0.2, K)
    y[:, 2] = np.sin(25 * t) + rng.normal(0, 1e-3, K)
    y[:, 3] = np.round(rng.normal(0, 0.5, K), 1)          # many exact zeros and repeats
    y[:, 4] = 1e-3 * rng.standard_cauchy(K)
    y[:, 5] = np.where(np.arange(K) % 7 < 3, 0.0, rng.normal(0, 0.05, K))
    dy = rng.normal(0, 1.0, (K, B))
    dy[::13, 3] = 0.0
    dy[40:60, 1] = np.nan                                  # a stretch without a derivative
    for k in nan_at:
        y[k, nan_run] = np.nan
        dy[k + 30, nan_run] = np.nan
    return y, dy


def run_single(law_type, gains, y, dy, use_dy):
    law = law_type(gains, dt=DT)
    out = np.empty(len(y))
    state = []
    for k, (yk, dk) in enumerate(zip(y, dy)):
        out[k] = law.step(float(yk), float(dk) if use_dy else math.nan)
        state.append(law.internal())
    return out, np.array(state, dtype=float).reshape(len(y), -1)


def run_batch(law_type, gains, y, dy, use_dy):
    law = law_type(stacked(gains), dt=DT)
    out = np.empty(y.shape)
    with np.errstate(all='ignore'):
        for k in range(len(y)):
            v = law.step(y[k], dy[k] if use_dy else math.nan)
            assert np.shape(v) == (y.shape[1],)
            out[k] = v
    return out, law


def assert_batch_equals_single(law_type, gains, use_dy, seed=0):
    y, dy = inputs(seed)
    batch, law = run_batch(law_type, gains, y, dy, use_dy)
    for i, g in enumerate(gains):
        single, state = run_single(law_type, g, y[:, i], dy[:, i], use_dy)
        np.testing.assert_allclose(batch[:, i], single, rtol=1e-12, atol=1e-12, equal_nan=True,
                                   err_msg=f'{law_type.name} run {i}')
        final = np.array([np.broadcast_to(v, (B,))[i] for v in law.internal()], dtype=float)
        np.testing.assert_allclose(final, state[-1], rtol=1e-12, atol=1e-12, equal_nan=True)
    return y, dy, batch


def assert_nan_stays_in_its_run(law_type, gains, use_dy, seed=0):
    """The same batch without the NaN: every other run is unchanged, bit for bit."""
    y, dy = inputs(seed)
    clean_y, clean_dy = inputs(seed, nan_at=())
    with_nan, _ = run_batch(law_type, gains, y, dy, use_dy)
    without, _ = run_batch(law_type, gains, clean_y, clean_dy, use_dy)
    others = [i for i in range(B) if i != 2]
    np.testing.assert_array_equal(with_nan[:, others], without[:, others])


KHAN = [dict(), dict(u0=0.5, lam=0.9, k=2.0, W=3.0), dict(u0=0.1, lam=0.3, k=0.1, W=0.5),
        dict(u0=1.0, lam=2.0, k=1.0, W=2.0), dict(u0=0.2, lam=0.25, k=5.0, W=0.05),
        dict(u0=0.05, lam=1.5, k=0.5, W=10.0)]


def khan_gains():
    return [KhanLaw.Gains(**kw) for kw in KHAN]


def test_khan_batch_equals_the_single_runs():
    _, _, batch = assert_batch_equals_single(KhanLaw, khan_gains(), use_dy=False)
    assert np.isnan(batch[:, 2]).any() and np.isfinite(batch[:, [0, 1, 3, 4, 5]]).all()


def test_khan_nan_stays_in_its_run():
    assert_nan_stays_in_its_run(KhanLaw, khan_gains(), use_dy=False)


def test_khan_batch_with_shared_gains_and_state_from_floats():
    law = KhanLaw(dt=DT)
    assert law.internal() == (0.0,) and type(law.internal()[0]) is float
    g = law.gains
    u = law.step(np.array([0.3, -0.2, 0.0]))
    np.testing.assert_array_equal(u, [-g.lam, g.lam, 0.0])
    assert law.internal()[0].shape == (3,)
    u = law.step(np.array([0.3, -0.2, 0.0]))   # |u| = lam > u0: u2' = -k u
    np.testing.assert_allclose(u, [-g.lam * (1 - DT * g.k), g.lam * (1 - DT * g.k), 0.0], rtol=1e-15)
    law.reset()
    assert law.internal() == (0.0,)


@pytest.mark.parametrize('y', [0.3, np.float64(-0.2), 0.0])
def test_khan_single_run_stays_on_floats(y):
    law = KhanLaw(dt=DT)
    for _ in range(3):
        assert type(law.step(y)) is float
    law.takeover(0.1, y)
    assert type(law.internal()[0]) is float
