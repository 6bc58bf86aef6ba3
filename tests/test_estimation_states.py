"""State estimates from a log: the numpy Savitzky-Golay derivative equals SciPy's; positions
rebuilt from velocities are the encoder's."""

import dataclasses

import numpy as np
import pytest
from scipy.signal import savgol_filter

from estimation import measured_states
from estimation.states import positions_from_velocities, savgol_derivative
from test_estimation_common import driven


@pytest.mark.parametrize("n, window", [(1000, 21), (21, 21), (50, 5)])
def test_savgol_derivative_equals_scipys(n, window):
    y = 1e-3 * np.cumsum(np.random.default_rng(n).normal(size=n))
    expected = savgol_filter(y, window, 2, deriv=1, delta=1e-3)
    assert np.allclose(savgol_derivative(y, window, 1e-3), expected, rtol=0, atol=1e-12 * np.max(np.abs(expected)))


def test_measured_velocities_follow_the_simulated_ones():
    log = driven(0, duration=3.0)
    X = measured_states(log)
    assert np.array_equal(X[:, :2], np.column_stack([log.xc, log.x2]))
    assert np.all(np.isfinite(X)) and np.max(np.abs(X[:, 2:])) > 0.01


def velocity_only(log):
    """`log` as lab software logs velocities: backward differences of the encoder positions, no positions."""
    v = {name: np.diff(getattr(log, pos), prepend=getattr(log, pos)[0]) / log.Ts
         for pos, name in (("xc", "dxc"), ("x2", "dx2"))}
    return dataclasses.replace(log, xc=None, x2=None, **v)


def test_positions_rebuilt_from_backward_difference_velocities_are_exact():
    log = driven(1, duration=1.0)
    rebuilt = positions_from_velocities(velocity_only(log))
    for name in ("xc", "x2"):
        assert np.allclose(getattr(rebuilt, name), getattr(log, name) - getattr(log, name)[0], rtol=0, atol=1e-12)
    assert rebuilt.dxc is not None and positions_from_velocities(log) is log
