"""The figure of an experiment design: the input, the predicted motion within the limits, and
what it tells against the standard inputs."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from estimation.experiment_design.fisher import Information
from lfjc_opt.plotting import figure_axes

#: Colour of the limit lines.
LIMIT_COLOUR = "C3"


def relative_text(value: float) -> str:
    """A relative standard deviation `value` (a fraction) with two significant digits: in % from
    0.1 % up, in ppm (parts per million) below."""
    return f"{100 * value:.2g} %" if value >= 1e-3 else f"{1e6 * value:.2g} ppm"


def _limit(ax: Any, bound: float, label: str, style: str = "--") -> None:
    for sign in (1.0, -1.0):
        ax.axhline(sign * bound, color=LIMIT_COLOUR, ls=style, lw=0.9, label=label if sign > 0 else None)


def _bars(ax: Any, design: Any, compared: Mapping[str, Information]) -> None:
    """Relative standard deviations (log scale; % or ppm) per parameter, the design beside each
    compared input, whose legend entry gives the design's D value as a multiple of its own."""
    inputs = {"designed": design.information, **compared}
    free = design.information.free
    p = len(free)
    largest = max(max(info.relative_stderr.values()) for info in inputs.values())
    scale, unit = (100.0, "%") if largest >= 1e-3 else (1e6, "ppm")
    width = 0.8 / len(inputs)
    for i, (label, info) in enumerate(inputs.items()):
        values = [scale * info.relative_stderr[n] for n in free]
        name = f"designed: det(F)^(1/{p}) = {info.d_value:.3g}" if label == "designed" else \
            f"{label}: the design's det(F)^(1/{p}) is ×{design.information.d_value / info.d_value:.2g}"
        ax.bar(np.arange(p) + (i - (len(inputs) - 1) / 2) * width, values, width,
               color="k" if label == "designed" else f"C{i - 1}", edgecolor="black", linewidth=0.5, label=name)
    ax.set_yscale("log")
    low, high = ax.get_ylim()
    ax.set_ylim(low, high * (high / low) ** (0.045 * (len(inputs) + 1)))   # room above the bars for the legend
    ax.set_xticks(np.arange(p), free)
    ax.set_ylabel(f"predicted relative std, Cramér–Rao bound ({unit})")
    ax.set_title("what each input tells: lower is better\n(standard inputs at their largest amplitude within the limits)",
                 fontsize="medium")
    ax.legend(fontsize="x-small", loc="upper left")
    ax.grid(True, which="both", axis="y", alpha=0.3)


def plot_design(design: Any, compared: Mapping[str, Information] | None = None, axes: Any = None) -> Any:
    """Voltage (V), positions (mm) and spring deflection (mm) of `design` against time (s), each
    with its limits (dashed: the limit kept, dotted: the track's safety limit beyond the
    margin), and, with `compared`, a bar panel of the predicted relative standard deviation of
    each parameter under the design and under each compared input.

    Parameters
    ----------
    design
        The :class:`estimation.experiment_design.result.Design`.
    compared
        Per label, the :class:`Information` of an input under the same limits (e.g. the
        standard inputs of ``lfjc-opt design --compare``); no bar panel when None.
    axes
        Three matplotlib Axes (four with `compared`, the bar panel last); a new figure when None.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if axes is None:
        import matplotlib.pyplot as plt  # noqa: PLC0415

        if compared:
            fig, named = plt.subplot_mosaic([["u", "bars"], ["x", "bars"], ["d", "bars"]], figsize=(14, 8),
                                            width_ratios=(2.0, 1.0))
            named["x"].sharex(named["u"])
            named["d"].sharex(named["u"])
            panels = [named[k] for k in ("u", "x", "d", "bars")]
        else:
            fig, grid = figure_axes(None, 3, 1, sharex=True, figsize=(9, 8))
            panels = list(grid[:, 0])
    else:
        panels = list(np.ravel(axes))
        fig = panels[0].figure
    ax_u, ax_x, ax_d = panels[:3]
    limits = design.limits
    ax_u.plot(design.t, design.vm, color="k", lw=0.7, label="Vm, the designed input")
    _limit(ax_u, limits.u_max, f"±u_max = ±{limits.u_max:g} V")
    ax_x.plot(design.t, 1e3 * design.states[:, 0], lw=0.8, label="xc (IP02 cart), predicted")
    ax_x.plot(design.t, 1e3 * design.states[:, 1], lw=0.8, label="x2 (load cart), predicted")
    _limit(ax_x, 1e3 * limits.position, f"±{1e3 * limits.position:g} mm kept ({1e3 * limits.margin:g} mm margin)")
    _limit(ax_x, 1e3 * limits.x_max, f"±x_max = ±{1e3 * limits.x_max:g} mm", ":")
    ax_d.plot(design.t, 1e3 * (design.states[:, 0] - design.states[:, 1]), lw=0.8, color="C2",
              label="deflection xc - x2, predicted")
    if limits.deflection_max is not None:
        _limit(ax_d, 1e3 * limits.deflection_max, f"±deflection_max = ±{1e3 * limits.deflection_max:g} mm")
    ax_u.set_ylabel("motor voltage Vm (V)")
    ax_x.set_ylabel("position (mm)")
    ax_d.set_ylabel("deflection xc - x2 (mm)")
    ax_d.set_xlabel("time (s)")
    entries: dict[str, Any] = {}                  # one legend below the time panels: the traces fill them
    for ax in (ax_u, ax_x, ax_d):
        ax.grid(True, alpha=0.3)
        for handle, label in zip(*ax.get_legend_handles_labels()):
            entries.setdefault(label, handle)
    rel = ", ".join(f"{n} {relative_text(v)}" for n, v in design.relative_stderr.items())
    ax_u.set_title(f"{design.criterion}-optimal {design.parametrisation} design, "
                   f"{design.t[-1] - design.t[0]:g} s; predicted relative std: {rel}", fontsize="medium")
    if compared:
        _bars(panels[3], design, compared)
    fig.tight_layout(rect=(0.0, 0.09, 1.0, 1.0))
    box = ax_d.get_position()
    fig.legend(entries.values(), entries.keys(), loc="upper center", ncol=3, fontsize="small", frameon=False,
               bbox_to_anchor=(box.x0 + box.width / 2, 0.085))
    return fig
