"""Exact answers to the condensed MPC QP that one linear solve can certify.

The QP of `mpc.qp` is ``minimise ½ z' P z + q' z  subject to  l <= A z <= u``. Two O(1)
checks, each one linear solve and a test of the KKT conditions, give its exact optimum when
they apply:

- the *unconstrained minimiser*: the input coordinates ``c = -P_cc⁻¹ q_c`` with every slack at
  zero, one precomputed map of the step's parameters; it is the optimum when it meets every
  row (most steady-state steps: the LQR move);
- a *guessed active set*: the rows taken as active at their upper or lower bound (OSQP's
  duals at its approximate solution, or the previous step's set shifted by one step). Rows
  that bound one variable fix it; the others enter the equality-constrained QP

      [[P_FF, E_F'], [E_F, 0]] [z_F; λ] = [-(q_F + P_FX z_X); b_E - E_X z_X]

  over the free variables F. The answer is accepted only when every row holds and every
  multiplier has the sign of its side (OSQP's convention: ``P z + q + A' y = 0``, y > 0 at an
  upper bound, < 0 at a lower one). Otherwise it declines (None): it changes speed and
  accuracy, never the answer.
"""

from __future__ import annotations

import numpy as np

from mpc.qp.condensed import CondensedQP, unit_rows

__all__ = ["Certifier", "PRIMAL_TOL", "DUAL_TOL"]

#: Slack of the primal checks (V for voltage and rate rows, m for soft rows).
PRIMAL_TOL = 1e-9
#: Slack of the multiplier signs, relative to 1 + max |q|.
DUAL_TOL = 1e-9
#: Dual regularisation of the KKT matrix, ``[[H, E'], [E, -δ I]]``: nonsingular when a guessed
#: set holds dependent rows; an accepted point still meets its rows within PRIMAL_TOL.
REGULARISE = 1e-13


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
        A_c = np.ascontiguousarray(A[:, :self.nc])
        self._A_c = None if A_c.shape == (self.nc, self.nc) and np.array_equal(A_c, np.eye(self.nc)) else A_c
        self._unit, self._var = unit_rows(A)

    def minimiser_map(self, Q_map: np.ndarray, out_z0: np.ndarray, out_p0: np.ndarray) -> np.ndarray:
        """``M`` (nc + 1, np) with ``M p = [c; u_0]``: the unconstrained minimiser's input
        coordinates ``c = -P_cc⁻¹ (Q_map p)_c`` (the slacks' linear cost does not enter them)
        and its first move ``u_0 = out_z0 · z + out_p0 · p``, for the p-map `Q_map` (n, np) of
        q and the first row of the plan map, `out_z0` (n,), `out_p0` (np,)."""
        C = self._minus_P_inv_c @ Q_map[:self.nc]
        return np.vstack([C, out_z0[:self.nc] @ C + out_p0])

    def feasible(self, c: np.ndarray, l: np.ndarray, u: np.ndarray) -> bool:
        """Whether the inputs `c` (nc,) with zero slacks meet every row ``l <= A z <= u`` (m,)."""
        r = c if self._A_c is None else self._A_c @ c
        return bool(np.maximum.reduce(np.maximum(l - r, r - u)) <= PRIMAL_TOL)

    def with_slacks(self, c: np.ndarray) -> np.ndarray:
        """z (n,) = `c` (nc,) with zero slacks (`c` itself when there are none)."""
        if self.nc == self.n:
            return c
        z = np.zeros(self.n)
        z[:self.nc] = c
        return z

    def active_set(self, q: np.ndarray, l: np.ndarray, u: np.ndarray, upper: np.ndarray,
                   lower: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The optimum z (n,) and row duals y (m,) when the rows `upper` / `lower` (boolean
        (m,)) active at u / l make a KKT point of the QP with cost `q` (n,) and bounds `l`,
        `u` (m,); else None."""
        fixed_rows = (upper | lower) & self._unit
        general = np.nonzero((upper | lower) & ~self._unit)[0]
        z = np.zeros(self.n)
        is_fixed = np.zeros(self.n, dtype=bool)
        fv = self._var[fixed_rows]
        if np.unique(fv).size != fv.size:
            return None
        z[fv] = np.where(upper[fixed_rows], u[fixed_rows], l[fixed_rows])
        is_fixed[fv] = True
        free = np.nonzero(~is_fixed)[0]
        E = self.A[general]
        b = np.where(upper[general], u[general], l[general])
        nf, k = free.size, general.size
        if nf:
            K = np.zeros((nf + k, nf + k))
            K[:nf, :nf] = self.P[np.ix_(free, free)]
            K[:nf, nf:] = E[:, free].T
            K[nf:, :nf] = E[:, free]
            K[nf:, nf:] -= REGULARISE * np.eye(k)
            rhs = np.concatenate([-(q[free] + self.P[free] @ z), b - E @ z])
            try:
                sol = np.linalg.solve(K, rhs)
            except np.linalg.LinAlgError:
                return None
            z[free] = sol[:nf]
            lam = sol[nf:]
        elif k:
            return None
        else:
            lam = np.zeros(0)
        if not np.all(np.isfinite(z)):
            return None
        r = self.A @ z
        if not ((r >= l - PRIMAL_TOL).all() and (r <= u + PRIMAL_TOL).all()):
            return None
        y = np.zeros(self.m)
        y[general] = lam
        grad = self.P @ z + q + E.T @ lam                 # the fixed variables' bound rows take the rest
        y[fixed_rows] = -grad[fv]
        tol = DUAL_TOL * (1.0 + float(np.abs(q).max()))
        if (y[upper] < -tol).any() or (y[lower] > tol).any():
            return None
        if np.abs(grad[free]).max(initial=0.0) > 1e-6 * (1.0 + float(np.abs(q).max())):
            return None
        return z, y
