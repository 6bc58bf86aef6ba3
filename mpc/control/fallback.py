"""What every controller of the package shares at run time: the deadline (counted, or enforced
in real-time mode) and the clock that times it, the fallback ladder for a solve that failed
(or, in real-time mode, came late), and the limits of the command it returns."""

from __future__ import annotations

import math
import warnings
from numbers import Real
from typing import Any, Callable

import numpy as np

from lfjc_opt.checks import require_positive
from lfjc_opt.errors import PlausibilityWarning
from mpc.control.model import NX
from mpc.control.stats import StatsRecorder
from mpc.control.weights import RIGID_REFERENCE
from mpc.errors import WeightError

#: Shortest deadline (s) that real-time mode accepts without a warning: a step takes tens of
#: µs even when no solver runs (the benchmark's p99 CPU time is 60–300 µs), so below this
#: most steps would miss the deadline and fall back.
REALTIME_MIN_DEADLINE = 1e-4


class FallbackLadder:
    """The command when a step has no fresh plan: the latest solved plan shifted by one step
    per sample while it lasts (N - 1 samples), then the LQR ``-K (x - x_ref) - d`` (the caller
    saturates it); each counted in the step's statistics.

    Parameters
    ----------
    K : (1, 4) or (4,) the LQR gain (V/m, V·s/m).
    N : the plan's length (samples).
    u_max, du_max : the command's limit (V) and rate limit (V per sample; inf for none), which
        :meth:`finish` holds every command to.
    x_ref, v_ref : the equilibrium per unit target (state (4,), net input): the LQR is
        ``-K (x - x_ref r) + v_ref r - d``; the load-cart target's ``[1, 1, 0, 0]``, 0 by default.
    """

    def __init__(self, K: np.ndarray, N: int, u_max: float = math.inf, du_max: float = math.inf,
                 x_ref: np.ndarray = RIGID_REFERENCE, v_ref: float = 0.0) -> None:
        self._K = np.asarray(K, dtype=float).reshape(NX)
        self._x_ref, self._v_ref = np.asarray(x_ref, dtype=float).reshape(NX), float(v_ref)
        self.N = int(N)
        self.u_max, self.du_max = float(u_max), float(du_max)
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
        u = -float(self._K @ (x - self._x_ref * r0)) + self._v_ref * r0 - d
        return u if math.isfinite(u) else 0.0


    def finish(self, cmd: float | None, x: np.ndarray, r0: float, d: float, plan_row: Callable[[int], float],
               stats: StatsRecorder, u_prev: float) -> float:
        """How every controller's step ends: `cmd` (V), the first move of a plan solved this
        step (counted in `stats`), or with None the fallback of :meth:`command` at `x`, `r0`,
        `d` and `plan_row`; either within ±u_max and within du_max of the previous command
        `u_prev` (V)."""
        if cmd is None:
            cmd = self.command(x, r0, d, plan_row, stats)
        else:
            self.solved(stats)
        return clamp_command(cmd, u_prev, self.u_max, self.du_max)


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


def realtime_mode(realtime: Any, clock: Any, deadline: float, halved: bool,
                  stacklevel: int) -> tuple[bool, Callable[[], float]]:
    """`realtime` and `clock` checked, as a controller keeps them; a warning when real-time mode
    has a `deadline` (s; Ts / 2 when `halved`) below :data:`REALTIME_MIN_DEADLINE`, issued
    at `stacklevel` counted from the function that calls this one (2: its caller).

    Raises
    ------
    WeightError
        `realtime` not a bool, `clock` not callable.
    """
    if not isinstance(realtime, (bool, np.bool_)):
        raise WeightError(f"realtime must be True or False, got {realtime!r}")
    if not callable(clock):
        raise WeightError(f"clock must be a callable returning seconds, got {clock!r}")
    if realtime and deadline < REALTIME_MIN_DEADLINE:
        warnings.warn(f"deadline = {deadline:g} s{' (Ts / 2)' if halved else ''} is below "
                      f"{REALTIME_MIN_DEADLINE:g} s: a step takes tens of µs even without a solve, so in "
                      "real-time mode most steps would miss it and apply the fallback; give a longer "
                      "deadline or Ts", PlausibilityWarning, stacklevel=stacklevel + 1)
    return bool(realtime), clock


def optional_positive(name: str, value: Any) -> float | None:
    """`value` checked positive and finite (WeightError naming `name`), or None."""
    return None if value is None else require_positive(name, value, WeightError)
