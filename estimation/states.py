"""State estimates from a log, to start a fit's shooting nodes and a validation's predictions."""

from __future__ import annotations

import numpy as np
from scipy.signal import savgol_filter

from lfjc_opt.log import Log

__all__ = ["measured_states", "SMOOTHING_WINDOW"]

#: Savitzky-Golay window (s) for velocities differentiated from positions.
SMOOTHING_WINDOW = 0.021


def measured_states(log: Log) -> np.ndarray:
    """The state ``[xc, x2, dxc, dx2]`` (N, 4) at every sample, as far as the log tells it.

    Positions are the logged ones (0 where not logged); velocities the logged ones, else the
    derivative of a quadratic Savitzky-Golay fit over ±10 ms of the position (a non-causal,
    noise-averaging estimate), else 0.
    """
    X = np.zeros((log.n, 4))
    window = max(2 * int(round(SMOOTHING_WINDOW / log.Ts / 2)) + 1, 5)
    for j, (pos, vel) in enumerate((("xc", "dxc"), ("x2", "dx2"))):
        p, v = getattr(log, pos), getattr(log, vel)
        if p is not None:
            X[:, j] = p
        if v is not None:
            X[:, 2 + j] = v
        elif p is not None and log.n >= window:
            X[:, 2 + j] = savgol_filter(p, window, 2, deriv=1, delta=log.Ts)
    return X
