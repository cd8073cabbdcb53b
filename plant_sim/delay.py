"""The recorded past of a scalar signal against a monotone key (the crank angle).

A model whose right-hand side reads the past of one of its signals gets one of these from its
:class:`plant_sim.simulation.Simulation` (see there for the protocol).
"""

from __future__ import annotations

import bisect

from plant_sim.model import ModelError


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
