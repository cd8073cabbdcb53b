"""The recorded past of a scalar signal against a monotone key (the crank angle).

A model whose right-hand side reads the past of one of its signals gets one of these from its
:class:`plant_sim.simulation.Simulation` (see there for the protocol): a :class:`DelayLine`
for a single run, a :class:`BatchDelayLine` (:func:`batch_line`) for a batch of runs stepped
together, whose methods take and return one value per run (:mod:`plant_sim.arrays`).
"""

from __future__ import annotations

import bisect

import numpy as np

from plant_sim.arrays import Value
from plant_sim.model import FloatArray, ModelError


class DelayLine:
    """The recorded past of a scalar signal against a monotone key, read by linear interpolation.

    The key integrates a positive rate (the crank angle, of ``N``) by the trapezoidal rule
    over each interval between samples: :meth:`key_at` gives it at a time ``t`` after the last
    sample from the rate there, and :meth:`record` appends the sample at the end of a step.
    The rule's error per step is ``dt^3/12 |rate''|``: for the engine in its super-twisting
    scenarios (``|N''|`` up to 1.1e4 rad/s^3 at the speed steps, ``dt = 1 ms``) at most 9e-7
    rad a step and 1e-5 rad over an 11 s run (measured against Simpson's rule on the same
    samples), against the ``N dt`` = 0.3 rad between samples.

    ``at(key)`` interpolates linearly between the two samples around ``key``; ``mean(a, b)``
    is the mean over ``[a, b]`` of that piecewise-linear signal (exact: a running trapezoid
    integral with the partial intervals at both ends). Keys before the first sample read the
    first value; keys after the last one are refused (the past is not known yet). Samples
    more than ``span`` behind the last key are dropped, in blocks, so a long run keeps
    ``span / (key per sample)`` samples and not its whole history.
    """

    #: Dropped samples are deleted once this many have accumulated (amortised O(1) per sample).
    PRUNE_BLOCK = 1024

    def __init__(self, span: float, key: float, value: float, t: float = 0.0, rate: float = 0.0):
        if not span > 0.0:
            msg = f'delay line span must be > 0, got {span}'
            raise ModelError(msg)
        self.span = span
        self._keys, self._values, self._integral = [float(key)], [float(value)], [0.0]
        self._pruned = False
        self._t, self._rate = float(t), float(rate)

    def __len__(self) -> int:
        return len(self._keys)

    @property
    def last_key(self) -> float:
        return self._keys[-1]

    def key_at(self, t: float, rate: float) -> float:
        """The key at time ``t`` (from the last sample on) where its rate is ``rate`` (trapezoidal rule)."""
        return self._keys[-1] + 0.5 * (self._rate + rate) * (t - self._t)

    def advance(self, t: float, rate: float, value: float) -> None:
        """Append the sample at time ``t`` with the key's rate ``rate`` there and the signal ``value``."""
        self.record(self.key_at(t, rate), value)
        self._t, self._rate = float(t), float(rate)

    def record(self, key: float, value: float) -> None:
        """Append the sample ``(key, value)``; ``key`` must exceed the last key."""
        keys, values = self._keys, self._values
        if not key > keys[-1]:
            msg = f'delay line keys must increase: {key!r} after {keys[-1]!r}'
            raise ModelError(msg)
        self._integral.append(self._integral[-1] + 0.5 * (values[-1] + value) * (key - keys[-1]))
        keys.append(float(key))
        values.append(float(value))
        stale = bisect.bisect_left(keys, key - self.span) - 1
        if stale >= self.PRUNE_BLOCK:
            del keys[:stale], values[:stale], self._integral[:stale]
            self._pruned = True

    def _locate(self, key: float) -> int:
        if key > self._keys[-1]:
            msg = (f'delay line read at key {key:.6g} beyond its last sample {self._keys[-1]:.6g}: the delay '
                   f'is shorter than one control period; shorten dt')
            raise ModelError(msg)
        if key < self._keys[0] and self._pruned:
            msg = (f'delay line read at key {key:.6g}, more than its span {self.span:g} before its last '
                   f'sample {self._keys[-1]:.6g}')
            raise ModelError(msg)
        return bisect.bisect_right(self._keys, key) - 1

    def at(self, key: float) -> float:
        """The signal at ``key``, interpolated linearly between the samples around it."""
        i = self._locate(key)
        keys, values = self._keys, self._values
        if i < 0:
            return values[0]
        if i == len(keys) - 1:
            return values[i]
        w = (key - keys[i]) / (keys[i + 1] - keys[i])
        return values[i] + w * (values[i + 1] - values[i])

    def integral(self, key: float) -> float:
        """The integral of the interpolated signal from the first sample to ``key`` (negative before it)."""
        i = self._locate(key)
        keys, values = self._keys, self._values
        if i < 0:
            return (key - keys[0]) * values[0]
        if i == len(keys) - 1:
            return self._integral[i]
        s = key - keys[i]
        slope = (values[i + 1] - values[i]) / (keys[i + 1] - keys[i])
        return self._integral[i] + s * (values[i] + 0.5 * slope * s)

    def mean(self, a: float, b: float) -> float:
        """The mean of the interpolated signal over ``[a, b]``, ``a < b``."""
        if not b > a:
            msg = f'delay line mean needs a < b, got [{a!r}, {b!r}]'
            raise ModelError(msg)
        return (self.integral(b) - self.integral(a)) / (b - a)


