"""Free-oscillation analysis of a logged load-cart position (IP02 cart clamped).

The rest offset is removed, the positive peaks are located to a fraction of a sample, and
two estimates are formed: the handout's two-peak method (the first two positive peaks), and a
log-decrement regression over every peak above the noise, ``ln h_k = a - delta k``,
``t_k = t_0 + T k``, which uses all the data and gives standard errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from estimation.errors import EstimationError, NoOscillationError
from estimation.oscillation.closed_form import Oscillation, oscillation_from_peaks
from estimation.preprocessing.noise import noise_level
from lfjc_opt.checks import require_finite, require_positive
from lfjc_opt.io.log import Log

__all__ = ["FreeOscillation", "free_oscillation"]

#: Peak refinements: a least-squares quadratic over ±half_window, or the 3-point parabola.
REFINEMENTS = ("quadratic", "parabolic")
#: Peaks lower than this many noise standard deviations are not used.
PEAK_SNR = 10.0
#: Fraction of the log at its end whose median is taken as the rest position.
REST_FRACTION = 0.2
#: Largest displacement from rest (m) of a real load cart: its track's whole length.
MAX_DISPLACEMENT = 1.0
#: Largest |vm| (V) of a free-oscillation log (a release: the amplifier commands nothing).
MAX_RELEASE_INPUT = 0.05


@dataclass(frozen=True)
class FreeOscillation:
    """The result of :func:`free_oscillation`.

    Attributes
    ----------
    t : (N,) time (s).
    x : (N,) load-cart position minus the rest offset (m).
    offset : rest position removed (m).
    noise : noise standard deviation of the position (m).
    peak_times, peak_heights : (K,) refined positive peaks: time (s), height above rest (m).
    two_peak : the handout's method on the first two peaks.
    regression : the log-decrement regression over all K peaks (the recommended estimate).
    stderr : standard errors of the regression's ``Ks, Beq2, zeta, wn, wd, period`` (SI units;
        inf with only two peaks).
    refine : the peak refinement used.
    """

    t: np.ndarray = field(repr=False)
    x: np.ndarray = field(repr=False)
    offset: float
    noise: float
    peak_times: np.ndarray
    peak_heights: np.ndarray
    two_peak: Oscillation
    regression: Oscillation
    stderr: dict[str, float]
    refine: str

    @property
    def Ks(self) -> float:
        """Spring stiffness from the regression (N/m)."""
        return self.regression.Ks

    @property
    def Beq2(self) -> float:
        """Load-cart damping from the regression (N·s/m)."""
        return self.regression.Beq2

    def to_dict(self) -> dict[str, Any]:
        """The regression's ``Ks, Beq2, zeta, wn, wd, Rp, period``, with ``stderr``, ``two_peak``
        (the same keys, and the peaks it used: heights ``p1, p2`` (m) at times ``t1, t2`` (s)),
        ``peaks`` (count) and ``offset`` (m) — the CLI's JSON.

        Returns
        -------
        dict
            Plain JSON types (SI units).
        """
        return {**self.regression.to_dict(), "stderr": dict(self.stderr),
                "two_peak": {**self.two_peak.to_dict(), "p1": float(self.peak_heights[0]),
                             "p2": float(self.peak_heights[1]), "t1": float(self.peak_times[0]),
                             "t2": float(self.peak_times[1])},
                "peaks": int(self.peak_times.size), "offset": self.offset}

    def envelope(self, t: Any) -> np.ndarray:
        """The regression's decay envelope ``h(t)`` (m) at times `t` (s).

        Parameters
        ----------
        t : array_like
            Times (s), any shape.

        Returns
        -------
        numpy.ndarray
            The envelope (m), of `t`'s shape: the first peak's height decaying at the
            regression's rate.
        """
        decay = math.log(self.regression.Rp) / self.regression.period
        t = np.asarray(t, dtype=float)
        t0, h0 = self.peak_times[0], self._h0
        return h0 * np.exp(-decay * (t - t0))

    @property
    def _h0(self) -> float:
        decay = math.log(self.regression.Rp) / self.regression.period
        w = self.peak_heights**2
        return float(np.exp(np.sum(w * (np.log(self.peak_heights) + decay * (self.peak_times - self.peak_times[0])))
                            / np.sum(w)))

    def plot(self, ax: Any = None) -> Any:
        """Response (mm) against time (s) with the peaks, the two the handout's method used
        (marked and labelled with their heights and period), and the ± envelope of the
        log-decrement regression.

        Parameters
        ----------
        ax : matplotlib.axes.Axes or None
            The Axes to draw into; a new figure when None.

        Returns
        -------
        matplotlib.figure.Figure
            The figure drawn into.
        """
        import matplotlib.pyplot as plt  # noqa: PLC0415  (keep import time low for the CLI)

        if ax is None:
            fig, ax = plt.subplots(figsize=(8, 5))
        else:
            fig = ax.figure
        env = 1e3 * self.envelope(self.t)
        ax.plot(self.t, 1e3 * self.x, lw=0.8, label="x2 - rest (measured)")
        ax.plot(self.peak_times, 1e3 * self.peak_heights, "o", ms=4,
                label=f"{self.peak_times.size} peaks ({self.refine})")
        (t1, t2), (p1, p2) = self.peak_times[:2], 1e3 * self.peak_heights[:2]
        ax.plot([t1, t2], [p1, p2], "s", ms=9, mfc="none", mec="C3", mew=1.5,
                label=f"handout's two peaks: p1 = {p1:.3g} mm, p2 = {p2:.3g} mm, period {t2 - t1:.4g} s")
        for t, p, name in ((t1, p1, "p1"), (t2, p2, "p2")):
            ax.annotate(name, (t, p), xytext=(4, 6), textcoords="offset points", color="C3")
        ax.plot(self.t, env, "k--", lw=0.8, label="log-decrement envelope (all peaks)")
        ax.plot(self.t, -env, "k--", lw=0.8)
        r, h = self.regression, self.two_peak
        ax.set_title(f"Load cart released against the clamped IP02 cart ({self.t[-1] - self.t[0]:.3g} s, "
                     f"{1e3 * self.peak_heights[0]:.3g} mm first peak)\n"
                     f"regression over {self.peak_times.size} peaks: Ks = {r.Ks:.2f} ± {self.stderr['Ks']:.2g} N/m, "
                     f"Beq2 = {r.Beq2:.3f} N·s/m\ntwo-peak (handout): Ks = {h.Ks:.2f} N/m, Beq2 = {h.Beq2:.3f} N·s/m",
                     fontsize=9)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("load-cart position from rest (mm)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
        fig.tight_layout()
        return fig


def _dominant_period(y: np.ndarray, Ts: float) -> float:
    n = 1 << int(math.ceil(math.log2(8 * y.size)))
    spectrum = np.abs(np.fft.rfft(y * np.hanning(y.size), n))
    spectrum[0] = 0.0
    k = int(np.argmax(spectrum))
    if k == 0:
        raise NoOscillationError("the load-cart position does not oscillate (flat spectrum)")
    return n * Ts / k


def _refine(t: np.ndarray, y: np.ndarray, idx: np.ndarray, refine: str, half: int) -> tuple[np.ndarray, np.ndarray]:
    times, heights = np.empty(idx.size), np.empty(idx.size)
    for j, k in enumerate(idx):
        h = 1 if refine == "parabolic" else half
        lo, hi = max(k - h, 0), min(k + h, y.size - 1)
        tt = t[lo:hi + 1] - t[k]
        a, b, c = np.polyfit(tt, y[lo:hi + 1], 2) if hi - lo >= 2 else (0.0, 0.0, y[k])
        if a < 0:
            times[j], heights[j] = t[k] - b / (2 * a), c - b * b / (4 * a)
        else:  # flat or convex top (a quantised plateau at the edge): keep the sample
            times[j], heights[j] = t[k], y[k]
    return times, heights


def _regression(times: np.ndarray, heights: np.ndarray, period0: float, m_c2: float | None) -> tuple[Oscillation, dict[str, float]]:
    k = np.round((times - times[0]) / period0)
    A = np.column_stack([np.ones_like(k), k])
    w = heights**2  # var(ln h) ~ (noise / h)^2
    (a, slope_h), res_h = _wls(A, np.log(heights), w)
    (t0, period), res_t = _wls(A, times, w)  # timing noise ~ noise / (h wd) as well
    osc = oscillation_from_peaks(math.exp(-slope_h), period, m_c2)
    dof = k.size - 2
    if dof <= 0:
        return osc, {name: math.inf for name in ("Ks", "Beq2", "zeta", "wn", "wd", "period")}
    s_delta = math.sqrt(res_h / dof * np.linalg.inv(A.T @ (w[:, None] * A))[1, 1])
    s_period = math.sqrt(res_t / dof * np.linalg.inv(A.T @ (w[:, None] * A))[1, 1])
    # Delta method with central differences in (ln Rp, period), taken as independent.
    stderr = {}
    grads = []
    for step in ((1e-6 * max(abs(slope_h), 1e-9), 0.0), (0.0, 1e-6 * period)):
        hi = oscillation_from_peaks(math.exp(-slope_h + step[0]), period + step[1], m_c2)
        lo = oscillation_from_peaks(math.exp(-slope_h - step[0]), period - step[1], m_c2)
        grads.append({n: (getattr(hi, n) - getattr(lo, n)) / (2 * (step[0] + step[1]))
                      for n in ("Ks", "Beq2", "zeta", "wn", "wd", "period")})
    for name in grads[0]:
        stderr[name] = math.hypot(grads[0][name] * s_delta, grads[1][name] * s_period)
    return osc, stderr


def _wls(A: np.ndarray, y: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, float]:
    sw = np.sqrt(w)
    coef, *_ = np.linalg.lstsq(A * sw[:, None], y * sw, rcond=None)
    return coef, float(np.sum(w * (y - A @ coef) ** 2))


def free_oscillation(log: Log, *, m_c2: float | None = None, refine: str = "quadratic",
                     half_window: float = 0.025, offset: float | None = None) -> FreeOscillation:
    """Identify Ks and Beq2 from a free oscillation of the load cart against the clamped IP02.

    Parameters
    ----------
    log
        The experiment; its ``x2`` (N,) (m) is used, released from a displacement at rest.
    m_c2
        Load-cart mass (kg); ``Parameters.handout().Mc2`` when None.
    refine
        ``"quadratic"``: least-squares parabola over ±`half_window` s around each sampled peak
        (averages the noise and the encoder steps); ``"parabolic"``: the 3-point parabola.
    half_window
        Half-width of the quadratic fit (s); keep it well under a quarter period.
    offset
        Rest position (m); the median of the last 20 % of the log when None.

    Returns
    -------
    FreeOscillation

    Raises
    ------
    NoOscillationError
        Fewer than two positive peaks above 10 noise standard deviations, or peaks that do not
        decay (overdamped, too short or too noisy a log).
    EstimationError
        No x2 in the log, an unknown `refine`, a `half_window` not under a quarter period,
        displacements over ``MAX_DISPLACEMENT`` (positions not in metres), or a driven log
        (|vm| over ``MAX_RELEASE_INPUT``).
    """
    if refine not in REFINEMENTS:
        raise EstimationError(f"unknown peak refinement {refine!r}; valid: {', '.join(REFINEMENTS)}")
    if log.x2 is None:
        raise EstimationError(f"log {log.name!r} has no load-cart position x2 to analyse")
    half_window = require_positive("half_window", half_window)
    drive = float(np.max(np.abs(log.vm)))
    if drive > MAX_RELEASE_INPUT:
        raise EstimationError(f"log {log.name!r} is driven (|vm| up to {drive:.3g} V): a free oscillation is a release "
                              f"with vm = 0 (fit a driven run as experiment 'driven')")
    x2 = log.x2
    rest = float(np.median(x2[-max(int(REST_FRACTION * x2.size), 1):])) if offset is None else require_finite("offset", offset)
    y = x2 - rest
    noise = noise_level(y)
    if not math.isfinite(noise) or float(np.max(np.abs(y))) > MAX_DISPLACEMENT:
        raise EstimationError(f"log {log.name!r}: the load cart moves {float(np.max(np.abs(y))):.3g} m from rest, "
                              f"over {MAX_DISPLACEMENT:g} m (the track): are the positions in m? (--units x2=mm)")
    threshold = PEAK_SNR * noise
    if np.max(y) <= threshold:
        raise NoOscillationError(
            f"no positive peak above {threshold:.3g} m ({PEAK_SNR:g} noise std) in log {log.name!r}")
    period0 = _dominant_period(y, log.Ts)
    if half_window >= period0 / 4:
        raise EstimationError(f"half_window {half_window:g} s must be under a quarter of the oscillation's period "
                              f"({period0:.4g} s), or the peak fits would span the troughs")
    from scipy.signal import find_peaks  # noqa: PLC0415  (scipy.signal costs the CLI 0.7 s to import)

    idx, _ = find_peaks(y, height=threshold, prominence=threshold, distance=max(int(0.6 * period0 / log.Ts), 1))
    if idx.size < 2:
        raise NoOscillationError(
            f"found {idx.size} positive peak(s) above {threshold:.3g} m in log {log.name!r}; need at least 2 "
            "(overdamped, too short, or too noisy)")
    half = max(int(round(half_window / log.Ts)), 1)
    times, heights = _refine(log.t, y, idx, refine, half)
    if not np.all(np.diff(heights) < 0):
        k = int(np.flatnonzero(np.diff(heights) >= 0)[0])
        raise NoOscillationError(
            f"peak {k + 2} ({heights[k + 1]:.4g} m) is not lower than peak {k + 1} ({heights[k]:.4g} m): "
            "the oscillation does not decay (driven, or the IP02 cart not clamped?)")
    two = oscillation_from_peaks(heights[0] / heights[1], times[1] - times[0], m_c2)
    reg, stderr = _regression(times, heights, period0, m_c2)
    return FreeOscillation(t=log.t, x=y, offset=rest, noise=noise, peak_times=times, peak_heights=heights,
                           two_peak=two, regression=reg, stderr=stderr, refine=refine)
