"""Figure of closed-loop runs: positions, spring deflection, voltage (and its rate of change)
with the limits drawn and each controller's violations counted."""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from lfjc_opt.plotting import LINE_STYLES, figure_axes, require_drawable
from lfjc_opt.rig.limits import STATE_ROWS, Limits, StateLimit
from mpc.closedloop.metrics import tracked
from mpc.closedloop.violations import limit_name, limit_violations, quantity_name, quantity_unit

__all__ = ["plot_closed_loop"]

#: Colour of the limit lines and of the shaded region beyond them.
LIMIT_COLOUR = "tab:red"
#: A position panel gets a zoomed inset at the limit when a run comes within this distance
#: of x_max (m); the inset spans it below the limit.
ZOOM_BAND = 0.02


def scenario_title(runs: Sequence[tuple[str, Any]]) -> str:
    """A title naming the scenario of `runs` ``[(label, run), …]``: the target step (mm), the
    voltage limit (V) and the controllers compared."""
    first = runs[0][1]
    row = getattr(first, "reference_row", None)
    step = 1e3 * (float(first.r[-1]) - float(tracked(first.x, row)[0]))
    names = " vs ".join(label for label, _ in runs if label)
    quantity = reference_name(row)
    what = {"x2": "the load cart", "xc": "the IP02 cart", "deflection": "the deflection"}.get(quantity, quantity)
    head = f"{step:+.0f} mm step of {what}, ±{first.u_max:g} V limit, Ts = {1e3 * (first.t[1] - first.t[0]):g} ms"
    return f"{names}: {head}" if names else head


def reference_name(row: Any) -> str:
    """The name of the referenced quantity of row `row` (4,) (a run's ``reference_row``; None:
    ``"x2"``), as `quantity_name` gives it."""
    return "x2" if row is None else quantity_name(row)


def transient_window(runs: Sequence[tuple[str, Any]]) -> float:
    """End of the time window (s) that shows the transient of `runs` ``[(label, run), …]``:
    twice the slowest settling time (at least 0.5 s), within the run; the whole run when one
    has not settled."""
    end = float(runs[0][1].t[-1])
    settle = max(run.metrics.settling_time for _, run in runs)
    if not math.isfinite(settle):
        return end
    return min(end, max(0.5, 2.0 * settle))


def _label(name: str, run: Any, limits: Limits | None, panel: Sequence[str], what: str = "") -> str:
    """The legend entry of controller `name` in a panel: `what` it draws (e.g. ``"x2"``),
    then the run's account of each limit of `limits` drawn on the panel, `panel` (their names in
    the accounts, e.g. ``["position", "x2"]``): ``"27 samples over, peak +32.9 mm"`` or
    ``"within the limit"``, named when the panel shows more than one."""
    parts = [what] if what else []
    found = {v.name: v for v in limit_violations(run, limits)} if limits is not None else {}
    shown = [found[limit] for limit in dict.fromkeys(panel) if limit in found]
    for v in shown:
        scale, unit = _scale(v.unit)
        amount = scale * v.peak_excess
        excess = f"{amount:.1f}" if unit == "mm" and amount >= 0.1 else f"{amount:.2g}"
        account = f"{v.samples} samples over, peak +{excess} {unit}".rstrip() if v.samples else "within the limit"
        parts.append(f"{v.name} {account}" if len(shown) > 1 else account)
    return f"{name}: {', '.join(parts)}" if parts else name


def _scale(unit: str) -> tuple[float, str]:
    """How a panel draws a quantity of SI `unit`: its factor and unit (m as mm)."""
    return (1e3, "mm") if unit == "m" else (1.0, unit)


def _draw_limit(ax: Any, lower: float, upper: float, label: str) -> None:
    """Dotted lines at the finite bounds `lower`, `upper` on `ax` and the region beyond them
    shaded (the view kept)."""
    low, high = ax.get_ylim()
    first = True
    for bound, beyond in ((upper, (upper, high)), (lower, (low, lower))):
        if not math.isfinite(bound):
            continue
        ax.axhline(bound, color=LIMIT_COLOUR, ls=":", lw=1.2, label=label if first else None)
        first = False
        if beyond[1] > beyond[0]:
            ax.axhspan(*beyond, color=LIMIT_COLOUR, alpha=0.08, lw=0)
    ax.set_ylim(low, high)


def _state_limit_label(state: StateLimit, scale: float, unit: str) -> str:
    """The legend entry of the state limit `state` drawn at `scale` in `unit`."""
    low, high = scale * state.min, scale * state.max
    side = f"≥ {low:g}" if math.isinf(high) else f"≤ {high:g}" if math.isinf(low) else f"{low:g} … {high:g}"
    return f"{limit_name(state)} {side}{' ' + unit if unit else ''} ({'soft' if state.soft else 'hard'})"


