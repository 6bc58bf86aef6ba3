"""The interface every QP backend of the MPC implements, and what a solve returns.

A backend is built once from a :class:`mpc.qp.condensed.CondensedQP` and then solves it for
new vectors ``q, l, u``; it returns the solution (None when not solved), a status code, the
iteration count and the solve time. Its settings are checked when it is built (a bad one is a
:class:`mpc.SolverChoiceError` then, never a failure at run time), and the controller puts
any failure at run time (a status, an exception, a solution of the wrong shape) on its
fallback ladder.
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Integral, Real
from typing import Any, Mapping

import numpy as np

from mpc.errors import SolverChoiceError

#: Status codes, OSQP's ``status_val`` (the other backends map theirs to these): solved,
#: iteration limit, time limit (the deadline), not solved. Written as OSQP's numbers, so that
#: importing the MPC does not load OSQP (0.4 s); tests/test_startup.py checks they are its.
SOLVED = 1
MAX_ITER = 7
TIME_LIMIT = 8
UNSOLVED = 11
#: The backend raised, or returned a solution of the wrong shape or not finite.
BACKEND_ERROR = 12

@dataclass(slots=True)
class SolveResult:
    """One solve: `z` (n,) or None when not solved, `status` code, `iterations` (-1 unknown),
    `solve_time` (s), and the multipliers `y` of the backend's rows when the solver gives them
    (OSQP: the QP's m rows; DAQP: its own rows, see :class:`mpc.solvers.daqp.DAQPBackend`). (Slots, not
    frozen: it is made on every step, and a frozen dataclass's constructor costs ~2 µs.)"""

    z: np.ndarray | None
    status: int
    iterations: int
    solve_time: float
    y: np.ndarray | None = None


def checked(res: Any, n: int) -> SolveResult | None:
    """A backend's answer `res` as the controller takes it: a SolveResult whose z is None or a
    finite (n,) float array; None when it is anything else (a backend error)."""
    if not isinstance(res, SolveResult):
        return None
    z = res.z
    if z is not None:
        z = np.asarray(z, dtype=float)
        if z.shape != (n,) or not np.isfinite(z).all():
            return None
    return SolveResult(z, int(res.status), int(res.iterations), float(res.solve_time), res.y)


class Backend:
    """Interface: ``solve(q, l, u) -> SolveResult`` on the fixed P and A of a CondensedQP."""

    name: str = ""

    def solve(self, q: np.ndarray, l: np.ndarray, u: np.ndarray) -> SolveResult:
        """Solve with the linear cost `q` (n,) and the row bounds `l`, `u` (m,)."""
        raise NotImplementedError

    def hint(self, z: np.ndarray, y: np.ndarray | None = None) -> None:
        """The step was solved without the backend (optimum `z` (n,), row duals `y` (m,) or
        None for zeros): start the next solve from them. Backends without warm start ignore it."""

    def forget(self) -> None:
        """Start the next solve cold (after a failed step)."""

    def reset(self) -> None:
        """Return to the state right after set-up (`MPC.reset`): the next solve is computed as
        the first one was, whatever came before."""
        self.forget()


def check_settings(solver: str, settings: Mapping[str, Any], valid: Mapping[str, tuple[str, float, bool]]
                   ) -> None:
    """Raise SolverChoiceError, naming the `solver` and the setting, when a value of
    `settings` is outside its range in `valid` (``name -> (kind "int" | "real" | "bool",
    smallest, strictly above it)``); names not in `valid` are not checked here."""
    for key, value in settings.items():
        if key not in valid:
            continue
        kind, low, strict = valid[key]
        if kind == "bool":
            ok = isinstance(value, (bool, np.bool_)) or value in (0, 1)
            if not ok:
                raise SolverChoiceError(f"{solver} setting {key} must be True or False, got {value!r}")
            continue
        number = isinstance(value, Integral if kind == "int" else Real) and not isinstance(value, bool)
        if not number or not np.isfinite(float(value)) or value < low or (strict and value == low):
            what = "an integer" if kind == "int" else "a finite number"
            bound = f"> {low}" if strict else f">= {low}"
            raise SolverChoiceError(f"{solver} setting {key} must be {what} {bound}, got {value!r}")
