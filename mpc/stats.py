"""Per-step solver statistics in fixed-size ring buffers (no memory growth in a long run)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpc.errors import WeightError

__all__ = ["MPCStats", "StatsRecorder"]


@dataclass(frozen=True)
class MPCStats:
    """What the controller's solver did, over its whole life and for its latest steps.

    Attributes
    ----------
    steps : number of `step` calls that returned a command.
    solved : steps whose QP the solver reported solved (status 1).
    fallback_shifted : steps that applied the previous plan, shifted.
    fallback_lqr : steps that applied the saturated LQR.
    solve_time : (k,) solver time of the latest k <= capacity steps (s), oldest first.
    step_time : (k,) wall time of the whole `step` call (s).
    iterations : (k,) solver iterations (-1 when the solver does not say; 0 when the optimum
        was certified without the solver: unconstrained minimiser feasible, or a guessed
        active set meeting the KKT conditions, see `mpc.activeset`).
    status : (k,) solver status codes (OSQP's ``status_val``: 1 solved, 2 solved inaccurate,
        7 max iterations, …; 11 unsolved for a qpsolvers backend that failed).
    """

    steps: int
    solved: int
    fallback_shifted: int
    fallback_lqr: int
    solve_time: np.ndarray
    step_time: np.ndarray
    iterations: np.ndarray
    status: np.ndarray

    @property
    def fallbacks(self) -> int:
        """All fallback steps (shifted plan + LQR)."""
        return self.fallback_shifted + self.fallback_lqr


class StatsRecorder:
    """Ring buffers of `capacity` steps, allocated once; `snapshot()` gives an MPCStats."""

    def __init__(self, capacity: int) -> None:
        if isinstance(capacity, bool) or int(capacity) != capacity or capacity < 1:
            raise WeightError(f"stats_capacity must be a positive integer, got {capacity!r}")
        self.capacity = int(capacity)
        self._solve_time = np.zeros(self.capacity)
        self._step_time = np.zeros(self.capacity)
        self._iterations = np.zeros(self.capacity, dtype=np.int64)
        self._status = np.zeros(self.capacity, dtype=np.int64)
        self.steps = self.solved = self.fallback_shifted = self.fallback_lqr = 0

    def record(self, solve_time: float, step_time: float, iterations: int, status: int) -> None:
        """Store one step's figures (overwriting the oldest once full): `solve_time` and
        `step_time` (s), solver `iterations` and `status` code."""
        i = self.steps % self.capacity
        self._solve_time[i] = solve_time
        self._step_time[i] = step_time
        self._iterations[i] = iterations
        self._status[i] = status
        self.steps += 1

    def snapshot(self) -> MPCStats:
        """Copies of the counters and of the latest steps' figures, oldest first."""
        k = min(self.steps, self.capacity)
        order = (np.arange(k) + (self.steps - k)) % self.capacity
        return MPCStats(self.steps, self.solved, self.fallback_shifted, self.fallback_lqr,
                        self._solve_time[order], self._step_time[order], self._iterations[order],
                        self._status[order])
