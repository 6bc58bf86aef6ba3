"""Synthetic lab logs: the clamped free oscillation and voltage-driven runs, with real sensors."""

from __future__ import annotations

import inspect
import warnings
from typing import Any

import numpy as np

from lfjc_opt.checks import SAMPLE_TIME_RANGE, require_finite, require_in_range, require_positive
from lfjc_opt.errors import LfjcWarning, ParameterError
from lfjc_opt.io.log import Log
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.simulation.plant import Sensor, simulate_states
from lfjc_opt.simulation.signals import SIGNALS

__all__ = ["EXPERIMENTS", "synthesize"]

#: Most samples one synthetic log may hold (1e7: 2.8 h at 1 kHz, 0.3 GB of float64 columns).
MAX_SAMPLES = 10_000_000

#: Experiment kinds `synthesize` knows: the free oscillation and the driven inputs.
EXPERIMENTS = ("free-oscillation",) + tuple(SIGNALS)


def signal_settings(kind: str, options: dict[str, Any] | None = None) -> dict[str, Any]:
    """The settings of the driven input `kind` (its generator's defaults, updated by `options`).

    Raises
    ------
    ParameterError
        When `options` names a setting the generator of `kind` does not have.
    """
    if kind not in SIGNALS:
        raise ParameterError(f"{kind!r} is not a driven input; valid: {', '.join(SIGNALS)}")
    defaults = {name: p.default for name, p in inspect.signature(SIGNALS[kind]).parameters.items()
                if name not in ("t", "amplitude")}
    unknown = sorted(set(options or {}) - set(defaults))
    if unknown:
        raise ParameterError(f"the {kind} input has no setting {', '.join(unknown)}; its settings: {', '.join(defaults)}")
    return {**defaults, **(options or {})}


_SIGNAL_TEXT = {
    "step": "step of {amplitude:g} V at {t0:g} s",
    "square": "square wave ±{amplitude:g} V at {frequency:g} Hz",
    "sine": "sine ±{amplitude:g} V at {frequency:g} Hz",
    "prbs": "PRBS ±{amplitude:g} V, hold {hold:g} s",
    "chirp": "chirp ±{amplitude:g} V, {f0:g}–{f1:g} Hz",
}


def describe(kind: str, *, duration: float, rate: float, amplitude: float = 0.0, x2_0: float = 0.0,
             clamp: bool = True, options: dict[str, Any] | None = None) -> str:
    """One line saying what the experiment `kind` was: its input (`amplitude` V and the
    generator's `options`) or release offset `x2_0` (m, `clamp`: IP02 cart held), `duration` (s)
    and `rate` (Hz): the title of its figures."""
    if kind == "free-oscillation":
        what = f"free oscillation from x2 = {x2_0:g} m, IP02 cart {'clamped' if clamp else 'free'}"
    else:
        what = _SIGNAL_TEXT[kind].format(amplitude=amplitude, **signal_settings(kind, options))
    return f"{what}; {duration:g} s at {rate:g} Hz"


