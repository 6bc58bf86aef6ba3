"""Figure of a closed-loop run: positions, spring deflection, voltage with its limits."""

from __future__ import annotations

from typing import Any, Sequence

from mpc.closedloop import ClosedLoopResult

__all__ = ["plot_closed_loop"]


def plot_closed_loop(results: ClosedLoopResult | Sequence[tuple[str, ClosedLoopResult]],
                     axes: Any = None) -> Any:
    """Positions (mm), deflection ``xc - x2`` (mm) and Vm (V, with ±u_max) against time (s).

    `results` is one run or ``[(label, run), …]`` to compare (e.g. MPC vs clipped LQR);
    `axes` an optional triple of matplotlib Axes. Returns the Figure.
    """
    import matplotlib.pyplot as plt  # noqa: PLC0415  (keep import time low for the CLI)

    runs = [("", results)] if isinstance(results, ClosedLoopResult) else list(results)
    if axes is None:
        fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    else:
        fig = axes[0].figure
    ax_x, ax_d, ax_u = axes
    for label, run in runs:
        tag = f" {label}" if label else ""
        ax_x.plot(run.t, 1e3 * run.x[:, 1], label=f"x2 (load cart){tag}")
        ax_x.plot(run.t, 1e3 * run.x[:, 0], "--", lw=0.8, label=f"xc (IP02 cart){tag}")
        ax_d.plot(run.t, 1e3 * (run.x[:, 0] - run.x[:, 1]), label=label or None)
        ax_u.step(run.t, run.u, where="post", lw=0.9, label=label or None)
    first = runs[0][1]
    ax_x.plot(first.t, 1e3 * first.r, "k:", lw=1.0, label="target r")
    for sign in (1.0, -1.0):
        ax_u.axhline(sign * first.u_max, color="r", ls=":", lw=1.0)
    ax_x.set_ylabel("position (mm)")
    ax_d.set_ylabel("deflection xc - x2 (mm)")
    ax_u.set_ylabel("motor voltage Vm (V)")
    ax_u.set_xlabel("time (s)")
    ax_x.legend(loc="best", fontsize="small")
    if any(label for label, _ in runs):
        ax_d.legend(loc="best", fontsize="small")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig
