"""Default weights, the reference state and the run-time state check shared by the controllers."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mpc.errors import StepInputError

__all__ = ["DEFAULT_Q", "DEFAULT_R", "reference_state", "validated_state"]

#: Default state weight, diagonal over ``[xc, x2, dxc, dx2]`` (1/m², 1/m², s²/m², s²/m²): the
#: load-cart position dominates; the cart position and the load-cart speed damp the spring.
DEFAULT_Q: tuple[float, float, float, float] = (100.0, 2000.0, 0.0, 1.0)
#: Default voltage weight (1/V²): with it a 0.1 m step drives the ±10 V limit.
DEFAULT_R: float = 5e-4


def reference_state(r: float) -> np.ndarray:
    """The equilibrium ``x_ref = [r, r, 0, 0]`` (m, m, m/s, m/s) for a load-cart target `r` (m)."""
    return np.array([r, r, 0.0, 0.0])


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
