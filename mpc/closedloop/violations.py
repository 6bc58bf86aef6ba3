"""How far a closed-loop run went past the rig's limits: samples over each limit and the peak excess."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lfjc_opt.rig.limits import STATE_ROWS, Limits, StateLimit, state_row

#: An excess below this fraction of its limit is rounding, not a violation (a hard rate limit
#: met exactly leaves |Δu| - du_max at about 1e-16 V).
TOLERANCE = 1e-9


@dataclass(frozen=True)
class Violation:
    """One limit's account over a run.

    Attributes
    ----------
    name : ``"position"`` (|xc|, |x2| against x_max), ``"deflection"`` (|xc - x2|),
        ``"rate"`` (|Vm[k] - Vm[k-1]| per sample, Vm[-1] = 0), or a state limit's quantity
        (:class:`lfjc_opt.rig.limits.StateLimit`, named by `quantity_name`).
    limit : the limit (m, or V per sample for the rate; a state limit's largest finite |bound|).
    unit : ``"m"``, ``"m/s"`` or ``"V"`` (``""`` for a row mixing positions and velocities).
    samples : number of samples over the limit.
    peak_excess : the largest amount by which the limit was exceeded (same unit; 0 when never).
    """

    name: str
    limit: float
    unit: str
    samples: int
    peak_excess: float


def limit_excess(run: Any, limits: Limits) -> dict[str, tuple[float, str, np.ndarray]]:
    """Per limited quantity of `limits` (those set: position, deflection, rate, then each state
    limit), its limit, unit and the (n,) amount by which `run` exceeds it at each sample
    (negative: inside)."""
    x, u = run.x, run.u
    out: dict[str, tuple[float, str, np.ndarray]] = {}
    if limits.x_max is not None:
        out["position"] = (limits.x_max, "m", np.max(np.abs(x[:, :2]), axis=1) - limits.x_max)
    if limits.deflection_max is not None:
        out["deflection"] = (limits.deflection_max, "m", np.abs(x[:, 0] - x[:, 1]) - limits.deflection_max)
    if limits.du_max is not None:
        out["rate"] = (limits.du_max, "V", np.abs(np.diff(u, prepend=0.0)) - limits.du_max)
    for state in limits.states:
        value = x @ state.row
        bound = max(abs(b) for b in (state.min, state.max) if np.isfinite(b))
        out[limit_name(state)] = (bound, quantity_unit(state.row), np.maximum(value - state.max, state.min - value))
    return out


def limit_name(state: StateLimit) -> str:
    """The name of the state limit `state` in the accounts: its quantity's (`quantity_name`)."""
    return quantity_name(state.quantity)


def quantity_name(quantity: Any) -> str:
    """The name of a state quantity: a name of ``STATE_ROWS`` as it is, a row (4,) as the
    name it has there or else as ``"[1, 1, 0, 0]"``."""
    if isinstance(quantity, str):
        return quantity
    row = tuple(float(c) for c in state_row(quantity))
    names = {values: name for name, values in STATE_ROWS.items()}
    return names.get(row, f"[{', '.join(f'{c:g}' for c in row)}]")


def quantity_unit(row: np.ndarray) -> str:
    """The unit of the state quantity ``row' x`` (`row` (4,) over ``[xc, x2, dxc, dx2]``):
    ``"m"`` (positions only), ``"m/s"`` (velocities only) or ``""`` (a mix)."""
    return "m" if not row[2:].any() else "m/s" if not row[:2].any() else ""


def limit_violations(run: Any, limits: Limits) -> tuple[Violation, ...]:
    """The account of each limit set in `limits` over `run`, in the order position, deflection,
    rate, then the state limits.

    The limits are judged on the true plant's states and the applied voltage, whatever the
    controller knew of them (the clipped LQR knows none but the voltage limit, which the
    amplifier enforces, so it has no entry here).

    Parameters
    ----------
    run
        A closed-loop run (`simulate_closed_loop`).
    limits
        The limits to judge it by (`Limits`; ``u_max`` is not checked).

    Returns
    -------
    tuple of Violation
    """
    found = []
    for name, (limit, unit, excess) in limit_excess(run, limits).items():
        over = excess > TOLERANCE * limit
        found.append(Violation(name, float(limit), unit, int(np.count_nonzero(over)),
                               float(excess.max()) if over.any() else 0.0))
    return tuple(found)
