"""Super-twisting, PID, DSM, the terminal surface law and Levant's differentiator in batch form.

A batch of runs stepped together (``y``, ``dy`` and the varied gains ``(B,)``, gains stacked by
``plant_sim.batch.stack_params``) must give each run what the single run with its own gains
and inputs gives, over 500 samples of random sequences, zeros, sign changes and tiny values,
and a NaN in one run's input must leave every other run exactly as it was.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hosm_ros.control import (PID, DynamicSlidingMode, LevantDifferentiator, MvemSlidingMode, SuperTwistingLaw,
                              TerminalSurfaceSMC)
from hosm_ros.control.mvem_dsm import MvemGains
from plant_sim.batch import stack_params
from plant_sim.mvem import MeanValueEngine

K = 500       # samples
NAN_RUN, NAN_AT = 4, 260     # the run, and the sample, whose input is NaN


def _inputs(seed: int, nan: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """``(K, 6)`` sequences of ``y`` and ``dy``: random, zeros, sign changes, a sine, random with a
    NaN, tiny values. Any run's sample can be 0 exactly."""
    rng = np.random.default_rng(seed)
    t = np.arange(K) * 1e-3
    y = np.column_stack([
        rng.uniform(-0.5, 0.5, K),
        np.zeros(K),
        0.02 * (-1.0) ** np.arange(K),
        0.3 * np.sin(20 * t) * np.exp(-3 * t),
        rng.normal(0.0, 0.2, K),
        rng.uniform(-1e-7, 1e-7, K) * (rng.uniform(size=K) > 0.2),
    ])
    dy = np.column_stack([rng.uniform(-1, 1, K), np.zeros(K), 20 * (-1.0) ** np.arange(K),
                          6 * np.cos(20 * t), rng.normal(0.0, 1.0, K), rng.uniform(-1e-4, 1e-4, K)])
    if nan:
        y[NAN_AT, NAN_RUN] = math.nan
        dy[NAN_AT + 3, NAN_RUN] = math.nan
    return y, dy


