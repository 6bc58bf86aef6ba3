"""Per-step solver statistics in fixed-size ring buffers (no memory growth in a long run)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpc.errors import WeightError

__all__ = ["MPCStats", "StatsRecorder"]


@dataclass(frozen=True, repr=False)
class MPCStats:
    """What the controller's solver did, over its whole life and for its latest steps.

    Attributes
    ----------
    steps : number of `step` calls that returned a command.
    solved : steps whose QP was solved (by the solver, or exactly by the unconstrained
        shortcut) within the deadline.
    fallback_shifted : steps that applied the previous plan, shifted.
    fallback_lqr : steps that applied the saturated LQR.
    solve_time : (k,) solver time of the latest k <= capacity steps (s), oldest first.
    step_time : (k,) wall time of the whole `step` call (s).
    iterations : (k,) solver iterations (-1 when the solver does not say; 0 when the
        unconstrained minimiser was feasible and no solver ran).
    status : (k,) status codes (OSQP's ``status_val``: 1 solved, 7 iteration limit, 8 time
        limit or deadline missed, 11 unsolved; 12 the backend raised or returned a solution
        of the wrong shape).
    deadline_misses : steps that took longer than the deadline: those whose solve returned
        late applied the fallback (status 8), the others (late after the solve, e.g.
        preempted) their solved command.
    backend_errors : steps whose backend raised or returned a malformed solution.
    """

    steps: int
    solved: int
    fallback_shifted: int
    fallback_lqr: int
    solve_time: np.ndarray
    step_time: np.ndarray
    iterations: np.ndarray
    status: np.ndarray
    deadline_misses: int = 0
    backend_errors: int = 0

    @property
    def fallbacks(self) -> int:
        """All fallback steps (shifted plan + LQR)."""
        return self.fallback_shifted + self.fallback_lqr

    def summary(self) -> dict[str, float]:
        """The counters and, over the latest steps, the step time's median, p99 and max (s)."""
        t = self.step_time
        times = {"step_time_p50": float(np.median(t)), "step_time_p99": float(np.percentile(t, 99)),
                 "step_time_max": float(t.max())} if t.size else {}
        return {"steps": self.steps, "solved": self.solved, "fallback_shifted": self.fallback_shifted,
                "fallback_lqr": self.fallback_lqr, "deadline_misses": self.deadline_misses,
                "backend_errors": self.backend_errors} | times

    def _parts(self) -> list[str]:
        s = self.summary()
        parts = [f"{k}={s[k]}" for k in ("steps", "solved", "fallback_shifted", "fallback_lqr",
                                         "deadline_misses", "backend_errors")]
        if "step_time_p50" in s:
            parts.append(f"step time (latest {self.step_time.size}) median {1e6 * s['step_time_p50']:.0f} µs, "
                         f"p99 {1e6 * s['step_time_p99']:.0f} µs, max {1e6 * s['step_time_max']:.0f} µs")
        return parts

    def __repr__(self) -> str:
        return "MPCStats(" + ", ".join(self._parts()) + ")"

    def _repr_html_(self) -> str:
        rows = "".join(f"<tr><td>{p}</td></tr>" for p in self._parts())
        return f"<table><caption>MPCStats</caption>{rows}</table>"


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
        self.deadline_misses = self.backend_errors = 0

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
                        self._status[order], self.deadline_misses, self.backend_errors)
