"""The NMPC's nonlinear program written out in full and solved to convergence by IPOPT: the
exact reference the real-time iterations are checked against (too slow for the loop: seconds).

Variables: the inputs U (N), the states X = x_1 … x_N (4, N) and the slacks S (n_c, N) >= 0
of the soft limits. The cost, the model (the same sample map, as equality constraints:
multiple shooting) and the limits are :class:`mpc.nonlinear.rti.NMPC`'s; the soft-limit
penalty ``w (s + SOFT_QUADRATIC s²)`` is smooth in the slack variables.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lfjc_opt.lazy import lazy_import
from lfjc_opt.threads import one_thread
from mpc.control.model import NX
from mpc.control.weights import validated_state
from mpc.errors import MPCError
from mpc.nonlinear.rti import NMPC
from mpc.qp.condensed import SOFT_QUADRATIC

ca = lazy_import("casadi")

__all__ = ["ReferenceNLP"]


#: IPOPT's settings: converged to 1e-12 (KKT error), bounds not relaxed.
IPOPT_OPTIONS = {"tol": 1e-12, "acceptable_tol": 1e-12, "print_level": 0, "max_iter": 3000,
                 "mu_strategy": "adaptive", "bound_relax_factor": 0.0}


class ReferenceNLP:
    """IPOPT on the nonlinear program of `nmpc` (its sample map, parameters, weights, horizon,
    limits): the exact solution the real-time iteration approximates.

    Parameters
    ----------
    nmpc : NMPC
        The controller whose problem is solved.
    **ipopt
        IPOPT options, over the defaults (tight tolerances, no output).
    """

    def __init__(self, nmpc: NMPC, **ipopt: Any) -> None:
        N, lim = nmpc.N, nmpc.limits
        soft = lim.soft_rows()
        nc = len(soft)
        U, X, S = ca.MX.sym("U", 1, N), ca.MX.sym("X", NX, N), ca.MX.sym("S", max(nc, 1), N)
        x0, r, uprev = ca.MX.sym("x0", NX), ca.MX.sym("r"), ca.MX.sym("uprev")
        pe = ca.MX.sym("pe", nmpc.sample_model.pe.size)
        defects = nmpc.sample_model.F.map(N)(ca.horzcat(x0, X[:, :-1]), U, ca.repmat(pe, 1, N)) - X
        xref = ca.vertcat(r, r, 0, 0)
        Q, P = ca.DM(nmpc.Q), ca.DM(nmpc.lqr.P)
        J = 0
        for k in range(N):
            e = X[:, k] - xref
            J += ca.bilin(P if k == N - 1 else Q, e, e) + nmpc.R * (U[0, k] + pe[-1]) ** 2
        g, lbg, ubg = [ca.vec(defects)], [np.zeros(NX * N)], [np.zeros(NX * N)]
        if lim.du_max is not None:
            g.append(ca.vec(U - ca.horzcat(uprev, U[:, :-1])))
            lbg.append(np.full(N, -lim.du_max))
            ubg.append(np.full(N, lim.du_max))
        for j, (c, b) in enumerate(soft):
            cx = ca.mtimes(ca.DM(c).T, X)
            g += [ca.vec(cx - S[j, :]), ca.vec(cx + S[j, :])]
            lbg += [np.full(N, -np.inf), np.full(N, -b)]
            ubg += [np.full(N, b), np.full(N, np.inf)]
            J += nmpc.soft_weight * ca.sum2(S[j, :] + SOFT_QUADRATIC * S[j, :] ** 2)
        w = ca.vertcat(ca.vec(U), ca.vec(X), ca.vec(S))
        nlp = {"x": w, "p": ca.vertcat(x0, r, pe, uprev), "f": J, "g": ca.vertcat(*g)}
        self.solver = ca.nlpsol("reference", "ipopt", nlp, {"ipopt": {**IPOPT_OPTIONS, **ipopt}, "print_time": False})
        self._lbx, self._ubx = np.full(w.numel(), -np.inf), np.full(w.numel(), np.inf)
        self._lbx[:N], self._ubx[:N] = -nmpc.u_max, nmpc.u_max
        self._lbx[(NX + 1) * N:] = 0.0
        if not nc:
            self._ubx[(NX + 1) * N:] = 0.0
        self._lbg, self._ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.nmpc = nmpc
        #: The latest solution [U; vec(X); vec(S)] (IPOPT's variables).
        self.solution: np.ndarray | None = None

    def solve(self, x0: Any, r: float, u_prev: float = 0.0, d: float = 0.0,
              guess: np.ndarray | None = None) -> np.ndarray:
        """The optimal plan from state `x0`, with the NMPC's current parameters (IPOPT to convergence).

        The whole solution is kept in `solution` (a start for the next call's `guess`).

        Parameters
        ----------
        x0
            State ``[xc, x2, dxc, dx2]`` (4,) in m, m, m/s, m/s.
        r
            Load-cart target (m), held over the horizon (used as given: not clipped to the
            controller's ``r_max``).
        u_prev
            Previous command (V), the start of the rate limit.
        d
            Input offset (V) the model adds to the command; 0 = none.
        guess
            A start for IPOPT's variables ``[U; vec(X); vec(S)]`` (the size of `solution`);
            None: x0 held, zero inputs and slacks.

        Returns
        -------
        numpy.ndarray
            The optimal inputs u_0 … u_{N-1} (N,) in V.

        Raises
        ------
        StepInputError
            `x0` not of shape (4,) or not finite.
        MPCError
            When IPOPT does not converge.
        """
        N = self.nmpc.N
        x0 = validated_state(x0, "x0")
        pe = self.nmpc.sample_model.pe.copy()
        pe[:-1], pe[-1] = self.nmpc.parameters, d
        if guess is None:
            guess = np.zeros(self._lbx.size)
            guess[N:(NX + 1) * N] = np.tile(x0, N)
        with one_thread():  # IPOPT's path follows BLAS's thread count otherwise
            sol = self.solver(x0=guess, p=np.concatenate([x0, [r], pe, [u_prev]]), lbx=self._lbx, ubx=self._ubx,
                              lbg=self._lbg, ubg=self._ubg)
        status = self.solver.stats()["return_status"]
        if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
            raise MPCError(f"IPOPT did not solve the reference NLP: {status}")
        self.solution = np.asarray(sol["x"], dtype=float).reshape(-1)
        return self.solution[:N].copy()