def _single(make, y: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """One run: its outputs, NaN from where it refused its input (a NaN dy for dsm)."""
    law, out = make(), np.full(len(y), math.nan)
    for k in range(len(y)):
        try:
            u = law.step(float(y[k]), float(dy[k]))
        except ValueError:
            break
        assert type(u) is float
        out[k] = u
    return out


def _batch(law, y: np.ndarray, dy: np.ndarray) -> np.ndarray:
    out = np.empty_like(y)
    for k in range(len(y)):
        u = law.step(y[k], dy[k])
        assert np.shape(u) == (y.shape[1],)
        out[k] = u
    return out


def _check_batch(cls, gains: list, y: np.ndarray, dy: np.ndarray, dt: float = 1e-3) -> np.ndarray:
    """The batch equals every single run to 1e-12 (the NaN run up to its first NaN input)."""
    with np.errstate(all='raise'):       # no warning from a run's finite values
        batch = _batch(cls(stack_params(gains), dt=dt), y, dy)
    for i, g in enumerate(gains):
        single = _single(lambda g=g: cls(g, dt=dt), y[:, i], dy[:, i])
        end = NAN_AT if i == NAN_RUN else K
        np.testing.assert_allclose(batch[:end, i], single[:end], rtol=1e-12, atol=1e-12,
                                   err_msg=f'{cls.__name__} run {i}')
        assert np.isfinite(batch[:end, i]).all()
    return batch


def _check_isolated(cls, gains: list, seed: int, dt: float = 1e-3) -> None:
    """A NaN in one run changes no bit of the others."""
    y, dy = _inputs(seed)
    clean_y, clean_dy = _inputs(seed, nan=False)
    with np.errstate(invalid='ignore'):
        dirty = _batch(cls(stack_params(gains), dt=dt), y, dy)
    clean = _batch(cls(stack_params(gains), dt=dt), clean_y, clean_dy)
    others = [i for i in range(len(gains)) if i != NAN_RUN]
    assert np.array_equal(dirty[:, others], clean[:, others])
    assert np.array_equal(dirty[:NAN_AT, NAN_RUN], clean[:NAN_AT, NAN_RUN])


def _varied(cls, base: dict, **columns) -> list:
    """Six gains records: ``base`` with the i-th value of every column in run i."""
    g0 = dataclasses.replace(cls.Gains(), **base)
    return [dataclasses.replace(g0, **{k: v[i] for k, v in columns.items()}) for i in range(6)]


def _case(cls, table: dict, case: str, seed: int) -> tuple[list, np.ndarray, np.ndarray]:
    base, columns = table[case]
    return (_varied(cls, base, **columns), *_inputs(seed))


ST_CASES = {
    'genset': ({}, dict(lam=[0.0064, 0.5, 1.5, 2.0, 0.9, 3.0], W=[0.01, 0.3, 1.1, 2.0, 0.7, 5.0],
                        L=[0.0005, 0.0, 0.2, 1.0, 0.1, 0.05])),
    'bounded': (dict(st_form='bounded'), dict(lam=[1.5, 0.5, 1.0, 2.0, 0.9, 3.0], W=[1.1, 0.3, 1.1, 2.0, 0.7, 5.0],
                                              U_M=[0.5, 0.01, 1.0, 0.2, 0.05, 2.0], s0=[0.1, 0.0, 0.01, 0.0, 0.05, 1e-8])),
    'simplified rho': (dict(st_form='simplified'), dict(rho=[0.5, 0.3, 0.45, 0.2, 0.5, 0.35],
                                                        lam=[1.5, 0.5, 1.0, 2.0, 0.9, 3.0])),
    'implicit': (dict(discretisation='implicit'), dict(lam=[1.5, 0.5, 1.0, 2.0, 0.9, 3.0],
                                                       W=[1.1, 0.3, 1.1, 2.0, 0.7, 5.0],
                                                       input_gain=[1.0, 2.0, 0.5, 1.0, 3.0, 1.2])),
    'implicit rho': (dict(discretisation='implicit', st_form='simplified'),
                     dict(rho=[0.4, 0.3, 0.45, 0.2, 0.5, 0.35], W=[1.1, 0.3, 1.1, 2.0, 0.7, 5.0])),
    'implicit bounded': (dict(discretisation='implicit', st_form='bounded'),
                         dict(s0=[0.05, 0.0, 1e-3, 0.0, 0.2, 1e-6], U_M=[0.5, 0.05, 1.0, 0.2, 0.05, 2.0],
                              lam=[1.5, 0.5, 1.0, 2.0, 0.9, 3.0])),
}


TERMINAL_CASES = {
    'sign': ({}, dict(c=[1.0, 0.5, 2.0, 1.5, 3.0, 1.0], eps=[0.01, 0.1, 1e-3, 0.05, 0.2, 0.3],
                      K=[2.0, 1.0, 5.0, 0.5, 3.0, 2.0])),
    'layer and slope': (dict(slope_term=True, a=1, b=3),
                        dict(delta=[0.5, 0.0, 0.05, 1.0, 0.0, 2.0], eps=[0.01, 0.1, 1e-3, 0.05, 0.2, 0.3],
                             K=[2.0, 1.0, 5.0, 0.5, 3.0, 2.0])),
}


PLAIN_CASES = [(SuperTwistingLaw, ST_CASES, case, 1) for case in ST_CASES] + [
    (TerminalSurfaceSMC, TERMINAL_CASES, case, 4) for case in TERMINAL_CASES]


@pytest.mark.parametrize(('cls', 'table', 'case', 'seed'), PLAIN_CASES,
                         ids=[f'{c.name}-{case}' for c, _, case, _ in PLAIN_CASES])
def test_law_batch_equals_single_runs(cls, table, case, seed):
    gains, y, dy = _case(cls, table, case, seed)
    _check_batch(cls, gains, y, dy)
    _check_isolated(cls, gains, seed)


def test_super_twisting_implicit_batch_reaches_the_band_in_some_runs():
    """Closed loop on s' = f + u: the implicit form's two branches are both taken in one batch."""
    gains = _varied(SuperTwistingLaw, dict(discretisation='implicit'), lam=[1.5, 0.5, 1.0, 2.0, 0.9, 3.0],
                    W=[1.1, 0.3, 1.1, 2.0, 0.7, 5.0])
    law, singles = SuperTwistingLaw(stack_params(gains), dt=1e-3), [SuperTwistingLaw(g, dt=1e-3) for g in gains]
    s, s1 = np.linspace(-0.3, 0.3, 6), np.linspace(-0.3, 0.3, 6).tolist()
    for k in range(2000):
        f = 0.2 * math.sin(k * 1e-3)
        u = law.step(s)
        u1 = [one.step(x) for one, x in zip(singles, s1)]
        np.testing.assert_allclose(u, u1, rtol=1e-12, atol=1e-12)
        s = s + 1e-3 * (f + u)
        s1 = [x + 1e-3 * (f + v) for x, v in zip(s1, u1)]
    assert (np.abs(s) < 1e-5).sum() >= 4     # most runs end within the band (s^ = 0), one still reaches


PID_CASES = {
    'filtered': ({}, dict(kp=[1.0, 2.0, 0.0, 5.0, 0.5, 3.0], ki=[0.0, 1.0, 2.0, 10.0, 0.5, 0.0],
                          kd=[0.0, 0.1, 0.0, 0.05, 0.2, 0.01], tf=[0.0, 0.01, 0.0, 0.002, 0.05, 0.0])),
    'limited back-calculation': (dict(kp=2.0, ki=5.0, kd=0.1, tf=0.01),
                                 dict(output_min=[-0.3, 0.0, -1.0, -0.05, 0.0, -2.0],
                                      output_max=[0.3, 0.0, 0.2, 0.05, 0.0, 2.0],
                                      tt=[0.0, 0.0, 0.05, 0.0, 0.2, 1e-4])),
    'clamping measured': (dict(derivative='measured', anti_windup='clamping', kd=0.1),
                          dict(kp=[2.0, 1.0, 0.5, 3.0, 2.0, 1.0], ki=[5.0, 1.0, 20.0, 0.0, 2.0, 8.0],
                               output_min=[-0.3, 0.0, -0.1, -0.05, -1.0, -0.2],
                               output_max=[0.3, 0.0, 0.1, 0.05, 1.0, 0.2])),
    'no anti-windup': (dict(anti_windup='none', output_min=-0.2, output_max=0.2),
                       dict(kp=[2.0, 1.0, 0.5, 3.0, 2.0, 1.0], ki=[5.0, 1.0, 20.0, 0.0, 2.0, 8.0])),
}


@pytest.mark.parametrize('case', list(PID_CASES))
def test_pid_batch_equals_single_runs(case):
    gains, y, dy = _case(PID, PID_CASES, case, 2)
    if case == 'clamping measured':     # some runs without a derivative at some samples: filtered there
        dy[::7, 1] = math.nan
        dy[::5, 3] = math.nan
    _check_batch(PID, gains, y, dy)
    _check_isolated(PID, gains, 2)


def test_pid_tracking_time_per_run():
    gains = _varied(PID, {}, kp=[1.0, 2.0, 0.0, 5.0, 1.0, 3.0], ki=[0.0, 1.0, 2.0, 10.0, 0.5, 1.0],
                    kd=[0.0, 0.1, 0.0, 0.0, 0.2, 0.01], tt=[0.0, 0.0, 0.0, 0.0, 0.0, 0.3])
    batch = PID(stack_params(gains), dt=1e-3).tracking_time()
    assert batch.tolist() == [PID(g, dt=1e-3).tracking_time() for g in gains]


DSM_CASES = {
    'explicit': ({}, dict(m1=[2.0, 1.0, 5.0, 0.5, 3.0, 2.0], m2=[1.0, 0.5, 6.0, 0.1, 2.0, 1.0],
                          W=[1.0, 0.1, 5.0, 2.0, 0.5, 1e-3], input_gain=[1.0, 2.0, 0.5, 1.0, 3.0, 1.0])),
    'implicit': (dict(discretisation='implicit'),
                 dict(m1=[2.0, 1.0, 5.0, 0.5, 3.0, 2.0], W=[1.0, 0.1, 5.0, 2.0, 0.5, 1e-3])),
}


@pytest.mark.parametrize('case', list(DSM_CASES))
def test_dsm_batch_equals_single_runs(case):
    gains, y, dy = _case(DynamicSlidingMode, DSM_CASES, case, 3)
    batch = _check_batch(DynamicSlidingMode, gains, y, dy)
    # the single run refuses its NaN dy; in the batch that run's command is NaN from there
    assert np.isnan(batch[NAN_AT + 4:, NAN_RUN]).all()
    _check_isolated(DynamicSlidingMode, gains, 3)


def test_dsm_refuses_a_nan_dy_shared_by_the_batch():
    law = DynamicSlidingMode(stack_params(_varied(DynamicSlidingMode, {}, W=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0])))
    with pytest.raises(ValueError, match='finite derivative'):
        law.step(np.zeros(6), math.nan)


