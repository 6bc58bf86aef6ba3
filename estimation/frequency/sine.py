"""The measured frequency response of sine runs: gain and phase at the excitation frequency.

A sine run (one excitation frequency f, as the lab's sweep records) gives one point per output:
each whole period k of the run is fitted by least squares with
``y(t) ≈ Re(Y_k e^{jωt}) + c0 + c1 t`` (ω = 2π f; the offset and drift absorb the position's
integrator), the input likewise (``U_k``), and ``H_k = Y_k / U_k``. Periods at the start that
still differ from the run's final steady state are cut as transient (see
``steady_start``); the point is the mean of the rest, its uncertainty their spread divided by
√(number of periods). The logged input is held over each sample (:func:`zoh`), so the point is
taken against the held input, not the samples (half a sample later). The standard errors are
at least :data:`RESOLUTION_FLOOR` (relative): a run of a few long periods can scatter far less
than its common errors. Broadband runs (chirp,
PRBS) are estimated by :mod:`estimation.frequency.welch`; :mod:`estimation.frequency.measure`
takes a mix of both.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from estimation.errors import FrequencyError
from estimation.frequency.inputs import (
    SINE_POWER_FRACTION,
    check_alias,
    check_input,
    input_frequency,
    response_outputs,
    sine_fraction,
)
from lfjc_opt.analysis.frequency import FREQUENCY_OUTPUTS
from lfjc_opt.checks import require_finite, require_nonnegative
from lfjc_opt.io.log import Log
from lfjc_opt.model.eom import STATE_UNITS

__all__ = ["OutputPoint", "SineResponse", "sine_response", "MeasuredResponse"]

#: A period is transient while its response differs from the steady state by more than this many
#: robust standard deviations of the steady periods' scatter.
TRANSIENT_THRESHOLD = 4.0
#: The steady periods' halves may differ by at most this many standard errors (else more is cut).
HALVES_SIGMAS = 2.5
#: Periods whose input amplitude is below this fraction of the median are before the sine starts.
INPUT_ON_FRACTION = 0.5
#: An output is resolved at a frequency when its gain exceeds this many standard errors.
RESOLVED_SIGMAS = 3.0
#: Smallest standard error of a point, relative to its gain (and in radians of phase): effects
#: common to every period, which their scatter cannot show (a transient's residue decaying over
#: the run, the logged input's resolution), stay below about this.
RESOLUTION_FLOOR = 1e-4
#: Relative floor of the steady-state scatter (noise-free runs still differ by round-off).
SCATTER_FLOOR = 1e-6



@dataclass(frozen=True)
class OutputPoint:
    """One output's response at one frequency.

    Attributes
    ----------
    response : complex
        The response: m/V or (m/s)/V, per V of the logged input (a voltage or a force in volt units).
    gain_std : float
        The standard error of its gain (same unit).
    phase_std : float
        The standard error of its phase (degrees).
    """

    response: complex
    gain_std: float
    phase_std: float

    @property
    def gain(self) -> float:
        """``|H|`` (m or m/s per input unit)."""
        return abs(self.response)

    @property
    def phase(self) -> float:
        """``arg H`` in degrees, in (-180, 180]."""
        return math.degrees(np.angle(self.response))


@dataclass(frozen=True)
class SineResponse:
    """The response of a sine run at its excitation frequency.

    Attributes
    ----------
    name : the log's name.
    frequency : the excitation frequency (Hz).
    amplitude : the input's amplitude (V or N).
    transient : the time cut from the start as transient (s).
    periods : number of whole steady periods averaged.
    outputs : per resolved output, its :class:`OutputPoint`.
    unresolved : per output whose response is not above its noise, the reason.
    """

    name: str
    frequency: float
    amplitude: float
    transient: float
    periods: int
    outputs: dict[str, OutputPoint]
    unresolved: dict[str, str]

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: frequency (Hz), amplitude, transient (s), periods, per output gain
        (SI per input unit), phase (deg) and their standard errors, and the unresolved reasons.

        Returns
        -------
        dict
            Plain JSON types.
        """
        return {"name": self.name, "frequency": self.frequency, "amplitude": self.amplitude,
                "transient": self.transient, "periods": self.periods,
                "outputs": {k: {"gain": p.gain, "gain_std": p.gain_std, "phase": p.phase, "phase_std": p.phase_std}
                            for k, p in self.outputs.items()},
                "unresolved": dict(self.unresolved)}


