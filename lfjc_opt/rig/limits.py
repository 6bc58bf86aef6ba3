"""The limits a run on the rig must respect: one set for an experiment design and a controller,
and the limits on any state or combination of states (`StateLimit`, MATLAB's ``StateVariables``
Min / Max), hard or soft."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lfjc_opt.checks import require_nonnegative, require_positive
from lfjc_opt.errors import ParameterError
from lfjc_opt.rig.parameters import Parameters

__all__ = ["Limits", "StateLimit"]

#: The named quantities of the state ``[xc, x2, dxc, dx2]`` a limit or a reference may name:
#: each row ``c`` (4,) gives the quantity ``c' x`` (m or m/s).
STATE_ROWS: dict[str, tuple[float, float, float, float]] = {
    "xc": (1.0, 0.0, 0.0, 0.0), "x2": (0.0, 1.0, 0.0, 0.0), "dxc": (0.0, 0.0, 1.0, 0.0),
    "dx2": (0.0, 0.0, 0.0, 1.0), "deflection": (1.0, -1.0, 0.0, 0.0),
}


def state_row(quantity: Any, what: str = "quantity") -> np.ndarray:
    """The row ``c`` (4,) of the state quantity `quantity`: a name of :data:`STATE_ROWS`
    (``"xc"``, ``"x2"``, ``"dxc"``, ``"dx2"``, ``"deflection"`` = xc - x2) or a row of 4 finite
    numbers over ``[xc, x2, dxc, dx2]``, not all zero. `what` names the argument in errors.

    Raises
    ------
    ParameterError
        An unknown name (the message lists the valid ones), a row that is not 4 finite numbers,
        or a zero row.
    """
    if isinstance(quantity, str):
        if quantity not in STATE_ROWS:
            raise ParameterError(f"{what} {quantity!r} is not a state quantity; valid names: "
                                 f"{', '.join(STATE_ROWS)}, or a row of 4 numbers over [xc, x2, dxc, dx2]")
        return np.array(STATE_ROWS[quantity])
    try:
        row = np.asarray(quantity, dtype=float).reshape(-1) if np.ndim(quantity) <= 2 else None
    except (TypeError, ValueError):
        row = None
    if row is None or row.shape != (4,) or not np.all(np.isfinite(row)) or not np.any(row):
        raise ParameterError(f"{what} must be a name ({', '.join(STATE_ROWS)}) or a nonzero row of 4 finite "
                             f"numbers over [xc, x2, dxc, dx2], got {quantity!r}")
    return row


@dataclass(frozen=True)
class StateLimit:
    """A limit ``min <= c' x <= max`` on a state quantity over the predicted states: a cart's
    position or velocity, the deflection, or any combination (MATLAB's ``StateVariables``
    Min / Max, and its ``MinECR`` / ``MaxECR`` for the soft ones).

    Attributes
    ----------
    quantity : a name of ``STATE_ROWS`` or a row ``c`` (4,) over ``[xc, x2, dxc, dx2]``
        (kept as given; :attr:`row` is the row).
    min, max : the bounds (m or m/s, the quantity's unit); ``-inf`` / ``inf`` (or None) for none.
    soft : a soft limit may be exceeded at an L1 cost (the controller's ``soft_weight`` per unit
        per step), so its QP is always feasible; a hard one may not (a state that cannot be
        brought within it makes the QP infeasible, and the controller's fallback applies).

    Raises
    ------
    ParameterError
        A bad quantity (see ``state_row``), a NaN bound, ``min >= max``, no bound at all, or
        `soft` not a bool.
    """

    quantity: Any
    min: float | None = -math.inf
    max: float | None = math.inf
    soft: bool = True

    def __post_init__(self) -> None:
        state_row(self.quantity, "a StateLimit's quantity")
        bounds = []
        for name, none in (("min", -math.inf), ("max", math.inf)):
            value = getattr(self, name)
            value = none if value is None else value
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or math.isnan(value):
                raise ParameterError(f"a StateLimit's {name} must be a number (or None for none), got {value!r}")
            bounds.append(float(value))
            object.__setattr__(self, name, float(value))
        if not bounds[0] < bounds[1]:
            raise ParameterError(f"a StateLimit's min ({bounds[0]!r}) must lie below its max ({bounds[1]!r})")
        if math.isinf(bounds[0]) and math.isinf(bounds[1]):
            raise ParameterError(f"a StateLimit on {self.quantity!r} needs a finite min or max")
        if not isinstance(self.soft, (bool, np.bool_)):
            raise ParameterError(f"a StateLimit's soft must be True or False, got {self.soft!r}")
        object.__setattr__(self, "soft", bool(self.soft))

    @property
    def row(self) -> np.ndarray:
        """The row ``c`` (4,) of the limited quantity ``c' x``."""
        return state_row(self.quantity)


@dataclass(frozen=True)
class Limits:
    """What a run on the rig must respect (SI units).

    Attributes
    ----------
    u_max : largest |command| (V), hard.
    du_max : largest change of the command from one sample to the next (V), or None for none.
    x_max : largest |xc| and |x2| from the track's centre (m), or None for none.
    deflection_max : largest spring deflection |xc - x2| (m), or None for none.
    states : further limits on any state quantity (:class:`mpc.StateLimit`), hard or soft.
    margin : kept clear of `x_max` (m): an experiment keeps the positions within
        ``x_max - margin`` (0 for a controller, whose position limit is soft).

    Raises
    ------
    ParameterError
        A limit that is not a finite positive number, a margin that leaves no room, or `states`
        not a sequence of StateLimit.
    """

    u_max: float
    du_max: float | None = None
    x_max: float | None = None
    deflection_max: float | None = None
    margin: float = 0.0
    states: tuple[StateLimit, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "u_max", require_positive("u_max (V)", self.u_max))
        for name in ("du_max", "x_max", "deflection_max"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, require_positive(f"{name} ({'V' if name == 'du_max' else 'm'})", value))
        object.__setattr__(self, "margin", require_nonnegative("margin (m)", self.margin))
        states = (self.states,) if isinstance(self.states, StateLimit) else self.states
        try:
            states = tuple(states)
        except TypeError:
            states = None
        if states is None or not all(isinstance(s, StateLimit) for s in states):
            raise ParameterError(f"states must be a sequence of StateLimit, got {self.states!r}")
        object.__setattr__(self, "states", states)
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

        Parameters
        ----------
        params : Parameters
            The rig.
        u_max : float or None
            Input limit (V); None: the rig's ``v_max``.
        x_max : float or None
            Cart position limit (m); None: the rig's ``x_safe``.
        margin : float
            Distance kept clear of `x_max` (m).
        deflection_max : float or None
            Limit on the spring deflection ``|xc - x2|`` (m); None: none.
        du_max : float or None
            Limit on the change of the input between samples (V); None: none.

        Returns
        -------
        Limits
            The limits of the run.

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
        """The largest fraction of a state limit (position, deflection) used by `states`.

        Parameters
        ----------
        states : numpy.ndarray, shape (N, 4)
            States ``[xc, x2, dxc, dx2]`` (m, m, m/s, m/s).

        Returns
        -------
        float
            The largest ``|xc|, |x2|`` over ``position`` and ``|xc - x2|`` over `deflection_max`
            (0 without state limits; above 1 where a limit is crossed).
        """
        used = float(np.max(np.abs(states[:, :2]))) / self.position
        if self.deflection_max is not None:
            used = max(used, float(np.max(np.abs(states[:, 0] - states[:, 1]))) / self.deflection_max)
        return used

    def soft_rows(self) -> list[tuple[np.ndarray, float]]:
        """The limited state quantities as ``(c, bound)`` meaning ``|c' x| <= bound``.

        Returns
        -------
        list of (numpy.ndarray, float)
            Each cart's position against `x_max`, then the deflection against `deflection_max`
            (the rows ``c`` of shape (4,), the bounds in m); empty without those limits.
        """
        rows = []
        if self.x_max is not None:
            rows += [(np.array([1.0, 0.0, 0.0, 0.0]), self.x_max), (np.array([0.0, 1.0, 0.0, 0.0]), self.x_max)]
        if self.deflection_max is not None:
            rows.append((np.array([1.0, -1.0, 0.0, 0.0]), self.deflection_max))
        return rows

    def state_limits(self) -> list[StateLimit]:
        """Every limit on the state as a :class:`mpc.StateLimit`.

        Returns
        -------
        list of StateLimit
            The soft position and deflection limits of :meth:`soft_rows` (symmetric), then
            `states`.
        """
        return [StateLimit(tuple(c), -bound, bound) for c, bound in self.soft_rows()] + list(self.states)
