"""Exact solves of a box-constrained QP from a guessed active set, checked by its KKT conditions.

For ``minimise ½ z' H z + q' z  subject to  lb <= z <= ub`` (H positive definite), a guess of
which bounds are active fixes those variables; the free ones solve ``H_FF z_F = -(q_F +
H_FS z_S)``. If the result is within its bounds and every fixed variable's gradient pushes
against its bound, the KKT conditions hold and it is *the* optimum, exactly. The MPC tries the
previous step's active set, shifted by one step: during a saturated transient the set moves
by at most a step per sample, so the guess is usually right, and a ~N³/3 solve replaces
tens of ADMM iterations. A wrong guess is corrected by a few primal-dual active-set updates
(Hintermüller, Ito & Kunisch, 2002); if they do not reach a KKT point, the step goes to the
QP solver.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BoxActiveSet"]

#: A variable within this of a bound (V) counts as on it in the previous solution.
ON_BOUND = 1e-6
#: Slack of the KKT checks (V for bounds, cost units for gradients).
KKT_TOL = 1e-9
#: Active-set updates tried before handing the step to the QP solver. On the benchmark's
#: closed loop (N = 20 … 100) the reference switches needed up to ~30 from the shifted guess;
#: with 4, those steps went to OSQP (up to 1.7e3 iterations, ~4 ms CPU at N = 50), with 30
#: none did and the slowest step took ~2 ms CPU.
ROUNDS = 30


class BoxActiveSet:
    """Guessed-active-set solves for the Hessian `H` (n, n), positive definite.

    Parameters
    ----------
    H : (n, n) the QP's Hessian.
    shift : (n,) indices shifting a solution by one step (the guess for the next sample).
    """

    def __init__(self, H: np.ndarray, shift: np.ndarray) -> None:
        self.H = H
        self._shift = shift
        self._lower: np.ndarray | None = None
        self._upper: np.ndarray | None = None

    def remember(self, z: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> None:
        """Record which bounds the accepted solution `z` (n,) sits on, for the next guess."""
        self._lower = (z <= lb + ON_BOUND)[self._shift]
        self._upper = (z >= ub - ON_BOUND)[self._shift]

    def forget(self) -> None:
        """No guess for the next step."""
        self._lower = self._upper = None

    def solve(self, q: np.ndarray, lb: np.ndarray, ub: np.ndarray,
              z_free: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray] | None:
        """The optimum z (n,) and row duals y (n,) (OSQP's sign: ``H z + q + y = 0``) for `q`,
        `lb`, `ub` (n,), or None.

        Starts from the remembered active set, or, without one, from the bounds that the
        unconstrained minimiser `z_free` (n,) violates; then up to :data:`ROUNDS` primal-dual
        active-set updates (free variables outside their bounds are fixed, fixed ones whose
        gradient pulls inwards are freed). Only a point meeting every KKT condition is
        returned, so the answer is exact or None.
        """
        if self._lower is not None and (self._lower.any() or self._upper.any()):
            lower, upper = self._lower, self._upper
        elif z_free is not None:
            lower, upper = z_free < lb, z_free > ub
        else:
            return None
        for _ in range(ROUNDS):
            fixed = lower | upper
            free = ~fixed
            z = np.where(lower, lb, ub)
            if free.any():
                z[free] = np.linalg.solve(self.H[np.ix_(free, free)],
                                          -(q[free] + self.H[np.ix_(free, fixed)] @ z[fixed]))
            grad = self.H @ z + q
            below, above = free & (z < lb - KKT_TOL), free & (z > ub + KKT_TOL)
            release = (lower & (grad < -KKT_TOL)) | (upper & (grad > KKT_TOL))
            if not (below.any() or above.any() or release.any()):
                return z, np.where(fixed, -grad, 0.0)
            lower = (lower & ~release) | below
            upper = (upper & ~release) | above
        return None
