"""Sliding variables built from measured outputs.

The relative-degree-2 surfaces of Khan (2003) §5.2 and §7.2.2 are linear in measured signals:
the DC motor's position surface (eq. 7.3) is ``s = s1 (theta - theta_r) + omega`` and its
speed surface (eq. 7.12) ``s = omega - omega_r``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np


class SurfaceError(ValueError):
    """The surface refers to outputs the plant does not have."""


class LinearSurface:
    """``s = sum_i c_i (y_i - r_i)``, with ``r_i`` the reference on the tracked output, else 0.

    Parameters
    ----------
    outputs
        Output names ``y_i`` (``("theta", "omega")``).
    gains
        Coefficients ``c_i`` (``(s1, 1.0)``); positive coefficients make a two-term surface
        Hurwitz.
    tracked
        The output that follows the reference.
    """

    def __init__(self, outputs: Sequence[str], gains: Sequence[float], tracked: str):
        if len(outputs) != len(gains) or not outputs:
            msg = f'surface needs one gain per output, got {list(outputs)} and {list(gains)}'
            raise SurfaceError(msg)
        if tracked not in outputs:
            msg = f'tracked output {tracked!r} is not among the surface outputs {list(outputs)}'
            raise SurfaceError(msg)
        self.outputs = tuple(outputs)
        self.gains = np.asarray(gains, dtype=float)
        self._tracked = self.outputs.index(tracked)
        self._indices: tuple[int, ...] | None = None
        self._names: tuple[str, ...] = ()

    def bind(self, output_names: Sequence[str]) -> None:
        """Resolve the surface's outputs against a plant's output names (done once)."""
        missing = [o for o in self.outputs if o not in output_names]
        if missing:
            msg = f'the plant has no output {", ".join(missing)} (it has {", ".join(output_names)})'
            raise SurfaceError(msg)
        self._names = tuple(output_names)
        self._indices = tuple(self._names.index(o) for o in self.outputs)

    def value(self, y: Sequence[float] | np.ndarray, reference: float,
              output_names: Sequence[str] | None = None) -> float:
        if output_names is not None and tuple(output_names) != self._names:
            self.bind(output_names)
        if self._indices is None:
            msg = 'surface is not bound to a plant: call bind(output_names) first'
            raise SurfaceError(msg)
        e = np.asarray(y, dtype=float)[list(self._indices)]
        e[self._tracked] -= reference
        return float(self.gains @ e)

    def value_by_name(self, outputs: Mapping[str, float], reference: float) -> float:
        names = tuple(outputs)
        return self.value([outputs[n] for n in names], reference, names)
