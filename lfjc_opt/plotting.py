"""Matplotlib figures of logs, labelled with units."""

from __future__ import annotations

from typing import Any

from lfjc_opt.log import Log

__all__ = ["plot_log"]


def plot_log(log: Log, axes: Any = None) -> Any:
    """Positions (mm) and voltage (V) of a log against time (s); returns the Figure.

    `axes` is an optional pair of matplotlib Axes to draw into.
    """
    import matplotlib.pyplot as plt  # noqa: PLC0415  (keep import time low for the CLI)

    if axes is None:
        fig, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    else:
        fig = axes[0].figure
    ax_x, ax_u = axes
    ax_x.plot(log.t, 1e3 * log.xc, label="xc (IP02 cart)")
    ax_x.plot(log.t, 1e3 * log.x2, label="x2 (load cart)")
    ax_x.set_ylabel("position (mm)")
    ax_x.legend(loc="best")
    ax_x.set_title(log.name or "log")
    ax_u.plot(log.t, log.vm, color="k", lw=0.8)
    ax_u.set_ylabel("motor voltage Vm (V)")
    ax_u.set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig
