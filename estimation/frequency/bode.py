"""The Bode figure: measured frequency-response points with their standard errors over the
models' curves, gains in m/V (dB re 1 m/V on request), the points a run could not resolve
marked where they were tried."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from estimation.frequency.models import model_state_space
from estimation.frequency.sine import MeasuredResponse
from estimation.results.fit_result import FitResult
from lfjc_opt.analysis.frequency import FREQUENCY_OUTPUTS, frequency_response
from lfjc_opt.analysis.gains import gain_db, gain_unit
from lfjc_opt.model.eom import INPUT_NAMES, INPUT_UNITS, check_input_kind
from lfjc_opt.model.linear import StateSpace
from lfjc_opt.plotting import figure_axes, line_style, require_drawable
from lfjc_opt.rig.parameters import Parameters

__all__ = ["bode_figure"]

#: Marker and colour of the frequencies where an output was not resolved.
UNRESOLVED_STYLE = {"marker": "v", "color": "0.45", "ms": 7, "ls": "none"}


def input_label(input: str) -> tuple[str, str]:
    """The input's symbol and unit for a figure: ``("Vm", "V")`` for the motor voltage, ``("Fc",
    "V")`` for the cart force, which lab models give in volts (:data:`lfjc_opt.model.eom.INPUT_UNITS`)."""
    kind = check_input_kind(input)
    return ("Vm" if kind == "voltage" else "Fc"), INPUT_UNITS[kind]


def _unresolved(measured: Any) -> dict[str, list[float]]:
    """Per output, the frequencies (Hz) of the sine runs that did not resolve it."""
    out: dict[str, list[float]] = {}
    for run in getattr(measured, "sine_runs", ()):
        for name in run.unresolved:
            out.setdefault(name, []).append(run.frequency)
    return out


def _log_frequency_axis(ax: Any) -> None:
    """Log frequency axis labelled at 1, 2, 5 × 10^k as plain numbers, minor ticks unlabelled
    (a span under a decade otherwise gets overlapping minor labels)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter  # noqa: PLC0415

    ax.set_xscale("log")
    ax.xaxis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_locator(LogLocator(base=10.0, subs=np.arange(1.0, 10.0)))
    ax.xaxis.set_minor_formatter(NullFormatter())