@pytest.mark.parametrize('settings', [dict(order=1, L=2.0), dict(order=1, L=2.0, discretisation='implicit'),
                                      dict(order=2, L=5.0, discretisation='taylor'),
                                      dict(order=3, L=2.0, substeps=3), dict(order=1, L=2.0, substeps=4,
                                                                             discretisation='implicit')])
def test_differentiator_batch_equals_single_runs(settings):
    y, _ = _inputs(5)
    batch = LevantDifferentiator(**settings)
    singles = [LevantDifferentiator(**settings) for _ in range(6)]
    for k in range(K):
        with np.errstate(invalid='ignore'):
            z = batch.update(y[k])
        for i, one in enumerate(singles):
            zi = one.update(float(y[k, i]))
            assert all(type(v) is float for v in zi)
            if i == NAN_RUN and k >= NAN_AT:
                continue
            np.testing.assert_allclose([v[i] for v in z], zi, rtol=1e-12, atol=1e-12)
    # the NaN stays in its run
    clean_y, _ = _inputs(5, nan=False)
    dirty, clean = LevantDifferentiator(**settings), LevantDifferentiator(**settings)
    for k in range(K):
        with np.errstate(invalid='ignore'):
            a = dirty.update(y[k])
        b = clean.update(clean_y[k])
        others = [i for i in range(6) if i != NAN_RUN]
        assert all(np.array_equal(u[others], v[others]) for u, v in zip(a, b))


