"""Residual analysis of a fit (MATLAB's ``resid``) and the fit figure built on it.

A model that explains the data leaves residuals ``e = y - ŷ`` that are white (their
auto-correlation is inside the band ``±z / sqrt(N)`` at every lag but 0) and unrelated to the
input (their cross-correlation with the input is inside the same band). Structure outside the
band is what the model misses: an unmodelled mode, friction, a wrong delay.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from estimation.errors import EstimationError
from estimation.results.record import FitRecord
from estimation.results.report import FIT_METRIC
from estimation.results.uncertainty import BAND_Z
from lfjc_opt.io.log import Log
from lfjc_opt.model.eom import STATE_NAMES
from lfjc_opt.plotting import figure_axes

__all__ = ["ResidualAnalysis", "residual_analysis", "plot_fit", "DEFAULT_MAX_LAG"]

#: Default longest lag (s): over one period of the spring mode.
DEFAULT_MAX_LAG = 0.5


def _correlation(a: np.ndarray, b: np.ndarray, max_lag: int) -> np.ndarray:
    """``Σ_t a[t + l] b[t] / sqrt(Σ a² Σ b²)`` for l = -max_lag .. max_lag (2 max_lag + 1,), by FFT."""
    n = a.size
    size = 1 << int(np.ceil(np.log2(2 * n)))
    full = np.fft.irfft(np.fft.rfft(a, size) * np.conj(np.fft.rfft(b, size)), size)
    scale = np.sqrt(np.sum(a * a) * np.sum(b * b))
    lags = np.concatenate([full[size - max_lag:], full[:max_lag + 1]]) if max_lag else full[:1]
    return lags / scale if scale > 0 else np.zeros(2 * max_lag + 1)


@dataclass(frozen=True)
class ResidualAnalysis:
    """Correlations of a fit's residuals on one log.

    Attributes
    ----------
    lags : (L + 1,) lags of the auto-correlation (samples); times ``lags * Ts`` (s).
    Ts : sample time (s).
    autocorrelation : per output, the normalised auto-correlation (L + 1,) (1 at lag 0).
    cross_lags : (2 L + 1,) lags -L .. L of the cross-correlation (samples).
    cross_correlation : per output, the normalised cross-correlation with the input (2 L + 1,).
    band : the white-noise band half-width ``BAND_Z / sqrt(N)`` (99 %, MATLAB's default).
    residuals : per output, ``y - ŷ`` (N,) (m or m/s).
    """

    lags: np.ndarray
    Ts: float
    autocorrelation: dict[str, np.ndarray]
    cross_lags: np.ndarray
    cross_correlation: dict[str, np.ndarray]
    band: float
    residuals: dict[str, np.ndarray] = field(repr=False)

    def outside_band(self) -> dict[str, float]:
        """Per output, the fraction of auto-correlation lags >= 1 outside the band (≈ 0.01 when white)."""
        return {n: float(np.mean(np.abs(acf[1:]) > self.band)) if acf.size > 1 else 0.0
                for n, acf in self.autocorrelation.items()}

    def plot(self, axes: Any = None) -> Any:
        """Auto-correlation (top) and input cross-correlation (bottom) per output against lag
        (s), with the band, into `axes` ((2, n_outputs) Axes; a new figure when None); the Figure."""
        names = list(self.autocorrelation)
        fig, axes = figure_axes(axes, 2, len(names), figsize=(5 * len(names), 5))
        for j, n in enumerate(names):
            panels = ((axes[0, j], self.lags, self.autocorrelation[n], f"auto-correlation of {n} residual"),
                      (axes[1, j], self.cross_lags, self.cross_correlation[n], f"{n} residual × input"))
            for ax, lags, values, label in panels:
                ax.plot(lags * self.Ts, values, lw=0.8)
                ax.axhspan(-self.band, self.band, color="0.8", alpha=0.6, label="99 % band (white)")
                ax.set_xlabel("lag (s)")
                ax.set_ylabel(f"{label} (1)")
                ax.grid(True, alpha=0.3)
                ax.legend(loc="upper right", fontsize="small")
        fig.suptitle("Residual analysis: correlations outside the band are what the model misses")
        fig.tight_layout(rect=(0, 0, 1, 0.95))
        return fig


def residual_analysis(log: Log, simulated: np.ndarray, outputs: tuple[str, ...],
                      max_lag: int | None = None) -> ResidualAnalysis:
    """Residual correlations of the states `simulated` (N, 4) against `log`, for `outputs`.

    Parameters
    ----------
    log
        The measured log (its input vm and the outputs).
    simulated
        The model's states (N, 4) ``[xc, x2, dxc, dx2]`` on the log's samples.
    outputs
        Names of the outputs to analyse (those the log has).
    max_lag
        Longest lag (samples); :data:`DEFAULT_MAX_LAG` s when None, at most N - 1.

    Raises
    ------
    EstimationError
        A trajectory of the wrong shape, or a negative `max_lag`.
    """
    X = np.asarray(simulated, dtype=float)
    if X.shape != (log.n, 4):
        raise EstimationError(f"simulated states must be of shape ({log.n}, 4), got {X.shape}")
    L = int(round(DEFAULT_MAX_LAG / log.Ts)) if max_lag is None else int(max_lag)
    if L < 0:
        raise EstimationError(f"max_lag must be >= 0, got {max_lag!r}")
    L = min(L, log.n - 1)
    names = [n for n in outputs if getattr(log, n) is not None]
    res = {n: getattr(log, n) - X[:, STATE_NAMES.index(n)] for n in names}
    u = log.vm - np.mean(log.vm)
    auto = {n: _correlation(e - e.mean(), e - e.mean(), L)[L:] for n, e in res.items()}
    cross = {n: _correlation(e - e.mean(), u, L) for n, e in res.items()}
    return ResidualAnalysis(lags=np.arange(L + 1), Ts=log.Ts, autocorrelation=auto,
                            cross_lags=np.arange(-L, L + 1), cross_correlation=cross,
                            band=BAND_Z / np.sqrt(log.n), residuals=res)


def plot_fit(result: FitRecord, index: int = 0, axes: Any = None) -> Any:
    """The fit figure of `result` on log `index`: measured vs fitted (mm or mm/s) with the fit %,
    the residuals' auto-correlation with its 99 % band, and their histogram, one column per
    output, into `axes` ((3, n_outputs) Axes; a new figure when None); the Figure."""
    if not 0 <= index < len(result.logs):
        raise EstimationError(f"log index {index} out of range: the fit has {len(result.logs)} log(s)")
    log = result.logs[index]
    analysis = residual_analysis(log, result.simulated[index], tuple(result.fit_percent))
    names = list(analysis.residuals)
    fig, axes = figure_axes(axes, 3, len(names), figsize=(5 * len(names), 8))
    for j, name in enumerate(names):
        unit = "mm" if name in ("xc", "x2") else "mm/s"
        y = 1e3 * getattr(log, name)
        y_hat = 1e3 * result.simulated[index][:, STATE_NAMES.index(name)]
        top, mid, bottom = axes[:, j]
        top.plot(log.t, y, lw=0.8, label="measured")
        top.plot(log.t, y_hat, "--", lw=0.8, label=f"fitted: fit {result.fit_percent[name]:.1f} %")
        top.set_xlabel("time (s)")
        top.set_ylabel(f"{name} ({unit})")
        top.legend(loc="best", fontsize="small")
        mid.plot(analysis.lags * log.Ts, analysis.autocorrelation[name], lw=0.8)
        mid.axhspan(-analysis.band, analysis.band, color="0.8", alpha=0.6, label="99 % band (white)")
        mid.set_xlabel("lag (s)")
        mid.set_ylabel(f"{name} residual auto-correlation (1)")
        mid.legend(loc="upper right", fontsize="small")
        e = 1e3 * analysis.residuals[name]
        bottom.hist(e, bins=50, color="C3", alpha=0.8)
        bottom.set_xlabel(f"{name} residual ({unit}); RMS {np.sqrt(np.mean(e ** 2)):.3g}")
        bottom.set_ylabel("samples")
        for ax in (top, mid, bottom):
            ax.grid(True, alpha=0.3)
    fig.suptitle(f"{log.name or 'log'}: {result.shooting} shooting, status {result.status}\n{FIT_METRIC}",
                 fontsize="medium")
    fig.tight_layout()
    return fig
