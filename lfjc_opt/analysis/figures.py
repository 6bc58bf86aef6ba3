"""One figure of the linear model: its Bode diagram (gain in m/V, or dB re 1 m/V; phase in
degrees), step response and pole-zero map, each panel labelled with its units."""

from __future__ import annotations

from typing import Any

from lfjc_opt.analysis.gains import gain_unit
from lfjc_opt.errors import EmptyResultError, ParameterError
from lfjc_opt.model.eom import INPUT_SYMBOLS, INPUT_UNITS, STATE_NAMES, STATE_UNITS

_LABELS = {"xc": "xc (IP02 cart)", "x2": "x2 (load cart)", "dxc": "dxc (IP02 cart)", "dx2": "dx2 (load cart)"}


def _bode(ax_gain: Any, ax_phase: Any, bode: Any, modes: Any, db: bool) -> None:
    if not bode.response or bode.frequency.size == 0:
        raise EmptyResultError("the frequency response holds no output or no frequency: nothing to draw")
    for i, name in enumerate(bode.response):
        out = STATE_UNITS[STATE_NAMES.index(name)]
        label = f"{_LABELS[name]} / {INPUT_SYMBOLS[bode.input]}" + ("" if out == "m" else f" (in {out})")
        ax_gain.semilogx(bode.frequency, bode.gain(name, db), color=f"C{i}", label=label)
        ax_phase.semilogx(bode.frequency, bode.phase(name), color=f"C{i}")
    if not db:
        ax_gain.set_yscale("log")
    units = {gain_unit(n, bode.input, db) for n in bode.response}
    ax_gain.set_ylabel(f"gain ({' or '.join(sorted(units))})")
    ax_phase.set_ylabel("phase (deg)")
    ax_phase.set_xlabel("frequency (Hz)")
    ax_gain.set_title("Bode diagram", fontsize=10)
    if modes is not None:
        for mode, what, style in ((modes.resonance, "resonance", "--"), (modes.antiresonance, "anti-resonance", ":")):
            if mode is not None:
                for ax in (ax_gain, ax_phase):
                    ax.axvline(mode.hz, color="0.4", ls=style, lw=0.9,
                               label=f"{what} {mode.hz:.3g} Hz" if ax is ax_gain else None)
    ax_gain.legend(loc="lower left", fontsize="small")


def _step(ax_pos: Any, ax_vel: Any, step: Any) -> None:
    if not step.response:
        raise EmptyResultError("the step response holds no output: nothing to draw")
    unit = INPUT_UNITS[step.input]
    for i, (name, y) in enumerate(step.response.items()):
        info = step.info[name]
        ax = ax_vel if name.startswith("d") else ax_pos
        if info.slope:
            label = f"{_LABELS[name]}: ramps at {1e3 * info.slope:.3g} mm/s"
        else:
            label = (f"{_LABELS[name]}: overshoot {info.overshoot:.3g} %, settles (2 %) in {info.settling_time:.3g} s")
            ax.axhline(1e3 * info.final, color=f"C{i}", ls=":", lw=0.9)
        ax.plot(step.t, 1e3 * y, color=f"C{i}", label=label)
    ax_pos.set_title(f"step response to {step.amplitude:g} {unit} from rest", fontsize=10)
    ax_pos.set_ylabel("position (mm)")
    ax_vel.set_ylabel("velocity (mm/s)")
    ax_vel.set_xlabel("time (s)")
    for ax in (ax_pos, ax_vel):
        if ax.lines:
            ax.legend(loc="best", fontsize="small")


def _pzmap(ax: Any, pz: Any) -> None:
    p = pz.poles
    ax.plot(p.real, p.imag, "x", color="k", ms=9, mew=2, label="poles")
    for i, (name, z) in enumerate(pz.zeros.items()):
        ratio = f"{name}/{INPUT_SYMBOLS[pz.input]}"
        text = f"zeros of {ratio}" if z.size else f"{ratio}: no zeros"
        ax.plot(z.real, z.imag, "o", mfc="none", color=f"C{i}", ms=9, mew=1.5, label=text)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.axvline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("real part (1/s)")
    ax.set_ylabel("imaginary part (rad/s)")
    ax.set_title("poles and zeros", fontsize=10)
    ax.legend(loc="best", fontsize="small")


def model_figure(*, bode: Any = None, step: Any = None, pz: Any = None, modes: Any = None, title: str = "",
                 db: bool = False) -> Any:
    """A figure with a column per analysis given: the Bode diagram (`bode`, gain in m/V on a log
    axis, or with `db` in dB re 1 m/V, over the phase, the resonance and anti-resonance of
    `modes` marked), the step response (`step`,
    positions in mm over velocities in mm/s, the final values dotted) and the pole-zero map (`pz`).

    Parameters
    ----------
    bode, step, pz
        From :func:`lfjc_opt.analysis.frequency.frequency_response`,
        :func:`lfjc_opt.analysis.response.step_response`, :func:`lfjc_opt.analysis.response.pole_zero`.
    modes
        From :func:`lfjc_opt.analysis.frequency.modes`, to mark on the Bode diagram.
    title
        The figure's title.
    db
        Draw the gain in dB re 1 m/V (or (m/s)/V) instead of m/V.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ParameterError
        When no analysis is given.
    EmptyResultError
        When `bode` holds no output or frequency, or `step` no output.
    """
    import matplotlib.pyplot as plt  # noqa: PLC0415  (keep import time low for the CLI)

    columns = [kind for kind, value in (("bode", bode), ("step", step), ("pz", pz)) if value is not None]
    if not columns:
        raise ParameterError("model_figure needs at least one of bode, step, pz")
    fig = plt.figure(figsize=(5.2 * len(columns), 6.5))
    grid = fig.add_gridspec(2, len(columns))
    for j, kind in enumerate(columns):
        if kind == "pz":
            _pzmap(fig.add_subplot(grid[:, j]), pz)
            continue
        top = fig.add_subplot(grid[0, j])
        bottom = fig.add_subplot(grid[1, j], sharex=top)
        if kind == "bode":
            _bode(top, bottom, bode, modes, db)
        else:
            _step(top, bottom, step)
    for ax in fig.axes:
        ax.grid(True, which="both" if ax.get_xscale() == "log" else "major", alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
