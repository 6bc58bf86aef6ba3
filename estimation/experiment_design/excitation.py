"""The rig's limits on an experiment, and standard inputs scaled to the largest amplitude within them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from estimation.experiment_design.fisher import DesignError
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.simulation.plant import simulate
from lfjc_opt.simulation.signals import SIGNALS
from lfjc_opt.validation import require_nonnegative, require_positive

__all__ = ["Limits", "envelope", "largest_amplitude", "scaled_input", "STANDARD_INPUTS"]

#: Standard excitations a design is compared with: PRBS, chirp and square wave.
STANDARD_INPUTS = ("prbs", "chirp", "square")


@dataclass(frozen=True)
class Limits:
    """What an experiment on the rig must respect.

    Attributes
    ----------
    v_max : largest |motor voltage| (V).
    x_max : largest |xc| and |x2| from the track's centre (m).
    margin : kept clear of `x_max` (m): positions stay within ``x_max - margin``.
    deflection_max : largest spring deflection |xc - x2| (m), or None for no limit.
    """

    v_max: float
    x_max: float
    margin: float = 0.02
    deflection_max: float | None = None

    def __post_init__(self) -> None:
        require_positive("v_max", self.v_max, DesignError)
        require_positive("x_max", self.x_max, DesignError)
        require_nonnegative("margin", self.margin, DesignError)
        if self.margin >= self.x_max:
            raise DesignError(f"margin {self.margin} m leaves no room within x_max = {self.x_max} m: the carts "
                              "could not leave their rest position")
        if self.deflection_max is not None:
            require_positive("deflection_max", self.deflection_max, DesignError)

    @classmethod
    def for_rig(cls, params: Parameters, v_max: float | None = None, x_max: float | None = None,
                margin: float = 0.02, deflection_max: float | None = None) -> "Limits":
        """Limits on the rig `params`: `v_max` (V) and `x_max` (m) default to its amplifier limit and
        safety limit, and may not exceed them (nor half the track's travel); `margin` and
        `deflection_max` (m) as in the class.

        Raises
        ------
        DesignError
            A limit beyond what the rig allows, or one that leaves the carts no room.
        """
        v_max = params.v_max if v_max is None else require_positive("v_max", v_max, DesignError)
        x_max = params.x_safe if x_max is None else require_positive("x_max", x_max, DesignError)
        if v_max > params.v_max:
            raise DesignError(f"v_max = {v_max} V exceeds the rig's amplifier limit of {params.v_max} V")
        if x_max > params.travel / 2:
            raise DesignError(f"x_max = {x_max} m lies beyond the track's end ({params.travel / 2} m from centre)")
        return cls(v_max, x_max, margin, deflection_max)

    @property
    def position(self) -> float:
        """The largest |xc|, |x2| allowed (m): ``x_max - margin``."""
        return self.x_max - self.margin

    def usage(self, states: np.ndarray) -> float:
        """The largest fraction of a state limit (position, deflection) used by `states` (N, 4)."""
        used = np.max(np.abs(states[:, :2])) / self.position
        if self.deflection_max is not None:
            used = max(used, np.max(np.abs(states[:, 0] - states[:, 1])) / self.deflection_max)
        return float(used)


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
        One of :data:`STANDARD_INPUTS` (the generators of :mod:`lfjc_opt.signals`).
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
    amplitude = limits.v_max / peak
    for _ in range(20):  # exact in one pass for a linear rig; a few for Coulomb friction
        used = limits.usage(simulate(params, t, amplitude * shape))
        if used <= 1.0 + 1e-9:
            break
        amplitude *= 0.999 / used
    return float(amplitude)
