"""OSQP as an MPC backend: set up once, warm-started, its answer made exact by one KKT solve."""

from __future__ import annotations

import time
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np
import osqp
from scipy import sparse

from mpc.errors import SolverChoiceError
from mpc.qp.condensed import CondensedQP
from mpc.qp.kkt import Certifier
from mpc.solvers.base import SOLVED, Backend, SolveResult, check_settings

__all__ = ["OSQP_SETTINGS", "OSQPBackend"]

#: OSQP settings (1.x names): with the previous solution shifted by one step as the warm start
#: (primal and dual), eps = 1e-7 and a termination check every 5 iterations. OSQP's own
#: polishing is off (its C code prints "Polishing not needed" to stdout whatever `verbose`
#: says); the first move is made exact instead by certifying OSQP's active set with one KKT
#: solve (:class:`mpc.qp.kkt.Certifier`).
OSQP_SETTINGS: Mapping[str, Any] = MappingProxyType({
    "eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": False, "warm_starting": True,
    "check_termination": 5, "max_iter": 4000, "verbose": False,
})

#: Range checks of OSQP's numeric settings: (kind, smallest, strictly above it).
_OSQP_RANGES = {
    "max_iter": ("int", 1, False), "check_termination": ("int", 0, False),
    "eps_abs": ("real", 0.0, False), "eps_rel": ("real", 0.0, False),
    "eps_prim_inf": ("real", 0.0, False), "eps_dual_inf": ("real", 0.0, False),
    "time_limit": ("real", 0.0, True), "rho": ("real", 0.0, True), "sigma": ("real", 0.0, True),
    "delta": ("real", 0.0, True), "alpha": ("real", 0.0, True), "scaling": ("int", 0, False),
    "polish_refine_iter": ("int", 0, False), "adaptive_rho_interval": ("int", 0, False),
}


class OSQPBackend(Backend):
    """OSQP set up once; each solve first tries the previous active set shifted by one step
    (one KKT solve, :class:`mpc.qp.kkt.Certifier`: exact when it certifies), else updates q, l,
    u, warm-starts OSQP from the previous solution shifted by one step, and solves; then
    OSQP's active set is certified by one KKT solve, which makes the answer exact (to ~1e-12)
    when OSQP found the right set.

    The per-step calls go to the compiled solver behind ``osqp.OSQP`` (its private
    ``_solver``) when it has the methods used here: the Python ``OSQP.solve()`` wrapper copies
    every info field into a new namespace on each call (~40 µs, more than OSQP's own
    iterations), and ``OSQP.update`` only adds the clipping to ±OSQP_INFTY done here too.
    Without it (another OSQP version), or with ``private=False``, the public
    ``update`` / ``warm_start`` / ``solve`` API is used: the same results, slower.

    Parameters
    ----------
    qp : the QP (its P and A are fixed here).
    settings : OSQP settings overriding :data:`OSQP_SETTINGS`.
    time_limit : OSQP's ``time_limit`` (s) unless `settings` sets one; 0 or inf = none.
    private : use the compiled solver directly when it is there (False: the public API).
    certify : try the shifted active set first and certify OSQP's (False: OSQP's answer as
        it is, every step).
    """

    name = "osqp"

    def __init__(self, qp: CondensedQP, settings: Mapping[str, Any] | None = None,
                 time_limit: float = 0.0, private: bool = True, certify: bool = True) -> None:
        merged = dict(OSQP_SETTINGS)
        if 0.0 < time_limit < np.inf:
            merged["time_limit"] = float(time_limit)
        merged.update(settings or {})
        wrapper = osqp.OSQP()
        valid = sorted(k for k in vars(wrapper.ext.OSQPSettings) if not k.startswith("_")) + ["solver_type"]
        unknown = sorted(set(merged) - set(valid))
        if unknown:
            raise SolverChoiceError(f"unknown OSQP setting(s) {unknown}; valid: {', '.join(valid)}")
        check_settings("OSQP", merged, _OSQP_RANGES | {k: ("bool", 0, False) for k in
                                                      ("polishing", "warm_starting", "verbose")})
        try:
            wrapper.setup(sparse.triu(sparse.csc_matrix(qp.P), format="csc"), qp.q0.copy(),
                          sparse.csc_matrix(qp.A), qp.l0, qp.u0, **merged)
        except (ValueError, TypeError, osqp.interface.OSQPException) as exc:
            raise SolverChoiceError(f"invalid OSQP settings {sorted(settings or {})}: {exc}") from exc
        self._wrapper = wrapper                 # keeps the compiled solver's owner alive
        solver = getattr(wrapper, "_solver", None) if private else None
        calls = ("update_data_vec", "warm_start", "solve", "info", "solution")
        self._solver = solver if all(hasattr(solver, name) for name in calls) else None
        self._infinity = float(wrapper.constant("OSQP_INFTY"))
        self._shift_x, self._shift_y = qp.shift_index(qp.n), qp.shift_index(qp.A.shape[0])
        self._certifier = Certifier(qp) if certify else None
        self._y0 = np.zeros(qp.A.shape[0])
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    def hint(self, z: np.ndarray, y: np.ndarray | None = None) -> None:
        """Warm-start the next solve from `z` (n,) and `y` (m,; zeros when None), shifted."""
        self._last = (z, self._y0 if y is None else y)

    def forget(self) -> None:
        """The next solve starts from OSQP's previous iterate, unshifted."""
        self._last = None

    def solve(self, q: np.ndarray, l: np.ndarray, u: np.ndarray) -> SolveResult:
        """Update `q` (n,), `l`, `u` (m,), warm-start with the shifted previous solution, solve
        and certify."""
        start = time.perf_counter()
        l = np.maximum(l, -self._infinity)
        u = np.minimum(u, self._infinity)
        if self._certifier is not None and self._last is not None:
            y = self._last[1][self._shift_y]        # the previous active set, shifted: one KKT solve
            tol = 1e-9 * (1.0 + float(np.abs(y).max(initial=0.0)))
            exact = self._certifier.active_set(q, l, u, y > tol, y < -tol)
            if exact is not None:
                self._last = exact
                return SolveResult(exact[0], SOLVED, 0, time.perf_counter() - start, exact[1])
        warm = None if self._last is None else (self._last[0][self._shift_x], self._last[1][self._shift_y])
        if self._solver is None:
            self._wrapper.update(q=q, l=l, u=u)
            if warm is not None:
                self._wrapper.warm_start(x=warm[0], y=warm[1])
            res = self._wrapper.solve(raise_error=False)
            info, sol = res.info, res
        else:
            solver = self._solver
            solver.update_data_vec(q=q, l=l, u=u)
            if warm is not None:
                solver.warm_start(*warm)
            solver.solve()
            info, sol = solver.info, solver.solution
        status = int(info.status_val)
        if status != SOLVED:
            self._last = None
            return SolveResult(None, status, int(info.iter), time.perf_counter() - start)
        z, y = np.array(sol.x), np.array(sol.y)
        if self._certifier is not None:
            tol = 1e-9 * (1.0 + float(np.abs(y).max(initial=0.0)))
            exact = self._certifier.active_set(q, l, u, y > tol, y < -tol)
            if exact is not None:
                z, y = exact
        self._last = (z, y)
        return SolveResult(z, status, int(info.iter), time.perf_counter() - start, y)
