"""Noise level of a sampled signal, for weighting residuals and thresholding peaks."""

from __future__ import annotations

from typing import Any

import numpy as np

from lfjc_opt.checks import as_vector

__all__ = ["noise_level"]

#: Smallest noise level returned (in the signal's unit): keeps weights finite on clean data.
NOISE_FLOOR = 1e-12


def noise_level(y: Any) -> float:
    """Standard deviation of the white measurement noise on `y` (N,), from its second difference.

    For white noise of variance s², ``y[k+1] - 2 y[k] + y[k-1]`` has variance 6 s², while a
    smooth signal sampled at 1 kHz contributes only ``Ts² d²y/dt²`` (micrometres for a cart).
    Encoder quantisation counts as noise of about ``resolution / sqrt(12)``.

    Parameters
    ----------
    y : array_like
        (N,) a sampled signal (a position in m, say), N >= 3.

    Returns
    -------
    float
        The noise standard deviation in the unit of `y`, at least ``NOISE_FLOOR``.
    """
    y = as_vector(y, None, "signal")
    if y.size < 3:
        return NOISE_FLOOR
    return max(float(np.std(np.diff(y, 2))) / np.sqrt(6.0), NOISE_FLOOR)


def quantisation_floor(y: Any, resolution: float) -> float:
    """The noise level (the unit of `y`) a quantised signal `y` (N,) has at least: its grid
    (the smallest step between its samples) over ``sqrt(12)``; for a signal that never changes
    (a cart that did not move), `resolution`, the sensor's step, over ``sqrt(12)``. A run whose
    cart stays on one encoder count then weighs as its sensor does, not as a noise-free signal."""
    y = as_vector(y, None, "signal")
    steps = np.abs(np.diff(y))
    steps = steps[steps > 0.0]
    return float(np.min(steps) if steps.size else resolution) / np.sqrt(12.0)
