"""Exact answers to the condensed MPC QP that a linear solve can certify.

The QP of `mpc.qp` is ``minimise ½ z' P z + q' z  subject to  l <= A z <= u``. Two checks,
each a linear solve and a test of the KKT conditions, give its exact optimum when they apply:

- the *unconstrained minimiser*: the input coordinates ``c = -P_cc⁻¹ q_c`` with every slack at
  zero, one precomputed map of the step's parameters; it is the optimum when it meets every
  row (most steady-state steps: the LQR move);
- a *guessed active set*: the rows taken as active at their upper or lower bound (OSQP's
  duals at its approximate solution, or the previous step's set shifted by one step). Rows
  that bound one variable fix it; the others enter the equality-constrained QP

      [[P_FF, E_F'], [E_F, 0]] [z_F; λ] = [-(q_F + P_FX z_X); b_E - E_X z_X]

  over the free variables F (a general row whose variables the set all fixes frees them).
  The system is equilibrated, regularised and refined (`_solve_kkt`): the multipliers of
  violated soft limits reach 1e6 and the matrix's entries span 1e-7 to 1e7. The answer is
  accepted only when every row holds and every multiplier has the sign of its side (OSQP's
  convention: ``P z + q + A' y = 0``, y > 0 at an upper bound, < 0 at a lower one). A set
  that fails may be corrected a few times (primal-dual active-set steps: violated rows join,
  wrong-signed ones leave); otherwise it declines (None): it changes speed and accuracy,
  never the answer.

The KKT solves use LAPACK's ``dgesv`` of scipy, which ran on the calling thread at every size
measured (up to 500 unknowns; numpy's ``linalg.solve`` starts OpenBLAS's threads from 100).
"""

from __future__ import annotations

import numpy as np

from lfjc_opt.lazy import lazy_import
from mpc.qp.condensed import CondensedQP, unit_rows
from mpc.qp.serial import SERIAL_ENTRIES, serial_matvec

lapack = lazy_import("scipy.linalg.lapack")

#: Slack of the primal checks (V for voltage and rate rows, m for soft rows).
PRIMAL_TOL = 1e-9
#: Slack of the multiplier signs, relative to 1 + max |q|.
DUAL_TOL = 1e-9
#: Largest gradient on the free variables at an accepted point, relative to 1 + max |q|.
STATIONARY_TOL = 1e-6
#: Most rows a guessed set may be off (violated, or of the wrong sign) at its first solve for
#: it to be corrected: on the benchmark's scenarios with OSQP, the sets that corrections made
#: exact were 1 to 5 rows off, those more than 5 off almost never became exact.
CORRECTABLE = 5
#: Dual regularisation of the KKT matrix, ``[[H, E'], [E, -δ I]]``: nonsingular when a guessed
#: set holds dependent rows; an accepted point still meets its rows within PRIMAL_TOL.
REGULARISE = 1e-12
#: Refinement steps of a KKT solve against the unregularised matrix.
REFINE = 2


