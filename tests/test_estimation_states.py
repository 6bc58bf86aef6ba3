"""State estimates from a log: the numpy Savitzky-Golay derivative equals SciPy's; the IP02
cart's velocity follows a step of its acceleration; positions rebuilt from velocities are the
encoder's."""

import dataclasses

import numpy as np
import pytest
from scipy.signal import savgol_filter
from test_estimation_common import HANDOUT, TRUE, driven

from estimation import fit, measured_states
from estimation.preprocessing.states import kinked_derivative, positions_from_velocities, savgol_derivative
from lfjc_opt.simulation.plant import simulate_states


@pytest.mark.parametrize("n, window", [(1000, 21), (21, 21), (50, 5)])
def test_savgol_derivative_equals_scipys(n, window):
    y = 1e-3 * np.cumsum(np.random.default_rng(n).normal(size=n))
    expected = savgol_filter(y, window, 2, deriv=1, delta=1e-3)
    assert np.allclose(savgol_derivative(y, window, 1e-3), expected, rtol=0, atol=1e-12 * np.max(np.abs(expected)))


def test_the_kinked_derivative_is_exact_across_a_step_of_the_acceleration():
    """A cart at 0.2 m/s whose acceleration steps from -3 to 40 m/s² at a sample, with a cubic
    term: the kinked fit gives its velocity there exactly, a quadratic across the step is off
    by a quarter of the velocity gained over its half window (about 5 %)."""
    Ts, window = 1e-3, 31
    t = (np.arange(201) - 100) * Ts
    x = 0.2 * t + np.where(t < 0, -1.5, 20.0) * t**2 + 30.0 * t**3
    kinked = kinked_derivative(x, window, Ts)
    assert kinked.size == x.size - window + 1
    assert kinked[100 - window // 2] == pytest.approx(0.2, abs=1e-9)
    assert abs(savgol_derivative(x, 21, Ts)[100] - 0.2) > 0.04
    assert np.allclose(kinked_derivative(30.0 * t**3, window, Ts), 90.0 * t[15:-15] ** 2, rtol=0, atol=1e-9)


def test_measured_velocities_follow_the_simulated_ones():
    """The positions are the log's; the velocities smoothed from the noisy, quantised encoders
    follow the true ones within 2 % of their range (RMS), where differencing the encoders (3 cm/s
    RMS) or a 5 ms lag (1.5 cm/s) would not."""
    log = driven(0, duration=3.0)
    X = measured_states(log)
    truth = simulate_states(TRUE, log.t, log.vm)
    assert np.array_equal(X[:, :2], np.column_stack([log.xc, log.x2]))
    for j in (2, 3):
        error = X[:, j] - truth[:, j]
        assert np.sqrt(np.mean(error**2)) < 0.02 * np.ptp(truth[:, j]) and np.max(np.abs(error)) < 0.01, j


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


def test_a_velocity_only_log_started_with_the_spring_stretched_gives_the_rig():
    """The rebuilt positions start at 0 on both carts: the initial spring deflection (3 mm here)
    is the fit's one unknown offset per log, seen by the spring only (the measured positions
    shift with it), so the prediction-error fit still finds the rig."""
    command = driven(3, duration=2.0)
    X = simulate_states(TRUE, command.t, command.vm, np.array([3e-3, 0.0, 0.0, 0.0]))
    rng = np.random.default_rng(11)
    encoders = np.round((X[:, :2] + rng.normal(0.0, 2e-5, X[:, :2].shape)) / 22.75e-6) * 22.75e-6
    log = velocity_only(dataclasses.replace(command, xc=encoders[:, 0], x2=encoders[:, 1]))
    r = fit(log, HANDOUT, ("Ks", "Beq1", "Beq2"), objective="prediction")
    assert r.usable
    for name, tol in (("Ks", 0.01), ("Beq1", 0.03), ("Beq2", 0.1)):
        assert r.estimates[name] == pytest.approx(getattr(TRUE, name), rel=tol), name
    assert np.max(np.abs(r.simulated[0][:, 0] - positions_from_velocities(log).xc)) < 1e-3  # the rebuilt frame


def test_a_cart_that_never_moves_weighs_as_its_encoder_not_as_a_noise_free_signal():
    from estimation.preprocessing.noise import noise_level, quantisation_floor  # noqa: PLC0415

    still = np.full(1000, 3 * 22.7485e-6)
    assert noise_level(still) == pytest.approx(1e-12)  # no noise seen at all
    assert quantisation_floor(still, 22.7485e-6) == pytest.approx(22.7485e-6 / np.sqrt(12))
    grid = 4.66e-6 * np.round(np.cumsum(np.random.default_rng(0).normal(0, 3, 1000)))
    assert quantisation_floor(grid, 22.7485e-6) == pytest.approx(4.66e-6 / np.sqrt(12))  # the signal's own grid
