"""State estimates from a log, to start a fit's shooting nodes and a validation's predictions."""

from __future__ import annotations

import dataclasses

import numpy as np

from estimation.preprocessing.noise import noise_level
from lfjc_opt.io.log import Log

__all__ = ["measured_states"]

#: Savitzky-Golay window (s) for velocities differentiated from positions.
SMOOTHING_WINDOW = 0.021
#: Window (s) of the IP02 cart's velocity fit whose acceleration may step at its centre
#: (:func:`kinked_derivative`).
KINK_WINDOW = 0.031
#: How far (in standard deviations of their difference under the noise) the kinked fit's
#: velocity must differ from the quadratic's for the IP02 cart's velocity to be the kinked
#: one's: elsewhere the quadratic's, with a fifth of its noise, is as true.
KINK_THRESHOLD = 4.0


def measured_states(log: Log) -> np.ndarray:
    """The state ``[xc, x2, dxc, dx2]`` (N, 4) at every sample, as far as the log tells it.

    Positions are the logged ones (0 where not logged); velocities the logged ones, else
    differentiated from the position by a non-causal, noise-averaging local fit, else 0: the
    derivative of a quadratic Savitzky-Golay fit over ±10 ms. The command acts on the IP02
    cart: its acceleration steps wherever the command does (a reference step, a square wave's
    edge) and follows the command's transients, which a quadratic across them misses (by up to
    a quarter of the velocity gained over its window at a step); prediction windows started
    there biased the fitted IP02 mass by 3-6 % on simulated rigs. Where the quadratic's
    velocity is off the kinked fit's (``kinked_derivative`` over ±15 ms: a cubic whose
    acceleration may step at the sample) by more than ``KINK_THRESHOLD`` standard
    deviations of their difference under the position's noise, the IP02 cart's velocity is the
    kinked fit's. The spring drives the load cart, whose acceleration is continuous.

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
    window = _odd_window(SMOOTHING_WINDOW, log.Ts)
    for j, (pos, vel) in enumerate((("xc", "dxc"), ("x2", "dx2"))):
        p, v = getattr(log, pos), getattr(log, vel)
        if p is not None:
            X[:, j] = p
        if v is not None:
            X[:, 2 + j] = v
        elif p is not None and log.n >= window:
            X[:, 2 + j] = _driven_velocity(p, window, log.Ts) if j == 0 else savgol_derivative(p, window, log.Ts)
    return X


def _odd_window(span: float, Ts: float) -> int:
    """The odd number of samples (at least 5) closest to `span` s at a sample time of `Ts` s."""
    return max(2 * int(round(span / Ts / 2)) + 1, 5)


def kinked_derivative(y: np.ndarray, window: int, delta: float) -> np.ndarray:
    """Derivative (N - window + 1,) of `y` (N >= `window`) sampled every `delta` s, at the
    centre of every full `window` (odd, >= 5; samples ``m .. N - m - 1``, ``m = window // 2``):
    the slope at ``j = 0`` of the least-squares fit ``a + b j + c₋ j² [j < 0] + c₊ j² [j > 0]
    + d j³`` over ``j = -m..m``. Position and velocity are continuous at the centre, the
    acceleration may step there (a command held from that sample on): exact for such a motion
    and for a cubic one."""
    return np.correlate(y, _kinked_row(window) / delta, mode="valid")


def _kinked_row(window: int) -> np.ndarray:
    """The weights (window,) of :func:`kinked_derivative`'s slope (per sample: times 1/delta)."""
    m = window // 2
    j = np.arange(-m, m + 1, dtype=float)
    basis = np.column_stack([np.ones_like(j), j, j ** 2 * (j < 0), j ** 2 * (j > 0), j ** 3])
    return np.linalg.pinv(basis)[1]


def _driven_velocity(p: np.ndarray, window: int, Ts: float) -> np.ndarray:
    """The IP02 cart's velocity (N,) from its position `p` (N >= the kinked window): the
    quadratic Savitzky-Golay derivative over `window` samples, and inside the log the kinked
    fit's (:func:`kinked_derivative` over :data:`KINK_WINDOW`) where the two differ by more
    than :data:`KINK_THRESHOLD` standard deviations of their difference under the position's
    noise (:func:`estimation.preprocessing.noise.noise_level`), held within the mean velocities
    over the `window` // 2 samples before and after (as far again as their noise): the velocity
    of a cart that keeps its trend lies between them, and that of a cart which has just hit a
    stop (its velocity jumps, which neither fit follows) stays near its rest."""
    v = savgol_derivative(p, window, Ts)
    kink = _odd_window(KINK_WINDOW, Ts)
    if p.size < kink or window > kink:
        return v
    m, half = kink // 2, window // 2
    j = np.arange(-half, half + 1, dtype=float)
    difference = _kinked_row(kink)
    difference[m - half:m + half + 1] -= j / float(j @ j)
    inner = slice(m, p.size - m)
    noise = noise_level(p)
    gap = np.abs(np.correlate(p, difference, mode="valid"))
    # a velocity that keeps its trend over ±half samples lies between its means over the half
    # before and the half after (within their noise): a cart that hit a stop has none between
    before = (p[inner] - p[m - half:p.size - m - half]) / (half * Ts)
    after = (p[m + half:p.size - m + half] - p[inner]) / (half * Ts)
    margin = KINK_THRESHOLD * np.sqrt(2.0) * noise / (half * Ts)
    kinked = np.clip(kinked_derivative(p, kink, Ts), np.minimum(before, after) - margin,
                     np.maximum(before, after) + margin)
    v[inner] = np.where(gap > KINK_THRESHOLD * noise * float(np.linalg.norm(difference)), kinked, v[inner])
    return v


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