def bode_figure(measured: Any,
                models: Mapping[str, Parameters | StateSpace | FitResult] | None = None, input: str = "voltage",
                simulated: Mapping[str, Mapping[str, MeasuredResponse]] | None = None, axes: Any = None,
                title: str | None = None, db: bool = False) -> Any:
    """The Bode figure: measured points with ±1 standard error over the models' curves.

    Gains are in m (or m/s) per input unit on a log axis (with `db`, in dB re 1 m/V), phases in
    degrees, against frequency (Hz) on a log axis; each model's curve has its own colour and
    line style (the first wide and solid, the next dashed on top), so curves that coincide stay visible. Every model's curve spans the frequencies of all outputs' points, and the
    frequencies where a sine run did not resolve an output (its response not above the noise)
    are marked along the bottom of that output's gain panel.

    Parameters
    ----------
    measured
        A :class:`estimation.frequency.measure.Measurement` (its points and, from its sine runs, the unresolved
        frequencies), or per output its points.
    models
        Per label, a model (see :func:`estimation.frequency.compare.compare`); none when None.
        Each is drawn as its linear transfer function (a line).
    input
        Input kind of the rigs given as `Parameters` and of the points when no model says it:
        ``"voltage"`` (per V of motor voltage) or ``"force"`` (per V of the cart force in the
        lab's volt units); a model's own input kind (a StateSpace's) comes first.
    simulated
        Per label, the model's simulated points (:func:`simulated_measurement`), drawn as crosses
        in the model's colour.
    axes
        A (2, n_outputs) array of matplotlib Axes (gain above phase); a new figure when None.
    title
        The figure's title; by default it names the outputs, the input and what is drawn.
    db
        Gains in dB re 1 m/V (or (m/s)/V) instead of m/V.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    EmptyResultError
        When `measured` holds no point and no unresolved frequency.
    """
    points = dict(measured.points) if hasattr(measured, "points") else dict(measured)
    unresolved = _unresolved(measured)
    names = [n for n in FREQUENCY_OUTPUTS if n in points or n in unresolved]
    require_drawable(len(names), "the frequency-response measurement")
    scale = gain_db if db else np.asarray
    fig, axes = figure_axes(axes, 2, len(names), sharex="col", figsize=(5.5 * len(names), 6.5))
    spaces = {label: model_state_space(m, input) for label, m in (models or {}).items()}
    kinds = {ss.input for ss in spaces.values()} or {check_input_kind(input)}
    kind = kinds.pop() if len(kinds) == 1 else None       # models of both kinds: the logged input, u
    symbol = input_label(kind)[0] if kind else "u"
    every = np.concatenate([p.frequency for p in points.values()] + [np.asarray(f) for f in unresolved.values()])
    grid = np.geomspace(every.min() / 1.5, every.max() * 1.5, 600)
    for j, name in enumerate(names):
        pts = points.get(name)
        gain_ax, phase_ax = axes[0, j], axes[1, j]
        reference = None
        for k, (label, ss) in enumerate(spaces.items()):
            curve = frequency_response(ss, grid, (name,))
            phase = curve.phase(name)
            reference = (grid, phase) if reference is None else reference
            style = line_style(k)
            gain_ax.plot(grid, scale(curve.gain(name)), color=f"C{k + 1}", label=f"{label} (transfer function)", **style)
            phase_ax.plot(grid, phase, color=f"C{k + 1}", **style)
            sim = (simulated or {}).get(label, {}).get(name)
            if sim is not None:
                sim_phase = sim.phase + 360.0 * np.round((np.interp(sim.frequency, grid, phase) - sim.phase) / 360.0)
                gain_ax.plot(sim.frequency, scale(sim.gain), "x", color=f"C{k + 1}", ms=6,
                             label=f"{label}, simulated and measured as the rig")
                phase_ax.plot(sim.frequency, sim_phase, "x", color=f"C{k + 1}", ms=6)
        if pts is not None:
            phase = pts.phase
            if reference is not None:  # measured phases on the branch of the first model's curve
                near = np.interp(pts.frequency, *reference)
                phase = phase + 360.0 * np.round((near - phase) / 360.0)
            style = {"fmt": "o", "ms": 4, "color": "C0", "capsize": 2} if pts.coherence is None else \
                {"fmt": ".-", "ms": 2, "lw": 0.6, "color": "C0", "elinewidth": 0.4}
            value = scale(pts.gain)
            spread = [value - scale(np.maximum(pts.gain - pts.gain_std, 1e-3 * pts.gain)),
                      scale(pts.gain + pts.gain_std) - value]
            gain_ax.errorbar(pts.frequency, value, yerr=spread, label="measured (±1 standard error)", zorder=3, **style)
            phase_ax.errorbar(pts.frequency, phase, yerr=pts.phase_std, zorder=3, **style)
        missed = sorted(unresolved.get(name, []))
        if missed:
            gain_ax.plot(missed, np.full(len(missed), 0.04), transform=gain_ax.get_xaxis_transform(),
                         label=f"{name} not resolved (within its noise) at {', '.join(f'{f:g}' for f in missed)} Hz",
                         **UNRESOLVED_STYLE)
        if not db:
            gain_ax.set_yscale("log")
        gain_ax.set_ylabel(f"|{name} / {symbol}| ({gain_unit(name, kind or 'voltage', db)})")
        phase_ax.set_ylabel(f"phase of {name} / {symbol} (deg)")
        phase_ax.set_xlabel("frequency (Hz)")
        gain_ax.set_title(name)
        for ax in (gain_ax, phase_ax):
            _log_frequency_axis(ax)
            ax.set_xlim(grid[0], grid[-1])
            ax.grid(True, which="major", alpha=0.4)
            ax.grid(True, which="minor", alpha=0.15)
    what = f"the {INPUT_NAMES[kind]}" if kind else "the logged input u (V; models of both input kinds)"
    drawn = "measured points" + (" against the models' transfer functions" if spaces else "")
    fig.suptitle(title if title is not None else f"Frequency response of {', '.join(names)} to {what}\n{drawn}")
    entries = {}                                   # one legend for the figure, below it, each label once
    for ax in axes[0]:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            entries.setdefault(label, handle)
    fig.tight_layout(rect=(0.0, 0.02 + 0.03 * ((len(entries) + 1) // 2), 1.0, 1.0))
    fig.legend(entries.values(), entries.keys(), loc="lower center", ncol=2, fontsize=8, frameon=False)
    return fig