def _state_panels(limits: Limits | None) -> tuple[dict[str, list[StateLimit]], dict[str, list[StateLimit]]]:
    """The state limits of `limits` by where they are drawn: on the position panel (a cart's
    position), the deflection panel, or (by name, in order) a panel of their own."""
    on_shown: dict[str, list[StateLimit]] = {"position": [], "deflection": []}
    own: dict[str, list[StateLimit]] = {}
    for state in () if limits is None else limits.states:
        row = tuple(state.row)
        if row in (STATE_ROWS["xc"], STATE_ROWS["x2"]):
            on_shown["position"].append(state)
        elif row == STATE_ROWS["deflection"]:
            on_shown["deflection"].append(state)
        else:
            own.setdefault(limit_name(state), []).append(state)
    return on_shown, own


def _zoom_at_limit(ax: Any, runs: Sequence[tuple[str, Any]], x_max: float, end: float) -> float:
    """An inset of the position panel `ax` at the limit ±`x_max` (m) that the runs come closest
    to, from the first sample within :data:`ZOOM_BAND` of it to the window's `end` (s), in the
    corner away from that limit; returns the limit's sign (0 when no run came near it)."""
    positions = np.stack([run.x[:, :2] for _, run in runs])            # (runs, n, 2)
    sign = 1.0 if positions.max() >= -positions.min() else -1.0
    near = np.any(sign * positions > x_max - ZOOM_BAND, axis=(0, 2))
    if not near.any():
        return 0.0
    t = runs[0][1].t
    limit, top = 1e3 * sign * x_max, 1e3 * float(np.max(sign * positions))
    headroom = max(top - 1e3 * x_max, 2.0) + 3.0
    inset = ax.inset_axes([0.6, 0.05, 0.38, 0.45] if sign > 0 else [0.6, 0.5, 0.38, 0.45])
    for line in ax.get_lines():
        if np.size(line.get_xdata()) > 2:                              # the traces, not the limit lines
            inset.plot(line.get_xdata(), line.get_ydata(), color=line.get_color(), ls=line.get_linestyle(),
                       lw=line.get_linewidth(), alpha=line.get_alpha())
    inset.axhline(limit, color=LIMIT_COLOUR, ls=":", lw=1.2)
    low, high = (limit - 1e3 * ZOOM_BAND, limit + headroom) if sign > 0 else (limit - headroom, limit + 1e3 * ZOOM_BAND)
    inset.axhspan(*((limit, high) if sign > 0 else (low, limit)), color=LIMIT_COLOUR, alpha=0.08, lw=0)
    inset.set_xlim(max(float(t[0]), float(t[near][0]) - 0.05), end)
    inset.set_ylim(low, high)
    inset.set_title("at the position limit (mm)", fontsize="small")
    inset.tick_params(labelsize="x-small")
    inset.grid(True, alpha=0.3)
    return sign


