"""Figure of a robustness study: histograms of the key figures and fans of the trajectories."""

from __future__ import annotations

from typing import Any

import numpy as np

from lfjc_opt.plotting import figure_axes
from mpc.robustness.summary import RobustnessResult

__all__ = ["plot_robustness", "FAN_BAND"]

#: Probabilities of the fan's shaded band (5 % to 95 % of the rigs at each time).
FAN_BAND = (0.05, 0.95)
#: Histogram panels: metric, axis label, scale to the label's unit.
_PANELS = (("overshoot", "overshoot (%)", 1.0), ("settling_time", "settling time (s)", 1.0),
           ("peak_deflection", "peak deflection |xc - x2| (mm)", 1e3), ("time_saturated", "time saturated (s)", 1.0))


def plot_robustness(result: RobustnessResult, axes: Any = None) -> Any:
    """Histograms (MPC and clipped LQR overlaid) of overshoot (%), settling time (s), peak
    deflection (mm) and time saturated (s) over the ok rigs, and fans of the load-cart position
    x2 (mm) and the applied voltage (V) against time (s): median, 5–95 % band and the rig with
    the largest peak |x2 - r|, per controller.

    `result` is a :class:`mpc.robustness.summary.RobustnessResult`; `axes` an optional (2, 3)
    array of matplotlib Axes. Returns the Figure. Unsettled runs (settling time inf) are left
    out of that histogram and counted in its title.
    """
    fig, axes = figure_axes(axes, 2, 3, figsize=(14, 7.5))
    hist_axes = [axes[0, 0], axes[0, 1], axes[0, 2], axes[1, 0]]
    for ax, (metric, label, scale) in zip(hist_axes, _PANELS):
        data = {c: scale * result.values(c, metric) for c in result.controllers}
        finite = {c: v[np.isfinite(v)] for c, v in data.items()}
        pooled = np.concatenate(list(finite.values()))
        bins = np.histogram_bin_edges(pooled, bins=30) if pooled.size and np.ptp(pooled) > 0 else 10
        for c, v in finite.items():
            ax.hist(v, bins=bins, alpha=0.55, label=c)
        unsettled = {c: int(np.sum(~np.isfinite(v))) for c, v in data.items()}
        if any(unsettled.values()):
            ax.set_title("not settled: " + ", ".join(f"{c} {k}" for c, k in unsettled.items()), fontsize="small")
        ax.set_xlabel(label)
        ax.set_ylabel("rigs")
        ax.legend(fontsize="small")
    _fan(axes[1, 1], result, "x2", 1e3, "load-cart position x2 (mm)")
    _fan(axes[1, 2], result, "u", 1.0, "motor voltage Vm (V)")
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{len(result.ok)} of {len(result.samples)} rigs, scenario {result.scenario.name!r}, "
                 f"controllers built on the nominal model")
    fig.tight_layout()
    return fig


def _fan(ax: Any, result: RobustnessResult, name: str, scale: float, label: str) -> None:
    """Median, band and worst rig of trajectory `name` (``"x2"`` or ``"u"``) into `ax`."""
    ok = [s for s in result.ok if getattr(s, name)]
    ax.set_xlabel("time (s)")
    ax.set_ylabel(label)
    if not ok:
        ax.text(0.5, 0.5, "trajectories not kept", ha="center", va="center", transform=ax.transAxes)
        return
    t = np.arange(next(iter(ok[0].x2.values())).size) * result.settings.Ts
    reference = result.scenario.reference(t)
    for k, c in enumerate(result.controllers):
        runs = scale * np.array([getattr(s, name)[c] for s in ok], dtype=float)
        lo, hi = np.quantile(runs, FAN_BAND, axis=0)
        color = f"C{k}"
        ax.fill_between(t, lo, hi, color=color, alpha=0.25, lw=0, label=f"{c} 5–95 %")
        ax.plot(t, np.median(runs, axis=0), color=color, lw=1.2, label=f"{c} median")
        error = np.array([np.max(np.abs(s.x2[c] - reference)) for s in ok])
        ax.plot(t, runs[int(np.argmax(error))], color=color, lw=0.8, ls="--", label=f"{c} worst rig")
    if name == "x2":
        ax.plot(t, 1e3 * reference, "k:", lw=1.0, label="target r")
    else:
        u_max = result.settings.u_max if result.settings.u_max is not None else result.nominal.v_max
        for sign in (1.0, -1.0):
            ax.axhline(sign * u_max, color="r", ls=":", lw=1.0)
    ax.legend(fontsize="x-small", loc="best")
