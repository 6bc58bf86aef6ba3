"""The Python MPC and its exported C library side by side on the same inputs, for the tests:
per step both moves, whether each side called its solver, the two solvers' active sets
(the signs of DAQP's multipliers), iterations and statuses."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mpc import MPC
from mpc.export.binding import ExportedLibrary, MeasurementTap


class SolveRecorder:
    """Wraps the `solve` of `controller`'s backend to keep the latest result (DAQP's
    multipliers in its ``y``) and count the solves."""

    def __init__(self, controller: MPC) -> None:
        backend = controller.backend
        self._solve, self.result, self.solves = backend.solve, None, 0
        backend.solve = self

    def __call__(self, q: np.ndarray, l: np.ndarray, u: np.ndarray) -> Any:
        self.result = self._solve(q, l, u)
        self.solves += 1
        return self.result


@dataclass
class TwinRecord:
    """Per step: the moves, solver calls, active-set agreement, active rows, iterations, statuses."""

    u_py: list[float] = field(default_factory=list)
    u_c: list[float] = field(default_factory=list)
    solver_py: list[bool] = field(default_factory=list)
    solver_c: list[bool] = field(default_factory=list)
    same_active: list[bool] = field(default_factory=list)
    n_active: list[int] = field(default_factory=list)
    iterations_py: list[int] = field(default_factory=list)
    iterations_c: list[int] = field(default_factory=list)
    status_py: list[int] = field(default_factory=list)
    status_c: list[int] = field(default_factory=list)

    def max_du(self) -> float:
        """max |u_C - u_py| (V)."""
        return float(np.max(np.abs(np.array(self.u_py) - np.array(self.u_c)), initial=0.0))


class Twin:
    """A controller for :func:`mpc.simulate_closed_loop`: each sample steps the Python MPC
    `py` and the exported `lib` on the same inputs and applies the C move. With `tap` (a
    MeasurementTap holding a Python KalmanFilter) the C library runs its own estimator on the
    measured positions while Python gets the Python filter's estimate; without, both get the
    loop's state estimate."""

    def __init__(self, py: MPC, lib: ExportedLibrary, tap: MeasurementTap | None = None) -> None:
        self.py, self.lib, self.tap = py, lib, tap
        self.Ts, self.u_max, self.model = py.Ts, py.u_max, py.model
        self.solves, self.record = SolveRecorder(py), TwinRecord()

    def step(self, x: Any, r: Any = 0.0, d: float = 0.0) -> float:
        before = self.solves.solves
        u_py = self.py.step(x, r, d)
        u_c = self.lib.step(self.tap.y, r) if self.tap is not None else self.lib.step_state(x, r, d)
        st, c = self.py.stats, self.lib.stats()
        rec = self.record
        ran_py, ran_c = self.solves.solves > before, c["last_exitflag"] != 0
        rec.u_py.append(u_py)
        rec.u_c.append(u_c)
        rec.solver_py.append(ran_py)
        rec.solver_c.append(ran_c)
        if ran_py and ran_c and self.solves.result.y is not None and c["last_exitflag"] > 0:
            a, b = np.sign(self.solves.result.y), np.sign(self.lib.duals())
            rec.same_active.append(bool(np.array_equal(a, b)))
            rec.n_active.append(int(np.count_nonzero(a)))
        else:                                   # no multipliers: a shortcut, or a failed solve on both sides
            rec.same_active.append(ran_py == ran_c)
            rec.n_active.append(0)
        rec.iterations_py.append(int(st.iterations[-1]))
        rec.iterations_c.append(c["last_iterations"])
        rec.status_py.append(int(st.status[-1]))
        rec.status_c.append(c["last_status"])
        return u_c

    def reset(self) -> None:
        self.py.reset()
        self.lib.reset()
