"""Per-step solver statistics in fixed-size ring buffers (no memory growth in a long run)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from mpc.errors import SolverFailureWarning, WeightError

__all__ = ["MPCStats"]


#: The counters that follow from the inputs alone (outside real-time mode).
_COUNTERS = ("steps", "solved", "fallback_shifted", "fallback_lqr", "backend_errors")


@dataclass(frozen=True, repr=False)
class MPCStats:
    """What the controller's solver did, over its whole life and for its latest steps.

    Two kinds of figures. Those of the solves (`steps` to `status`) follow from the inputs
    alone: the same run gives the same figures on any load (unless the controller is in
    real-time mode, where a late solve falls back). The timing figures (`late_steps`,
    `solve_time`, `step_time`) depend on the machine and its load.

    Attributes
    ----------
    steps : number of `step` calls that returned a command.
    solved : steps whose QP was solved (by the solver, or exactly by the unconstrained
        shortcut).
    fallback_shifted : steps that applied the previous plan, shifted.
    fallback_lqr : steps that applied the saturated LQR.
    backend_errors : solves whose backend raised, returned something other than a
        ``mpc.solvers.base.SolveResult``, or a solution of the wrong shape or not finite.
    last_backend_error : the latest such failure's cause (``"RuntimeError: …"``; "" for none).
    iterations : (k,) solver iterations of the latest k <= capacity steps, oldest first (-1
        when the solver does not say; 0 when no solver iteration ran: the unconstrained
        minimiser, or a certified guess).
    status : (k,) status codes (OSQP's ``status_val``: 1 solved, 7 iteration limit, 8 time
        limit (real-time mode: the solve was late and its step fell back), 11 unsolved; 12
        a backend error).
    late_steps : timing: steps whose `step` call took longer than the deadline. Counted
        only, by default; in real-time mode those whose solve was late applied the fallback
        (status 8), the others (late after the solve, e.g. preempted) their solved command.
    solve_time : (k,) timing: solver time (s).
    step_time : (k,) timing: time of the whole `step` call (s), by the controller's clock: the
        one measurement the late steps are counted from and a closed loop reports.
    """

    steps: int
    solved: int
    fallback_shifted: int
    fallback_lqr: int
    backend_errors: int
    iterations: np.ndarray
    status: np.ndarray
    late_steps: int
    solve_time: np.ndarray
    step_time: np.ndarray
    last_backend_error: str = ""

    @property
    def fallbacks(self) -> int:
        """All fallback steps (shifted plan + LQR)."""
        return self.fallback_shifted + self.fallback_lqr

    def summary(self, timing: bool = True) -> dict[str, float]:
        """The counters and, with `timing`, the late steps and, over the latest steps, the step
        time's median, p99 and max (s).

        Parameters
        ----------
        timing : bool
            Whether to add the timing figures; False keeps the figures that follow from the
            inputs alone.

        Returns
        -------
        dict of str to float
            Each counter by name, then (with `timing`) ``late_steps`` and, when a step was
            timed, ``step_time_p50``, ``step_time_p99``, ``step_time_max`` (s).
        """
        out: dict[str, float] = {name: getattr(self, name) for name in _COUNTERS}
        if timing:
            out["late_steps"] = self.late_steps
            t = self.step_time
            if t.size:
                out |= {"step_time_p50": float(np.median(t)), "step_time_p99": float(np.percentile(t, 99)),
                        "step_time_max": float(t.max())}
        return out

    def _parts(self) -> list[str]:
        s = self.summary()
        parts = [f"{k}={s[k]}" for k in _COUNTERS]
        if self.last_backend_error:
            parts.append(f"last_backend_error={self.last_backend_error!r}")
        timing = f"timing: late_steps={self.late_steps}"
        if "step_time_p50" in s:
            timing += (f", step time (latest {self.step_time.size}) median {1e6 * s['step_time_p50']:.0f} µs, "
                       f"p99 {1e6 * s['step_time_p99']:.0f} µs, max {1e6 * s['step_time_max']:.0f} µs")
        return parts + [timing]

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
        self.late_steps = self.backend_errors = 0
        self.last_backend_error = ""
        self.last_step_time = 0.0
        self._warned = False

    def backend_failed(self, cause: BaseException) -> None:
        """Count a failed solve whose `cause` is the backend's exception (or our description of
        its bad answer), keep the cause, and warn the first time (:class:`mpc.SolverFailureWarning`)."""
        self.backend_errors += 1
        self.last_backend_error = f"{type(cause).__name__}: {cause}"
        if not self._warned:
            self._warned = True
            warnings.warn(f"the QP backend failed ({self.last_backend_error}); the step applied the fallback. "
                          "Further failures are counted in stats.backend_errors, the latest cause in "
                          "stats.last_backend_error", SolverFailureWarning, stacklevel=4)

    def record(self, solve_time: float, step_time: float, iterations: int, status: int, deadline: float) -> None:
        """Store one step's figures (overwriting the oldest once full): `solve_time` and
        `step_time` (s; also kept as `last_step_time`), solver `iterations` and `status` code;
        a step longer than `deadline` (s) counts as late."""
        self.last_step_time = step_time
        if step_time > deadline:
            self.late_steps += 1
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
        return MPCStats(self.steps, self.solved, self.fallback_shifted, self.fallback_lqr, self.backend_errors,
                        self._iterations[order], self._status[order], self.late_steps,
                        self._solve_time[order], self._step_time[order], self.last_backend_error)