def synthesize(kind: str = "free-oscillation", params: Parameters | None = None, *,
               duration: float = 5.0, rate: float = 1000.0, amplitude: float = 3.0,
               noise: float = 2e-5, quantise: bool = True, seed: int = 0,
               x2_0: float = 0.01, clamp_cart: bool | None = None,
               signal_options: dict[str, Any] | None = None) -> Log:
    """A synthetic log of one experiment on a rig, as its encoders would record it.

    Parameters
    ----------
    kind
        ``"free-oscillation"`` (IP02 cart clamped, load cart released from `x2_0` m at rest,
        vm = 0) or a driven input: ``"step"``, ``"square"``, ``"sine"``, ``"prbs"``, ``"chirp"``.
    params
        The true rig (the handout's when None).
    duration, rate
        Length (s) and sample rate (Hz).
    amplitude
        Input amplitude (V) of a driven run.
    noise, quantise
        Position noise standard deviation (m) and whether the encoders quantise.
    seed
        Seeds both the noise and a PRBS input.
    x2_0
        The free oscillation's release offset of the load cart (m).
    clamp_cart
        Hold the IP02 cart still; by default only for the free oscillation. ``False`` with
        ``kind="free-oscillation"`` releases the load cart with the IP02 cart free.
    signal_options
        Extra keyword arguments for the signal generator (e.g. ``{"hold": 0.02}`` for PRBS).

    Returns
    -------
    Log
        Measured positions (no velocities), the applied voltage and the time; its
        `description` says what the experiment was, and any warning below.

    Raises
    ------
    ParameterError
        On an unknown kind or setting, a non-positive duration, a rate outside 1 … 1e5 Hz,
        more than ``MAX_SAMPLES`` samples, or `x2_0` off the track.

    Warns
    -----
    LfjcWarning
        When the amplitude exceeds the amplifier's ``v_max`` (the command is clipped) or a cart
        leaves the track (``|x| > travel / 2``); the log's description records it too.

    Examples
    --------
    >>> from lfjc_opt import synthesize
    >>> log = synthesize("prbs", duration=2.0, amplitude=1.0)
    >>> log.t.size, log.description
    (2001, 'PRBS ±1 V, hold 0.05 s; 2 s at 1000 Hz')
    """
    params = Parameters.handout() if params is None else params
    if kind not in EXPERIMENTS:
        raise ParameterError(f"unknown experiment kind {kind!r}; valid kinds: {', '.join(EXPERIMENTS)}")
    duration, rate = require_positive("duration", duration), require_positive("rate", rate)
    require_in_range("rate", rate, 1.0 / SAMPLE_TIME_RANGE[1], 1.0 / SAMPLE_TIME_RANGE[0], unit="Hz")
    samples = duration * rate + 1
    if samples > MAX_SAMPLES:
        raise ParameterError(f"duration {duration:g} s at rate {rate:g} Hz asks for {samples:.3g} samples; "
                             f"at most {MAX_SAMPLES:.0e} are simulated at once")
    n = int(round(duration * rate)) + 1
    if n < 3:
        raise ParameterError(f"duration {duration} s at rate {rate} Hz gives only {n} samples")
    t = np.arange(n) / rate
    options = dict(signal_options or {})
    half_track = params.travel / 2.0
    notes: list[str] = []
    if kind == "free-oscillation":
        u = np.zeros(n)
        x2_0 = require_finite("x2_0", x2_0)
        if abs(x2_0) > half_track:
            raise ParameterError(f"x2_0 = {x2_0:g} m is off the track (±{half_track:g} m from centre); "
                                 f"a release offset is a few cm, e.g. 0.01 m")
        x0 = np.array([0.0, x2_0, 0.0, 0.0])
        clamp = True if clamp_cart is None else clamp_cart
        title = describe(kind, duration=duration, rate=rate, x2_0=x2_0, clamp=clamp)
    else:
        amplitude = require_finite("amplitude", amplitude)
        if kind == "prbs":
            options.setdefault("seed", seed)
        title = describe(kind, duration=duration, rate=rate, amplitude=amplitude, options=options)
        u = SIGNALS[kind](t, amplitude, **options)
        if abs(amplitude) > params.v_max:
            notes.append(f"amplitude {abs(amplitude):g} V exceeds the amplifier's limit v_max = {params.v_max:g} V: "
                         f"the command is clipped to ±{params.v_max:g} V")
        x0 = np.zeros(4)
        clamp = bool(clamp_cart)
    u = np.clip(u, -params.v_max, params.v_max)
    x = simulate_states(params, t, u, x0, clamp_cart=clamp)
    for j, name in ((0, "xc"), (1, "x2")):
        reach = float(np.max(np.abs(x[:, j])))
        if reach > half_track:
            k = int(np.argmax(np.abs(x[:, j]) > half_track))
            notes.append(f"{name} leaves the track (±{half_track:g} m) at t = {t[k]:.3g} s and reaches {reach:.3g} m: "
                         f"a real rig would hit the end stops; lower the amplitude or the duration")
    for note in notes:
        warnings.warn(note, LfjcWarning, stacklevel=2)
    description = "\n".join([title] + [f"warning: {note}" for note in notes])
    log = Log(t=t, vm=u, xc=x[:, 0], x2=x[:, 1], name=kind, description=description, input="voltage")
    return Sensor(noise_std=noise, resolution=None if quantise else 0.0).read(log, params, np.random.default_rng(seed))