class Certifier:
    """The two checks of the module docstring on a fixed `qp` (P and A set up once).

    Parameters
    ----------
    qp : the condensed QP (P positive definite on the inputs, no cross terms with the slacks).
    """

    def __init__(self, qp: CondensedQP) -> None:
        A = qp.A
        self.n, self.m, self.nc = qp.n, A.shape[0], qp.n - qp.n_slack
        self.P, self.A = qp.P, A
        self._minus_P_inv_c = -np.linalg.inv(qp.P[:self.nc, :self.nc])
        A_c = A[:, :self.nc]
        identity = A_c.shape == (self.nc, self.nc) and np.array_equal(A_c, np.eye(self.nc))
        self._A_c = None if identity else serial_matvec(A_c)
        self._unit, self._var = unit_rows(A)
        per_variable = np.bincount(self._var[self._unit], minlength=self.n)
        shared = self._unit & (per_variable[self._var] > 1)
        self._shared = shared if shared.any() else None          # unit rows of a variable with several
        self._P_dot, self._A_dot, self._At_dot = serial_matvec(qp.P), serial_matvec(A), serial_matvec(A.T)
        self._small = max(A.size, qp.P.size) <= SERIAL_ENTRIES   # row subsets may go to BLAS as they are

    def minimiser_map(self, Q_map: np.ndarray, out_z0: np.ndarray, out_p0: np.ndarray) -> np.ndarray:
        """``M`` (nc + 1, np) with ``M p = [c; u_0]``: the unconstrained minimiser's input
        coordinates ``c = -P_cc⁻¹ (Q_map p)_c`` (the slacks' linear cost does not enter them)
        and its first move ``u_0 = out_z0 · z + out_p0 · p``, for the p-map `Q_map` (n, np) of
        q and the first row of the plan map, `out_z0` (n,), `out_p0` (np,)."""
        C = self._minus_P_inv_c @ Q_map[:self.nc]
        return np.vstack([C, out_z0[:self.nc] @ C + out_p0])

    def feasible(self, c: np.ndarray, l: np.ndarray, u: np.ndarray) -> bool:
        """Whether the inputs `c` (nc,) with zero slacks meet every row ``l <= A z <= u`` (m,)."""
        r = c if self._A_c is None else self._A_c(c)
        return bool(np.maximum.reduce(np.maximum(l - r, r - u)) <= PRIMAL_TOL)

    def with_slacks(self, c: np.ndarray) -> np.ndarray:
        """z (n,) = `c` (nc,) with zero slacks (`c` itself when there are none)."""
        if self.nc == self.n:
            return c
        z = np.zeros(self.n)
        z[:self.nc] = c
        return z

    def active_set(self, q: np.ndarray, l: np.ndarray, u: np.ndarray, upper: np.ndarray,
                   lower: np.ndarray, rounds: int = 0) -> tuple[np.ndarray, np.ndarray] | None:
        """The optimum z (n,) and row duals y (m,) when the rows `upper` / `lower` (boolean
        (m,)) active at u / l make a KKT point of the QP with cost `q` (n,) and bounds `l`,
        `u` (m,); else None. With `rounds` > 0, a set that fails is corrected up to that many
        times, each a primal-dual active-set step: the rows its point violates join the set,
        those whose multiplier has the wrong sign leave it; a set more than
        :data:`CORRECTABLE` rows off at the first solve is given up at once. The answer is
        still accepted only as a KKT point."""
        tol = DUAL_TOL * (1.0 + float(np.abs(q).max()))
        for round_ in range(rounds + 1):
            point = self._kkt_point(q, l, u, upper, lower)
            if point is None:
                return None
            z, y, r, stationary = point
            above, below = r > u + PRIMAL_TOL, r < l - PRIMAL_TOL
            wrong_upper, wrong_lower = upper & (y < -tol), lower & (y > tol)
            off = int(np.count_nonzero(above | below | wrong_upper | wrong_lower))
            if off == 0:
                return (z, y) if stationary else None
            if round_ == 0 and off > CORRECTABLE:
                return None
            upper = (upper & ~wrong_upper & ~below) | above
            lower = (lower & ~wrong_lower & ~above) | below
        return None

    def _kkt_point(self, q: np.ndarray, l: np.ndarray, u: np.ndarray, upper: np.ndarray,
                   lower: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool] | None:
        """The solution of the equality-constrained QP of the module docstring for the rows
        `upper` / `lower` taken as active: z (n,), the duals y (m,), A z (m,), and whether the
        free variables' gradient vanishes. A general row whose variables the set fixes all
        frees them (it holds them instead). None when the set fixes a variable at two values
        or its KKT matrix is singular."""
        active = upper | lower
        fixed_rows = active & self._unit
        if self._shared is not None and (fixed_rows & self._shared).any():
            fixed_rows = self._one_row_per_variable(fixed_rows, upper, l, u)
            if fixed_rows is None:
                return None
        general = np.flatnonzero(active > self._unit)
        E = self.A[general]
        free_mask = np.ones(self.n, dtype=bool)
        free_mask[self._var[fixed_rows]] = False
        if general.size:
            held = E[:, ~free_mask] != 0.0
            blocked = ~(E[:, free_mask] != 0.0).any(axis=1)
            if blocked.any():
                released = np.flatnonzero(~free_mask)[held[blocked].any(axis=0)]
                free_mask[released] = True
                fixed_rows = fixed_rows & ~free_mask[self._var]
        fv = self._var[fixed_rows]
        z = np.zeros(self.n)
        z[fv] = np.where(upper[fixed_rows], u[fixed_rows], l[fixed_rows])
        free = np.flatnonzero(free_mask)
        nf, k = free.size, general.size
        lam = np.zeros(0)
        if nf:
            E_free = E[:, free]
            P_free = self.P[free]
            K = np.empty((nf + k, nf + k))
            K[:nf, :nf] = P_free[:, free]
            K[:nf, nf:] = E_free.T
            K[nf:, :nf] = E_free
            K[nf:, nf:] = 0.0
            Pz, Ez = (P_free @ z, E @ z) if self._small else (self._P_dot(z)[free], self._A_dot(z)[general])
            rhs = np.concatenate([-(q[free] + Pz), np.where(upper[general], u[general], l[general]) - Ez])
            sol = _solve_kkt(K, rhs, nf)
            if sol is None:
                return None
            z[free] = sol[:nf]
            lam = sol[nf:]
        elif k:
            return None
        y = np.zeros(self.m)
        y[general] = lam
        grad = self._P_dot(z) + q + (E.T @ lam if self._small else self._At_dot(y))
        y[fixed_rows] = -grad[fv]                         # the fixed variables' bound rows take the rest
        stationary = np.abs(grad[free]).max(initial=0.0) <= STATIONARY_TOL * (1.0 + float(np.abs(q).max()))
        return z, y, self._A_dot(z), bool(stationary)

    def _one_row_per_variable(self, fixed_rows: np.ndarray, upper: np.ndarray, l: np.ndarray,
                              u: np.ndarray) -> np.ndarray | None:
        """`fixed_rows` (boolean (m,)) with one row per variable: of several active unit rows
        of a variable on one side, the tightest; None when they hold it at both sides."""
        rows = np.flatnonzero(fixed_rows)
        var = self._var[rows]
        keep = fixed_rows.copy()
        for j in np.flatnonzero(np.bincount(var) > 1):
            mine = rows[var == j]
            sides = upper[mine]
            if sides.any() and not sides.all():
                return None
            keep[mine] = False
            keep[mine[np.argmin(u[mine])] if sides[0] else mine[np.argmax(l[mine])]] = True
        return keep


def _solve_kkt(K: np.ndarray, rhs: np.ndarray, nf: int) -> np.ndarray | None:
    """The solution of ``K x = rhs`` for the KKT matrix `K` (nf + k, nf + k), whose last k
    rows are the constraints (zero lower-right block): equilibrated (each row and column
    scaled by the inverse square root of its largest entry), factored with the dual
    regularisation -REGULARISE on the constraint block, then refined against the
    unregularised matrix (so that the constraints hold to rounding); None when singular."""
    d = 1.0 / np.sqrt(np.abs(K).max(axis=1))
    Ks = K * d[:, None] * d
    b = rhs * d
    diag = np.arange(nf, K.shape[0])
    Ks[diag, diag] = -REGULARISE
    lu, piv, x, info = lapack.dgesv(Ks, b)
    if info != 0:
        return None
    Ks[diag, diag] = 0.0
    product = serial_matvec(Ks)
    for _ in range(REFINE):
        dx, info = lapack.dgetrs(lu, piv, b - product(x))
        x += dx
    x *= d
    return x if np.isfinite(x).all() else None
