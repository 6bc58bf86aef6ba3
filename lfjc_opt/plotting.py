"""Matplotlib figures of logs, labelled with units.

The functions take a :class:`lfjc_opt.io.log.Log` without importing it: ``Log.plot`` draws
with them, and the module that defines `Log` must not be imported back from here.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lfjc_opt.errors import ShapeError

_LABELS = {"xc": "xc (IP02 cart)", "x2": "x2 (load cart)", "dxc": "dxc (IP02 cart)", "dx2": "dx2 (load cart)"}


def figure_axes(axes: Any, rows: int, cols: int, **subplots: Any) -> tuple[Any, np.ndarray]:
    """The Figure and a (rows, cols) array of Axes to draw into: `axes` reshaped when given
    (any nesting of `rows` × `cols` matplotlib Axes), else a new figure made by
    ``plt.subplots(rows, cols, **subplots)``."""
    if axes is None:
        import matplotlib.pyplot as plt  # noqa: PLC0415  (keep import time low for the CLI)

        fig, axes = plt.subplots(rows, cols, squeeze=False, **subplots)
        return fig, axes
    axes = np.asarray(axes).reshape(rows, cols)
    return axes[0, 0].figure, axes


def log_title(log: Any) -> str:
    """A figure title for the `Log` `log`: its description's first line (the experiment's settings), after
    its name when that says something else (a file name), else the name alone."""
    what = log.description.splitlines()[0] if log.description else ""
    if not what:
        return log.name or "log"
    return what if not log.name or log.name in what.replace(" ", "-") else f"{log.name}: {what}"


def plot_log(log: Any, axes: Any = None) -> Any:
    """Positions (mm), velocities (mm/s) when logged, and the voltage (V) of the `Log` `log`
    against time (s); returns the Figure.

    A run with the voltage zero throughout (a free oscillation) gets no voltage panel. `axes`
    is an optional sequence of matplotlib Axes to draw into, one per panel: positions (if
    logged), velocities (if logged), voltage (if not all zero).
    """
    panels = [kind for kind, names in (("position", ("xc", "x2")), ("velocity", ("dxc", "dx2")))
              if any(getattr(log, n) is not None for n in names)]
    if np.any(log.vm != 0.0):
        panels.append("voltage")
    if axes is not None and np.size(axes) != len(panels):
        raise ShapeError(f"plot_log needs {len(panels)} axes for the panels {', '.join(panels)}, got {np.size(axes)}")
    fig, grid = figure_axes(axes, len(panels), 1, sharex=True, figsize=(8, 2.2 + 1.6 * len(panels)))
    axes = list(grid[:, 0])
    for ax, panel in zip(axes, panels):
        if panel == "voltage":
            ax.plot(log.t, log.vm, color="k", lw=0.8)
            ax.set_ylabel("motor voltage Vm (V)")
            continue
        names = ("xc", "x2") if panel == "position" else ("dxc", "dx2")
        for name in names:
            if getattr(log, name) is not None:
                ax.plot(log.t, 1e3 * getattr(log, name), lw=0.9, label=_LABELS[name])
        ax.set_ylabel("position (mm)" if panel == "position" else "velocity (mm/s)")
        ax.legend(loc="best")
    if "voltage" not in panels:
        axes[-1].annotate("Vm = 0 V throughout (free run)", xy=(0.99, 0.02), xycoords="axes fraction",
                          ha="right", va="bottom", fontsize=8, color="0.4")
    axes[0].set_title(log_title(log), fontsize=10)
    axes[-1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig
