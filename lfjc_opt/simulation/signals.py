"""Input signals for driven experiments, sampled on a time grid (V)."""

from __future__ import annotations

from typing import Any

import numpy as np

from lfjc_opt.checks import as_vector, require_finite, require_positive
from lfjc_opt.errors import ParameterError

__all__ = ["step", "square", "sine", "prbs", "chirp", "SIGNALS"]


def step(t: Any, amplitude: float = 1.0, t0: float = 0.1) -> np.ndarray:
    """A step of `amplitude` at time `t0`.

    Parameters
    ----------
    t : array_like
        (N,) times (s).
    amplitude : float
        The step (V).
    t0 : float
        When it steps (s).

    Returns
    -------
    numpy.ndarray
        (N,) the signal (V): 0 before `t0`, `amplitude` from it on.
    """
    t = as_vector(t, None, "t")
    return np.where(t >= require_finite("t0", t0), require_finite("amplitude", amplitude), 0.0)


def square(t: Any, amplitude: float = 1.0, frequency: float = 0.5) -> np.ndarray:
    """A ±`amplitude` square wave of `frequency`, starting positive at t = 0.

    Parameters
    ----------
    t : array_like
        (N,) times (s).
    amplitude : float
        The level (V).
    frequency : float
        Its frequency (Hz), positive.

    Returns
    -------
    numpy.ndarray
        (N,) the signal (V).
    """
    t = as_vector(t, None, "t")
    f = require_positive("frequency", frequency)
    return np.where(np.floor(2.0 * f * t) % 2 == 0, 1.0, -1.0) * require_finite("amplitude", amplitude)


def sine(t: Any, amplitude: float = 1.0, frequency: float = 1.0) -> np.ndarray:
    """A sine of `amplitude` and `frequency` from zero at the grid's start: one run of a frequency
    sweep, as the lab records it.

    Parameters
    ----------
    t : array_like
        (N,) uniformly sampled times (s).
    amplitude : float
        Its amplitude (V).
    frequency : float
        Its frequency (Hz), positive and below half the sample rate.

    Returns
    -------
    numpy.ndarray
        (N,) the signal (V).

    Raises
    ------
    ParameterError
        A frequency that is not positive, or not below half the grid's sample rate.
    """
    t = as_vector(t, None, "t")
    f = require_positive("frequency", frequency)
    if t.size > 1 and f >= 0.5 / (t[1] - t[0]):
        raise ParameterError(f"a sine of {f:g} Hz is not below half the sample rate ({0.5 / (t[1] - t[0]):g} Hz): "
                             "the samples could not show it")
    return require_finite("amplitude", amplitude) * np.sin(2.0 * np.pi * f * (t - t[0]))


def prbs(t: Any, amplitude: float = 1.0, hold: float = 0.05, seed: int = 0) -> np.ndarray:
    """A pseudo-random binary ±`amplitude` sequence switching at most every `hold` s (MATLAB's
    ``idinput(N, "prbs")``).

    The level is redrawn (fair coin) every `hold` seconds from a seeded generator, so the
    signal is reproducible and excites the plant up to about ``1 / (2 hold)`` Hz.

    Parameters
    ----------
    t : array_like
        (N,) times (s).
    amplitude : float
        The level (V).
    hold : float
        How long a level holds at least (s), positive.
    seed : int
        Seeds the levels.

    Returns
    -------
    numpy.ndarray
        (N,) the signal (V).

    Examples
    --------
    >>> import numpy as np
    >>> from lfjc_opt.simulation.signals import prbs
    >>> u = prbs(np.arange(0.0, 1.0, 0.001), amplitude=2.0, hold=0.02)
    >>> sorted(set(u))
    [-2.0, 2.0]
    """
    t = as_vector(t, None, "t")
    hold = require_positive("hold", hold)
    slots = np.floor((t - t[0]) / hold + 1e-9).astype(int)  # t = k hold starts slot k despite rounding
    levels = np.random.default_rng(seed).choice([-1.0, 1.0], size=int(slots[-1]) + 1)
    return require_finite("amplitude", amplitude) * levels[slots]


def chirp(t: Any, amplitude: float = 1.0, f0: float = 0.2, f1: float = 10.0) -> np.ndarray:
    """A linear chirp of `amplitude` sweeping from `f0` to `f1` over the grid's span.

    Parameters
    ----------
    t : array_like
        (N,) times (s), of positive span.
    amplitude : float
        Its amplitude (V).
    f0, f1 : float
        The start and end frequencies (Hz), positive.

    Returns
    -------
    numpy.ndarray
        (N,) the signal (V).

    Raises
    ------
    ParameterError
        A grid of no span, or a frequency that is not positive.
    """
    t = as_vector(t, None, "t")
    f0, f1 = require_positive("f0", f0), require_positive("f1", f1)
    span = t[-1] - t[0]
    if span <= 0:
        raise ParameterError(f"chirp needs a time grid of positive span, got {span!r} s")
    tau = t - t[0]
    phase = 2.0 * np.pi * (f0 * tau + 0.5 * (f1 - f0) * tau**2 / span)
    return require_finite("amplitude", amplitude) * np.sin(phase)


#: Signal generators by experiment kind.
SIGNALS = {"step": step, "square": square, "sine": sine, "prbs": prbs, "chirp": chirp}