def _phasors(t: np.ndarray, signals: np.ndarray, f: float, edges: np.ndarray) -> np.ndarray:
    """Complex amplitudes (periods, channels) of `signals` (N, channels) over each period
    ``[edges[k], edges[k+1])`` (s), fitted with cos, sin, offset and drift."""
    w = 2.0 * np.pi * f
    out = np.empty((edges.size - 1, signals.shape[1]), dtype=complex)
    for k, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        idx = np.flatnonzero((t >= a) & (t < b))
        tk = t[idx]
        X = np.column_stack([np.cos(w * tk), np.sin(w * tk), np.ones(idx.size), tk - 0.5 * (a + b)])
        coef = np.linalg.lstsq(X, signals[idx], rcond=None)[0]
        out[k] = coef[0] - 1j * coef[1]  # y = Re(Y e^{jwt}) with Y = a - jb
    return out


def zoh(frequency: float | np.ndarray, Ts: float) -> complex | np.ndarray:
    """The zero-order hold's response ``e^{-jωTs/2} sin(ωTs/2) / (ωTs/2)`` at `frequency` (Hz)
    for a sample time `Ts` (s): what the rig receives from a logged input held over each sample,
    relative to the logged samples (a half-sample delay, 0.18 ° per Hz at 1 kHz)."""
    x = np.pi * np.asarray(frequency, dtype=float) * Ts
    return np.exp(-1j * x) * np.sinc(x / np.pi)


