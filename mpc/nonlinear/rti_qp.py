"""The QP of one real-time iteration, handed to DAQP in its own terms and set up once.

Variables: the N inputs U (V), simply bounded by ±u_max. General rows: the rate rows
``u_k - u_{k-1}`` (fixed; ``u_{-1}`` is the previous command, in row 0's bounds), then the
soft rows ``A_s U`` of the limited quantities at x_1 … x_N, which change with every
linearisation. Each soft row is one of DAQP's soft constraints with the linear MPC's penalty
``w (s + SOFT_QUADRATIC s²)`` (``w_soft = w``, ``rho_soft = 1 / (2 SOFT_QUADRATIC w)``), as
:class:`mpc.solvers.daqp.DAQPBackend` does for the linear MPC. Each iteration updates H and
the soft rows (:meth:`RTIQP.prepare`), then the linear term and the bounds
(:meth:`RTIQP.solve`); DAQP keeps its working set from one solve to the next.
"""

from __future__ import annotations

import math
import time

import numpy as np

from lfjc_opt.lazy import lazy_import
from lfjc_opt.rig.limits import Limits
from mpc.errors import SolverChoiceError
from mpc.qp.condensed import SOFT_QUADRATIC
from mpc.solvers.base import SolveResult
from mpc.solvers.daqp import SOFT, SOLVED_FLAGS, status_of

daqp = lazy_import("daqp")


class RTIQP:
    """DAQP on the RTI's condensed QP ``½ U' H U + q' U`` with the limits of `limits`.

    Parameters
    ----------
    N : horizon (samples).
    limits : voltage and rate limits (hard), the soft-limited quantities' bounds.
    soft_weight : the soft rows' L1 weight (per metre of violation per step).
    R : the input weight (1/V²), for the placeholder H of the set-up.
    time_limit : DAQP's time limit per solve (s); inf for none.
    iter_limit : DAQP's iteration cap per solve; None for DAQP's own.
    """

    def __init__(self, N: int, limits: Limits, soft_weight: float, R: float, time_limit: float,
                 iter_limit: int | None = None) -> None:
        rows = limits.soft_rows()
        self.N = N
        self.soft_bounds = np.tile([b for _, b in rows], N) if rows else np.zeros(0)
        self.n_rate = N if limits.du_max is not None else 0
        self.n_soft = self.soft_bounds.size
        self.du_max = limits.du_max
        #: DAQP's general rows (rate rows, then soft rows), C order as DAQP reads them.
        self.A = np.zeros((self.n_rate + self.n_soft, N))
        if self.n_rate:
            self.A[:N] = np.eye(N) - np.eye(N, k=-1)
        m = N + self.n_rate + self.n_soft
        self._upper, self._lower = np.zeros(m), np.zeros(m)
        self._upper[:N], self._lower[:N] = limits.u_max, -limits.u_max
        if self.n_rate:
            self._upper[N:N + self.n_rate], self._lower[N:N + self.n_rate] = limits.du_max, -limits.du_max
        sense = np.zeros(m, dtype=np.int32)
        sense[N + self.n_rate:] = SOFT
        self._cold = sense
        self._sense: np.ndarray | None = None
        model = daqp.Model()
        flag, _ = model.setup(2.0 * R * np.eye(N), np.zeros(N), self.A, self._upper.copy(), self._lower.copy(),
                              sense=sense.copy())
        if flag < 0:
            raise SolverChoiceError(f"DAQP rejected the RTI's QP at set-up (exit flag {flag})")
        model.settings = {"time_limit": time_limit if math.isfinite(time_limit) else 0.0}
        if iter_limit is not None:
            model.settings = {"iter_limit": int(iter_limit)}
        if self.n_soft:
            rho, w = np.ones(m), np.zeros(m)
            rho[N + self.n_rate:] = 1.0 / (2.0 * SOFT_QUADRATIC * soft_weight)
            w[N + self.n_rate:] = soft_weight
            model.soft_weights(rho_l=rho, rho_u=rho, w_l=w, w_u=w)
        self._model = model

    def prepare(self, H: np.ndarray, AsT: np.ndarray) -> None:
        """Hand DAQP the Hessian `H` (N, N) and the soft rows' transpose `AsT` (N, n_soft)."""
        if self.n_soft:
            self.A[self.n_rate:] = AsT.T
        if self.A.shape[0]:
            self._model.update(H=H, A=self.A)
        else:
            self._model.update(H=H)

    def solve(self, q: np.ndarray, u_prev: float, soft_offset: np.ndarray | None) -> SolveResult:
        """Solve for the linear term `q` (N,), the previous command `u_prev` (V) and
        `soft_offset`, the soft rows' values ``S_x x_0 + S_γ`` at U = 0 (n_soft,; None without
        soft rows); the result's z is U (N,) or None."""
        start = time.perf_counter()
        N, upper, lower = self.N, self._upper, self._lower
        if self.n_rate:
            upper[N], lower[N] = u_prev + self.du_max, u_prev - self.du_max
        if self.n_soft:
            np.subtract(self.soft_bounds, soft_offset, out=upper[N + self.n_rate:])
            np.subtract(-self.soft_bounds, soft_offset, out=lower[N + self.n_rate:])
        if self._sense is None:
            self._model.update(f=q, bupper=upper, blower=lower)
        else:
            self._model.update(f=q, bupper=upper, blower=lower, sense=self._sense)
            self._sense = None
        U, _, flag, info = self._model.solve()
        iterations = int(info["iterations"])
        if flag not in SOLVED_FLAGS:
            self.forget()
            return SolveResult(None, status_of(flag), iterations, time.perf_counter() - start)
        return SolveResult(np.asarray(U, dtype=float), status_of(flag), iterations, time.perf_counter() - start)

    def forget(self) -> None:
        """Start the next solve from an empty working set."""
        self._sense = self._cold.copy()
