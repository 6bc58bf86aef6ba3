"""Stops and obstructions in a log: a cart held at one position under a push friction cannot hold.

A cart *held* is one whose position stays within :data:`BAND` (a few encoder counts) for at
least :data:`MIN_HOLD`. Friction holds a cart while the force on it (the drive less the spring
for the IP02 cart, the spring for the load cart, friction left out) stays within its
breakaway force ``Fstatic = Fcoul + dFstatic``. A hold under a push of :data:`STOP_RATIO`
times that or more, of one sign throughout, is not friction: an end stop, a bumper or an
obstruction. Once one is found, every other hold of that cart at the same position (within
:data:`SAME_POSITION`) pushed beyond its breakaway force towards the same side is the same
stop, met with a weaker push (:func:`detect_stops`).

Measured on the two-cart rig's shared runs: the largest sustained push on a held cart is 2.44
times its fitted breakaway force (friction holds it there); stops pushed at 3.6-8 times are
found. Before any rig is known, :func:`pushed_holds` marks the IP02 cart's holds under a
command of at least half the log's largest (one that moves a free cart briskly), so a first fit
can be made that no stop of the driven cart bends (the rig the detection then uses; the load
cart is pushed by the spring, whose force needs that rig); :func:`stop_mask` marks the samples
of the stops found.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from estimation.errors import EstimationError
from lfjc_opt.errors import LfjcWarning
from lfjc_opt.io.log import Log
from lfjc_opt.rig.parameters import Parameters

__all__ = ["Stop"]

#: A held cart stays within this band (m): about 4 counts of a 4.66 µm encoder, 1 of a 22.7 µm one.
BAND = 20e-6
#: Shortest hold (s).
MIN_HOLD = 0.05
#: A hold pushed at this many times the breakaway force is a stop.
STOP_RATIO = 3.0
#: Holds this close (m) to a stop's position are the same stop.
SAME_POSITION = 2e-4
#: A hold under a command of at least this fraction of the log's largest may be a stop.
PUSHED_COMMAND = 0.5
#: A cart that rests this many samples within the band of a stop's position touches the stop.
TOUCH_SAMPLES = 3


@dataclass(frozen=True)
class Stop:
    """A cart held by something other than friction.

    Attributes
    ----------
    run : the log's name.
    cart : 1 (the IP02 cart, xc) or 2 (the load cart, x2).
    position : where it is held (m, the encoder's frame: the median over the hold).
    t0, t1 : first and last sample of the hold (s, on the log's clock).
    push : mean push over the hold in units of the cart's breakaway force.
    side : +1 when pushed towards +x (a stop on the positive side), -1 otherwise.
    """

    run: str
    cart: int
    position: float
    t0: float
    t1: float
    push: float
    side: int

    def describe(self) -> str:
        """One line, e.g. ``"2-1: cart 1 held at +40.02 mm, 1.234-1.834 s, pushed 5.1x its breakaway force (+x)"``.

        Returns
        -------
        str
            The run, the cart, where (mm) and when (s) it was held, and how hard it was pushed.
        """
        return (f"{self.run or 'log'}: cart {self.cart} held at {1e3 * self.position:+.2f} mm, {self.t0:.3f}-{self.t1:.3f} s, "
                f"pushed {self.push:.1f}x its breakaway force ({'+' if self.side > 0 else '-'}x)")

    def to_dict(self) -> dict[str, float | int | str]:
        """The fields as a JSON-ready dict (SI units).

        Returns
        -------
        dict
            ``run``, ``cart``, ``position`` (m), ``t0``, ``t1`` (s), ``push`` and ``side``.
        """
        return {"run": self.run, "cart": self.cart, "position": self.position, "t0": self.t0, "t1": self.t1,
                "push": self.push, "side": self.side}


def held_intervals(x: np.ndarray, band: float = BAND, samples: int = 2) -> list[tuple[int, int]]:
    """The holds of the position `x` (n,) (m): disjoint sample ranges ``[i, j)`` of at least
    `samples` over which `x` stays within `band` (m), found greedily from the start."""
    runs, i, n = [], 0, x.size
    while i < n:
        j, lo, hi = i + 1, x[i], x[i]
        while j < n and max(hi, x[j]) - min(lo, x[j]) <= band:
            lo, hi, j = min(lo, x[j]), max(hi, x[j]), j + 1
        if j - i >= samples:
            runs.append((i, j))
            i = j
        else:
            i += 1
    return runs


def _samples(log: Log, min_hold: float) -> int:
    return max(int(round(min_hold / log.Ts)), 2)


def held_mask(log: Log, band: float = BAND, min_hold: float = MIN_HOLD) -> np.ndarray:
    """(n,) booleans: the samples where either cart of `log` is held (within `band` m for at
    least `min_hold` s)."""
    mask = np.zeros(log.n, dtype=bool)
    for x in (log.xc, log.x2):
        if x is not None:
            for i, j in held_intervals(x, band, _samples(log, min_hold)):
                mask[i:j] = True
    return mask


def pushed_holds(log: Log, limit: float | None = None, fraction: float = PUSHED_COMMAND, band: float = BAND,
                 min_hold: float = MIN_HOLD, same: float = SAME_POSITION) -> np.ndarray:
    """(n,) booleans: what a stop of the IP02 cart of `log` may hold, known before any rig is:
    every hold of it (within `band` m for at least `min_hold` s) at the position (within `same`
    m) of a hold under a command, saturated at ±`limit` (None: as logged), of at least
    `fraction` of the command's largest magnitude. A command that is zero throughout pushes no
    hold: nothing is marked, with an :class:`lfjc_opt.errors.LfjcWarning` saying so."""
    mask = np.zeros(log.n, dtype=bool)
    if log.xc is None:
        return mask
    u = np.abs(log.vm if limit is None else np.clip(log.vm, -limit, limit))
    peak = float(np.max(u))
    if peak == 0.0:
        warnings.warn(f"log {log.name!r}: its command is zero throughout, so no hold of the IP02 cart is pushed "
                      "by it: none is left out as a possible stop before the first fit", LfjcWarning, stacklevel=2)
        return mask
    strong = u >= fraction * peak
    n_min = _samples(log, min_hold)
    holds = held_intervals(log.xc, band, n_min)
    centres = np.array([float(np.median(log.xc[i:j])) for i, j in holds])
    suspects = [c for c, (i, j) in zip(centres, holds) if np.count_nonzero(strong[i:j]) >= n_min]
    for c, (i, j) in zip(centres, holds):
        if any(abs(c - s) <= same for s in suspects):
            mask[i:j] = True
    for position in suspects:
        mask |= touches(log.xc, position, band)
    return mask


def touches(x: np.ndarray, position: float, band: float = BAND, samples: int = TOUCH_SAMPLES) -> np.ndarray:
    """(n,) booleans: where the position `x` (n,) rests at `position` (m): runs of at least
    `samples` samples within `band` / 2 of it (a cart touching a stop, however briefly)."""
    near = np.abs(x - position) <= 0.5 * band
    mask = np.zeros(x.size, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], near.astype(int), [0]])))
    for i, j in zip(edges[::2], edges[1::2]):
        if j - i >= samples:
            mask[i:j] = True
    return mask


def pushing_forces(log: Log, params: Parameters, input: str = "voltage",
                   input_limit: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The forces (n,) on the IP02 cart and on the load cart of `log` other than friction, at
    rest (N, or the input's units), for the rig `params`: the drive (the command, of kind
    `input`, saturated at v_max or `input_limit`, with the rig's input offset, through the
    motor for a voltage) less the spring ``Ks (xc - x2 - x2_offset)``, and the spring."""
    if log.xc is None or log.x2 is None:
        raise EstimationError(f"log {log.name!r}: finding stops needs both cart positions (the spring's force)")
    limit = params.v_max if input == "voltage" else (math.inf if input_limit is None else input_limit)
    limit = min(limit, params.u_sat)  # the actuator's saturation, exact here
    drive = np.clip(log.vm, -limit, limit) + params.u_offset
    if input == "voltage":
        drive = params.force_gain * drive
    spring = params.Ks * (log.xc - log.x2 - params.x2_offset)
    return drive - spring, spring


def _breakaways(params: Parameters) -> tuple[float, float]:
    forces = (params.Fstatic1, params.Fstatic2)
    if params.friction_law == "viscous" or min(forces) <= 0.0:
        raise EstimationError(f"finding stops compares the push on a held cart with its breakaway force, but the rig's "
                              f"are {forces[0]:g} and {forces[1]:g}: give (or fit) Fcoul1 and Fcoul2")
    return forces


def detect_stops(log: Log, params: Parameters, input: str = "voltage", input_limit: float | None = None, *,
                 ratio: float = STOP_RATIO, band: float = BAND, min_hold: float = MIN_HOLD,
                 same: float = SAME_POSITION) -> tuple[Stop, ...]:
    """The stops in `log` for the rig `params` (see the module docstring), in time order per cart.

    Parameters
    ----------
    log
        A log with both positions.
    params, input, input_limit
        The rig (its spring, offsets and breakaway forces) and how the command acts on it.
    ratio
        A hold pushed at `ratio` times the breakaway force or more (of one sign, for at least
        `min_hold`) is a stop.
    band, min_hold
        What a hold is: within `band` (m) for at least `min_hold` (s).
    same
        Holds within `same` (m) of a stop, pushed beyond breakaway towards it, are that stop too.

    Raises
    ------
    EstimationError
        A log without both positions, or a rig without breakaway friction on a cart.
    """
    forces = pushing_forces(log, params, input, input_limit)
    breakaway = _breakaways(params)
    n_min = _samples(log, min_hold)
    found: list[Stop] = []
    for cart, x in ((1, log.xc), (2, log.x2)):
        F, Fs = forces[cart - 1], breakaway[cart - 1]
        holds = held_intervals(x, band, n_min)
        strong = []
        for i, j in holds:
            strong += _pushed_runs(F[i:j], i, ratio * Fs, n_min)
        stops = [_stop(log, cart, x, F, Fs, k, m) for k, m in strong]
        for i, j in holds:  # weaker pushes of the same cart at a stop's position, towards it
            centre = float(np.median(x[i:j]))
            for stop in [s for s in stops if abs(centre - s.position) <= same]:
                pushed = np.flatnonzero(stop.side * F[i:j] > Fs)
                if pushed.size >= n_min and not any(s.t0 <= log.t[i + pushed[0]] <= s.t1 for s in stops):
                    stops.append(_stop(log, cart, x, F, Fs, i + int(pushed[0]), i + int(pushed[-1]) + 1,
                                       position=stop.position))
                    break
        found += _merged(sorted(stops, key=lambda s: s.t0), log.Ts * n_min / 2, same)
    return tuple(found)


def _merged(stops: list[Stop], gap: float, same: float) -> list[Stop]:
    """`stops` of one cart (in order of their starts) with those that overlap or follow one
    another within `gap` s at the same position (within `same` m), pushed towards the same side,
    joined into one from the first start to the last end: a hold that a noise excursion split,
    or a weaker push around a strong one. The push is the mean over the joined intervals."""
    out: list[Stop] = []
    for stop in stops:
        last = out[-1] if out else None
        if last is not None and stop.t0 - last.t1 <= gap and abs(stop.position - last.position) <= same \
                and stop.side == last.side:
            weight = (last.t1 - last.t0, stop.t1 - stop.t0)
            push = (last.push * weight[0] + stop.push * weight[1]) / max(sum(weight), 1e-12)
            out[-1] = Stop(last.run, last.cart, last.position, last.t0, max(last.t1, stop.t1), push, last.side)
        else:
            out.append(stop)
    return out


def _pushed_runs(F: np.ndarray, offset: int, threshold: float, n_min: int) -> list[tuple[int, int]]:
    """Ranges ``[k, m)`` (offset into the log) of at least `n_min` samples where ``|F| > threshold``
    with one sign throughout."""
    runs, k = [], 0
    while k < F.size:
        if abs(F[k]) <= threshold:
            k += 1
            continue
        m, sign = k, math.copysign(1.0, F[k])
        while m < F.size and abs(F[m]) > threshold and math.copysign(1.0, F[m]) == sign:
            m += 1
        if m - k >= n_min:
            runs.append((offset + k, offset + m))
        k = m
    return runs


def _stop(log: Log, cart: int, x: np.ndarray, F: np.ndarray, Fs: float, k: int, m: int,
          position: float | None = None) -> Stop:
    side = 1 if float(np.mean(F[k:m])) > 0 else -1
    return Stop(log.name, cart, float(np.median(x[k:m])) if position is None else position, float(log.t[k]),
                float(log.t[m - 1]), float(np.mean(np.abs(F[k:m])) / Fs), side)


def stop_mask(log: Log, stops: tuple[Stop, ...], band: float = BAND) -> np.ndarray:
    """(n,) booleans: the samples of `log` within the intervals of `stops` (found in it), and
    wherever that cart :func:`touches` a stop's position (within `band`)."""
    mask = np.zeros(log.n, dtype=bool)
    for stop in stops:
        mask |= (log.t >= stop.t0 - 1e-12) & (log.t <= stop.t1 + 1e-12)
        mask |= touches(log.xc if stop.cart == 1 else log.x2, stop.position, band)
    return mask
