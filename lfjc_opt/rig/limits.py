"""The limits a run on the rig must respect: one set for an experiment design and a controller."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lfjc_opt.checks import require_nonnegative, require_positive
from lfjc_opt.errors import ParameterError
from lfjc_opt.rig.parameters import Parameters

__all__ = ["Limits"]


@dataclass(frozen=True)
class Limits:
    """What a run on the rig must respect (SI units).

    Attributes
    ----------
    u_max : largest |command| (V), hard.
    du_max : largest change of the command from one sample to the next (V), or None for none.
    x_max : largest |xc| and |x2| from the track's centre (m), or None for none.
    deflection_max : largest spring deflection |xc - x2| (m), or None for none.
    margin : kept clear of `x_max` (m): an experiment keeps the positions within
        ``x_max - margin`` (0 for a controller, whose position limit is soft).

    Raises
    ------
    ParameterError
        A limit that is not a finite positive number, or a margin that leaves no room.
    """

    u_max: float
    du_max: float | None = None
    x_max: float | None = None
    deflection_max: float | None = None
    margin: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "u_max", require_positive("u_max (V)", self.u_max))
        for name in ("du_max", "x_max", "deflection_max"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, require_positive(f"{name} ({'V' if name == 'du_max' else 'm'})", value))
        object.__setattr__(self, "margin", require_nonnegative("margin (m)", self.margin))
        if self.margin > 0.0 and (self.x_max is None or self.margin >= self.x_max):
            raise ParameterError(f"margin {self.margin} m leaves no room within x_max = {self.x_max} m: the carts "
                                 "could not leave their rest position")

    @classmethod
    def for_rig(cls, params: Parameters, u_max: float | None = None, x_max: float | None = None,
                margin: float = 0.02, deflection_max: float | None = None, du_max: float | None = None
                ) -> "Limits":
        """The limits of a run on the rig `params`: `u_max` (V) and `x_max` (m) default to its
        amplifier limit ``v_max`` and its safety limit ``x_safe`` and may not exceed them (nor
        half the track's travel); `margin` (m, 20 mm kept clear of `x_max` by default: an
        experiment's carts stay off the safety limit), `deflection_max` and `du_max` as in the class.

        Raises
        ------
        ParameterError
            A limit beyond what the rig allows, or one that leaves the carts no room.
        """
        u_max = params.v_max if u_max is None else require_positive("u_max (V)", u_max)
        x_max = params.x_safe if x_max is None else require_positive("x_max (m)", x_max)
        if u_max > params.v_max:
            raise ParameterError(f"u_max = {u_max} V exceeds the rig's amplifier limit of {params.v_max} V")
        if x_max > params.travel / 2:
            raise ParameterError(f"x_max = {x_max} m lies beyond the track's end ({params.travel / 2} m from centre)")
        return cls(u_max, du_max, x_max, deflection_max, margin)

    @property
    def position(self) -> float:
        """The largest |xc|, |x2| allowed (m): ``x_max - margin`` (inf without a position limit)."""
        return math.inf if self.x_max is None else self.x_max - self.margin

    def usage(self, states: np.ndarray) -> float:
        """The largest fraction of a state limit (position, deflection) used by `states` (N, 4)
        ``[xc, x2, dxc, dx2]``; 0 without state limits."""
        used = float(np.max(np.abs(states[:, :2]))) / self.position
        if self.deflection_max is not None:
            used = max(used, float(np.max(np.abs(states[:, 0] - states[:, 1]))) / self.deflection_max)
        return used

    def soft_rows(self) -> list[tuple[np.ndarray, float]]:
        """The limited state quantities as ``(c (4,), bound)`` meaning ``|c' x| <= bound``:
        each cart's position against `x_max`, then the deflection against `deflection_max`."""
        rows = []
        if self.x_max is not None:
            rows += [(np.array([1.0, 0.0, 0.0, 0.0]), self.x_max), (np.array([0.0, 1.0, 0.0, 0.0]), self.x_max)]
        if self.deflection_max is not None:
            rows.append((np.array([1.0, -1.0, 0.0, 0.0]), self.deflection_max))
        return rows
