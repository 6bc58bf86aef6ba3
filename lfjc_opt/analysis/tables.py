"""The linear model's analyses as text (what ``lfjc-opt model --damp --pzmap --step --bode``
prints) and as JSON-ready dicts, every value with its SI unit."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lfjc_opt.analysis.frequency import FrequencyResponse, Mode, Modes
from lfjc_opt.analysis.gains import gain_db, gain_unit
from lfjc_opt.analysis.response import PoleInfo, PoleZero, StepResponse
from lfjc_opt.model.eom import INPUT_SYMBOLS, INPUT_UNITS


def _complex(z: complex) -> str:
    return f"{z.real:.4g} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.4g}j" if z.imag else f"{z.real:.4g}"


def _pair(z: complex) -> list[float]:
    return [float(z.real), float(z.imag)]


def format_damp(rows: tuple[PoleInfo, ...]) -> str:
    """The damping table `rows` (from :func:`lfjc_opt.analysis.response.damp`, MATLAB's ``damp``)
    as text: per pole, wn (rad/s), zeta, the time constant (s), f (Hz)."""
    lines = ["damping of the poles:",
             f"  {'pole (1/s)':<22}{'wn (rad/s)':>11}{'zeta':>9}{'tau (s)':>10}{'f (Hz)':>9}"]
    for row in rows:
        zeta = f"{row.zeta:9.4f}" if math.isfinite(row.zeta) else f"{'-':>9}"
        tau = f"{row.time_constant:10.4g}" if math.isfinite(row.time_constant) else f"{'inf':>10}"
        note = "  (an integrator)" if row.wn == 0.0 else ""
        lines.append(f"  {_complex(row.pole):<22}{row.wn:11.4g}{zeta}{tau}{row.hz:9.4g}{note}")
    return "\n".join(lines)


def damp_dict(rows: tuple[PoleInfo, ...]) -> list[dict[str, Any]]:
    """The damping table as JSON-ready rows: pole ``[re, im]`` (1/s), wn (rad/s), zeta, time_constant (s), hz."""
    return [{"pole": _pair(r.pole), "wn": r.wn, "zeta": r.zeta, "time_constant": r.time_constant, "hz": r.hz}
            for r in rows]


def format_pole_zero(pz: PoleZero) -> str:
    """The poles of `pz`, then the zeros of each output's transfer function, in 1/s."""
    symbol = INPUT_SYMBOLS[pz.input]
    lines = ["poles (1/s): " + ", ".join(_complex(p) for p in pz.poles)]
    for name, zeros in pz.zeros.items():
        lines.append(f"zeros of {name}/{symbol} (1/s): " + (", ".join(_complex(z) for z in zeros) if zeros.size else "none"))
    return "\n".join(lines)


def pole_zero_dict(pz: PoleZero) -> dict[str, Any]:
    """The poles and zeros of `pz` as ``[re, im]`` pairs (1/s)."""
    return {"poles": [_pair(p) for p in pz.poles], "zeros": {n: [_pair(z) for z in zs] for n, zs in pz.zeros.items()}}


def format_step(step: StepResponse) -> str:
    """The step response `step` as text, per output: the final value, rise time, settling
    time, overshoot and peak of a settling output; the steady slope of an integrating one."""
    unit = INPUT_UNITS[step.input]
    dt = step.t[1] - step.t[0]
    lines = [f"step response to {step.amplitude:g} {unit} from rest (exact ZOH, {step.t.size} samples of "
             f"{1e3 * dt:.3g} ms over {step.t[-1]:.3g} s):"]
    for name, info in step.info.items():
        out = step.unit(name)
        if info.slope:
            lines.append(f"  {name:<4} ramps at {info.slope:.4g} m/s (it integrates its velocity: no final value)")
        else:
            settle = f"{info.settling_time:.3g} s" if math.isfinite(info.settling_time) else "not within the response"
            lines.append(f"  {name:<4} final {info.final:.4g} {out}, rise time {info.rise_time:.3g} s, "
                         f"settling time (2 %) {settle}, overshoot {info.overshoot:.3g} %, "
                         f"peak {info.peak:.4g} {out} at {info.peak_time:.3g} s")
    return "\n".join(lines)


def step_dict(step: StepResponse) -> dict[str, Any]:
    """The figures of `step` per output (final and peak in m or m/s, slope in m/s, times in
    s, overshoot in %), with the input and amplitude."""
    return {"input": step.input, "amplitude": step.amplitude, "duration": float(step.t[-1]),
            "outputs": {name: info.to_dict() for name, info in step.info.items()}}


def _gain_at(bode: FrequencyResponse, output: str, hz: float) -> float:
    """Gain (m/V or (m/s)/V) of `output` at `hz`, interpolated in log gain and log frequency on the grid."""
    return float(np.exp(np.interp(np.log(hz), np.log(bode.frequency), np.log(bode.gain(output)))))


def _mode_line(what: str, mode: Mode, bode: FrequencyResponse, output: str, db: bool) -> str:
    gain = _gain_at(bode, output, mode.hz)
    value = f"{float(gain_db(gain)):.3g}" if db else f"{gain:.4g}"
    return (f"  {what}: {mode.wn:.4g} rad/s ({mode.hz:.4g} Hz), zeta {mode.zeta:.3g}; "
            f"|{output}/{INPUT_SYMBOLS[bode.input]}| = {value} {gain_unit(output, bode.input, db)} there")


def format_bode(bode: FrequencyResponse, modes: Modes, db: bool = False) -> str:
    """The landmarks of the Bode data `bode`: the resonance of `modes` (the gain of x2 there),
    the anti-resonance of xc (its gain there) and the frequency grid; gains in m/V (dB re 1 m/V
    with `db`)."""
    f = bode.frequency
    lines = [f"Bode diagram ({bode.input} input, {f[0]:.3g}–{f[-1]:.3g} Hz):"]
    if modes.resonance is not None and "x2" in bode.response:
        lines.append(_mode_line("resonance", modes.resonance, bode, "x2", db))
    if modes.antiresonance is not None and "xc" in bode.response:
        lines.append(_mode_line("anti-resonance of xc", modes.antiresonance, bode, "xc", db))
    return "\n".join(lines)


def bode_dict(bode: FrequencyResponse, modes: Modes) -> dict[str, Any]:
    """The frequency grid (Hz) of `bode`, each output's ``gain`` (m/V or (m/s)/V) with its
    ``gain_unit``, phase (deg), and the `modes` (rad/s)."""
    mode = {k: None if m is None else {"wn": m.wn, "zeta": m.zeta, "hz": m.hz}
            for k, m in (("resonance", modes.resonance), ("antiresonance", modes.antiresonance))}
    return {"input": bode.input, "frequency": bode.frequency.tolist(),
            "gain": {n: bode.gain(n).tolist() for n in bode.response},
            "gain_unit": {n: gain_unit(n, bode.input) for n in bode.response},
            "phase_deg": {n: bode.phase(n).tolist() for n in bode.response}, **mode}
