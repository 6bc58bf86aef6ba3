"""Starts of a multi-start fit besides the given one: closed-form estimates of the load cart's
spring and damping, and points drawn within the parameters' bounds.

The load cart's equation of motion does not involve the input or the IP02 cart's parameters,

    Mc2 ddx2 = Ks (xc - x2 - x2_offset) - Beq2 dx2 - Fcoul2 sign(dx2),

so its rates ``Ks / Mc2``, ``Beq2 / Mc2`` (and ``Fcoul2 / Mc2``) follow from the logs by linear
least squares, whatever the rest of the rig: from the ratio of the two carts' responses at the
frequencies of sine runs, ``H2 / H1 = Ks / (Ks - Mc2 ω² + j Beq2 ω)`` (the resonance of the
load cart, :func:`resonance_rates`), or from the logged motion itself (:func:`motion_rates`).
With the load cart's mass of the nominal rig they give the spring and the damping
(:func:`closed_form_start`): a start in the basin where the spring couples the carts, never the
decoupled one (Ks on its lower bound, a vanishing load mass) a wrong start can fall into.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from lfjc_opt.io.log import Log
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.sampling import with_values

#: Sine points where the load cart moves less than this fraction of the IP02 cart are left out
#: of :func:`resonance_rates`: a stuck load cart says nothing of the spring.
MIN_RATIO = 0.05
#: Samples of :func:`motion_rates` where the load cart moves slower than this (m/s) are left
#: out: a cart held by its friction does not follow the linear law.
MIN_SPEED = 2e-3
#: A fit is decoupled when Ks ends within this factor of its lower bound, or Mc2 below this
#: fraction of the nominal rig's.
DECOUPLED_FACTOR = 2.0
DECOUPLED_MASS = 0.05
#: How far a drawn start may go from the first start's value: a factor either way for a positive
#: parameter, this many typical sizes either way for another.
_SPREAD = 10.0


@dataclass(frozen=True)
class LoadCartRates:
    """The load cart's rates: ``stiffness = Ks / Mc2`` (1/s²), ``damping = Beq2 / Mc2`` (1/s),
    ``friction = Fcoul2 / Mc2`` (m/s², 0 when not estimated), and what they came from."""

    stiffness: float
    damping: float
    friction: float
    source: str

    @property
    def resonance(self) -> float:
        """The load cart's natural frequency on a held IP02 cart, ``sqrt(Ks / Mc2) / 2π`` (Hz)."""
        return math.sqrt(self.stiffness) / (2.0 * math.pi)


def resonance_rates(frequency: np.ndarray, ratio: np.ndarray, ratio_std: np.ndarray) -> LoadCartRates | None:
    """The load cart's rates from the ratio of the carts' responses at sine frequencies.

    ``1 / (H2 / H1) = 1 - (Mc2 / Ks) ω² + j (Beq2 / Ks) ω`` is linear in ``Mc2 / Ks`` and
    ``Beq2 / Ks``: weighted least squares over its real and imaginary parts.

    Parameters
    ----------
    frequency
        (n,) Hz.
    ratio
        (n,) complex ``H2 / H1`` (load cart over IP02 cart, either both positions or both velocities).
    ratio_std
        (n,) standard error of ``|ratio|``; points with ``|ratio|`` under :data:`MIN_RATIO` are
        left out.

    Returns
    -------
    LoadCartRates or None
        None when fewer than two points remain or the fit is not physical (a stiffness or
        damping rate at or below 0).
    """
    frequency, ratio, ratio_std = (np.asarray(a) for a in (frequency, ratio, ratio_std))
    keep = np.abs(ratio) >= MIN_RATIO
    if np.count_nonzero(keep) < 2:
        return None
    omega, inverse = 2.0 * np.pi * frequency[keep], 1.0 / ratio[keep]
    sigma = np.abs(inverse) * np.maximum(ratio_std[keep] / np.abs(ratio[keep]), 1e-3)  # σ of 1/r, relative floor
    rows = np.vstack([np.column_stack([-omega ** 2, np.zeros_like(omega)]) / sigma[:, None],
                      np.column_stack([np.zeros_like(omega), omega]) / sigma[:, None]])
    rhs = np.concatenate([(inverse.real - 1.0) / sigma, inverse.imag / sigma])
    (mass_per_k, damping_per_k), *_ = np.linalg.lstsq(rows, rhs, rcond=None)
    if not (mass_per_k > 0 and damping_per_k >= 0):
        return None
    return LoadCartRates(float(1.0 / mass_per_k), float(damping_per_k / mass_per_k), 0.0,
                         f"the resonance of {np.count_nonzero(keep)} sine point(s)")


