"""Matplotlib figures of logs, labelled with units.

The functions take a :class:`lfjc_opt.io.log.Log` without importing it: ``Log.plot`` draws
with them, and the module that defines `Log` must not be imported back from here.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lfjc_opt.errors import EmptyResultError, LogError, ShapeError

#: Line style and width per curve of one quantity (cycled): the first drawn wide and solid
#: underneath, the next ones dashed and dotted on top, so curves that coincide stay visible.
LINE_STYLES = (("-", 2.4), ("--", 1.5), ("-.", 1.4), (":", 1.8))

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


def line_style(i: int) -> dict[str, Any]:
    """Matplotlib keywords (``ls``, ``lw``) of the `i`-th curve drawn over the same quantity
    (:data:`LINE_STYLES`, cycled)."""
    style, width = LINE_STYLES[i % len(LINE_STYLES)]
    return {"ls": style, "lw": width}


def require_drawable(count: int, what: str) -> None:
    """Raise :class:`lfjc_opt.errors.EmptyResultError` naming `what` when `count` (the samples,
    runs or points a figure would draw) is 0."""
    if count == 0:
        raise EmptyResultError(f"{what} is empty: nothing to draw")


def log_title(log: Any) -> str:
    """A figure title for the `Log` `log`: its description's first line (the experiment's settings), after
    its name when that says something else (a file name), else the name alone."""
    what = log.description.splitlines()[0] if log.description else ""
    if not what:
        return log.name or "log"
    return what if not log.name or log.name in what.replace(" ", "-") else f"{log.name}: {what}"


#: Closed-loop columns a run's file may hold beside a log's (``lfjc-opt mpc --out``), drawn by
#: :func:`plot_log` on the panel of their unit: name -> (panel, label, style).
RUN_COLUMNS = {
    "r": ("position", "target r (load cart)", {"color": "k", "ls": ":", "lw": 1.4}),
    "disturbance": ("voltage", "input disturbance d", {"color": "C3", "ls": "-", "lw": 1.8}),
    "d_hat": ("voltage", "estimated disturbance d̂", {"color": "C2", "ls": "--", "lw": 1.3}),
}
#: Characters of a title line before it is wrapped (a figure 8 in wide at 10 pt holds about 100).
TITLE_WIDTH = 90


def wrapped_title(text: str, width: int = TITLE_WIDTH) -> str:
    """`text` broken into lines of at most `width` characters at spaces (each line of it kept),
    so that a long title stays inside the figure."""
    import textwrap  # noqa: PLC0415

    return "\n".join(part for line in text.splitlines() for part in (textwrap.wrap(line, width) or [""]))


def plot_log(log: Any, axes: Any = None, extra: dict[str, Any] | None = None) -> Any:
    """Positions (mm), velocities (mm/s) when logged, and the voltage (V) of the `Log` `log`
    against time (s); returns the Figure.

    A run with the voltage zero throughout (a free oscillation) gets no voltage panel. `axes`
    is an optional sequence of matplotlib Axes to draw into, one per panel: positions (if
    logged), velocities (if logged), voltage (if not all zero, or a disturbance is drawn).
    `extra` holds a closed-loop run's columns on the log's samples (:data:`RUN_COLUMNS`: the
    target ``r`` in m, the ``disturbance`` and its estimate ``d_hat`` in V), each drawn on its
    panel with its legend entry. Every panel of several lines has a legend (a lone voltage is
    named by its axis label) and the title wraps to stay in the figure.

    Raises
    ------
    ShapeError
        When `axes` does not hold one Axes per panel, or an `extra` column's length is not the log's.
    LogError
        When `extra` names a column that is not one of :data:`RUN_COLUMNS`.
    """
    extra = dict(extra or {})
    unknown = sorted(set(extra) - set(RUN_COLUMNS))
    if unknown:
        raise LogError(f"plot_log draws the run columns {', '.join(RUN_COLUMNS)}, not {', '.join(unknown)}")
    for name, values in extra.items():
        if np.shape(values) != (log.n,):
            raise ShapeError(f"run column {name!r} has shape {np.shape(values)}; the log has {log.n} samples")
    panels = [kind for kind, names in (("position", ("xc", "x2")), ("velocity", ("dxc", "dx2")))
              if any(getattr(log, n) is not None for n in names)]
    if np.any(log.vm != 0.0) or any(RUN_COLUMNS[n][0] == "voltage" for n in extra):
        panels.append("voltage")
    if axes is not None and np.size(axes) != len(panels):
        raise ShapeError(f"plot_log needs {len(panels)} axes for the panels {', '.join(panels)}, got {np.size(axes)}")
    fig, grid = figure_axes(axes, len(panels), 1, sharex=True, figsize=(8, 2.2 + 1.6 * len(panels)))
    axes = list(grid[:, 0])
    for ax, panel in zip(axes, panels):
        if panel == "voltage":
            ax.plot(log.t, log.vm, color="k", lw=0.8, label="command vm")
            ax.set_ylabel("motor voltage Vm (V)")
        else:
            names = ("xc", "x2") if panel == "position" else ("dxc", "dx2")
            for name in names:
                if getattr(log, name) is not None:
                    ax.plot(log.t, 1e3 * getattr(log, name), lw=0.9, label=_LABELS[name])
            ax.set_ylabel("position (mm)" if panel == "position" else "velocity (mm/s)")
        for name, values in extra.items():
            where, label, style = RUN_COLUMNS[name]
            if where == panel:
                ax.plot(log.t, (1e3 if panel == "position" else 1.0) * np.asarray(values), label=label, **style)
        if len(ax.get_lines()) > 1:                     # a lone voltage is named by its axis label
            ax.legend(loc="best", fontsize="small")
    if "voltage" not in panels:
        axes[-1].annotate("Vm = 0 V throughout (free run)", xy=(0.99, 0.02), xycoords="axes fraction",
                          ha="right", va="bottom", fontsize=8, color="0.4")
    axes[0].set_title(wrapped_title(log_title(log)), fontsize=10)
    axes[-1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig
