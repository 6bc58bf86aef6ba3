"""Exact optima that are cheap to certify, tried before the QP solver runs.

Three checks, each of which returns the exact optimum or declines (never an approximation):

1. The unconstrained minimiser ``-P^-1 q`` of the problem without soft limits (the "core"),
   when it satisfies the core's rows: the LQR move, most of the time in steady state.
2. For a box-only core (the default problem), a guessed active set — the previous step's,
   shifted — corrected by primal-dual active-set updates and accepted only at a KKT point
   (`mpc.activeset`): the saturated transients.
3. With soft limits: the core's optimum with zero slacks, when it satisfies every soft row.
   It is then optimal for the soft problem too: it is feasible there with no penalty, and no
   point of the soft problem costs less than the core's optimum.
"""

from __future__ import annotations

import numpy as np

from mpc.activeset import BoxActiveSet
from mpc.qp import NX, CondensedQP

__all__ = ["Certifier", "scalar_r"]


def scalar_r(M: np.ndarray) -> np.ndarray:
    """The p-map `M` (rows, 4 + N + 3) with its N + 1 target columns summed: (rows, 7), the map of
    ``p_s = [x (4), r, u_prev, d]`` for a constant target r."""
    return np.hstack([M[:, :NX], M[:, NX:-2].sum(axis=1, keepdims=True), M[:, -2:]])


class Certifier:
    """The checks above for `qp`, whose problem without soft limits is `core` (no slacks;
    `qp` itself when it has none). Both QPs use the same p.

    Parameters
    ----------
    qp : the controller's QP.
    core : the same problem without its soft limits.
    """

    def __init__(self, qp: CondensedQP, core: CondensedQP) -> None:
        self.qp, self.core = qp, core
        Pinv = np.linalg.inv(core.P)
        self._Z = {False: -Pinv @ core.Qp, True: -Pinv @ scalar_r(core.Qp)}
        self._Q = {False: core.Qp, True: scalar_r(core.Qp)}
        self._L = {False: core.Lp, True: scalar_r(core.Lp)}
        self._U = {False: core.Up, True: scalar_r(core.Up)}
        n = core.n
        self._identity = core.A.shape == (n, n) and bool(np.array_equal(core.A, np.eye(n)))
        self._active = BoxActiveSet(core.P, core.shift_index(n)) if self._identity else None
        self._soft = core is not qp
        if self._soft:
            self._A_v = qp.A[:, :n]
            m_core = core.A.shape[0]
            self._core_rows = np.concatenate([np.arange(core.N), core.N + qp.n_slack + np.arange(m_core - core.N)])
            self._zeros_s = np.zeros(qp.n_slack)
        self._lo = self._hi = core.l0

    def solve(self, p: np.ndarray, scalar: bool, lo: np.ndarray, hi: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray | None] | None:
        """The exact optimum z (n,) of `qp` and its row duals (m,) or None (zeros), for the
        parameters `p` (the scalar-target p_s when `scalar`) and `qp`'s row bounds `lo`, `hi`
        (m,); None when no check certifies it."""
        core = self.core
        if self._soft:
            clo = core.l0 + self._L[scalar] @ p
            chi = core.u0 + self._U[scalar] @ p
        else:
            clo, chi = lo, hi
        self._lo, self._hi = clo, chi
        v = self._Z[scalar] @ p
        y = None
        Av = v if self._identity else core.A @ v
        if not ((Av >= clo).all() and (Av <= chi).all()):
            if self._active is None:
                return None
            found = self._active.solve(self._Q[scalar] @ p, clo, chi, v)
            if found is None:
                return None
            v, y = found
        if not self._soft:
            return v, y
        Az = self._A_v @ v
        if not ((Az >= lo).all() and (Az <= hi).all()):
            return None
        y_full = None
        if y is not None:
            y_full = np.zeros(self.qp.A.shape[0])
            y_full[self._core_rows] = y
        return np.concatenate([v, self._zeros_s]), y_full

    def remember(self, z: np.ndarray | None) -> None:
        """The accepted solution `z` of `qp` (None when the step failed), for the next guess."""
        if self._active is None:
            return
        if z is None:
            self._active.forget()
        else:
            self._active.remember(z[:self.core.n], self._lo, self._hi)

    def forget(self) -> None:
        """No guess for the next step (after `reset`)."""
        if self._active is not None:
            self._active.forget()
