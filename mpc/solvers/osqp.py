"""OSQP as an MPC backend: set up once, warm-started, its answer made exact by certifying the
active set of its iterates.

ADMM finds the active set long before it meets a tight tolerance: on the benchmark's S3
(rate limit, soft position limits) OSQP needs 400 to 4000 iterations to reach eps = 1e-7 at
a target switch, while the rows its iterate holds at a bound are right, or one or two rows
off, after 10 to 50. So OSQP runs in stages (:data:`CERTIFY_AT`); after each, the rows with a
nonzero dual are taken as the active set, corrected by a few primal-dual active-set steps,
and certified by the KKT conditions (:class:`mpc.qp.kkt.Certifier`). A certified set gives
the exact optimum; OSQP's own answer is taken only when it converges first.
"""

from __future__ import annotations

import time
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from lfjc_opt.lazy import lazy_import
from mpc.errors import SolverChoiceError
from mpc.qp.condensed import CondensedQP
from mpc.qp.kkt import Certifier
from mpc.solvers.base import MAX_ITER, SOLVED, TIME_LIMIT, Backend, SolveResult, check_settings

osqp = lazy_import("osqp")
sparse = lazy_import("scipy.sparse")

#: OSQP settings (1.x names): with the previous solution shifted by one step as the warm start
#: (primal and dual), eps = 1e-7 and a termination check every 5 iterations; OSQP's own
#: scaling, and its adaptive rho checked every 25 iterations instead of 50, so that it adapts
#: within the first stages of :data:`CERTIFY_AT` (steady steps leave rho near 1e-3; a target
#: switch of S3 then certified after 100 iterations instead of 200; every 10 failed a step of
#: a deflection-limited closed loop). Measured against these: no scaling, a fixed rho, or rho
#: 0.01 or 1 each failed more steps of the soft-limited scenarios.
#: OSQP's own polishing is off (its C code prints "Polishing not needed" to stdout whatever
#: `verbose` says); the answer is made exact by certifying OSQP's active set instead.
OSQP_SETTINGS: Mapping[str, Any] = MappingProxyType({
    "eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": False, "warm_starting": True,
    "check_termination": 5, "max_iter": 4000, "adaptive_rho_interval": 25, "verbose": False,
})

#: Cumulative OSQP iterations after which its iterate's active set is certified, until one
#: certifies, OSQP converges, or it reaches max_iter.
CERTIFY_AT = (10, 25, 50, 100, 200, 400, 800, 1600)
#: Primal-dual active-set corrections of each stage's set before it is given up (each one KKT
#: solve). Measured on the soft-limited scenarios: with none, a target switch of S3 took up
#: to 4000 iterations; with 3, at most 200.
CORRECTIONS = 3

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
    """OSQP set up once (see the module docstring). Each solve first tries the previous
    active set shifted by one step (one KKT solve: exact when it certifies); else it updates
    q, l, u, warm-starts OSQP from the previous solution shifted by one step, and iterates in
    the stages of :data:`CERTIFY_AT`, certifying each stage's active set.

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
    time_limit : OSQP's ``time_limit`` (s) unless `settings` sets one, also checked between
        stages; 0 or inf = none.
    private : use the compiled solver directly when it is there (False: the public API).
    certify : certify active sets (False: OSQP's answer as it is, one run to max_iter).
    stages : cumulative iterations after which OSQP's set is certified (:data:`CERTIFY_AT`;
        empty: only when OSQP converges).
    corrections : active-set corrections per stage (:data:`CORRECTIONS`).
    """

    name = "osqp"

    def __init__(self, qp: CondensedQP, settings: Mapping[str, Any] | None = None,
                 time_limit: float = 0.0, private: bool = True, certify: bool = True,
                 stages: tuple[int, ...] = CERTIFY_AT, corrections: int = CORRECTIONS) -> None:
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
        calls = ("update_data_vec", "update_settings", "warm_start", "solve", "info", "solution")
        self._solver = solver if all(hasattr(solver, name) for name in calls) else None
        self._settings = wrapper.settings
        self._infinity = float(wrapper.constant("OSQP_INFTY"))
        self._shift_x, self._shift_y = qp.shift_index(qp.n), qp.shift_index(qp.A.shape[0])
        self._certifier = Certifier(qp) if certify else None
        self._corrections = int(corrections)
        max_iter = int(self._settings.max_iter)
        self._stages = (tuple(k for k in stages if k < max_iter) if certify else ()) + (max_iter,)
        limit = float(merged.get("time_limit", 0.0))
        self._time_limit = limit if 0.0 < limit < np.inf else 0.0
        self._y0 = np.zeros(qp.A.shape[0])
        self._x0 = np.zeros(qp.n)
        self._last: tuple[np.ndarray, np.ndarray] | None = None
        self._guess = False                     # whether self._last holds duals worth a try
        self._cold = False                      # whether the next solve starts from zero (after reset)
        self._rho0, self._rho_moved = float(self._settings.rho), False

    def hint(self, z: np.ndarray, y: np.ndarray | None = None) -> None:
        """Warm-start the next solve from `z` (n,) and `y` (m,), shifted; without `y` (the
        unconstrained minimiser, whose set the controller has just ruled out) the next solve
        does not try the shifted set and starts OSQP from zero duals."""
        self._last = (z, self._y0 if y is None else y)
        self._guess = y is not None

    def forget(self) -> None:
        """The next solve starts from OSQP's previous iterate, unshifted."""
        self._last = None

    def reset(self) -> None:
        """The next solve starts as the first one did: from zero, with the initial rho (OSQP's
        adaptive rho may have moved it: one refactorisation)."""
        self._last, self._cold = None, True
        if self._rho_moved:
            if self._solver is None:
                self._wrapper.update_settings(rho=self._rho0)
            else:
                self._solver.update_rho(self._rho0)
            self._rho_moved = False

    def solve(self, q: np.ndarray, l: np.ndarray, u: np.ndarray) -> SolveResult:
        """Update `q` (n,), `l`, `u` (m,), warm-start with the shifted previous solution, iterate
        in stages and certify each stage's active set."""
        start = time.perf_counter()
        l = np.maximum(l, -self._infinity)
        u = np.minimum(u, self._infinity)
        certifier = self._certifier
        if certifier is not None and self._last is not None and self._guess:
            exact = certifier.active_set(q, l, u, *self._guess_of(self._last[1][self._shift_y]))   # shifted
            if exact is not None:
                return self._solved(exact, 0, start)
        warm = None if self._last is None else (self._last[0][self._shift_x], self._last[1][self._shift_y])
        if self._cold:
            warm, self._cold = (self._x0, self._y0), False
        self._update(q, l, u, warm)
        done, status, x, y, tried = 0, MAX_ITER, None, None, None
        for stage in self._stages:
            status, iterations, x, y = self._run(stage - done)
            done += iterations
            if certifier is not None and status in (SOLVED, MAX_ITER):
                guess = self._guess_of(y)
                if tried is None or not (np.array_equal(guess[0], tried[0]) and np.array_equal(guess[1], tried[1])):
                    exact = certifier.active_set(q, l, u, *guess, self._corrections)
                    if exact is not None:
                        return self._solved(exact, done, start)
                    tried = guess                       # the same set at the next stage would fail again
            if status != MAX_ITER:
                break
            if self._time_limit and time.perf_counter() - start > self._time_limit:
                status = TIME_LIMIT
                break
        if status != SOLVED:
            self._last = None
            return SolveResult(None, status, done, time.perf_counter() - start)
        return self._solved((x, y), done, start)

    def _solved(self, point: tuple[np.ndarray, np.ndarray], iterations: int, start: float) -> SolveResult:
        """Keep `point` (z (n,), y (m,)) as the next warm start and return it as solved."""
        self._last, self._guess = point, True
        return SolveResult(point[0], SOLVED, iterations, time.perf_counter() - start, point[1])

    @staticmethod
    def _guess_of(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The active set that duals `y` (m,) suggest: the rows (boolean (m,)) at their upper
        bound (y > 0) and at their lower bound (y < 0), beyond rounding."""
        tol = 1e-9 * (1.0 + float(np.abs(y).max(initial=0.0)))
        return y > tol, y < -tol

    def _update(self, q: np.ndarray, l: np.ndarray, u: np.ndarray,
                warm: tuple[np.ndarray, np.ndarray] | None) -> None:
        """Hand OSQP the vectors and, when given, the warm start (x (n,), y (m,))."""
        if self._solver is None:
            self._wrapper.update(q=q, l=l, u=u)
            if warm is not None:
                self._wrapper.warm_start(x=warm[0], y=warm[1])
        else:
            self._solver.update_data_vec(q=q, l=l, u=u)
            if warm is not None:
                self._solver.warm_start(*warm)

    def _run(self, iterations: int) -> tuple[int, int, np.ndarray, np.ndarray]:
        """Up to `iterations` more OSQP iterations from its current iterate: status, iterations
        done, x (n,) and y (m,)."""
        if self._settings.max_iter != iterations:
            if self._solver is None:
                self._wrapper.update_settings(max_iter=iterations)
            else:
                self._settings.max_iter = iterations
                self._solver.update_settings(self._settings)
        if self._solver is None:
            res = self._wrapper.solve(raise_error=False)
            info, sol = res.info, res
        else:
            self._solver.solve()
            info, sol = self._solver.info, self._solver.solution
        self._rho_moved = self._rho_moved or info.rho_updates > 0
        return int(info.status_val), int(info.iter), np.array(sol.x), np.array(sol.y)
