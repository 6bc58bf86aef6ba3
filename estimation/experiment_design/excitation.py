"""The rig's limits on an experiment, and standard inputs scaled to the largest amplitude within them."""

from __future__ import annotations

from typing import Any

import numpy as np

from estimation.errors import DesignError
from lfjc_opt.checks import require_positive
from lfjc_opt.rig.limits import Limits
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.simulation.plant import simulate_states
from lfjc_opt.simulation.signals import SIGNALS

__all__ = ["scaled_input", "STANDARD_INPUTS"]

#: Standard excitations a design is compared with: PRBS, chirp and square wave.
STANDARD_INPUTS = ("prbs", "chirp", "square")


def envelope(states: np.ndarray) -> dict[str, tuple[float, float]]:
    """(min, max) of each state of `states` (N, 4) ``[xc, x2, dxc, dx2]`` (m, m/s) and of the
    spring deflection ``xc - x2`` (m)."""
    columns = {"xc": states[:, 0], "x2": states[:, 1], "dxc": states[:, 2], "dx2": states[:, 3],
               "deflection": states[:, 0] - states[:, 1]}
    return {k: (float(np.min(v)), float(np.max(v))) for k, v in columns.items()}


def scaled_input(kind: str, params: Parameters, limits: Limits, duration: float, Ts: float = 1e-3,
                 **options: Any) -> tuple[np.ndarray, float]:
    """A standard input at the largest amplitude that keeps the rig within `limits`.

    Parameters
    ----------
    kind
        One of :data:`STANDARD_INPUTS` (the generators of :mod:`lfjc_opt.simulation.signals`).
    params
        The rig, simulated from rest.
    limits
        Voltage, position (``x_max - margin``) and deflection limits.
    duration, Ts
        Length and sample time (s).
    **options
        The generator's own options (``hold`` and ``seed`` for a PRBS, ``f0``, ``f1`` (Hz) for a
        chirp, ``frequency`` (Hz) for a square wave).

    Returns
    -------
    vm, amplitude
        The input (N,) in V at the samples ``k Ts`` and its amplitude (V, at most ``v_max``).

    Raises
    ------
    DesignError
        An unknown input, options the generator refuses, or an input that is zero everywhere.
    """
    if kind not in STANDARD_INPUTS:
        raise DesignError(f"unknown standard input {kind!r}; valid: {', '.join(STANDARD_INPUTS)}")
    t = np.arange(int(round(require_positive("duration", duration, DesignError) / Ts)) + 1) * Ts
    try:
        unit = SIGNALS[kind](t, 1.0, **options)
    except TypeError as exc:  # an option the generator does not take
        raise DesignError(f"{kind}: {exc}") from exc
    amplitude = largest_amplitude(unit, params, limits, Ts)
    return amplitude * unit, amplitude


def largest_amplitude(shape: np.ndarray, params: Parameters, limits: Limits, Ts: float = 1e-3) -> float:
    """The largest factor (V per unit of `shape`) by which the input `shape` (N,) at the samples
    ``k Ts`` (s) may be multiplied and keep the rig `params`, started at rest, within `limits`
    (voltage, positions, deflection)."""
    shape = np.asarray(shape, dtype=float)
    peak = float(np.max(np.abs(shape)))
    if peak == 0.0:
        raise DesignError("the input is zero everywhere: no amplitude can make it excite the rig")
    t = np.arange(shape.size) * Ts
    amplitude = limits.u_max / peak
    for _ in range(20):  # exact in one pass for a linear rig; a few for Coulomb friction
        used = limits.usage(simulate_states(params, t, amplitude * shape))
        if used <= 1.0 + 1e-9:
            break
        amplitude *= 0.999 / used
    return float(amplitude)
