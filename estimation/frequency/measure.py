"""Frequency response from a mixed set of logs: each by the method that fits it, joined per output."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from estimation.errors import FrequencyError
from estimation.frequency.inputs import SINE_POWER_FRACTION, check_input, input_frequency, sine_fraction
from estimation.frequency.options import FREQUENCY_METHODS
from estimation.frequency.sine import MeasuredResponse, SineResponse, collect, sine_response
from estimation.frequency.welch import welch_response
from lfjc_opt.analysis.frequency import FREQUENCY_OUTPUTS
from lfjc_opt.io.log import Log

__all__ = ["merge", "Measurement", "measure"]


def merge(parts: Sequence[Mapping[str, MeasuredResponse]]) -> dict[str, MeasuredResponse]:
    """The points of several measurements `parts` (each per output) joined per output, sorted by
    frequency (a coherence is kept only where every part has one)."""
    out: dict[str, MeasuredResponse] = {}
    for name in FREQUENCY_OUTPUTS:
        pieces = [part[name] for part in parts if name in part]
        if not pieces:
            continue
        f = np.concatenate([p.frequency for p in pieces])
        order = np.argsort(f, kind="stable")
        coherence = None if any(p.coherence is None for p in pieces) else \
            np.concatenate([p.coherence for p in pieces])[order]
        sources = sum((p.sources for p in pieces), ())
        out[name] = MeasuredResponse(name, f[order], np.concatenate([p.response for p in pieces])[order],
                                     np.concatenate([p.gain_std for p in pieces])[order],
                                     np.concatenate([p.phase_std for p in pieces])[order],
                                     tuple(sources[i] for i in order), coherence)
    return out


def is_sine_run(log: Log) -> bool:
    """Whether the input of `log` is a single sine: at least :data:`SINE_POWER_FRACTION` of its
    mean-removed power at one frequency (however short the run: :func:`sine_response` then says
    whether it holds enough periods)."""
    u = check_input(log)
    return sine_fraction(log.t, u, input_frequency(log, u)) >= SINE_POWER_FRACTION


@dataclass(frozen=True)
class Measurement:
    """Measured frequency response from several logs.

    Attributes
    ----------
    points : dict
        Output name -> its :class:`MeasuredResponse` (sine points and Welch bins together).
    sine_runs : tuple of SineResponse
        The sine runs it holds, with their transients.
    segment : float or None
        The Welch segment (s) used for the broadband logs (None: the default).
    """

    points: dict[str, MeasuredResponse]
    sine_runs: tuple[SineResponse, ...]
    segment: float | None = None

    def plot(self, models: Mapping[str, Any] | None = None, *, input: str = "voltage", db: bool = False) -> Any:
        """The Bode figure of these points with ±1 standard error over the `models`' transfer
        functions (:func:`estimation.frequency.bode.bode_figure`).

        Parameters
        ----------
        models : Mapping of str to model, or None
            Per label, a rig (``Parameters``), a ``StateSpace`` or a ``FitResult``, drawn as its
            transfer functions; None: the points alone.
        input : str
            The input kind (``"voltage"`` or ``"force"``) of the models that state none.
        db : bool
            Whether to draw the gains in dB re 1 m/V (else m/V).

        Returns
        -------
        matplotlib.figure.Figure
            The figure.

        Raises
        ------
        EmptyResultError
            When the measurement holds no point and no unresolved frequency.
        """
        from estimation.frequency.bode import bode_figure  # noqa: PLC0415  (it imports this module)

        return bode_figure(self, models, input=input, db=db)


def measure(logs: Log | Sequence[Log], outputs: Sequence[str] | None = None, *, method: str = "auto",
            transient: float | None = None, segment: float | None = None) -> Measurement:
    """The frequency response of each log, by the method that fits it, joined per output.

    Parameters
    ----------
    logs
        Sine runs and/or broadband runs.
    outputs
        Names present in every log; all present when None.
    method
        ``"sine"`` (:func:`sine_response`), ``"welch"`` (:func:`welch_response`) or ``"auto"``
        (sine for a log whose input is a single sine, ``is_sine_run``, else Welch).
    transient, segment
        Passed to :func:`sine_response` (s) and :func:`welch_response` (s).

    Returns
    -------
    Measurement
        The points per output, and the sine runs.

    Raises
    ------
    FrequencyError
        An unknown method, no logs, or what the estimators raise.

    Examples
    --------
    >>> from dataclasses import replace
    >>> from lfjc_opt import synthesize
    >>> from estimation import measure
    >>> runs = [replace(synthesize("sine", duration=4.0, amplitude=1.0, signal_options={"frequency": f}),
    ...                 name=f"sine {f:g} Hz") for f in (2.0, 3.0, 5.0)]
    >>> measurement = measure(runs)
    >>> measurement.points["x2"].frequency.round(3)  # Hz, each run's estimated frequency
    array([2., 3., 5.])
    """
    logs = (logs,) if isinstance(logs, Log) else tuple(logs)
    if method not in FREQUENCY_METHODS:
        raise FrequencyError(f"unknown method {method!r}; valid: {', '.join(FREQUENCY_METHODS)}")
    if not logs or not all(isinstance(log, Log) for log in logs):
        raise FrequencyError("measure needs one Log or a non-empty sequence of Logs")
    names = [log.name for log in logs]
    if len(set(names)) != len(names):
        raise FrequencyError(f"the logs' names must be distinct (points are traced to them): {names}")
    runs, parts = [], []
    for log in logs:
        sine = method == "sine" or (method == "auto" and is_sine_run(log))
        if sine:
            runs.append(sine_response(log, outputs, transient=transient))
        else:
            parts.append(welch_response(log, outputs, segment=segment))
    if runs:
        parts.append(collect(runs) if any(r.outputs for r in runs) else {})
    points = merge(parts)
    if not points:
        raise FrequencyError("no output is resolved at any frequency of these logs")
    return Measurement(points, tuple(runs), segment)