def sine_rates(logs: Sequence[Log]) -> LoadCartRates | None:
    """The load cart's rates from the sine runs among `logs` (those whose input is one sine and
    that log both carts' positions or both velocities): their response ratios at the excitation
    frequencies (:func:`estimation.frequency.sine.sine_response`) into :func:`resonance_rates`.
    None when fewer than two such points are resolved."""
    from estimation.errors import FrequencyError  # noqa: PLC0415  (the fitting package imports this module)
    from estimation.frequency.measure import is_sine_run  # noqa: PLC0415
    from estimation.frequency.sine import sine_response  # noqa: PLC0415

    rows = []
    for log in logs:
        pair = next((p for p in (("dxc", "dx2"), ("xc", "x2")) if all(getattr(log, n) is not None for n in p)), None)
        if pair is None:
            continue
        try:
            if not is_sine_run(log):
                continue
            response = sine_response(log, pair)
        except FrequencyError:
            continue
        if all(n in response.outputs for n in pair):
            h1, h2 = (response.outputs[n] for n in pair)
            ratio = h2.response / h1.response
            rel = math.hypot(h1.gain_std / abs(h1.response), h2.gain_std / abs(h2.response))
            rows.append((response.frequency, ratio, abs(ratio) * rel))
    if len(rows) < 2:
        return None
    frequency, ratio, std = (np.array(column) for column in zip(*rows))
    return resonance_rates(frequency, ratio, std)


def load_cart_rates(logs: Sequence[Log]) -> LoadCartRates | None:
    """The load cart's rates from the sine runs among `logs` (:func:`sine_rates`), else from
    their motion (:func:`motion_rates`); None when neither gives them."""
    return sine_rates(logs) or motion_rates(logs)


def motion_rates(logs: Sequence[Log]) -> LoadCartRates | None:
    """The load cart's rates from the logged motion: least squares of its acceleration on the
    spring's deflection, its velocity and its sign, with a spring zero per log, over the
    samples where it slides (faster than :data:`MIN_SPEED`).

    Velocities are the logged ones or smoothed derivatives of the positions, accelerations the
    smoothed derivatives of the velocities (:func:`estimation.preprocessing.states.savgol_derivative`);
    velocity-only logs enter with their positions rebuilt from the velocities. Logs without
    both carts are skipped.

    Returns
    -------
    LoadCartRates or None
        None when no log has both carts sliding, or the rates are not physical.
    """
    from estimation.preprocessing.states import (  # noqa: PLC0415  (the fitting package imports this module)
        SMOOTHING_WINDOW,
        measured_states,
        positions_from_velocities,
        savgol_derivative,
    )

    blocks, targets = [], []
    usable = [log for log in logs if (log.xc is not None or log.dxc is not None) and
              (log.x2 is not None or log.dx2 is not None)]
    for k, log in enumerate(usable):
        X = measured_states(positions_from_velocities(log))
        window = max(2 * int(round(SMOOTHING_WINDOW / log.Ts / 2)) + 1, 5)
        if log.n < 4 * window:
            continue
        accel = savgol_derivative(X[:, 3], window, log.Ts)
        moving = np.abs(X[:, 3]) > MIN_SPEED
        moving[:window] = moving[-window:] = False
        offsets = np.zeros((log.n, len(usable)))
        offsets[:, k] = 1.0
        blocks.append(np.column_stack([X[:, 0] - X[:, 1], -X[:, 3], -np.sign(X[:, 3]), offsets])[moving])
        targets.append(accel[moving])
    if not blocks or sum(len(t) for t in targets) < 10:
        return None
    A, b = np.vstack(blocks), np.concatenate(targets)
    scale = np.maximum(np.sqrt(np.mean(A ** 2, axis=0)), 1e-300)
    solution, *_ = np.linalg.lstsq(A / scale, b, rcond=None)
    stiffness, damping, friction = (solution / scale)[:3]
    if not (stiffness > 0 and damping >= 0):
        return None
    return LoadCartRates(float(stiffness), float(damping), float(max(friction, 0.0)),
                         f"the load cart's motion in {len(blocks)} log(s)")


