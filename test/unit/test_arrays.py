"""plant_sim.arrays: each helper on a batch equals the helper run by run, NaN stays in its run.

The values cover signs, zeros (both signs), large and tiny magnitudes, infinities and NaN.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant_sim.arrays import as_value, clip, is_batch, isfinite, maximum, minimum, runs, sign, spow, stack, where

VALUES = np.array([-3.5, -1.0, -1e-300, -0.0, 0.0, 1e-300, 0.25, 1.0, 7.0, 1e300, -math.inf, math.inf, math.nan])
OTHERS = np.roll(VALUES, 5)                   # a second argument that differs from the first in every run
FINITE = np.isfinite(VALUES)
#: Runs where neither argument is NaN: there one run and a batch agree. With a NaN, Python's
#: min/max answer by argument order (max(0.5, nan) is 0.5) and numpy's give NaN: a batch keeps a
#: failed run failed (tested below), which the driver ends anyway (contract rule 3).
NUMBERS = ~np.isnan(VALUES) & ~np.isnan(OTHERS)


def assert_same(batch, single) -> None:
    """Equal entry by entry, NaN where NaN, with the single run's type a Python scalar."""
    assert is_batch(batch) and batch.shape == single.shape
    np.testing.assert_array_equal(batch, single)


def test_single_run_helpers_give_python_scalars():
    assert type(where(True, 1.0, 2.0)) is float
    assert type(sign(-2.0)) is float and type(sign(0.0)) is float
    assert type(clip(5.0, 0.0, 1.0)) is float and type(maximum(1.0, 2.0)) is float
    assert type(minimum(1.0, 2.0)) is float and type(spow(-8.0, 1 / 3)) is float
    assert type(isfinite(1.0)) is bool and type(as_value(np.float64(2.0))) is float
    assert stack(1.0, 2.0).dtype == float and stack(1.0, 2.0).shape == (2,)
    assert not is_batch(1.0) and not is_batch(np.float64(1.0)) and not is_batch(np.array(1.0))


def test_where_per_run_equals_the_conditional_of_each_run():
    condition = VALUES > 0.0
    assert_same(where(condition, VALUES, OTHERS), np.array([a if c else b for c, a, b in zip(condition, VALUES, OTHERS)]))
    assert_same(where(condition, 1.0, OTHERS), np.array([1.0 if c else b for c, b in zip(condition, OTHERS)]))


def test_sign_per_run_equals_the_single_run():
    assert_same(sign(VALUES), np.array([sign(float(v)) for v in VALUES]))
    assert sign(-0.0) == 0.0 and math.isnan(sign(math.nan)) and math.isnan(sign(VALUES)[-1])


@pytest.mark.parametrize('helper', [maximum, minimum])
def test_maximum_minimum_per_run_equal_the_single_run(helper):
    a, b = VALUES[NUMBERS], OTHERS[NUMBERS]
    assert_same(helper(a, b), np.array([helper(float(p), float(q)) for p, q in zip(a, b)]))
    assert_same(helper(a, 0.5), np.array([helper(float(p), 0.5) for p in a]))
    assert_same(helper(0.5, a), np.array([helper(0.5, float(p)) for p in a]))


def test_maximum_minimum_keep_nan_in_a_batch():
    # Python's max(0.5, nan) is 0.5, numpy's is nan: in a batch a failed run stays failed
    assert np.isnan(maximum(0.5, VALUES)[-1]) and np.isnan(minimum(VALUES, 0.5)[-1])


def test_clip_per_run_equals_the_single_run_and_keeps_nan():
    numbers = VALUES[~np.isnan(VALUES)]
    assert_same(clip(numbers, -1.0, 2.0), np.array([clip(float(a), -1.0, 2.0) for a in numbers]))
    lower, upper = np.full(numbers.size, -2.0), np.linspace(0.0, 12.0, numbers.size)
    expected = np.array([clip(float(a), float(lo), float(hi)) for a, lo, hi in zip(numbers, lower, upper)])
    assert_same(clip(numbers, lower, upper), expected)
    assert_same(clip(0.5, lower, upper), np.array([clip(0.5, -2.0, float(hi)) for hi in upper]))
    assert np.isnan(clip(VALUES, -1.0, 2.0)[-1])


def test_isfinite_per_run():
    assert_same(isfinite(VALUES), np.array([math.isfinite(v) for v in VALUES]))


@pytest.mark.parametrize('power', [0.5, 1.0 / 3.0, 2.0, 0.0])
def test_spow_per_run_equals_the_single_run(power):
    finite = VALUES[FINITE & (np.abs(VALUES) < 1e100)]   # 1e300 ** 2 overflows: inf in a batch, OverflowError alone
    single = np.array([spow(float(v), power) for v in finite])
    np.testing.assert_allclose(spow(finite, power), single, rtol=1e-15, atol=0.0)
    assert np.array_equal(np.sign(spow(finite, power)), np.sign(single))
    with np.errstate(over='ignore'):
        assert spow(0.0, power) == 0.0 and np.isnan(spow(VALUES, power)[-1])


def test_spow_is_odd_and_homogeneous():
    x = np.linspace(-5.0, 5.0, 41)
    np.testing.assert_allclose(spow(-x, 0.5), -spow(x, 0.5), rtol=0.0, atol=0.0)
    np.testing.assert_allclose(spow(4.0 * x, 0.5), 2.0 * spow(x, 0.5), rtol=1e-15)


def test_as_value():
    assert as_value(np.float64(3.0)) == 3.0 and type(as_value(np.array(3.0))) is float
    batch = np.arange(3.0)
    assert as_value(batch) is batch


def test_stack_repeats_shared_entries_for_every_run():
    batch = np.array([1.0, 2.0, 3.0])
    v = stack(batch, 5.0, -batch)
    assert v.shape == (3, 3) and v.dtype == float
    np.testing.assert_array_equal(v, [[1.0, 2.0, 3.0], [5.0, 5.0, 5.0], [-1.0, -2.0, -3.0]])
    for i in range(3):
        np.testing.assert_array_equal(v[:, i], stack(float(batch[i]), 5.0, float(-batch[i])))
    v[1, 0] = 9.0                            # a copy: writing one run leaves the others alone
    assert v[1, 1] == 5.0


def test_runs_counts_the_runs_and_refuses_mixed_sizes():
    assert runs(1.0, 2.0) is None
    assert runs(1.0, np.zeros(4), np.zeros((3, 4))) == 4
    with pytest.raises(ValueError, match=r'different numbers of runs: \[3, 4\]'):
        runs(np.zeros(3), np.zeros(4))


def test_nan_in_one_run_does_not_reach_another():
    x = np.array([1.0, math.nan, -2.0])
    with np.errstate(all='ignore'):
        results = [where(x > 0, x, -x), sign(x), clip(x, -1.0, 1.0), maximum(x, 0.0), minimum(x, 0.0), spow(x, 0.5),
                   stack(x, 1.0)[0]]
    for r in results:
        assert np.isnan(r[1]) and np.all(np.isfinite(r[[0, 2]]))
    assert not isfinite(x)[1] and isfinite(x)[[0, 2]].all()
