"""State estimates from a log, to start a fit's shooting nodes and a validation's predictions."""

from __future__ import annotations

import dataclasses

import numpy as np

from lfjc_opt.io.log import Log

__all__ = ["measured_states"]

#: Savitzky-Golay window (s) for velocities differentiated from positions.
SMOOTHING_WINDOW = 0.021


def measured_states(log: Log) -> np.ndarray:
    """The state ``[xc, x2, dxc, dx2]`` (N, 4) at every sample, as far as the log tells it.

    Positions are the logged ones (0 where not logged); velocities the logged ones, else the
    derivative of a quadratic Savitzky-Golay fit over ±10 ms of the position (a non-causal,
    noise-averaging estimate), else 0.

    Parameters
    ----------
    log : Log
        The log.

    Returns
    -------
    numpy.ndarray
        (N, 4) the state (m, m, m/s, m/s).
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
            X[:, 2 + j] = savgol_derivative(p, window, log.Ts)
    return X


def positions_from_velocities(log: Log) -> Log:
    """`log` with the positions rebuilt from its velocities, ``x_k = Ts Σ_{j=1..k} v_j`` (m,
    from 0 at the first sample), where it logs a velocity but not the position.

    Lab software logs an encoder's velocity as the backward difference of its counts,
    ``v_k = (x_k - x_{k-1}) / Ts``, so the running sum gives the encoder positions exactly, up
    to their initial values (which a fit frees). The velocities are kept.
    """
    rebuilt = {}
    for pos, vel in (("xc", "dxc"), ("x2", "dx2")):
        v = getattr(log, vel)
        if getattr(log, pos) is None and v is not None:
            x = np.zeros(log.n)
            x[1:] = np.cumsum(v[1:]) * log.Ts
            rebuilt[pos] = x
    return dataclasses.replace(log, **rebuilt) if rebuilt else log


def savgol_derivative(y: np.ndarray, window: int, delta: float) -> np.ndarray:
    """Derivative (N,) of `y` (N >= `window`) sampled every `delta` s from least-squares
    quadratics over `window` (odd) samples: SciPy's ``savgol_filter(y, window, 2, deriv=1,
    delta=delta)`` (mode ``"interp"``) in numpy, without importing ``scipy.signal`` (0.7 s).

    Inside, the fitted quadratic's slope at the centre is the least-squares line's,
    ``Σ_j j y[k+j] / (delta Σ_j j²)`` over ``j = -m..m``; the first and last ``m = window // 2``
    samples take the slope of the quadratic fitted to the first and last window.
    """
    m = window // 2
    j = np.arange(-m, m + 1, dtype=float)
    out = np.empty(y.size)
    out[m:y.size - m] = np.correlate(y, j / (delta * float(j @ j)), mode="valid")
    t = np.arange(window, dtype=float)
    for edge, points in ((slice(0, window), slice(0, m)), (slice(y.size - window, y.size), slice(window - m, window))):
        slope = np.polyder(np.polyfit(t, y[edge], 2))
        out[edge][points] = np.polyval(slope, t[points]) / delta
    return out