def closed_form_start(base: Parameters, nominal: Parameters, free: Sequence[str], rates: LoadCartRates) -> Parameters:
    """`base` with the free ones of Ks, Beq2 and Fcoul2 set from the load cart's `rates` and the
    load mass Mc2 of the `nominal` rig (also set where Mc2 is free): ``Ks = Mc2 stiffness``, ...
    A friction rate of 0 (not estimated) leaves Fcoul2 as `base` has it."""
    mass = nominal.Mc2
    values = {"Ks": mass * rates.stiffness, "Beq2": mass * rates.damping, "Mc2": mass}
    if rates.friction > 0:
        values["Fcoul2"] = mass * rates.friction
    return with_values(base, {n: v for n, v in values.items() if n in free})


def bounded_start(base: Parameters, free: Sequence[str], bounds: Mapping[str, tuple[float, float]],
                  scales: Mapping[str, float], rng: np.random.Generator) -> Parameters:
    """`base` with every free parameter drawn within its `bounds` (SI): a positive value bounded
    below by 0 or more log-uniformly within a factor :data:`_SPREAD` of `base`'s (cut to the
    bounds); any other uniformly within :data:`_SPREAD` times its typical size in `scales`
    either way of `base`'s (cut to the bounds); a name without a scale stays, and so does one
    whose value is infinite (no saturation ``u_sat``: the fit then scans for it from its own
    start, :func:`estimation.fitting.least_squares.fit`). `rng` draws them."""
    values = {}
    for name in free:
        value = float(getattr(base, name))
        if not math.isfinite(value):
            continue
        lo, hi = bounds.get(name, (-math.inf, math.inf))
        if value > 0 and lo >= 0:
            low, high = max(value / _SPREAD, lo, 1e-300), min(value * _SPREAD, hi)
            values[name] = float(np.exp(rng.uniform(np.log(low), np.log(high))))
        elif name in scales:
            low, high = max(value - _SPREAD * scales[name], lo), min(value + _SPREAD * scales[name], hi)
            values[name] = float(rng.uniform(low, high))
    return with_values(base, values)


def is_decoupled(estimates: Mapping[str, float], bounds: Mapping[str, tuple[float, float]],
                 nominal: Parameters) -> bool:
    """Whether a fit's `estimates` are the decoupled minimum, where they were free: Ks within
    :data:`DECOUPLED_FACTOR` of its lower bound in `bounds` (the spring carries no force between
    the carts), or Mc2 below :data:`DECOUPLED_MASS` of the `nominal` rig's (a load cart of no mass)."""
    if "Ks" in estimates and "Ks" in bounds and 0 < bounds["Ks"][0] and estimates["Ks"] <= DECOUPLED_FACTOR * bounds["Ks"][0]:
        return True
    return "Mc2" in estimates and estimates["Mc2"] < DECOUPLED_MASS * nominal.Mc2