def plot_closed_loop(results: Any,
                     axes: Any = None, *, title: str | None = None, window: float | None = None,
                     limits: Limits | None = None) -> Any:
    """Positions (mm), deflection ``xc - x2`` (mm) and Vm (V, with ±u_max) against time (s);
    with `limits`, each limit drawn on its panel and every controller's violations counted in
    its legend entry.

    Parameters
    ----------
    results
        One run, or ``[(label, run), …]`` to compare (e.g. MPC vs clipped LQR): one colour
        and one line style per controller, the same in every panel.
    axes
        An optional sequence of matplotlib Axes, one per panel: three, one more with a rate
        limit, and one more per quantity of a state limit not on the first panels.
    title
        The figure's title; by default ``scenario_title`` (the step, the limit, the
        controllers).
    window
        End of the time axis (s); by default ``transient_window``; ``math.inf``: the
        whole run.
    limits
        The limits to judge the runs by (:class:`lfjc_opt.rig.limits.Limits`, e.g. the MPC's
        ``limits``): ±x_max on the positions (with an inset at the limit when a run comes
        near it), ±deflection_max on the deflection, and a fourth panel of the voltage's
        change per sample (V) with ±du_max. Its state limits (`StateLimit`) are drawn as these
        are: one on a cart's position on the position panel, one on the deflection on its
        panel, any other on a panel of its quantity (m as mm, m/s) below. The voltage panel
        shows ±u_max of the runs.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    EmptyResultError
        No run, or a run without samples.
    """
    runs = list(results) if isinstance(results, Sequence) else [("", results)]
    require_drawable(len(runs), "the list of closed-loop runs")
    for label, run in runs:
        require_drawable(np.size(run.t), f"closed-loop run {label or 'run'!r}")
    rate = limits is not None and limits.du_max is not None
    on_shown, own = _state_panels(limits)
    n_panels = 3 + rate + len(own)
    heights = [1.5] + [1.0] * (n_panels - 1) if limits is not None else [1.0] * n_panels
    fig, grid = figure_axes(axes, n_panels, 1, sharex=True, figsize=(9, (12 if rate else 8) + 2.5 * len(own)),
                            gridspec_kw={"height_ratios": heights})
    axes = grid[:, 0]
    ax_x, ax_d, ax_u = axes[:3]
    ax_own = dict(zip(own, axes[3 + rate:]))
    panels = {"position": ["position"] + [limit_name(s) for s in on_shown["position"]],
              "deflection": ["deflection"] + [limit_name(s) for s in on_shown["deflection"]]}
    first = runs[0][1]
    for i, (label, run) in enumerate(runs):
        colour = f"C{i}"
        style, width = LINE_STYLES[i % len(LINE_STYLES)]
        name = label or "run"
        ax_x.plot(run.t, 1e3 * run.x[:, 1], color=colour, ls=style, lw=width,
                  label=_label(name, run, limits, panels["position"], "x2"))
        ax_x.plot(run.t, 1e3 * run.x[:, 0], color=colour, ls=style, lw=1.0, alpha=0.7,
                  label=f"_{name}: xc (IP02 cart)")                  # named by the proxy below
        ax_d.plot(run.t, 1e3 * (run.x[:, 0] - run.x[:, 1]), color=colour, ls=style, lw=width,
                  label=_label(name, run, limits, panels["deflection"]))
        ax_u.step(run.t, run.u, where="post", color=colour, ls=style, lw=width, label=name)
        if rate:
            axes[3].step(run.t, np.diff(run.u, prepend=0.0), where="post", color=colour, ls=style, lw=width,
                         label=_label(name, run, limits, ["rate"]))
        for quantity, states in own.items():
            scale = _scale(quantity_unit(states[0].row))[0]
            ax_own[quantity].plot(run.t, scale * (run.x @ states[0].row), color=colour, ls=style, lw=width,
                                  label=_label(name, run, limits, [quantity]))
    ax_x.plot([], [], color="0.4", lw=1.0, alpha=0.7, label="thick: x2 (load cart), thin: xc (IP02 cart)")
    quantity = reference_name(getattr(first, "reference_row", None))
    (ax_d if quantity == "deflection" else ax_x).step(first.t, 1e3 * first.r, where="post", color="k", ls=":", lw=1.0,
                                                      label="target r" + ("" if quantity == "x2" else f" of {quantity}"))
    end = transient_window(runs) if window is None else min(float(window), float(first.t[-1]))
    ax_u.set_xlim(float(first.t[0]), end)
    _draw_limit(ax_u, -first.u_max, first.u_max, f"±u_max = ±{first.u_max:g} V")
    zoomed = 0.0
    if limits is not None:
        if limits.x_max is not None:
            _draw_limit(ax_x, -1e3 * limits.x_max, 1e3 * limits.x_max, f"±x_max = ±{1e3 * limits.x_max:g} mm")
            zoomed = _zoom_at_limit(ax_x, runs, limits.x_max, end)
        if limits.deflection_max is not None:
            bound = 1e3 * limits.deflection_max
            _draw_limit(ax_d, -bound, bound, f"±deflection_max = ±{bound:g} mm")
        if rate:
            _draw_limit(axes[3], -limits.du_max, limits.du_max, f"±du_max = ±{limits.du_max:g} V per sample")
            axes[3].set_ylabel("change of Vm per sample (V)")
        drawn = [(ax_x, s) for s in on_shown["position"]] + [(ax_d, s) for s in on_shown["deflection"]] + [
            (ax_own[quantity], s) for quantity, states in own.items() for s in states]
        for ax, state in drawn:
            scale, unit = _scale(quantity_unit(state.row))
            _draw_limit(ax, scale * state.min, scale * state.max, _state_limit_label(state, scale, unit))
        for quantity, states in own.items():
            unit = _scale(quantity_unit(states[0].row))[1]
            ax_own[quantity].set_ylabel(f"{quantity} ({unit})" if unit else f"{quantity} (SI units)")
    ax_x.set_ylabel("position (mm)")
    ax_d.set_ylabel("deflection xc - x2 (mm)")
    ax_u.set_ylabel("motor voltage Vm (V)")
    axes[-1].set_xlabel("time (s)")
    for ax in axes[1:]:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    ax_x.grid(True, alpha=0.3)
    if zoomed:   # above the panel: inside, the traces and the close-up leave it no room
        ax_x.legend(loc="lower left", bbox_to_anchor=(0.0, 1.02, 1.0, 0.1), mode="expand", ncol=2,
                    fontsize="small", borderaxespad=0.0)
    else:
        ax_x.legend(loc="best", fontsize="small")
    fig.suptitle(scenario_title(runs) if title is None else title)
    fig.tight_layout()
    return fig