class BatchDelayLine:
    """One :class:`DelayLine` per run for a batch of ``B`` runs stepped in lockstep (``hosm sweep``).

    Every method takes and returns per-run values (arrays ``(B,)``; a float is given to every
    run) and computes, run by run, exactly what :class:`DelayLine` computes for that run: the
    same trapezoidal key, linear interpolation and running integral, in the same order, so a
    run of the batch is bit-identical to the single run. The samples of all runs are appended
    together (one per control period), so they are held as rows of ``(samples, B)`` arrays,
    each column one run's line with its own keys.

    A read finds, per run, the sample at or before its key. First where the last read of the
    same shape found it, if that is still every run's (an integrator's stages read about one
    sample apart: a check of two keys per run); else by counting the samples at or before it
    within a window at the end of the rows: a read at most ``span`` behind its run's last key
    (every read of the model that sets ``span``) is in the window, which starts at the last row
    whose key is that far behind in every run; a read further back counts over all rows. The
    count is one comparison of the window with the keys, ``O(window * B)``; a choice made on
    measurements (CPU time on the loaded 2-core machine, the engine's window of 34 rows, 3 pi
    of crank at 300 rad/s and 1 ms): counting takes 20 us at B = 5 and 60 us at B = 1000,
    against 19 us and 3.5-5 ms for ``np.searchsorted`` run by run; the check of the last rows
    16 and 24 us. The IC engine's batch step at B = 1000 (RK4, 10 sub-steps) costs 8.7 ms
    with ``delayed`` and 11.4 ms with ``sampled`` torque, against 4.4 ms ``continuous``.

    Where :class:`DelayLine` raises for one run, the batch gives NaN for that run and goes on
    with the others (a run that fails is ended by its driver and NaN never reaches another
    run): a read beyond a run's last sample, ``mean(a, b)`` with ``b <= a``, a read of a run
    whose keys stopped increasing (from that record on, every read of that run is NaN), and a
    read before the first row held once rows were dropped. Rows behind the window are dropped
    when the buffer fills (at least half of it each time, amortised O(B) per sample), so a
    read more than ``span`` back may find NaN where the single line, which drops in blocks of
    :attr:`DelayLine.PRUNE_BLOCK` samples, still has the value; within ``span`` both agree.
    """

    #: Rows held at the start (a choice: the buffer doubles when the window fills it).
    INITIAL_ROWS = 64

    def __init__(self, span: float, key: Value, value: Value, t: float = 0.0, rate: Value = 0.0):
        if not span > 0.0:
            msg = f'delay line span must be > 0, got {span}'
            raise ModelError(msg)
        value = np.array(value, dtype=float)
        if value.ndim != 1:
            msg = f'a batch delay line needs one value per run, shape (B,), got shape {value.shape}'
            raise ModelError(msg)
        self.span = span
        runs = value.shape[0]
        self._keys = np.empty((self.INITIAL_ROWS, runs))
        self._values = np.empty_like(self._keys)
        self._integral = np.empty_like(self._keys)
        self._keys[0], self._values[0], self._integral[0] = key, value, 0.0
        self._size = 1                          # rows in use
        self._window = 0                        # first row a read within span can need
        self._pruned = False
        self._broken = np.zeros(runs, dtype=bool)
        self._columns = np.arange(runs)
        self._hints: dict[tuple[int, ...], FloatArray] = {}   # the rows of the last read, by the reads' shape
        self._t, self._rate = float(t), np.array(np.broadcast_to(rate, (runs,)), dtype=float)

    def __len__(self) -> int:
        return self._size

    @property
    def runs(self) -> int:
        return self._keys.shape[1]

    @property
    def last_key(self) -> FloatArray:
        return self._keys[self._size - 1].copy()

    def key_at(self, t: float, rate: Value) -> FloatArray:
        """The key of every run at time ``t`` from its last sample on, where its rate is ``rate``."""
        return self._keys[self._size - 1] + 0.5 * (self._rate + rate) * (t - self._t)

    def advance(self, t: float, rate: Value, value: Value) -> None:
        """Append every run's sample at time ``t``: the key's rate ``rate`` there and the signal ``value``."""
        self.record(self.key_at(t, rate), value)
        self._t, self._rate = float(t), np.array(np.broadcast_to(rate, (self.runs,)), dtype=float)

    def record(self, key: Value, value: Value) -> None:
        """Append every run's sample ``(key, value)``; a run whose key does not exceed its last one
        is broken from here on (its reads are NaN)."""
        if self._size == self._keys.shape[0]:
            self._make_room()
        i, keys, values = self._size, self._keys, self._values
        with np.errstate(all='ignore'):
            self._broken |= ~(key > keys[i - 1])
            keys[i], values[i] = key, value
            self._integral[i] = self._integral[i - 1] + 0.5 * (values[i - 1] + values[i]) * (keys[i] - keys[i - 1])
        self._size = i + 1
        self._move_window()

    def _move_window(self) -> None:
        """Move the window's start to the last row at or before ``last key - span`` in every live run."""
        n, start, keys = self._size, self._window, self._keys
        behind = start + np.count_nonzero(keys[start:n] <= keys[n - 1] - self.span, axis=0)
        live = behind[~self._broken]
        self._window = max(int(live.min()) - 1, 0) if live.size else n - 1

    def _make_room(self) -> None:
        """Drop the rows before the window, or double the buffer if that frees less than half of it."""
        start, n = self._window, self._size
        if start >= self._keys.shape[0] // 2:
            for rows in (self._keys, self._values, self._integral):
                rows[:n - start] = rows[start:n]
            self._size, self._window, self._pruned = n - start, 0, True
            self._hints.clear()
            return
        grown = 2 * self._keys.shape[0]
        self._keys, self._values, self._integral = (np.concatenate([rows, np.empty_like(rows)])[:grown]
                                                    for rows in (self._keys, self._values, self._integral))

    def _per_run(self, key: Value) -> FloatArray:
        key = np.asarray(key, dtype=float)
        return key if key.shape[-1:] == (self.runs,) else np.broadcast_to(key, (self.runs,))

    def _count(self, rows: FloatArray, key: FloatArray) -> FloatArray:
        """Per run (and per row of ``key``, ``(..., B)``), how many of ``rows`` ``(r, B)`` are at or before ``key``."""
        shaped = rows.reshape((rows.shape[0],) + (1,) * (key.ndim - 1) + (self.runs,))
        return np.count_nonzero(shaped <= key, axis=0)

    def _locate(self, key: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Per run, the row of the last sample at or before ``key`` (-1 before the first) and
        whether the read is refused (NaN)."""
        n, start, keys = self._size, self._window, self._keys
        row = self._hinted(key)
        if row is None:                            # count the samples at or before the keys
            count = self._count(keys[start:n], key)
            row = start - 1 + count
            if start and not count.all():          # a read before the window: count over all rows
                row = np.where(count == 0, self._count(keys[:n], key) - 1, row)
            self._hints[key.shape] = row
        refused = ~(key <= keys[n - 1]) | self._broken
        if self._pruned:
            refused |= key < keys[0]
        return row, refused

    def _hinted(self, key: FloatArray) -> FloatArray | None:
        """The rows of the last read of this shape if they are still every key's (the reads of an
        integrator's stages move by about one sample at a time), else None."""
        row = self._hints.get(key.shape)
        if row is None or self._size < 2:
            return None
        keys, runs = self._keys.ravel(), self.runs
        row = np.minimum(row, self._size - 2)
        at = row * runs + self._columns
        if ((keys[at] <= key) & (key < keys[at + runs]) | self._broken).all():   # a broken run is refused
            return row
        return None

    def _around(self, row: FloatArray) -> tuple[FloatArray, ...]:
        """Per run, the keys and values of the samples ``lo`` and ``lo + 1`` around ``row`` and the
        integral at ``lo`` (``lo`` is ``row`` clipped to the intervals; needs two samples)."""
        runs = self.runs
        lo = np.clip(row, 0, self._size - 2) * runs + self._columns
        hi = lo + runs
        keys, values = self._keys.ravel(), self._values.ravel()
        return keys[lo], keys[hi], values[lo], values[hi], self._integral.ravel()[lo]

    def at(self, key: Value) -> FloatArray:
        """Every run's signal at its ``key``, interpolated linearly between the samples around it."""
        key = self._per_run(key)
        row, refused = self._locate(key)
        n, values = self._size, self._values
        if n == 1:
            value = values[0]
        else:
            k0, k1, v0, v1, _ = self._around(row)
            value = np.where(row < 0, values[0], np.where(row == n - 1, values[n - 1],
                                                          v0 + (key - k0) / (k1 - k0) * (v1 - v0)))
        return np.where(refused, np.nan, value)

    def integral(self, key: Value) -> FloatArray:
        """Every run's integral of its interpolated signal from its first sample to ``key``."""
        key = self._per_run(key)
        row, refused = self._locate(key)
        n = self._size
        first = (key - self._keys[0]) * self._values[0]
        if n == 1:
            value = np.where(row < 0, first, self._integral[0])
        else:
            k0, k1, v0, v1, i0 = self._around(row)
            s = key - k0
            inside = i0 + s * (v0 + 0.5 * ((v1 - v0) / (k1 - k0)) * s)
            value = np.where(row < 0, first, np.where(row == n - 1, self._integral[n - 1], inside))
        return np.where(refused, np.nan, value)

    def mean(self, a: Value, b: Value) -> FloatArray:
        """Every run's mean of its interpolated signal over ``[a, b]`` (NaN where not ``a < b``)."""
        keys = np.empty((2, self.runs))
        keys[0], keys[1] = b, a                 # both ends located in one count
        at_b, at_a = self.integral(keys)
        return (at_b - at_a) / np.where(b > a, b - a, np.nan)


def batch_line(span: float, key: Value, value: Value, t: float = 0.0, rate: Value = 0.0) -> BatchDelayLine:
    """A :class:`BatchDelayLine`: one delay line per run, started at ``key`` (shared or ``(B,)``)
    with the runs' ``value`` ``(B,)`` at time ``t``, where the key's rates are ``rate``."""
    return BatchDelayLine(span, key, value, t, rate)
