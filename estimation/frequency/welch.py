"""Broadband runs (chirp, PRBS): the empirical frequency response from Welch-averaged cross-spectra.

The H1 estimate ``H(f) = P_uy(f) / P_uu(f)`` (as MATLAB's ``tfestimate``), taken against the
held input (:func:`estimation.frequency.sine.zoh`), with the coherence ``|P_uy|² / (P_uu P_yy)`` and
the random-error formulas of Bendat and Piersol. The windows bias the estimate near a lightly
damped resonance by about the ratio of its decay time to the segment length; the reported
uncertainty is the random error only. To judge a model on such points, estimate its simulation
the same way (:func:`estimation.frequency.compare.simulated_measurement`): it shares the bias.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from estimation.errors import FrequencyError
from estimation.frequency.inputs import check_input, response_outputs
from estimation.frequency.sine import MeasuredResponse, zoh
from lfjc_opt.io.log import Log

__all__ = ["welch_response"]

#: Outputs that are positions (estimated through their first difference).
POSITION_NAMES = ("xc", "x2")


def welch_response(log: Log, outputs: Sequence[str] | None = None, *, segment: float | None = None,
                   band: tuple[float, float] | None = None) -> dict[str, MeasuredResponse]:
    """The empirical frequency response of a broadband run (chirp, PRBS): Welch's H1 estimate.

    Parameters
    ----------
    log
        The run: input vm (V or N) and outputs (m or m/s).
    outputs
        Names present in the log; all present when None.
    segment
        Welch segment length (s), Hann windows overlapping by half, each linearly detrended;
        an eighth of the run when None. Longer segments resolve finer
        frequencies, shorter ones average more (a smaller variance).
    band
        ``(f_lo, f_hi)`` Hz of the bins to return; by default the bins (above 0) where the
        input's spectral density is within 20 dB of its peak.

    A position output is estimated through its first difference (a velocity, free of the
    integrator's drift that biases the lowest bins by tens of degrees), divided by the
    difference's response ``(1 - e^{-jωTs}) / Ts``.

    Returns
    -------
    dict
        Per output, a :class:`MeasuredResponse` with its coherence and the standard errors
        ``|H| √((1 - γ²) / (2 n_d γ²))`` (gain) and the same in radians (phase) over ``n_d``
        averaged segments (Bendat and Piersol's random-error formulas).

    Raises
    ------
    FrequencyError
        No excitation, a segment shorter than 16 samples or longer than the run, a band outside
        (0, Nyquist), or absent outputs.
    """
    from scipy import signal  # noqa: PLC0415  (import time)

    names = response_outputs(log, outputs)
    check_input(log)
    seg = log.n // 8 if segment is None else int(round(float(segment) / log.Ts))
    if not 16 <= seg <= log.n:
        raise FrequencyError(f"log {log.name!r}: a Welch segment of {seg} samples is not within 16 … {log.n}")
    fs = 1.0 / log.Ts
    kw = {"fs": fs, "nperseg": seg, "detrend": "linear"}
    f, Puu = signal.welch(log.vm, **kw)
    if band is None:
        keep = (f > 0) & (Puu >= 1e-2 * Puu[1:].max())
    else:
        lo, hi = (float(b) for b in band)
        if not 0.0 < lo < hi <= fs / 2:
            raise FrequencyError(f"band {band!r} Hz must satisfy 0 < f_lo < f_hi <= {fs / 2:g} (Nyquist)")
        keep = (f >= lo) & (f <= hi)
    n_avg = max(1, 2 * (log.n // seg) - 1)  # half-overlapping segments
    out = {}
    # a position drifts with the integrator, which no per-segment detrend removes: estimate its
    # first difference instead (stationary), then divide by the difference's response
    difference = (1.0 - np.exp(-2j * np.pi * f * log.Ts)) / log.Ts
    for name in names:
        y = getattr(log, name)
        position = name in POSITION_NAMES
        if position:
            y = np.diff(y, prepend=y[0]) / log.Ts
        _, Puy = signal.csd(log.vm, y, **kw)
        _, Pyy = signal.welch(y, **kw)
        H = Puy / Puu / zoh(f, log.Ts)  # scipy's csd(u, y) averages conj(U) Y: H1 = S_uy / S_uu
        if position:
            H = np.divide(H, difference, out=np.zeros_like(H), where=difference != 0)
        coh = np.abs(Puy) ** 2 / np.maximum(Puu * Pyy, 1e-300)
        rel = np.sqrt((1.0 - np.clip(coh, 0.0, 1.0)) / (2.0 * n_avg * np.maximum(coh, 1e-12)))
        out[name] = MeasuredResponse(name, f[keep], H[keep], (np.abs(H) * rel)[keep], np.degrees(rel)[keep],
                                     (log.name,) * int(keep.sum()), coh[keep])
    return out
