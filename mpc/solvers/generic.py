"""Any qpsolvers solver as an MPC backend: the same QP, dense, rebuilt by the solver each step."""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np

from lfjc_opt.lazy import lazy_import
from mpc.errors import SolverChoiceError
from mpc.qp.condensed import CondensedQP, unit_rows
from mpc.solvers.base import SOLVED, UNSOLVED, Backend, SolveResult

qpsolvers = lazy_import("qpsolvers")


class InequalityForm:
    """``l <= A z <= u`` as qpsolvers wants it: bounds ``lb <= z <= ub`` and ``G z <= h``.

    Rows with a single unit entry are bounds on their variable; the others become G rows,
    one per finite side. Which rows and sides those are is fixed when the QP is built, so G
    (rows, n) is formed once and only h, lb and ub per solve.
    """

    def __init__(self, qp: CondensedQP) -> None:
        A = qp.A
        unit, var = unit_rows(A)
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
        self._form = InequalityForm(qp)
        self._x0: np.ndarray | None = None
        try:                                    # a trial solve, once: bad options fail here, loudly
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

    def forget(self) -> None:
        """No initial guess for the next solve."""
        self._x0 = None

    def solve(self, q: np.ndarray, l: np.ndarray, u: np.ndarray) -> SolveResult:
        """Solve for `q` (n,) and row bounds `l`, `u` (m,) with qpsolvers. No solution is a
        status (UNSOLVED); a solver's exception propagates, and the controller counts it as a
        backend error. The warning filters, global to the process, are left alone: a solver's
        own warnings show as Python shows them (once per place, by default)."""
        start = time.perf_counter()
        z = self._call(q, l, u)
        elapsed = time.perf_counter() - start
        if z is None or not np.all(np.isfinite(z)):
            return SolveResult(None, UNSOLVED, -1, elapsed)
        self._x0 = z
        return SolveResult(np.asarray(z, dtype=float), SOLVED, -1, elapsed)
