"""Batch form of Khan's law, the first-order laws and the second-order laws (contract rule 7).

A batch of runs with different gains and inputs, stepped together, gives every run what the
same law gives that run alone (to 1e-12; in fact bit for bit), and a NaN in one run's input
never reaches another run. The batch's gains come from ``plant_sim.batch.stack_params``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hosm_ros.control import DriftAlgorithm, FirstOrderSMC, KhanLaw, PrescribedLaw, ReachingLaw, SubOptimal, Twisting
from plant_sim.batch import stack_params

B = 6
K = 500
DT = 1e-3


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
    law = law_type(stack_params(gains), dt=DT)
    out = np.empty(y.shape)
    y_buffer, dy_buffer = np.empty(y.shape[1]), np.empty(y.shape[1])   # reused: the law keeps no view of it
    with np.errstate(all='ignore'):
        for k in range(len(y)):
            y_buffer[:], dy_buffer[:] = y[k], dy[k]
            v = law.step(y_buffer, dy_buffer if use_dy else math.nan)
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


# gains of the six runs for every law and option (different in each run; the forms and
# choices are shared by the runs of a batch)
SMC = [dict(K=1.0, delta=0.1, q=0.5, u_eq=0.0, input_gain=1.0),
       dict(K=2.5, delta=0.05, q=0.2, u_eq=0.3, input_gain=3.0),
       dict(K=0.4, delta=0.3, q=0.0, u_eq=-1.0, input_gain=0.5),
       dict(K=10.0, delta=0.01, q=0.9, u_eq=0.0, input_gain=100.0),
       dict(K=1.0, delta=1.0, q=0.5, u_eq=2.0, input_gain=2.0),
       dict(K=0.7, delta=0.2, q=0.7, u_eq=0.1, input_gain=700.0)]
REACH = [dict(k1=1.0, k2=1.0, lam=1.0, input_gain=1.0), dict(k1=5.0, k2=0.1, lam=3.0, input_gain=2.0),
         dict(k1=0.2, k2=4.0, lam=0.5, input_gain=0.3), dict(k1=50.0, k2=2.0, lam=10.0, input_gain=1.0),
         dict(k1=1.0, k2=0.5, lam=1.0, input_gain=10.0), dict(k1=3.0, k2=3.0, lam=0.1, input_gain=1.0)]
TWIST = [dict(V_M=2.0, V_m=0.8, U_M=2.0), dict(V_M=5.0, V_m=1.0, U_M=0.01), dict(V_M=1.0, V_m=0.9, U_M=0.5),
         dict(V_M=30.0, V_m=3.0, U_M=1.0), dict(V_M=2.0, V_m=1.9, U_M=0.003), dict(V_M=8.0, V_m=0.1, U_M=5.0)]
SUBOPT = [dict(alpha_star=0.5, V_M=3.0), dict(alpha_star=1.0, V_M=1.0), dict(alpha_star=0.1, V_M=20.0),
          dict(alpha_star=0.9, V_M=0.5), dict(alpha_star=0.3, V_M=3.0), dict(alpha_star=0.7, V_M=100.0)]
PRESC = [dict(alpha=2.0, lam=1.0, U_M=1.0), dict(alpha=50.0, lam=5.0, U_M=0.02), dict(alpha=0.5, lam=0.2, U_M=3.0),
         dict(alpha=10.0, lam=2.0, U_M=0.005), dict(alpha=2.0, lam=1.0, U_M=0.5), dict(alpha=300.0, lam=10.0, U_M=1.0)]
DRIFT = [dict(V_M=2.0, V_m=0.8, U_M=1.0), dict(V_M=50.0, V_m=10.0, U_M=0.02), dict(V_M=1.0, V_m=0.9, U_M=3.0),
         dict(V_M=30.0, V_m=3.0, U_M=0.004), dict(V_M=2.0, V_m=1.9, U_M=0.5), dict(V_M=800.0, V_m=1.0, U_M=1.0)]

CASES = {
    **{f'smc-{m}': (FirstOrderSMC, [dict(kw, smoothing=m) for kw in SMC], False)
       for m in ('sign', 'sat', 'power', 'sigmoid', 'atan', 'tanh')},
    'smc-implicit': (FirstOrderSMC, [dict(kw, discretisation='implicit') for kw in SMC], False),
    **{f'reaching-{m}': (ReachingLaw, [dict(kw, reaching=m) for kw in REACH], False)
       for m in ('proportional', 'constant_rate', 'combined', 'power')},
    **{f'twisting-{form}-{src}': (Twisting, [dict(kw, twisting_form=form) for kw in TWIST], src == 'dy')
       for form in ('direct', 'integrated') for src in ('dy', 'increment')},
    **{f'suboptimal-{form}': (SubOptimal, [dict(kw, suboptimal_form=form) for kw in SUBOPT], False)
       for form in ('direct', 'integrated')},
    'prescribed-dy': (PrescribedLaw, PRESC, True),
    'prescribed-increment': (PrescribedLaw, PRESC, False),
    'drift': (DriftAlgorithm, DRIFT, False),
}


@pytest.mark.parametrize('case', CASES)
def test_batch_equals_the_single_runs(case):
    law_type, kws, use_dy = CASES[case]
    gains = [law_type.Gains(**kw) for kw in kws]
    _, _, batch = assert_batch_equals_single(law_type, gains, use_dy)
    assert np.isfinite(batch[:, [0, 1, 3, 4, 5]]).all()
    assert len(np.unique(batch[-50:].round(12), axis=1).T) == B   # the runs differ


@pytest.mark.parametrize('case', CASES)
def test_nan_stays_in_its_run(case):
    law_type, kws, use_dy = CASES[case]
    assert_nan_stays_in_its_run(law_type, [law_type.Gains(**kw) for kw in kws], use_dy)


@pytest.mark.parametrize('case', ['twisting-direct-dy', 'twisting-integrated-dy', 'prescribed-dy'])
def test_a_run_without_a_derivative_takes_its_own_increment(case):
    """``dy`` NaN in one run for a stretch (run 2, samples 100-159): that run falls back on its
    sampled increment there and its output changes; the other runs keep their ``dy`` and do
    not change at all."""
    law_type, kws, _ = CASES[case]
    gains = [law_type.Gains(**kw) for kw in kws]
    y, given = inputs(3, nan_at=())
    given[40:60, 1] = np.random.default_rng(4).normal(0, 1.0, 20)   # every run has its dy
    missing = given.copy()
    missing[100:160, 2] = np.nan
    with_dy, _ = run_batch(law_type, gains, y, given, True)
    without, _ = run_batch(law_type, gains, y, missing, True)
    others = [0, 1, 3, 4, 5]
    np.testing.assert_array_equal(without[:, others], with_dy[:, others])
    assert not np.array_equal(without[:, 2], with_dy[:, 2])


def test_batch_of_one_shape_and_state_start_as_floats():
    for law_type, kws, _ in CASES.values():
        law = law_type(law_type.Gains(**kws[1]), dt=DT)
        assert all(type(v) is float for v in law.internal())
        v = law.step(np.array([0.2, -0.1, 0.0]), np.array([1.0, np.nan, -1.0]))
        assert np.shape(v) == (3,)
        assert all(np.shape(x) in ((), (3,)) for x in law.internal())
        law.reset()
        assert all(type(v) is float for v in law.internal())


def test_the_single_run_path_stays_on_floats():
    y, dy = inputs(5)
    for law_type, kws, use_dy in CASES.values():
        law = law_type(law_type.Gains(**kws[0]), dt=DT)
        for k in range(60):
            v = law.step(float(y[k, 1]), float(dy[k, 1]) if use_dy else math.nan)
            assert type(v) is float, law_type.name
        assert all(type(x) is float for x in law.internal()), law_type.name


@pytest.mark.parametrize('law_type', [Twisting, SubOptimal, PrescribedLaw, DriftAlgorithm, KhanLaw])
@pytest.mark.parametrize('form', ['direct', 'integrated'])
def test_takeover_on_a_batch_is_the_takeover_of_each_run(law_type, form):
    """Takeover needs only a single run, but on arrays it must not break: it gives each run
    what the single-run takeover gives it."""
    opt = {Twisting: 'twisting_form', SubOptimal: 'suboptimal_form'}.get(law_type)
    if opt is None and form == 'integrated':
        pytest.skip('one form only')
    gains = law_type.Gains(**({opt: form} if opt else {}))
    u_now = np.array([0.5, -0.3, 0.0, 2.0, -0.01])
    y = np.array([0.2, -0.1, 0.0, 0.3, -0.4])
    batch = law_type(gains, dt=DT)
    batch.takeover(u_now, y)
    out = batch.step(y)
    for i in range(len(y)):
        single = law_type(gains, dt=DT)
        single.takeover(float(u_now[i]), float(y[i]))
        assert out[i] == single.step(float(y[i]))


VALUES = [0.0, -0.0, 0.3, -0.3, 1.0, -2.5, 1e-300, math.inf, -math.inf, math.nan]


def helper_cases():
    from hosm_ros.control import law as h
    from plant_sim import arrays
    return {
        'sign': (arrays.sign, 1), 'sign0': (h.sign0, 1), 'ssqrt': (h.ssqrt, 1), 'sqrt': (lambda x: h.sqrt(abs(x)), 1),
        'where': (lambda c, a, b: arrays.where(c > 0.0, a, b), 3),
        'select': (lambda c1, a, c2, b, d: h.select(c1 > 0.0, a, c2 < 0.0, b, d), 5),
        'clip': (lambda x: h.clip(x, -1.0, 1.0), 1),
        'relay': (h.relay, 4), 'bounded_rate': (h.bounded_rate, 6),
        'increment': (h.increment, 2), 'slope': (h.slope, 3), 'per_run': (h.per_run, 2),
    }


@pytest.mark.parametrize('name', list(helper_cases()))
def test_the_helpers_give_each_run_what_they_give_a_float(name):
    """Every helper of law.py (and the two of plant_sim.arrays the laws use most) on arrays
    equals the helper on each run's floats (zeros of both signs, infinities and NaN included),
    and on floats returns a float."""
    f, n = helper_cases()[name]
    rng = np.random.default_rng(7)
    args = [rng.choice(VALUES, 400) for _ in range(n)]
    with np.errstate(all='ignore'):
        batch = np.broadcast_to(f(*args), (400,))
        for i in range(400):
            one = f(*(float(a[i]) for a in args))
            assert type(one) is float, (name, [a[i] for a in args])
            assert one == batch[i] or (one != one and batch[i] != batch[i]), (name, [a[i] for a in args])
            assert math.copysign(1, one) == math.copysign(1, batch[i]) or one != one
        # a float mixed with arrays (state still a float, gains per run) gives the same
        mixed = np.broadcast_to(f(float(args[0][0]), *args[1:]), (400,))
        full = np.broadcast_to(f(np.full(400, args[0][0]), *args[1:]), (400,))
        np.testing.assert_array_equal(mixed, full)


def test_smc_gains_with_a_zero_layer_in_one_run_give_no_warning():
    """``delta = 0`` is allowed with ``sign`` smoothing: the cached ``1/delta`` of that run is inf,
    computed without a division warning, and the runs step as they do alone."""
    import warnings
    gains = [FirstOrderSMC.Gains(delta=0.0), FirstOrderSMC.Gains(delta=0.1, K=2.0)]
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        law = FirstOrderSMC(stack_params(gains), dt=DT)
        u = law.step(np.array([0.3, -0.2]))
    np.testing.assert_array_equal(u, [FirstOrderSMC(g, dt=DT).step(y) for g, y in zip(gains, (0.3, -0.2))])
