"""What MATLAB's ``iddata`` does to a recording, done to a `Log`: detrend, low-pass filter,
decimate, resample, merge several experiments into one set, plot.

`LogOperations` holds the methods (`lfjc_opt.io.log.Log` inherits them); `Logs` is a set of
experiments (what ``fit(logs)`` and ``cross_validate(logs)`` take, each log with its own
initial state), and :func:`merge` builds one.

The held input. A log's ``vm`` is held from one sample to the next (a zero-order hold). A new
sample grid gets, over each of its intervals, the mean of the held input over that interval:
the integral of the input, and so the momentum it gives the carts, is kept exactly, and the
result is again a held input. Decimating by q averages each block of q samples (a command held
over whole blocks, e.g. a PRBS whose hold is a multiple of q, comes through unchanged); an
integer up-sampling repeats each value. The input is never passed through the anti-alias
filter, which would smear its steps. The measured signals are low-passed (zero phase) below
the new Nyquist frequency before a coarser grid samples them.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Iterable, Iterator, Sequence
from typing import Any, TypeVar, overload

import numpy as np

from lfjc_opt.checks import SAMPLE_TIME_RANGE, require_count, require_positive
from lfjc_opt.errors import LfjcWarning, LogError
from lfjc_opt.lazy import lazy_import

interpolate = lazy_import("scipy.interpolate")
signal = lazy_import("scipy.signal")

__all__ = ["LogOperations", "Logs", "merge"]

#: What `LogOperations.detrend` removes: the mean, or the least-squares straight line in time.
DETREND_KINDS = ("mean", "linear")
#: Order of the Butterworth anti-alias filter run (forwards and backwards) before decimating.
ANTIALIAS_ORDER = 8
#: Its cut-off, as a fraction of the new Nyquist frequency (scipy's ``decimate`` uses 0.8 too).
ANTIALIAS_FRACTION = 0.8
#: Largest order of `LogOperations.filter`.
MAX_FILTER_ORDER = 10
#: Most samples a resampled log may have (8 bytes a sample per column: 80 MB a column).
MAX_SAMPLES = 10_000_000
#: Lowest low-pass cut-off, as a fraction of the Nyquist frequency: far below it the filter's
#: sections lose their precision (its initial conditions are a singular system at 1e-9).
MIN_CUTOFF_FRACTION = 1e-5

L = TypeVar("L", bound="LogOperations")


def held_mean(t: np.ndarray, u: np.ndarray, t_new: np.ndarray, Ts_new: float) -> np.ndarray:
    """The input `u` (N,), held from ``t[k]`` to ``t[k+1]`` (the last value for one more mean
    interval), averaged over each new interval ``[t_new[j], t_new[j] + Ts_new)`` (M,).

    The integral of a held input is piecewise linear in time, so interpolating it at the new
    interval ends is exact; the mean is its increase over each interval divided by `Ts_new`.
    """
    Ts = (t[-1] - t[0]) / (t.size - 1)
    end = max(t[-1] + Ts, t_new[-1] + Ts_new)
    knots = np.append(t, end)
    integral = np.concatenate(([0.0], np.cumsum(u * np.diff(knots))))
    return np.diff(np.interp(np.append(t_new, t_new[-1] + Ts_new), knots, integral)) / Ts_new


def _lowpass(y: np.ndarray, cutoff: float, rate: float, order: int, what: str) -> np.ndarray:
    """`y` (N, k) through a zero-phase Butterworth low-pass of `order` at `cutoff` Hz (rate in Hz);
    `what` (the operation asked for) starts every message."""
    lowest = MIN_CUTOFF_FRACTION * 0.5 * rate
    if cutoff < lowest:
        raise LogError(f"{what}: a low-pass at {cutoff:g} Hz is below {MIN_CUTOFF_FRACTION:g} of the Nyquist frequency "
                       f"({0.5 * rate:g} Hz), where the filter cannot be computed; give a cut-off of at least "
                       f"{lowest:g} Hz, or decimate the log first")
    sos = signal.butter(order, cutoff, fs=rate, output="sos")
    pad = 3 * (2 * len(sos) + 1)
    if y.shape[0] <= pad:
        raise LogError(f"{what}: a zero-phase filter of order {order} needs more than {pad} samples, "
                       f"the log has {y.shape[0]}")
    return signal.sosfiltfilt(sos, y, axis=0)


class LogOperations:
    """The ``iddata``-style operations of a `Log`; each returns a new Log (the original is
    frozen) whose `description` gains a line saying what was done."""

    def _checked_signals(self, signals: Sequence[str] | None, input: bool) -> tuple[str, ...]:
        names = self.signals if signals is None else tuple(signals)
        unknown = [n for n in names if n not in self.signals]
        if unknown:
            raise LogError(f"log {self.name!r} has no signal {', '.join(map(repr, unknown))}; "
                           f"it has {', '.join(self.signals)}")
        return names + (("vm",) if input else ())

    def _check_new_grid(self, Ts: float, request: str) -> None:
        """Refuse the sample time `Ts` (s) that `request` (e.g. ``"resample to Ts = 2 s"``)
        would give when it is outside ``lfjc_opt.checks.SAMPLE_TIME_RANGE``."""
        low, high = SAMPLE_TIME_RANGE
        if not low <= Ts < high:
            raise LogError(f"{request} of log {self.name!r} (sampled at {self.Ts:g} s) asks for a sample time of "
                           f"{Ts:g} s, outside what this rig's logs and controllers use ({low:g} s <= Ts < {high:g} s)")

    def _changed(self: L, note: str, **columns: Any) -> L:
        description = f"{self.description}\n{note}" if self.description else note
        return dataclasses.replace(self, description=description, **columns)

    def detrend(self: L, kind: str = "mean", *, signals: Sequence[str] | None = None, input: bool = False) -> L:
        """The log with each of `signals` less its mean or its least-squares line in time.

        Parameters
        ----------
        kind
            ``"mean"`` or ``"linear"`` (``DETREND_KINDS``).
        signals
            Names among ``xc, x2, dxc, dx2``; all the log has when None. Each is detrended on
            its own: a trend removed from a position is not removed from its velocity.
        input
            Detrend ``vm`` too (a voltage offset); off by default, since the model is driven
            by the command as applied.

        Returns
        -------
        Log
            Same time and length; the removed trends named in its description.

        Raises
        ------
        LogError
            An unknown `kind`, or a signal the log lacks.
        """
        if kind not in DETREND_KINDS:
            raise LogError(f"unknown detrend kind {kind!r}; valid: {', '.join(DETREND_KINDS)}")
        names = self._checked_signals(signals, input)
        y = np.column_stack([getattr(self, n) for n in names])
        tc = self.t - self.t.mean()
        slope = (tc @ (y - y.mean(axis=0))) / (tc @ tc) if kind == "linear" else np.zeros(len(names))
        trend = y.mean(axis=0) + np.outer(tc, slope)
        out = y - trend
        return self._changed(f"detrended ({kind}): {', '.join(names)}", **dict(zip(names, out.T)))

    def filter(self: L, cutoff: float, *, order: int = 4, signals: Sequence[str] | None = None,
               input: bool = False) -> L:
        """The log with `signals` low-passed at `cutoff` Hz by a zero-phase Butterworth filter
        (run forwards and backwards: no delay, the magnitude response squared).

        Parameters
        ----------
        cutoff
            Cut-off frequency (Hz), below the Nyquist frequency ``1 / (2 Ts)``.
        order
            The Butterworth filter's order, 1 to 10 (twice that after the backward pass).
        signals
            Names among ``xc, x2, dxc, dx2``; all the log has when None.
        input
            Filter ``vm`` too; off by default (a held command's steps are what drove the rig).

        Returns
        -------
        Log
            A new log; this one is unchanged.

        Raises
        ------
        LogError
            `cutoff` not positive or not below Nyquist, a bad `order`, a signal the log lacks,
            or a log too short for the filter.
        """
        cutoff = require_positive("cutoff (Hz)", cutoff, LogError)
        nyquist = 0.5 / self.Ts
        if cutoff >= nyquist:
            raise LogError(f"cutoff {cutoff:g} Hz must be below the Nyquist frequency of log {self.name!r}, "
                           f"{nyquist:g} Hz (sampled at {2 * nyquist:g} Hz)")
        order = require_count("order", order, 1, MAX_FILTER_ORDER, LogError)
        names = self._checked_signals(signals, input)
        y = _lowpass(np.column_stack([getattr(self, n) for n in names]), cutoff, 1.0 / self.Ts, order,
                     f"filter on log {self.name!r}")
        note = f"low-passed at {cutoff:g} Hz (Butterworth order {order}, zero phase): {', '.join(names)}"
        return self._changed(note, **dict(zip(names, y.T)))

    def decimate(self: L, factor: int) -> L:
        """Every `factor`-th sample, after an anti-alias filter (MATLAB's ``idresamp`` by an
        integer factor; scipy's ``decimate`` with zero phase).

        The measured signals are low-passed at ``ANTIALIAS_FRACTION`` of the new Nyquist
        frequency (Butterworth of order ``ANTIALIAS_ORDER``, zero phase); the held input is
        averaged over each block of `factor` samples, so it stays piecewise constant on the new
        grid with the same integral (see the module).

        Parameters
        ----------
        factor
            Integer >= 1 (1 returns the log unchanged); the new sample time is ``factor * Ts``.

        Returns
        -------
        Log
            A new log at ``factor * Ts``.

        Raises
        ------
        LogError
            A factor that is not an integer from 1 to N - 1 (N samples; N - 1 keeps the first
            and the last), or a new sample time of 1 s or more.
        """
        factor = require_count("factor", factor, 1, max(self.n - 1, 1), LogError)
        if factor == 1:
            return self
        self._check_new_grid(factor * self.Ts, f"decimate by {factor}")
        keep = np.arange(0, self.n, factor)
        cutoff = ANTIALIAS_FRACTION * 0.5 / (factor * self.Ts)
        y = _lowpass(np.column_stack([getattr(self, n) for n in self.signals]), cutoff, 1.0 / self.Ts,
                     ANTIALIAS_ORDER, f"decimate on log {self.name!r}")
        vm = held_mean(self.t, self.vm, self.t[keep], factor * self.Ts)
        note = (f"decimated by {factor} to {1.0 / (factor * self.Ts):g} Hz (anti-alias: Butterworth order "
                f"{ANTIALIAS_ORDER} at {cutoff:g} Hz, zero phase; input averaged over each {factor} samples)")
        return self._changed(note, t=self.t[keep], vm=vm, **{n: y[keep, j] for j, n in enumerate(self.signals)})

    def resample(self: L, Ts: float) -> L:
        """The log on a new uniform grid ``t[0] + k Ts`` (s) up to its last sample.

        The measured signals are low-passed first when the grid is coarser (as in `decimate`),
        then interpolated by a cubic spline; the held input is averaged over each new interval
        (exact for a held input, see the module). A log whose clock jitters comes out on an
        exactly uniform grid.

        Parameters
        ----------
        Ts
            New sample time (s), within ``lfjc_opt.checks.SAMPLE_TIME_RANGE``; it must leave
            at least 2 samples and at most ``MAX_SAMPLES``.

        Returns
        -------
        Log
            A new log at `Ts`.

        Raises
        ------
        LogError
            `Ts` not positive, outside that range, too long for the log, or so short that the
            log would exceed ``MAX_SAMPLES``.
        """
        Ts = require_positive("Ts (s)", Ts, LogError)
        self._check_new_grid(Ts, f"resample to Ts = {Ts:g} s")
        span = self.t[-1] - self.t[0]
        if span / Ts >= MAX_SAMPLES:
            raise LogError(f"resample to Ts = {Ts:g} s would give log {self.name!r} ({span:g} s long) "
                           f"{math.floor(span / Ts) + 1} samples, over the {MAX_SAMPLES} a log may have: "
                           "give a longer Ts, or trim the log first")
        count = int(math.floor(span / Ts * (1.0 + 1e-12))) + 1
        if count < 2:
            raise LogError(f"Ts = {Ts:g} s leaves fewer than 2 samples of log {self.name!r}, which spans "
                           f"{self.t[-1] - self.t[0]:g} s")
        t_new = self.t[0] + Ts * np.arange(count)
        y = np.column_stack([getattr(self, n) for n in self.signals])
        note = f"resampled to Ts = {Ts:g} s (cubic spline; input averaged over each interval"
        if Ts > self.Ts * (1.0 + 1e-9):
            cutoff = ANTIALIAS_FRACTION * 0.5 / Ts
            y = _lowpass(y, cutoff, 1.0 / self.Ts, ANTIALIAS_ORDER, f"resample on log {self.name!r}")
            note += f"; anti-alias: Butterworth order {ANTIALIAS_ORDER} at {cutoff:g} Hz, zero phase"
        y_new = interpolate.CubicSpline(self.t, y, axis=0)(np.minimum(t_new, self.t[-1]))
        return self._changed(note + ")", t=t_new, vm=held_mean(self.t, self.vm, t_new, Ts),
                             **{n: y_new[:, j] for j, n in enumerate(self.signals)})

    def merge(self, *others: LogOperations | Logs) -> Logs:
        """This log and `others` (logs or sets of logs) as one multi-experiment `Logs`, in order
        (MATLAB's ``merge``); see :func:`merge`.

        Parameters
        ----------
        *others : Log or Logs
            The experiments after this one.

        Returns
        -------
        Logs
            Every experiment, in order.
        """
        return merge(self, *others)

    def plot(self, axes: Any = None, extra: dict[str, Any] | None = None) -> Any:
        """Positions (mm), velocities (mm/s) and the voltage (V) against time (s)
        (``lfjc_opt.plotting.plot_log``).

        Parameters
        ----------
        axes : sequence of matplotlib.axes.Axes or None
            One Axes per panel to draw into; a new figure when None.
        extra : dict or None
            A closed-loop run's extra columns by name, each (N,): the target ``r`` (m), the
            ``disturbance`` and its estimate ``d_hat`` (V).

        Returns
        -------
        matplotlib.figure.Figure
            The figure drawn into.
        """
        from lfjc_opt.plotting import plot_log  # noqa: PLC0415  (matplotlib is slow to import)

        return plot_log(self, axes, extra)


class Logs(Sequence):
    """Several experiments on one rig, each a `Log` with its own initial state: MATLAB's
    multi-experiment ``iddata``. A sequence, so ``fit(logs)``, ``cross_validate(logs)`` and
    ``validate`` (per item) take it as they take a list.

    Parameters
    ----------
    logs
        One or more `Log` (a `Logs` is flattened into its logs).

    Raises
    ------
    LogError
        No logs, or an item that is not a Log.

    Warns
    -----
    LfjcWarning
        When the logs share no measured signal (a position log with a velocity-only one).
    """

    def __init__(self, logs: Iterable[LogOperations | Logs]) -> None:
        items: list[LogOperations] = []
        for i, item in enumerate(logs):
            if isinstance(item, Logs):
                items.extend(item)
            elif isinstance(item, LogOperations):
                items.append(item)
            else:
                raise LogError(f"item {i} of the logs to merge is a {type(item).__name__}, not a Log")
        if not items:
            raise LogError("a set of logs needs at least one Log")
        self._logs = tuple(items)
        if not self.signals:
            measured = "; ".join(f"{name}: {', '.join(log.signals)}" for name, log in zip(self.names, items))
            warnings.warn(f"the merged logs share no measured signal ({measured}): none is measured in all of "
                          "them (their `signals` is empty), so no one output can be compared over the set; a fit "
                          "compares each log on its own signals (a velocity-only log's positions rebuilt from its "
                          "velocities)", LfjcWarning, stacklevel=2)

    def __len__(self) -> int:
        return len(self._logs)

    @overload
    def __getitem__(self, index: int) -> LogOperations: ...

    @overload
    def __getitem__(self, index: slice) -> Logs: ...

    def __getitem__(self, index: int | slice) -> LogOperations | Logs:
        if isinstance(index, slice):
            return Logs(self._logs[index])
        return self._logs[index]

    def __iter__(self) -> Iterator[Any]:
        return iter(self._logs)

    def __repr__(self) -> str:
        runs = "; ".join(f"{log.name or f'run {i + 1}'} ({log.n} samples at {1.0 / log.Ts:.6g} Hz)"
                         for i, log in enumerate(self._logs))
        return f"<Logs: {len(self)} experiment(s): {runs}>"

    @property
    def names(self) -> tuple[str, ...]:
        """Each experiment's name (``"run k"`` for an unnamed one, k from 1)."""
        return tuple(log.name or f"run {i + 1}" for i, log in enumerate(self._logs))

    @property
    def signals(self) -> tuple[str, ...]:
        """The measured signals every experiment has (what a fit of all of them can use)."""
        return tuple(n for n in self._logs[0].signals if all(n in log.signals for log in self._logs))

    def _each(self, method: str, *args: Any, **kwargs: Any) -> Logs:
        out = []
        for name, log in zip(self.names, self._logs):
            try:
                out.append(getattr(log, method)(*args, **kwargs))
            except LogError as exc:
                raise LogError(f"{name}: {exc}") from exc
        return Logs(out)

    def detrend(self, kind: str = "mean", *, signals: Sequence[str] | None = None, input: bool = False) -> Logs:
        """``Log.detrend`` of every experiment.

        Parameters
        ----------
        kind : str
            ``"mean"`` or ``"linear"``.
        signals : sequence of str or None
            Names among ``xc, x2, dxc, dx2``; all each log has when None.
        input : bool
            Detrend ``vm`` too.

        Returns
        -------
        Logs
            The experiments detrended, in order.

        Raises
        ------
        LogError
            When an experiment's operation fails (its name leads the message).
        """
        return self._each("detrend", kind, signals=signals, input=input)

    def filter(self, cutoff: float, *, order: int = 4, signals: Sequence[str] | None = None,
               input: bool = False) -> Logs:
        """``Log.filter`` of every experiment.

        Parameters
        ----------
        cutoff : float
            Cut-off frequency (Hz).
        order : int
            Order of the Butterworth filter.
        signals : sequence of str or None
            Names among ``xc, x2, dxc, dx2``; all each log has when None.
        input : bool
            Filter ``vm`` too.

        Returns
        -------
        Logs
            The experiments filtered, in order.

        Raises
        ------
        LogError
            When an experiment's operation fails (its name leads the message).
        """
        return self._each("filter", cutoff, order=order, signals=signals, input=input)

    def decimate(self, factor: int) -> Logs:
        """``Log.decimate`` by `factor` of every experiment.

        Parameters
        ----------
        factor : int
            Keep every `factor`-th sample.

        Returns
        -------
        Logs
            The experiments decimated, in order.

        Raises
        ------
        LogError
            When an experiment's operation fails (its name leads the message).
        """
        return self._each("decimate", factor)

    def resample(self, Ts: float) -> Logs:
        """``Log.resample`` to `Ts` (s) of every experiment.

        Parameters
        ----------
        Ts : float
            The new sample time (s).

        Returns
        -------
        Logs
            The experiments resampled, in order.

        Raises
        ------
        LogError
            When an experiment's operation fails (its name leads the message).
        """
        return self._each("resample", Ts)

    def trim(self, start: float | None = None, stop: float | None = None) -> Logs:
        """``Log.trim`` of every experiment.

        Parameters
        ----------
        start, stop : float or None
            The part kept (s, on each log's clock); None: from the start, to the end.

        Returns
        -------
        Logs
            The experiments trimmed, in order.

        Raises
        ------
        LogError
            When an experiment's operation fails (its name leads the message).
        """
        return self._each("trim", start, stop)

    def merge(self, *others: LogOperations | Logs) -> Logs:
        """These experiments followed by `others` (logs or sets of logs).

        Parameters
        ----------
        *others : Log or Logs
            The experiments to append, in order.

        Returns
        -------
        Logs
            All the experiments as one set.
        """
        return merge(self, *others)


def merge(*logs: LogOperations | Logs) -> Logs:
    """The experiments `logs` (each a `Log` or a `Logs`) as one `Logs`, in the order given
    (MATLAB's ``merge(data1, data2, …)``); every log keeps its own time, rate and initial state.

    Parameters
    ----------
    *logs : Log or Logs
        The experiments, in order.

    Returns
    -------
    Logs
        One set of every experiment given.

    Raises
    ------
    LogError
        No logs, or an argument that is not a Log or Logs.
    """
    return Logs(logs)
