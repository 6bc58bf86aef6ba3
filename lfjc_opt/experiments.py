"""Synthetic lab logs: the clamped free oscillation and voltage-driven runs, with real sensors."""

from __future__ import annotations

from typing import Any

import numpy as np

from lfjc_opt.errors import ParameterError
from lfjc_opt.log import Log
from lfjc_opt.parameters import Parameters
from lfjc_opt.signals import SIGNALS
from lfjc_opt.simulate import Sensor, simulate
from lfjc_opt.validation import require_finite, require_positive

__all__ = ["EXPERIMENTS", "synthesize"]

#: Experiment kinds `synthesize` knows: the free oscillation and the driven inputs.
EXPERIMENTS = ("free-oscillation",) + tuple(SIGNALS)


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
        vm = 0) or a driven input: ``"step"``, ``"square"``, ``"prbs"``, ``"chirp"``.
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
    clamp_cart
        Hold the IP02 cart still; by default only for the free oscillation. ``False`` with
        ``kind="free-oscillation"`` releases the load cart with the IP02 cart free.
    signal_options
        Extra keyword arguments for the signal generator (e.g. ``{"hold": 0.02}`` for PRBS).

    Returns
    -------
    Log
        Measured positions (no velocities), the applied voltage and the time.
    """
    params = Parameters.handout() if params is None else params
    if kind not in EXPERIMENTS:
        raise ParameterError(f"unknown experiment kind {kind!r}; valid kinds: {', '.join(EXPERIMENTS)}")
    duration, rate = require_positive("duration", duration), require_positive("rate", rate)
    n = int(round(duration * rate)) + 1
    if n < 3:
        raise ParameterError(f"duration {duration} s at rate {rate} Hz gives only {n} samples")
    t = np.arange(n) / rate
    options = dict(signal_options or {})
    if kind == "free-oscillation":
        u = np.zeros(n)
        x0 = np.array([0.0, require_finite("x2_0", x2_0), 0.0, 0.0])
        clamp = True if clamp_cart is None else clamp_cart
    else:
        if kind == "prbs":
            options.setdefault("seed", seed)
        u = SIGNALS[kind](t, amplitude, **options)
        x0 = np.zeros(4)
        clamp = bool(clamp_cart)
    u = np.clip(u, -params.v_max, params.v_max)
    x = simulate(params, t, u, x0, clamp_cart=clamp)
    sensor = Sensor(noise_std=noise, resolution=None if quantise else 0.0)
    y = sensor.measure(x[:, :2], params, np.random.default_rng(seed))
    return Log(t=t, vm=u, xc=y[:, 0], x2=y[:, 1], name=kind)
