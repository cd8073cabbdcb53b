"""Sliding variables built from measured outputs, one per control channel.

A surface is a formula of the plant's outputs (by name), the sim time ``t``, the channel's
reference ``r`` and its tracking error ``e = y_tracked - r``, written in the whitelisted
language of :mod:`hosm_ros.control.expressions`. The relative-degree-2 surfaces of Khan
(2003) §5.2 and §7.2.2 are linear: the DC motor's position surface (eq. 7.3)
``s = s1 (theta - theta_r) + omega`` is ``"5*e + omega"`` with ``s1 = 5``, its speed surface
(eq. 7.12) ``s = omega - omega_r`` is ``"e"``; a tank level ``h1 - h1_r`` is ``"e"`` as well.

One run or a batch (:mod:`plant_sim.arrays`): with outputs ``y`` of shape ``(ny, B)`` the
error and ``s`` are ``(B,)`` arrays, entry ``j`` what run ``j``'s outputs alone give (the
expression's batch form, :meth:`~hosm_ros.control.expressions.Expression.batch`).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from hosm_ros.control.expressions import Expression, free_names

#: Names a surface may use besides the plant's outputs.
SURFACE_VARIABLES = ('t', 'r', 'e')


class SurfaceError(ValueError):
    """The surface refers to outputs the plant does not have."""


def missing_outputs(names: Iterable[str], outputs: Sequence[str]) -> str:
    """Why ``names`` (outputs a parameter refers to) are refused, or '' when the plant has them
    all: each missing name with its close matches among ``outputs``."""
    missing = sorted(set(names) - set(outputs))
    if not missing:
        return ''
    shown = []
    for name in missing:
        close = difflib.get_close_matches(name, outputs, n=3)
        shown.append(f'{name} (did you mean {" or ".join(close)}?)' if close else name)
    return f'the plant has no output {", ".join(shown)} (it has {", ".join(outputs)})'


class Surface:
    """``s = expression(y, t, r, e)`` for one channel tracking output ``tracked``."""

    def __init__(self, text: str, tracked: str):
        self.text = text
        self.tracked = tracked
        self.names = free_names(text) - set(SURFACE_VARIABLES)
        self._compiled: Expression | None = None
        self._bound: tuple[str, ...] = ()
        self._tracked_index = -1

    def bind(self, output_names: Sequence[str]) -> None:
        """Compile against a plant's output names (done once per plant)."""
        outputs = tuple(output_names)
        reason = missing_outputs(self.names | {self.tracked}, outputs)
        if reason:
            raise SurfaceError(reason)
        self._compiled = Expression(self.text, (*outputs, *SURFACE_VARIABLES))
        self._bound = outputs
        self._tracked_index = outputs.index(self.tracked)

    def error(self, y: Sequence[float], reference: float) -> float:
        """``e = y_tracked - r`` (per run for outputs ``(ny, B)``)."""
        tracked = y[self._tracked_index]
        return (tracked if tracked.__class__ is np.ndarray else float(tracked)) - reference

    def value(self, y: Sequence[float], output_names: Sequence[str], t: float, reference: float) -> float:
        """``s`` at outputs ``y`` (``(ny,)``, or ``(ny, B)``: one ``s`` per run)."""
        if self._compiled is None or tuple(output_names) != self._bound:
            self.bind(output_names)
        e = self.error(y, reference)
        env = [*y, t, reference, e]
        return self._compiled.batch(env) if e.__class__ is np.ndarray else self._compiled(env)

    def value_at(self, env: Sequence[float]) -> float:
        """``s`` of one run at ``env = [*y, t, r, e]`` (bound): the controller's step builds
        ``env`` once (:meth:`value` builds it again)."""
        return self._compiled(env)

    def batch_value(self, env: Sequence[Any]) -> np.ndarray:
        """``s`` per run at ``env = [*y, t, r, e]`` of a batch (bound, under the caller's
        ``numpy.errstate(all='ignore')``): the controller's batch step builds ``env`` once."""
        return self._compiled.batch(env, quiet=True)
