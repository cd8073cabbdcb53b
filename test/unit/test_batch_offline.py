"""The offline driver's overrides and its batch form (issue 14).

``simulate(..., overrides=...)`` applies ``{node: {parameter: value}}`` as ``hosm launch --set``
does; ``simulate_batch`` steps several runs of a scenario together and must give, run by run,
what ``simulate`` gives with that run's overrides.
"""

from __future__ import annotations

import numpy as np
import pytest

from hosm_ros.cli.overrides import OverrideError
from hosm_ros.offline import simulate


def test_overrides_change_the_run_as_launch_set_does():
    base = simulate('motor_position', duration=0.5)
    same = simulate('motor_position', duration=0.5, overrides={'controller': {'lam': 0.294}})
    finer = simulate('motor_position', duration=0.5,
                     overrides={'motor_plant': {'dt': 5e-4}, 'controller': {'dt': 5e-4, 'u0': [0.25]}})
    assert np.array_equal(base.u, same.u)   # the file's value given again: the same run
    assert len(finer.t) == 2 * len(base.t)
    assert not np.allclose(finer.u[::2], base.u)


def test_plant_duration_override_sets_the_run_length():
    run = simulate('motor_position', overrides={'motor_plant': {'duration': 0.25}})
    assert len(run.t) == 250


@pytest.mark.parametrize(('overrides', 'words'), [
    ({'plant': {'dt': 1e-4}}, "no node of scenario motor_position: 'plant'"),
    ({'controller': {'lamm': 1.0}}, "has no parameter 'lamm'"),
])
def test_unknown_override_is_refused_with_the_launch_message(overrides, words):
    with pytest.raises(OverrideError, match=words):
        simulate('motor_position', duration=0.1, overrides=overrides)
