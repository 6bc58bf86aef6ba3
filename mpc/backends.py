"""QP backends behind one interface: OSQP set up once (the default), or any qpsolvers solver.

Each backend is built once from a :class:`mpc.qp.CondensedQP` and then solves it for new
vectors ``q, l, u``; it returns the solution (None when not solved), a status code, the
iteration count and the solve time, and never raises for a numerical failure.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np
import osqp
import qpsolvers
from scipy import sparse

from mpc.errors import SolverChoiceError
from mpc.qp import CondensedQP

__all__ = ["SOLVED", "UNSOLVED", "OSQP_SETTINGS", "Backend", "OSQPBackend", "QpsolversBackend",
           "make_backend", "available_solvers", "InequalityForm", "SolveResult"]

#: Status codes (OSQP's ``status_val``; qpsolvers backends report only these two).
SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)
UNSOLVED = int(osqp.SolverStatus.OSQP_UNSOLVED)

#: OSQP settings (1.x names), chosen by measurement on the default problem (see
#: `benchmarks/mpc_step.py`): with the previous solution shifted by one step as the warm start
#: (primal and dual), eps = 1e-7 and a termination check every 5 iterations, the first move is
#: within ~1e-4 V of the exact optimum (eps 1e-6: up to 1.6e-3 V). Polishing would make it exact
#: (~1e-11 V) for ~+30 % time on constrained steps, but OSQP's C code then prints to stdout
#: ("Polishing not needed") whatever `verbose` says, so it is off.
OSQP_SETTINGS: Mapping[str, Any] = MappingProxyType({
    "eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": False, "warm_starting": True,
    "check_termination": 5, "max_iter": 4000, "verbose": False,
})

@dataclass(frozen=True)
class SolveResult:
    """One solve: `z` (n,) or None when not solved, `status` code, `iterations` (-1 unknown),
    `solve_time` (s), and the row duals `y` (m,) when the solver gives them."""

    z: np.ndarray | None
    status: int
    iterations: int
    solve_time: float
    y: np.ndarray | None = None


class Backend:
    """Interface: ``solve(q, l, u) -> SolveResult`` on the fixed P and A of a CondensedQP."""

    name: str = ""

    def solve(self, q: np.ndarray, l: np.ndarray | None, u: np.ndarray | None) -> SolveResult:
        """Solve with the new linear cost `q` (n,) and row bounds `l`, `u` (m,); `l`, `u` None
        keep the previous ones."""
        raise NotImplementedError

    def hint(self, z: np.ndarray, y: np.ndarray | None = None) -> None:
        """The step was solved without the backend (optimum `z` (n,), row duals `y` (m,) or
        None for zeros): start the next solve from them. Backends without warm start ignore it."""


class OSQPBackend(Backend):
    """OSQP set up once; each solve updates q (and l, u when given), warm-starts from the
    previous solution shifted by one step, and solves.

    The per-step calls go to the compiled solver behind ``osqp.OSQP`` (its private
    ``_solver``) when it has the methods used here: the Python ``OSQP.solve()`` wrapper copies
    every info field into a new namespace on each call (~40 µs here, more than OSQP's own
    iterations), and ``OSQP.update`` only adds the clipping to ±OSQP_INFTY done here too.
    Without it (another OSQP version), or with ``private=False``, the public
    ``update`` / ``warm_start`` / ``solve`` API is used: the same results, slower.

    Parameters
    ----------
    qp : the QP (its P and A are fixed here).
    settings : OSQP settings overriding :data:`OSQP_SETTINGS`.
    private : use the compiled solver directly when it is there (False: the public API).
    """

    name = "osqp"

    def __init__(self, qp: CondensedQP, settings: Mapping[str, Any] | None = None,
                 private: bool = True) -> None:
        merged = dict(OSQP_SETTINGS)
        merged.update(settings or {})
        wrapper = osqp.OSQP()
        valid = sorted(k for k in vars(wrapper.ext.OSQPSettings) if not k.startswith("_")) + ["solver_type"]
        unknown = sorted(set(merged) - set(valid))
        if unknown:
            raise SolverChoiceError(f"unknown OSQP setting(s) {unknown}; valid: {', '.join(valid)}")
        try:
            wrapper.setup(sparse.triu(sparse.csc_matrix(qp.P), format="csc"), qp.q0.copy(),
                          sparse.csc_matrix(qp.A), qp.l0, qp.u0, **merged)
        except ValueError as exc:
            raise SolverChoiceError(f"invalid OSQP settings {sorted(settings or {})}: {exc}") from exc
        self._wrapper = wrapper                 # keeps the compiled solver's owner alive
        solver = getattr(wrapper, "_solver", None) if private else None
        calls = ("update_data_vec", "warm_start", "solve", "info", "solution")
        self._solver = solver if all(hasattr(solver, name) for name in calls) else None
        self._infinity = float(wrapper.constant("OSQP_INFTY"))
        self._shift_x, self._shift_y = qp.shift_index(qp.n), qp.shift_index(qp.A.shape[0])
        self._solved_before = False
        self._hint: tuple[np.ndarray, np.ndarray] | None = None
        self._last: tuple[np.ndarray, np.ndarray] | None = None
        self._y0 = np.zeros(qp.A.shape[0])

    def hint(self, z: np.ndarray, y: np.ndarray | None = None) -> None:
        """Warm-start the next solve from `z` and `y` (zeros when None), shifted."""
        self._hint = (z, self._y0 if y is None else y)

    def solve(self, q: np.ndarray, l: np.ndarray | None, u: np.ndarray | None) -> SolveResult:
        """Update `q` (n,) (and `l`, `u` (m,) unless None), warm-start with the shifted previous
        solution and solve."""
        if l is not None:
            np.maximum(l, -self._infinity, out=l)
            np.minimum(u, self._infinity, out=u)
        start = None
        if self._hint is not None:
            start, self._hint = self._hint, None
        elif self._solved_before:
            start = self._last
        if start is not None:
            start = (start[0][self._shift_x], start[1][self._shift_y])
        if self._solver is None:
            self._wrapper.update(**({"q": q} if l is None else {"q": q, "l": l, "u": u}))
            if start is not None:
                self._wrapper.warm_start(x=start[0], y=start[1])
            res = self._wrapper.solve(raise_error=False)
            info, sol = res.info, res
        else:
            solver = self._solver
            solver.update_data_vec(q=q, l=l, u=u)
            if start is not None:
                solver.warm_start(*start)
            solver.solve()
            info, sol = solver.info, solver.solution
        status = int(info.status_val)
        self._solved_before = status == SOLVED
        z, y = (np.array(sol.x), np.array(sol.y)) if status == SOLVED else (None, None)
        if z is not None:
            self._last = (z, y)
        return SolveResult(z, status, int(info.iter), float(info.solve_time), y)


class InequalityForm:
    """``l <= A z <= u`` as qpsolvers wants it: bounds ``lb <= z <= ub`` and ``G z <= h``.

    Rows with a single unit entry are bounds on their variable; the others become G rows,
    one per finite side. Which rows and sides those are is fixed when the QP is built, so G
    (rows, n) is formed once and only h, lb and ub per solve.
    """

    def __init__(self, qp: CondensedQP) -> None:
        A = qp.A
        nonzero = A != 0.0
        unit = (nonzero.sum(axis=1) == 1) & (A.sum(axis=1) == 1.0)
        var = np.argmax(nonzero, axis=1)
        first = np.zeros(A.shape[0], dtype=bool)
        seen: set[int] = set()
        for i in np.nonzero(unit)[0]:
            if var[i] not in seen:
                seen.add(int(var[i]))
                first[i] = True
        self._bound_rows, self._bound_vars = np.nonzero(first)[0], var[first]
        general = ~first
        self._up = general & np.isfinite(qp.u0)
        self._lo = general & np.isfinite(qp.l0)
        G = np.vstack([A[self._up], -A[self._lo]])
        self.G = G if G.shape[0] else None
        self.n = qp.n

    def h(self, l: np.ndarray, u: np.ndarray) -> np.ndarray | None:
        """Right-hand side (rows,) of ``G z <= h`` for the row bounds `l`, `u` (m,)."""
        if self.G is None:
            return None
        return np.concatenate([u[self._up], -l[self._lo]])

    def bounds(self, l: np.ndarray, u: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """``lb, ub`` (n,) of z, infinite sides as ±1e20 (some solvers reject inf); None, None
        when no variable is bounded."""
        if self._bound_rows.size == 0:
            return None, None
        lb, ub = np.full(self.n, -1e20), np.full(self.n, 1e20)
        lb[self._bound_vars] = np.maximum(l[self._bound_rows], -1e20)
        ub[self._bound_vars] = np.minimum(u[self._bound_rows], 1e20)
        return lb, ub


class QpsolversBackend(Backend):
    """A qpsolvers solver on the same QP, dense; warm-started from the previous solution.

    Parameters
    ----------
    qp : the QP.
    solver : a qpsolvers solver name (``"daqp"``, ``"proxqp"``, ``"quadprog"``, …).
    solver_options : keyword arguments passed to that solver on each call.
    """

    def __init__(self, qp: CondensedQP, solver: str, **solver_options: Any) -> None:
        self.name = solver
        self._qp = qp
        self._options = solver_options
        self._l, self._u = qp.l0.copy(), qp.u0.copy()
        self._form = InequalityForm(qp)
        self._x0: np.ndarray | None = None
        try:                                    # a trial solve: bad options fail here, loudly
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self._call(qp.q0, qp.l0, qp.u0)
        except (TypeError, qpsolvers.exceptions.ParamError) as exc:
            raise SolverChoiceError(f"solver {solver!r} rejected solver_options "
                                    f"{sorted(solver_options)}: {str(exc).splitlines()[0]}") from exc
        except (qpsolvers.exceptions.QPError, ValueError, ArithmeticError):
            pass                                # a numerical failure: the steps will say so

    def _call(self, q: np.ndarray, l: np.ndarray, u: np.ndarray) -> np.ndarray | None:
        lb, ub = self._form.bounds(l, u)
        return qpsolvers.solve_qp(self._qp.P, q, self._form.G, self._form.h(l, u), lb=lb, ub=ub,
                                  solver=self.name, initvals=self._x0, **self._options)

    def hint(self, z: np.ndarray, y: np.ndarray | None = None) -> None:
        """Use `z` (n,) as the next initial guess (`y` is not used)."""
        self._x0 = z

    def solve(self, q: np.ndarray, l: np.ndarray | None, u: np.ndarray | None) -> SolveResult:
        """Solve for `q` (n,) and row bounds `l`, `u` (m,; None: the previous ones) with
        qpsolvers; any solver failure is a status, not an exception."""
        if l is not None:
            self._l, self._u = l, u
        start = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                z = self._call(q, self._l, self._u)
        except (qpsolvers.exceptions.QPError, ValueError, ArithmeticError, TypeError):
            z = None
        elapsed = time.perf_counter() - start
        if z is None or not np.all(np.isfinite(z)):
            return SolveResult(None, UNSOLVED, -1, elapsed)
        self._x0 = z
        return SolveResult(np.asarray(z, dtype=float), SOLVED, -1, elapsed)


def available_solvers() -> tuple[str, ...]:
    """Solver names `MPC` accepts: ``"osqp"`` (native, set up once) and qpsolvers' others."""
    return ("osqp",) + tuple(s for s in qpsolvers.available_solvers if s != "osqp")


def make_backend(qp: CondensedQP, solver: str, options: Mapping[str, Any] | None = None) -> Backend:
    """The backend for `solver`; `options` are OSQP settings or the qpsolvers solver's keywords.

    Raises
    ------
    SolverChoiceError
        When `solver` is not available (the message lists those that are).
    """
    valid = available_solvers()
    if solver not in valid:
        raise SolverChoiceError(f"unknown or unavailable solver {solver!r}; available: {', '.join(valid)}")
    if solver == "osqp":
        return OSQPBackend(qp, options)
    return QpsolversBackend(qp, solver, **dict(options or {}))
