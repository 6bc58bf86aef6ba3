"""Default weights, the reference state and targets, and the run-time state check shared by the controllers."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mpc.errors import StepInputError

__all__ = ["DEFAULT_Q", "DEFAULT_R"]

#: Default state weight, diagonal over ``[xc, x2, dxc, dx2]`` (1/m², 1/m², s²/m², s²/m²): the
#: load-cart position dominates; the cart position and the load-cart speed damp the spring.
DEFAULT_Q: tuple[float, float, float, float] = (100.0, 2000.0, 0.0, 1.0)
#: Default voltage weight (1/V²): with it a 0.1 m step drives the ±10 V limit.
DEFAULT_R: float = 5e-4
#: With soft position limits, targets are held this far (m) inside ±x_max: a target on or
#: beyond the limit makes the optimum degenerate (both carts resting on the limit rows), which
#: costs the solvers many iterations for no change in behaviour worth having.
REFERENCE_MARGIN = 1e-3
#: The load-cart target's equilibrium per unit target: both carts there, at rest, ``[1, 1, 0, 0]``.
RIGID_REFERENCE = np.array([1.0, 1.0, 0.0, 0.0])
RIGID_REFERENCE.setflags(write=False)


def reference_state(r: float) -> np.ndarray:
    """The equilibrium ``x_ref = [r, r, 0, 0]`` (m, m, m/s, m/s) for a load-cart target `r` (m)."""
    return np.array([r, r, 0.0, 0.0])


def reference_limit(x_max: float | None) -> float:
    """The largest |target| (m) a controller with soft position limit `x_max` (m; None for
    none) tracks: :data:`REFERENCE_MARGIN` inside it (inf without a limit)."""
    return math.inf if x_max is None else max(x_max - REFERENCE_MARGIN, 0.5 * x_max)


def reference_trajectory(r: Any, N: int, r_max: float, out: np.ndarray) -> None:
    """Write the targets `r` (1 to N + 1 values, m) into `out` (N + 1,), padded with the last
    value and clipped to ±`r_max`.

    Raises
    ------
    StepInputError
        `r` not numeric, of the wrong length or not finite.
    """
    try:
        ra = np.asarray(r, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise StepInputError(f"r must be a number or a vector of targets (m), got {r!r}") from exc
    if not 1 <= ra.size <= N + 1:
        raise StepInputError(f"r must have 1 to N + 1 = {N + 1} values, got {ra.size}")
    if not np.all(np.isfinite(ra)):
        raise StepInputError(f"r must be finite (no NaN or inf), got {ra.tolist()!r}")
    np.clip(ra, -r_max, r_max, out=out[:ra.size])       # the caller's array stays as it was
    out[ra.size:N + 1] = out[ra.size - 1]


def validated_state(x: Any, name: str = "x") -> np.ndarray:
    """`x` as a finite float array of shape (4,) (``[xc, x2, dxc, dx2]``, SI units); `name`
    is the argument's name in the error message.

    Raises
    ------
    StepInputError
        Wrong length (expected vs actual) or a NaN / infinite entry.
    """
    try:
        xa = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise StepInputError(f"{name} must be numeric with shape (4,), got {x!r}") from exc
    if xa.shape != (4,):
        raise StepInputError(f"{name} must have shape (4,) = [xc, x2, dxc, dx2], got shape {xa.shape}")
    if not math.isfinite(xa[0] + xa[1] + xa[2] + xa[3]):
        raise StepInputError(f"{name} must be finite (no NaN or inf), got {xa.tolist()!r}")
    return xa