def steady_start(H: np.ndarray) -> int:
    """Index of the first steady period of per-period responses `H` (periods, channels), complex.

    The steady state is the (real and imaginary) median of the last half of the periods; its
    scatter is 1.4826 × the median distance to it (at least :data:`SCATTER_FLOOR` of its size).
    Every period up to the last one farther than :data:`TRANSIENT_THRESHOLD` scatters from the
    steady state, in any channel, is transient. (:func:`sine_response` then cuts further while
    the kept periods' two halves disagree by more than :data:`HALVES_SIGMAS` standard errors.)
    """
    tail = H[H.shape[0] // 2:]
    ref = np.median(tail.real, axis=0) + 1j * np.median(tail.imag, axis=0)
    scatter = np.maximum(1.4826 * np.median(np.abs(tail - ref), axis=0), SCATTER_FLOOR * np.abs(ref))
    far = np.any(np.abs(H - ref) > TRANSIENT_THRESHOLD * np.maximum(scatter, 1e-300), axis=1)
    far[H.shape[0] // 2:] = False  # the reference half is steady by construction
    return int(np.flatnonzero(far)[-1]) + 1 if np.any(far) else 0


def _unbiased_start(H: np.ndarray, first: int) -> int:
    """From `first`, cut more periods of `H` (periods, channels) while the kept periods' two
    halves have means more than :data:`HALVES_SIGMAS` standard errors apart in some channel: a
    transient too small to show in one period but large against the average."""
    while H.shape[0] - first >= 6:
        kept = H[first:]
        a, b = kept[:kept.shape[0] // 2], kept[kept.shape[0] // 2:]
        se2 = np.var(a, axis=0, ddof=1) / a.shape[0] + np.var(b, axis=0, ddof=1) / b.shape[0]
        distance2 = np.abs(a.mean(axis=0) - b.mean(axis=0)) ** 2
        if np.all(distance2 <= HALVES_SIGMAS**2 * np.maximum(se2, (SCATTER_FLOOR * np.abs(b.mean(axis=0))) ** 2)):
            break
        first += max(1, (H.shape[0] - first) // 10)
    return first


def sine_response(log: Log, outputs: Sequence[str] | None = None, *, frequency: float | None = None,
                  transient: float | None = None) -> SineResponse:
    """Gain and phase of each output against the input at the excitation frequency of a sine run.

    Parameters
    ----------
    log
        A run with one sinusoidal input (vm, V or N) and the outputs (m or m/s).
    outputs
        Names among ``xc, x2, dxc, dx2`` present in the log; all present when None.
    frequency
        The excitation frequency (Hz); found from the input's spectrum when None.
    transient
        Time (s) to cut from the start (whole periods, rounded up); found from the per-period
        responses when None (``steady_start``). Periods before the sine starts (input
        amplitude below ``INPUT_ON_FRACTION`` of its median) are always cut.

    Returns
    -------
    SineResponse
        With the transient cut and the number of periods averaged; outputs whose gain is not
        above ``RESOLVED_SIGMAS`` standard errors (e.g. an encoder that never moves at high
        frequency) are listed as unresolved rather than given a meaningless phase.

    Raises
    ------
    FrequencyError
        No excitation (constant input), an input that is not a single sine or whose amplitude
        drops during the run, an aliased frequency (at or above ``ALIAS_LIMIT`` of the
        sampling rate, ``estimation.frequency.inputs.check_alias``), a run (after the transient) shorter than two
        periods, or unknown / absent outputs.
    """
    names = response_outputs(log, outputs)
    u = check_input(log)
    f = input_frequency(log, u) if frequency is None else require_finite("frequency", frequency, FrequencyError)
    if not f > 0.0:
        raise FrequencyError(f"log {log.name!r}: frequency {f!r} Hz must be positive")
    check_alias(log, f)
    span = log.t[-1] - log.t[0] + log.Ts
    if span * f < 2.0:
        raise FrequencyError(f"log {log.name!r}: {span:g} s holds {span * f:.2f} periods of {f:g} Hz; "
                             "a sine run needs at least two")
    edges = log.t[0] + np.arange(int(math.floor(span * f + 1e-9)) + 1) / f
    signals = np.column_stack([log.vm] + [getattr(log, n) for n in names])
    P = _phasors(log.t, signals, f, edges)
    on = np.abs(P[:, 0]) >= INPUT_ON_FRACTION * np.median(np.abs(P[:, 0]))
    started = int(np.argmax(on))  # periods before the sine starts are cut with the transient
    sine = log.t >= edges[started]
    fraction = sine_fraction(log.t[sine], log.vm[sine] - np.mean(log.vm[sine]), f)
    if fraction >= SINE_POWER_FRACTION / 2 and not np.all(on[started:]):
        k = started + int(np.argmin(on[started:]))
        raise FrequencyError(f"log {log.name!r}: the input's amplitude drops below {INPUT_ON_FRACTION:.0%} of its "
                             f"median in period {k} (t = {edges[k] - log.t[0]:g} s); a sine run holds one amplitude")
    if fraction < SINE_POWER_FRACTION:
        raise FrequencyError(f"log {log.name!r}: only {100 * fraction:.1f} % of the input's power is at "
                             f"{f:g} Hz, so it is not a sine run (use welch_response for broadband inputs)")
    H = np.zeros((P.shape[0], len(names)), dtype=complex)
    H[started:] = P[started:, 1:] / P[started:, :1]
    if transient is None:
        first = started + _unbiased_start(H[started:], steady_start(H[started:]))
    else:
        first = max(started, int(math.ceil(require_nonnegative("transient", transient, FrequencyError) * f - 1e-9)))
    steady = H[first:]
    if steady.shape[0] < 2:
        raise FrequencyError(f"log {log.name!r}: after a transient of {first / f:g} s only {steady.shape[0]} "
                             f"period(s) of {f:g} Hz remain; at least two steady periods are needed")
    points, unresolved = {}, {}
    n = steady.shape[0]
    for j, name in enumerate(names):
        Hm = complex(np.mean(steady[:, j])) / zoh(f, log.Ts)
        # the scatter along H (gain) and across it (phase), linearised about the mean
        along = steady[:, j] / zoh(f, log.Ts) * np.conj(Hm) / max(abs(Hm), 1e-300)
        gain_std = max(float(np.std(along.real, ddof=1)) / math.sqrt(n), RESOLUTION_FLOOR * abs(Hm))
        phase_std = math.degrees(max(float(np.std(along.imag, ddof=1)) / max(abs(Hm), 1e-300) / math.sqrt(n),
                                     RESOLUTION_FLOOR))
        if np.ptp(getattr(log, name)) == 0.0:
            unresolved[name] = f"{name} is constant over the run (no response resolved)"
        elif abs(Hm) <= RESOLVED_SIGMAS * gain_std:
            unresolved[name] = (f"|H| = {abs(Hm):.3g} is within {RESOLVED_SIGMAS:g} standard errors "
                                f"({gain_std:.3g}) of zero")
        else:
            points[name] = OutputPoint(Hm, gain_std, phase_std)
    amplitude = float(np.mean(np.abs(P[first:, 0])))
    return SineResponse(log.name, f, amplitude, first / f, n, points, unresolved)


@dataclass(frozen=True)
class MeasuredResponse:
    """One output's measured frequency response: points from sine runs or Welch bins.

    Attributes
    ----------
    output : ``xc, x2, dxc`` or ``dx2``.
    frequency : (n,) Hz, increasing.
    response : (n,) complex (m or m/s per V or N).
    gain_std : (n,) standard error of ``|response|`` (same unit).
    phase_std : (n,) standard error of the phase (degrees).
    sources : (n,) the log each point came from.
    coherence : (n,) for Welch estimates, else None.
    """

    output: str
    frequency: np.ndarray
    response: np.ndarray
    gain_std: np.ndarray
    phase_std: np.ndarray
    sources: tuple[str, ...]
    coherence: np.ndarray | None = None

    @property
    def gain(self) -> np.ndarray:
        """``|H|`` (n,)."""
        return np.abs(self.response)

    @property
    def phase(self) -> np.ndarray:
        """Phase (n,) in degrees, in (-180, 180]."""
        return np.degrees(np.angle(self.response))

    @property
    def unit(self) -> str:
        """Unit of the output (m or m/s); the gain is per unit of the input."""
        return STATE_UNITS[FREQUENCY_OUTPUTS.index(self.output)]

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: frequency (Hz), gain (SI per input unit), gain_std, phase and phase_std
        (deg), sources, and coherence where present.

        Returns
        -------
        dict
            Plain JSON types, with the ``unit`` of the output.
        """
        out = {"frequency": self.frequency, "gain": self.gain, "gain_std": self.gain_std, "phase": self.phase,
               "phase_std": self.phase_std, "sources": list(self.sources), "unit": self.unit}
        if self.coherence is not None:
            out["coherence"] = self.coherence
        return out


def collect(responses: Sequence[SineResponse]) -> dict[str, MeasuredResponse]:
    """The resolved points of several sine runs `responses`, per output, sorted by frequency."""
    if not responses:
        raise FrequencyError("collect needs at least one SineResponse")
    out: dict[str, MeasuredResponse] = {}
    names = [n for n in FREQUENCY_OUTPUTS if any(n in r.outputs for r in responses)]
    for name in names:
        rows = sorted(((r.frequency, r.outputs[name], r.name) for r in responses if name in r.outputs),
                      key=lambda row: row[0])  # by frequency only: two runs may share one
        out[name] = MeasuredResponse(
            name, np.array([f for f, _, _ in rows]), np.array([p.response for _, p, _ in rows]),
            np.array([p.gain_std for _, p, _ in rows]), np.array([p.phase_std for _, p, _ in rows]),
            tuple(s for _, _, s in rows))
    if not out:
        raise FrequencyError("no output is resolved at any frequency of these runs")
    return out
