"""Figure of closed-loop runs: positions, spring deflection, voltage with its limits."""

from __future__ import annotations

import math
from typing import Any, Sequence

from lfjc_opt.plotting import figure_axes
from mpc.simulation.closed_loop import ClosedLoopResult

__all__ = ["plot_closed_loop", "scenario_title", "transient_window"]

#: Line style per controller (cycled): the first drawn wide and solid underneath, the next
#: ones dashed on top, so lines that coincide stay visible.
STYLES = (("-", 2.2), ("--", 1.4), ("-.", 1.4), (":", 1.6))


def scenario_title(runs: Sequence[tuple[str, ClosedLoopResult]]) -> str:
    """A title naming the scenario of `runs` ``[(label, run), …]``: the target step (mm), the
    voltage limit (V) and the controllers compared."""
    first = runs[0][1]
    step = 1e3 * (float(first.r[-1]) - float(first.x[0, 1]))
    names = " vs ".join(label for label, _ in runs if label)
    head = f"{step:+.0f} mm step of the load cart, ±{first.u_max:g} V limit, Ts = {1e3 * (first.t[1] - first.t[0]):g} ms"
    return f"{names}: {head}" if names else head


def transient_window(runs: Sequence[tuple[str, ClosedLoopResult]]) -> float:
    """End of the time window (s) that shows the transient of `runs` ``[(label, run), …]``:
    twice the slowest settling time (at least 0.5 s), within the run; the whole run when one
    has not settled."""
    end = float(runs[0][1].t[-1])
    settle = max(run.metrics.settling_time for _, run in runs)
    if not math.isfinite(settle):
        return end
    return min(end, max(0.5, 2.0 * settle))


def plot_closed_loop(results: ClosedLoopResult | Sequence[tuple[str, ClosedLoopResult]],
                     axes: Any = None, *, title: str | None = None, window: float | None = None) -> Any:
    """Positions (mm), deflection ``xc - x2`` (mm) and Vm (V, with ±u_max) against time (s).

    Parameters
    ----------
    results
        One run, or ``[(label, run), …]`` to compare (e.g. MPC vs clipped LQR): one colour
        and one line style per controller, the same in every panel.
    axes
        An optional triple of matplotlib Axes.
    title
        The figure's title; by default :func:`scenario_title` (the step, the limit, the
        controllers).
    window
        End of the time axis (s); by default :func:`transient_window`; ``math.inf``: the
        whole run.

    Returns
    -------
    matplotlib.figure.Figure
    """
    runs = [("", results)] if isinstance(results, ClosedLoopResult) else list(results)
    fig, grid = figure_axes(axes, 3, 1, sharex=True, figsize=(8, 7.5))
    axes = grid[:, 0]
    ax_x, ax_d, ax_u = axes
    for i, (label, run) in enumerate(runs):
        colour = f"C{i}"
        style, width = STYLES[i % len(STYLES)]
        name = label or "run"
        ax_x.plot(run.t, 1e3 * run.x[:, 1], color=colour, ls=style, lw=width, label=f"{name}: x2 (load cart)")
        ax_x.plot(run.t, 1e3 * run.x[:, 0], color=colour, ls=style, lw=1.0, alpha=0.7,
                  label=f"{name}: xc (IP02 cart)")
        ax_d.plot(run.t, 1e3 * (run.x[:, 0] - run.x[:, 1]), color=colour, ls=style, lw=width, label=name)
        ax_u.step(run.t, run.u, where="post", color=colour, ls=style, lw=width, label=name)
    first = runs[0][1]
    ax_x.step(first.t, 1e3 * first.r, where="post", color="k", ls=":", lw=1.0, label="target r")
    for sign in (1.0, -1.0):
        ax_u.axhline(sign * first.u_max, color="r", ls=":", lw=1.0,
                     label=f"±u_max = ±{first.u_max:g} V" if sign > 0 else None)
    ax_x.set_ylabel("position (mm)")
    ax_d.set_ylabel("deflection xc - x2 (mm)")
    ax_u.set_ylabel("motor voltage Vm (V)")
    ax_u.set_xlabel("time (s)")
    end = transient_window(runs) if window is None else min(float(window), float(first.t[-1]))
    ax_u.set_xlim(float(first.t[0]), end)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    fig.suptitle(scenario_title(runs) if title is None else title)
    fig.tight_layout()
    return fig
