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

__all__ = ["ResidualAnalysis"]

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
        """Per output, the fraction of auto-correlation lags >= 1 outside the band (≈ 0.01 when white).

        Returns
        -------
        dict of str to float
            Output name to fraction, in [0, 1].
        """
        return {n: float(np.mean(np.abs(acf[1:]) > self.band)) if acf.size > 1 else 0.0
                for n, acf in self.autocorrelation.items()}

    def plot(self, axes: Any = None) -> Any:
        """Auto-correlation (top) and input cross-correlation (bottom) per output against lag
        (s), with the band.

        Parameters
        ----------
        axes : numpy.ndarray of matplotlib.axes.Axes, shape (2, n_outputs), or None
            The Axes to draw into; a new figure when None.

        Returns
        -------
        matplotlib.figure.Figure
            The figure drawn into.
        """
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


def objective_label(result: FitRecord) -> str:
    """What the fit `result` fitted, for a title: ``"prediction, 0.2 s windows every 50 ms"`` or
    ``"simulation, single shooting"`` (with the segments of multiple shooting)."""
    if result.objective == "prediction":
        return f"prediction, {result.horizon:g} s windows every {1e3 * result.spacing:g} ms"
    segments = f" ({result.segments} segments)" if result.shooting == "multiple" else ""
    return f"simulation, {result.shooting} shooting{segments}"


def model_label(result: FitRecord) -> str:
    """What the fit figure draws as the model's output of the fit `result`: the stitched
    predictions of a prediction fit, the fitted simulation otherwise."""
    if result.objective == "prediction":
        return f"{result.horizon:g} s predictions from the measured state, stitched"
    return "fitted model, simulated"


#: Window (s) of the moving RMS drawn over the residuals of the fit figure.
RMS_WINDOW = 0.1


def _moving_rms(t: np.ndarray, e: np.ndarray, window: float) -> tuple[np.ndarray, np.ndarray]:
    """The RMS of `e` over consecutive windows of `window` s of the times `t` (at least 1
    sample each): (window centres (s), RMS values)."""
    n = max(1, int(round(window / max(float(np.median(np.diff(t))), 1e-12)))) if t.size > 1 else 1
    m = t.size // n
    if m == 0:
        return t[:1], np.sqrt(np.mean(e ** 2, keepdims=True))
    blocks = e[:m * n].reshape(m, n)
    return t[:m * n].reshape(m, n).mean(axis=1), np.sqrt(np.mean(blocks ** 2, axis=1))


def plot_fit(result: FitRecord, index: int | None = None, axes: Any = None) -> Any:
    """The fit figure of `result`: per output (one column each), measured against the model
    (mm or mm/s; for a prediction fit its stitched predictions, :func:`model_label`), the
    residual against time (each sample a faint dot, its RMS over :data:`RMS_WINDOW` s drawn
    as ± lines, so that a drift or a burst shows), its auto-correlation from lag 1 with the 99 % band, and its
    histogram.

    Parameters
    ----------
    result
        The fit (its logs and trajectories).
    index
        The log to draw; None (the default) draws every log, one after another on the time axis.
    axes
        A (4, n_outputs) array of matplotlib Axes; a new figure when None.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    EstimationError
        An `index` outside the fit's logs.
    """
    n_logs = len(result.logs)
    if index is not None and not 0 <= index < n_logs:
        raise EstimationError(f"log index {index} out of range: the fit has {n_logs} log(s)")
    chosen = list(range(n_logs)) if index is None else [index]
    analyses = {k: residual_analysis(result.logs[k], result.simulated[k], tuple(result.fit_percent)) for k in chosen}
    names = list(analyses[chosen[0]].residuals)
    fig, axes = figure_axes(axes, 4, len(names), figsize=(5.5 * len(names), 10.5))
    times, offset = {}, 0.0
    for k in chosen:                                   # several logs: one after another, a gap between
        t = result.logs[k].t
        times[k] = t if len(chosen) == 1 else t - t[0] + offset
        offset = float(times[k][-1]) + 0.02 * sum(result.logs[j].t[-1] - result.logs[j].t[0] for j in chosen)
    for j, name in enumerate(names):
        unit = "mm" if name in ("xc", "x2") else "mm/s"
        trace, residual, acf, histogram = axes[:, j]
        for i, k in enumerate(chosen):
            log, analysis = result.logs[k], analyses[k]
            trace.plot(times[k], 1e3 * getattr(log, name), color="0.6", lw=2.4, label="measured" if i == 0 else None)
            trace.plot(times[k], 1e3 * result.simulated[k][:, STATE_NAMES.index(name)], "--", color="C1", lw=1.2,
                       label=model_label(result) if i == 0 else None)
            e = 1e3 * analysis.residuals[name]
            residual.plot(times[k], e, ".", color="C3", ms=1.0, alpha=0.35,
                          label="residual, each sample" if i == 0 else None)
            centre, spread = _moving_rms(times[k], e, RMS_WINDOW)
            residual.plot(centre, spread, color="k", lw=1.2, label=f"±RMS over {RMS_WINDOW:g} s" if i == 0 else None)
            residual.plot(centre, -spread, color="k", lw=1.2)
            acf.plot(analysis.lags[1:] * log.Ts, analysis.autocorrelation[name][1:], lw=0.9, color=f"C{i}",
                     label=(log.name or f"log {k}") if len(chosen) > 1 else "auto-correlation, lags from 1")
            if len(chosen) > 1:
                for ax in (trace, residual):
                    ax.axvline(times[k][0], color="0.5", lw=0.6, ls=":")
                trace.annotate(log.name or f"log {k}", (times[k][0], 1.0), xycoords=("data", "axes fraction"),
                               xytext=(2, -2), textcoords="offset points", va="top", fontsize="x-small")
        band = max(analyses[k].band for k in chosen)
        acf.axhspan(-band, band, color="0.8", alpha=0.6,
                    label="99 % band (white)" + (", shortest log" if len(chosen) > 1 else ""))
        e = 1e3 * np.concatenate([analyses[k].residuals[name] for k in chosen])
        histogram.hist(e, bins=50, color="C3", alpha=0.8)
        clock = "time (s)" if len(chosen) == 1 else "time (s), the logs one after another"
        trace.set(xlabel=clock, ylabel=f"{name} ({unit})")
        trace.set_title(f"{name}: fit {result.fit_percent[name]:.1f} %" + (" (all logs)" if n_logs > 1 else ""),
                        fontsize="medium")
        residual.set(xlabel=clock, ylabel=f"{name} residual ({unit})")
        residual.axhline(0.0, color="0.3", lw=0.6)
        residual.legend(loc="upper right", fontsize="small", markerscale=6)
        acf.set(xlabel="lag (s)", ylabel=f"{name} residual auto-correlation (1)")
        acf.legend(loc="upper right", fontsize="small")
        histogram.set(xlabel=f"{name} residual ({unit}); RMS {np.sqrt(np.mean(e ** 2)):.3g}", ylabel="samples")
        for ax in (trace, residual, acf, histogram):
            ax.grid(True, alpha=0.3)
    drawn = ", ".join(result.logs[k].name or f"log {k}" for k in chosen)
    which = f"{drawn}" if len(chosen) == n_logs else f"{drawn} (log {index + 1} of the {n_logs} fitted)"
    fig.suptitle(f"{which}: fit by {objective_label(result)}, status {result.status}\n{FIT_METRIC}",
                 fontsize="medium")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.95))
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="upper center", bbox_to_anchor=(0.5, 0.955), ncol=2,
               fontsize="small", frameon=False)
    return fig