def test_differentiator_reset_per_run():
    d, singles = LevantDifferentiator(order=2, L=3.0), [LevantDifferentiator(order=2, L=3.0) for _ in range(3)]
    start, rate = np.array([0.1, -0.2, 0.3]), np.array([1.0, 0.0, -2.0])
    d.reset(start, (rate,))
    for one, v, r in zip(singles, start, rate):
        one.reset(float(v), (float(r),))
    for k in range(50):
        f = start + rate * (k + 1) * 1e-3
        z = d.update(f)
        for i, one in enumerate(singles):
            assert [v[i] for v in z] == pytest.approx(one.update(float(f[i])), rel=1e-12, abs=1e-15)


def test_takeover_per_run_sets_the_next_output():
    """Each run's next output is its own command (super-twisting both forms, PID, DSM)."""
    s, u_now = np.array([0.2, -0.1, 0.0, 0.05]), np.array([0.3, -0.2, 0.1, 0.0])
    for law in (SuperTwistingLaw(dt=1e-3), SuperTwistingLaw(SuperTwistingLaw.Gains(discretisation='implicit')),
                PID(PID.Gains(kp=2.0, ki=1.0, kd=0.1)), DynamicSlidingMode()):
        law.takeover(u_now, s, np.zeros(4))
        np.testing.assert_allclose(law.step(s, np.zeros(4)), u_now, rtol=1e-12, atol=1e-15)


def _mvem_channels(gains: list):
    """The three channels of one mvem_dsm law (fuel, spark, throttle), each with its gains."""
    law = MvemSlidingMode(gains[0], dt=1e-3)
    channels = [law, law.channel(1), law.channel(2)]
    for ch, g in zip(channels, gains):
        ch.set_gains(g)
    return channels


def test_mvem_dsm_batch_equals_single_runs():
    """Four runs with different gains per channel, measured outputs near the operating point
    (one with a NaN pressure sample), the errors to demands that move, 300 samples."""
    engine = MeanValueEngine()
    x0 = engine.initial_state()
    names = engine.output_names
    rng = np.random.default_rng(6)
    runs, n = 4, 300
    t = np.arange(n) * 1e-3
    x = np.repeat(x0[:, None, None], runs, axis=2).repeat(n, axis=1)     # (4, n, runs)
    x[1] += 0.01 * np.sin(3 * t)[:, None] + 0.002 * rng.standard_normal((n, runs))
    x[2] += 0.005 * np.cos(2 * t)[:, None] + 0.001 * rng.standard_normal((n, runs))
    x[3] += 0.01 * rng.standard_normal((n, runs))
    x[2, 150, 3] = math.nan
    demand = np.stack([np.ones(n), 1.5 + 0.05 * np.sin(t), 0.9 + 0.02 * np.sin(1.5 * t)])   # lam, n, p
    errors = x[[3, 1, 2]] - demand[:, :, None]                                             # (3, n, runs)
    per_channel = [dict(K=[20.0, 15.0, 25.0, 20.0], k0=[0.2, 0.5, 0.0, 1.0], a=[29.0] * 4),
                   dict(K=[225.0, 100.0, 300.0, 225.0], k0=[5.0, 2.0, 8.0, 0.0], a=[29.0, 20.0, 35.0, 29.0]),
                   dict(K=[225.0, 150.0, 250.0, 200.0], k0=[5.0, 3.0, 1.0, 5.0], a=[29.0, 25.0, 30.0, 40.0])]
    for discretisation in ('explicit', 'implicit'):
        gains = [[MvemGains(discretisation=discretisation, **{k: v[r] for k, v in c.items()}) for c in per_channel]
                 for r in range(runs)]
        batch = _mvem_channels([stack_params([gains[r][i] for r in range(runs)]) for i in range(3)])
        singles = [_mvem_channels(gains[r]) for r in range(runs)]
        for k in range(n):
            y = np.stack([engine.h(x[:, k, r]) for r in range(runs)], axis=1)
            batch[0].observe(t[k], y, names)
            u = np.array([ch.step(errors[i, k]) for i, ch in enumerate(batch)])
            for r, channels in enumerate(singles):
                channels[0].observe(t[k], y[:, r], names)
                u1 = [ch.step(float(errors[i, k, r])) for i, ch in enumerate(channels)]
                if r == 3 and k >= 150:
                    continue     # the NaN run: not compared from its NaN sample
                np.testing.assert_allclose(u[:, r], u1, rtol=1e-12, atol=1e-15, err_msg=f'run {r} sample {k}')
