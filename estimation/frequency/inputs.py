"""What a frequency-response estimate asks of a log's input and outputs: outputs present and
not the input itself, an input that excites, its frequency, whether it is one sine, and a sine
frequency free of aliasing."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from estimation.errors import FrequencyError
from lfjc_opt.analysis.frequency import FREQUENCY_OUTPUTS
from lfjc_opt.io.log import Log

#: Largest change of an input (V or N) that is no excitation: far below any DAC's step, far above
#: the round-off a sine sampled at its Nyquist frequency leaves (sin(pi k) ~ 1e-13).
INPUT_FLOOR = 1e-9
#: Sine points are taken below this fraction of the sampling rate (see :func:`check_alias`).
ALIAS_LIMIT = 0.2
#: A sine run's input has at least this fraction of its (mean-removed) power at its frequency.
SINE_POWER_FRACTION = 0.9

def response_outputs(log: Log, outputs: Sequence[str] | None) -> tuple[str, ...]:
    """The outputs of `log` to estimate: `outputs` (names among ``xc, x2, dxc, dx2``), checked to
    be known, present and not the input itself, or all the log's signals when None;
    FrequencyError otherwise."""
    if not isinstance(log, Log):
        raise FrequencyError(f"expected a Log, got {type(log).__name__}")
    chosen = log.signals if outputs is None else (outputs,) if isinstance(outputs, str) else tuple(outputs)
    unknown = [n for n in chosen if n not in FREQUENCY_OUTPUTS]
    if unknown:
        raise FrequencyError(f"unknown output(s) {unknown}; valid: {', '.join(FREQUENCY_OUTPUTS)}")
    missing = [n for n in chosen if getattr(log, n) is None]
    if missing:
        raise FrequencyError(f"log {log.name!r} has no {', '.join(missing)}; it has {', '.join(log.signals)} "
                             "(velocity-only logs map their velocities to dxc, dx2)")
    same = [n for n in chosen if np.array_equal(getattr(log, n), log.vm)] if np.ptp(log.vm) > 0 else []
    if same:  # (a constant input, all zeros included, is check_input's to report: no excitation)
        raise FrequencyError(f"log {log.name!r}: output {same[0]} is the input vm itself (one file column mapped "
                             "to both?)")
    return chosen


def check_input(log: Log) -> np.ndarray:
    """The mean-removed input (N,) of `log`; FrequencyError when it is constant or never departs
    from its mean by more than :data:`INPUT_FLOOR` (no excitation)."""
    u = log.vm - np.mean(log.vm)
    swing = float(np.max(np.abs(u)))
    if swing == 0.0:
        raise FrequencyError(f"log {log.name!r}: the input vm is constant, so there is no excitation "
                             "(was the input column mapped?)")
    if not swing > INPUT_FLOOR:
        raise FrequencyError(f"log {log.name!r}: the input vm varies by {swing:.2g} only, so there is no excitation "
                             "(was the input column mapped? a sine sampled at exactly its Nyquist frequency, half "
                             "the sampling rate, reads as round-off around zero: aliased)")
    return u


def check_alias(log: Log, f: float) -> None:
    """Refuse a sine point at `f` Hz of `log` that aliasing corrupts: at or above
    :data:`ALIAS_LIMIT` of the sampling rate (FrequencyError, naming the frequencies involved).

    A sine above the Nyquist frequency fs/2 gives the samples of one at |fs - f| below it, so
    its frequency cannot be told from the log; and the held input of a sine at f has an image at
    fs - f with f / (fs - f) of its amplitude, which folds back onto f in the sampled outputs.
    Below fs/5 (:data:`ALIAS_LIMIT`) the image holds under a quarter of the amplitude and the
    rig's response to it far less.
    """
    fs = 1.0 / log.Ts
    if f >= ALIAS_LIMIT * fs:
        image = fs - f
        raise FrequencyError(
            f"log {log.name!r}: a sine at {f:g} Hz in a log sampled at {fs:g} Hz is aliased: a sine at {image:g} Hz "
            f"gives the same samples (above the Nyquist frequency {fs / 2:g} Hz, every sine reads as one below it), "
            f"and the held input's image at {image:g} Hz ({100 * f / image:.0f} % of its amplitude) folds back onto "
            f"the point; sine points are taken below {ALIAS_LIMIT * fs:g} Hz (a fifth of the sampling rate): "
            "sample faster or excite lower")


def input_frequency(log: Log, u: np.ndarray) -> float:
    """The frequency (Hz) of the sine that best fits `u` (N,), the mean-removed input of `log`:
    the largest peak of its Hann-windowed,
    8× zero-padded spectrum, then, within one padded bin of it, the frequency whose least-squares
    fit ``a cos ωt + b sin ωt + c`` explains most of `u` (unbiased by the spectrum's negative-
    frequency image when the run holds few periods)."""
    from scipy.optimize import minimize_scalar  # noqa: PLC0415  (import time)

    n_fft = 8 * int(2 ** math.ceil(math.log2(u.size)))
    spectrum = np.abs(np.fft.rfft(u * np.hanning(u.size), n_fft))
    k = int(np.argmax(spectrum[1:])) + 1
    bin_hz = 1.0 / (n_fft * log.Ts)
    t = log.t - log.t[0]

    def unexplained(f: float) -> float:
        X = np.column_stack([np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t), np.ones(t.size)])
        return float(np.sum((u - X @ np.linalg.lstsq(X, u, rcond=None)[0]) ** 2))

    found = minimize_scalar(unexplained, method="bounded",
                            bounds=((k - 1) * bin_hz, (k + 1) * bin_hz), options={"xatol": 1e-10 * k * bin_hz})
    return float(found.x)


def sine_fraction(t: np.ndarray, u: np.ndarray, f: float) -> float:
    """Fraction of the power of `u` (N,), a mean-removed input sampled at times `t` (N,) s, that a
    sine of `f` Hz explains."""
    whole = np.column_stack([np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t)])
    explained = whole @ np.linalg.lstsq(whole, u, rcond=None)[0]
    return float(np.sum(explained**2) / np.sum(u**2))
