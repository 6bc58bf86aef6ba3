"""Figure of a robustness study: histograms of the key figures and fans of the trajectories."""

from __future__ import annotations

from typing import Any

import numpy as np

from lfjc_opt.model.eom import INPUT_NAMES, INPUT_UNITS
from lfjc_opt.plotting import figure_axes, require_drawable
from mpc.closedloop.metrics import SETTLING_BAND

__all__ = ["plot_robustness"]

#: Probabilities of the fan's shaded band (5 % to 95 % of the rigs at each time).
FAN_BAND = (0.05, 0.95)
#: Histogram panels: metric, axis label, scale to the label's unit.
_PANELS = (("overshoot", "overshoot (%)", 1.0), ("settling_time", "settling time (s)", 1.0),
           ("peak_deflection", "peak deflection |xc - x2| (mm)", 1e3), ("time_saturated", "time saturated (s)", 1.0))


def plot_robustness(result: Any, axes: Any = None) -> Any:
    """Histograms (MPC and clipped LQR side by side) of overshoot (%), settling time (s), peak
    deflection (mm) and time saturated (s) over the ok rigs, and fans of the load-cart position
    x2 (mm) and the applied voltage (V) against time (s): median, 5–95 % band and the rig with
    the largest peak |x2 - r|, per controller.

    Unsettled runs (settling time inf) are left out of that histogram and counted in its title.
    The fans' legend is on the position fan (the voltage fan's lines are the same).

    Parameters
    ----------
    result : RobustnessResult
        The study (:func:`run_robustness`).
    axes : array of matplotlib.axes.Axes or None
        (2, 3) axes to draw on; a new figure when None.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from matplotlib.ticker import MaxNLocator  # noqa: PLC0415  (keep `import mpc` free of matplotlib)

    require_drawable(len(result.ok), f"the robustness study ({len(result.samples)} rigs, none ok)")
    fig, axes = figure_axes(axes, 2, 3, figsize=(14, 7.5))
    hist_axes = [axes[0, 0], axes[0, 1], axes[0, 2], axes[1, 0]]
    for ax, (metric, label, scale) in zip(hist_axes, _PANELS):
        data = {c: scale * result.values(c, metric) for c in result.controllers}
        finite = {c: v[np.isfinite(v)] for c, v in data.items()}
        pooled = np.concatenate(list(finite.values()))
        unsettled = {c: int(np.sum(~np.isfinite(v))) for c, v in data.items()}
        if any(unsettled.values()):
            ax.set_title("not settled: " + ", ".join(f"{c} {k}" for c, k in unsettled.items()), fontsize="small")
        ax.set_xlabel(label)
        ax.set_ylabel("rigs")
        if not pooled.size:  # no rig of either controller settled within the run
            ax.text(0.5, 0.5, "no rig settled within the run", transform=ax.transAxes, ha="center", va="center")
            ax.set_yticks([])
            continue
        ax.hist(list(finite.values()), bins=histogram_bins(pooled), label=list(finite),
                color=[f"C{k}" for k in range(len(finite))],
                alpha=0.8, edgecolor="black", linewidth=0.5)
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.legend(fontsize="small")
    end = fan_window(result)
    _fan(axes[1, 1], result, "x2", 1e3, "load-cart position x2 (mm)", end)
    kind = result.settings.input
    _fan(axes[1, 2], result, "u", 1.0, f"{INPUT_NAMES[kind]} ({INPUT_UNITS[kind]})", end)
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{len(result.ok)} of {len(result.samples)} rigs, scenario {result.scenario.name!r}, "
                 f"controllers built on the nominal model")
    fig.tight_layout()
    return fig


def histogram_bins(values: np.ndarray, most: int = 30) -> Any:
    """Bin edges for `values` (n,): one bin per step of a grid the values lie on (times that
    are multiples of Ts, say) when that takes at most `most` bins, else equal bins, about
    2 √n of them (8 to `most`); 10 bins when there is no spread."""
    distinct = np.unique(values)
    if distinct.size < 2:
        return 10
    step = float(np.min(np.diff(distinct)))
    on_grid = np.allclose((distinct - distinct[0]) / step, np.round((distinct - distinct[0]) / step), atol=1e-6)
    count = int(round((distinct[-1] - distinct[0]) / step)) + 1
    if on_grid and count <= most:
        return distinct[0] + step * (np.arange(count + 1) - 0.5)
    return np.histogram_bin_edges(values, bins=int(np.clip(2.0 * np.sqrt(values.size), 8, most)))


def fan_window(result: Any) -> float:
    """End of the fans' time axis (s) for the study `result`: twice the last time any kept trajectory is outside the
    settling band (:data:`mpc.closedloop.metrics.SETTLING_BAND` of the step) around its target,
    at least 0.5 s, within the run; the whole run when none is kept or one ends outside it."""
    ok = [s for s in result.ok if s.x2]
    duration = result.scenario.duration
    if not ok:
        return duration
    Ts = result.settings.Ts
    n = next(iter(ok[0].x2.values())).size
    reference = result.scenario.reference(np.arange(n) * Ts)
    band = SETTLING_BAND * max(abs(result.scenario.step), 1e-3)
    outside = np.zeros(n, dtype=bool)
    for s in ok:
        for x2 in s.x2.values():
            outside |= np.abs(x2 - reference) > band
    if not outside.any():
        return min(duration, 0.5)
    last = int(np.flatnonzero(outside)[-1])
    if last == n - 1:
        return duration
    return min(duration, max(0.5, 2.0 * (last + 1) * Ts))


def _fan(ax: Any, result: Any, name: str, scale: float, label: str, end: float) -> None:
    """Median, band and worst rig of trajectory `name` (``"x2"`` or ``"u"``) into `ax`, up to
    `end` (s); the legend on the position fan only."""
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
    ax.set_xlim(0.0, end)
    if name == "x2":
        ax.plot(t, 1e3 * reference, "k:", lw=1.0, label="target r")
        ax.legend(fontsize="x-small", loc="lower right", title="both fans", title_fontsize="x-small")
    else:
        model_limit = result.settings.model(result.nominal).limit   # v_max, or a force input's limit
        u_max = model_limit if result.settings.u_max is None else min(result.settings.u_max, model_limit)
        if np.isfinite(u_max):  # (a force input without a limit has no line to draw)
            unit = INPUT_UNITS[result.settings.input]
            limit = [ax.axhline(sign * u_max, color="r", ls=":", lw=1.0, label=f"±u_max = ±{u_max:g} {unit}")
                     for sign in (1.0, -1.0)]
            ax.set_ylim(-1.15 * u_max, 1.15 * u_max)
            ax.legend(handles=limit[:1], fontsize="x-small", loc="lower right")
