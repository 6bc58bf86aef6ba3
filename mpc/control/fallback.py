"""What every controller of the package shares at run time: the deadline, the fallback ladder
for a solve that failed or came late, and the limits of the command it returns."""

from __future__ import annotations

import math
from numbers import Real
from typing import Any, Callable

import numpy as np

from lfjc_opt.validation import require_positive
from mpc.control.model import NX
from mpc.control.stats import StatsRecorder
from mpc.control.weights import reference_state
from mpc.errors import WeightError

__all__ = ["FallbackLadder", "clamp_command", "deadline_budget", "optional_positive"]


class FallbackLadder:
    """The command when a step has no fresh plan: the latest solved plan shifted by one step
    per sample while it lasts (N - 1 samples), then the LQR ``-K (x - x_ref) - d`` (the caller
    saturates it); each counted in the step's statistics.

    Parameters
    ----------
    K : (1, 4) or (4,) the LQR gain (V/m, V·s/m).
    N : the plan's length (samples).
    """

    def __init__(self, K: np.ndarray, N: int) -> None:
        self._K = np.asarray(K, dtype=float).reshape(NX)
        self.N = int(N)
        self.reset()

    def reset(self) -> None:
        """Forget the plan."""
        self.age = 0
        self.has_plan = False

    def solved(self, stats: StatsRecorder) -> None:
        """A new plan was solved this step (counted in `stats`)."""
        self.age = 0
        self.has_plan = True
        stats.solved += 1

    def command(self, x: np.ndarray, r0: float, d: float, plan_row: Callable[[int], float],
                stats: StatsRecorder) -> float:
        """The fallback voltage (V) at state `x` (4,), target `r0` (m), disturbance `d` (V);
        ``plan_row(k)`` is input k of the latest plan. Counted in `stats`."""
        self.age += 1
        if self.has_plan and self.age < self.N:
            stats.fallback_shifted += 1
            return float(plan_row(self.age))
        stats.fallback_lqr += 1
        u = -float(self._K @ (x - reference_state(r0))) - d
        return u if math.isfinite(u) else 0.0


def clamp_command(cmd: float, u_prev: float, u_max: float, du_max: float) -> float:
    """`cmd` (V) within ±`u_max` and within `du_max` (V per sample; inf for none) of `u_prev`."""
    return min(max(cmd, -u_max, u_prev - du_max), u_max, u_prev + du_max)


def deadline_budget(deadline: Any, Ts: float) -> float:
    """The step's time budget (s): Ts / 2 when `deadline` is None, else `deadline` checked
    (> 0, or ``math.inf`` for none).

    Raises
    ------
    WeightError
        A deadline that is not a real number > 0 (a string or a bool is refused).
    """
    if deadline is None:
        return 0.5 * Ts
    if isinstance(deadline, (bool, np.bool_)) or not isinstance(deadline, Real) or math.isnan(deadline) or deadline <= 0:
        raise WeightError(f"deadline (s) must be a number > 0 (math.inf for none), got {deadline!r}")
    return float(deadline)


def optional_positive(name: str, value: Any) -> float | None:
    """`value` checked positive and finite (WeightError naming `name`), or None."""
    return None if value is None else require_positive(name, value, WeightError)
