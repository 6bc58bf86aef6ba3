"""Exact solves of the condensed MPC QP from a guessed active set, checked by its KKT conditions.

The QP ``minimise ½ z' P z + q' z  subject to  l <= A z <= u`` of `mpc.qp` has three kinds of
rows: *hard* rows on the inputs only (voltage, rate), *soft* rows ``a' c - s_j <= u`` or
``a' c + s_j >= l`` on the inputs c and one slack s_j, and the slack bounds ``s_j >= 0``.
With the slacks eliminated (``s_j`` is the largest violation of its rows, or 0; two rows of a
slack, ``|y| <= b``, are never violated together), a soft row with violation
``v = g' c - h`` costs ``φ(v) = w v + ½ σ v²`` when v > 0 (w, σ the slack's linear and
quadratic weights). A guess of each row's state then fixes an equality-constrained QP in the
N inputs alone:

- hard row: free, or active at its lower or upper bound (an equality);
- soft row: free (v <= 0, no cost), *on* its bound (v = 0, an equality whose multiplier must
  lie in [0, w]) or *over* it (v > 0, the quadratic φ is added to the cost).

Its solution, with the multipliers, is the exact optimum when every row is consistent with
its state (the KKT conditions of the QP with its slacks). The MPC guesses the previous step's
states, shifted by one step: the states move by about a step per sample, so the guess is
usually right, and one (N + active)-sized linear solve replaces tens of ADMM iterations. A
wrong guess is corrected by a primal active-set method (Nocedal & Wright, 2006, §16.5) on
this piecewise-quadratic problem, started from a point that meets the hard rows (the shifted
previous plan, or the previous command held): it moves towards the equality-constrained
optimum of the states until a row blocks (the row enters: a hard row becomes active, a soft
row comes *on* its bound), or, at that optimum, changes the state of the row whose multiplier
is most wrong. One change at a time keeps the active rows linearly independent, which a
primal-dual update of many rows at once did not (both cart positions on a limit in steady
state, one input to hold them). If no KKT point is reached within :data:`ROUNDS` changes, the
step goes to the QP solver.
"""

from __future__ import annotations

import numpy as np

from typing import Callable

from mpc.qp import CondensedQP

__all__ = ["ActiveSet", "FREE", "LOWER", "UPPER", "ON", "OVER"]

#: Row states: FREE, active at the LOWER or UPPER bound (for a soft row: *on* its bound), OVER
#: (a soft row whose slack is positive).
FREE, LOWER, UPPER, OVER = 0, -1, 1, 2
#: The state of a soft row on its bound (whichever side it limits).
ON = UPPER
#: A row within this of a bound (V, m) counts as on it in a solution from the QP solver.
ON_BOUND = 1e-6
#: Slack of the primal KKT checks (V for voltage and rate rows, m for soft rows).
KKT_TOL = 1e-9
#: Slack of the multiplier signs, relative to the largest |q|.
DUAL_TOL = 1e-10
#: Dual regularisation of the KKT matrix, ``[[H, E'], [E, -δ I]]``: it stays nonsingular when
#: a guess holds dependent rows; an accepted point still has its active rows within
#: :data:`KKT_TOL` of their bounds.
REGULARISE = 1e-13
#: Active-set changes tried before handing the step to the QP solver. A binding ±0.3 m limit
#: with the target beyond it (both carts held on the limit: a degenerate optimum) took up to
#: ~1000 from the shifted guess on the closed loop at N = 50 (150: a third of those steps
#: went to OSQP, which then hit max_iter), the voltage, rate and deflection limits a few.
ROUNDS = 1000
#: The same without soft rows: a cold step onto a rate-limited ramp needs about one per row
#: of the ramp (~N), a warm one a few; with ``prestabilise`` (dense rows) a declined cold
#: step spent ~1 s in 1000.
HARD_ROUNDS = 300
#: Primal-dual rounds (many rows change at once) tried first from each guess: with the
#: voltage and rate limits they reach the optimum in a few rounds, where one change at a
#: time would take one round per row.
PD_ROUNDS = 8


class ActiveSet:
    """Guessed-active-set solves of `qp` (see the module docstring).

    Parameters
    ----------
    qp : the condensed QP; its P must be positive definite on the inputs and diagonal on the
        slacks, with no cross terms (as `mpc.qp.build_qp` makes it).
    """

    def __init__(self, qp: CondensedQP) -> None:
        nc = qp.n - qp.n_slack
        A = qp.A
        on_c, on_s = np.any(A[:, :nc] != 0, axis=1), np.any(A[:, nc:] != 0, axis=1)
        self.nc, self.m = nc, A.shape[0]
        self.hard = _index(np.nonzero(on_c & ~on_s)[0])
        self.soft = _index(np.nonzero(on_c & on_s)[0])
        self._bound_rows = np.nonzero(~on_c & on_s)[0]                  # s_j >= 0
        self._bound_slack = np.nonzero(A[self._bound_rows, nc:])[1]
        self.P = qp.P[:nc, :nc]
        self.P_inv = np.linalg.inv(self.P)
        self.A_hard = A[self.hard, :nc]
        self._slack = np.nonzero(A[self.soft, nc:])[1]                  # one slack per soft row
        self.sign = np.where(A[self.soft][np.arange(self._slack.size), nc + self._slack] < 0, 1.0, -1.0)  # +1: upper
        self.G = self.sign[:, None] * A[self.soft, :nc]                 # v = G c - h
        self._sigma = np.diag(qp.P)[nc + self._slack]
        self._norm = np.linalg.norm(np.vstack([self.A_hard, self.G]), axis=1)
        self._shift, self._shift_c = qp.shift_index(self.m), qp.shift_index(nc)
        self.state = np.zeros(self.m, dtype=np.int8)
        self._c = np.zeros(nc)
        self._guesses: tuple[np.ndarray, ...] = ()
        self._start: np.ndarray | None = None

    def _soft_bounds(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """h (soft rows,) with violation ``v = G c - h``."""
        return np.where(self.sign > 0, hi[self.soft], -lo[self.soft])

    def remember(self, z: np.ndarray, lo: np.ndarray, hi: np.ndarray, y: np.ndarray | None = None) -> None:
        """Record the states of the rows at the solution `z` (n,) from a QP solver, for the row
        bounds `lo`, `hi` (m,), shifted by one step: the next guess. With its row duals `y`
        (m,), a row counts as active only where its dual is nonzero (a row on a bound with a
        zero multiplier may be dependent on the others)."""
        c = z[:self.nc]
        state = np.zeros(self.m, dtype=np.int8)
        r = self.A_hard @ c
        state[self.hard] = np.where(r <= lo[self.hard] + ON_BOUND, LOWER,
                                    np.where(r >= hi[self.hard] - ON_BOUND, UPPER, FREE))
        v = self.G @ c - self._soft_bounds(lo, hi)
        state[self.soft] = np.where(v > ON_BOUND, OVER, np.where(v >= -ON_BOUND, ON, FREE))
        if y is not None:
            state[np.abs(y) <= DUAL_TOL * (1.0 + np.abs(y).max())] = FREE
            state[self.soft] = np.where(v > ON_BOUND, OVER, state[self.soft])
        self._guesses, self._start = (state[self._shift],), c[self._shift_c]

    def keep(self) -> None:
        """Record the latest accepted `solve` (states and inputs), shifted by one step; its
        states unshifted are the second guess (at a steady state on a limit the QP repeats,
        and of the many sets of rows that certify its degenerate optimum, the previous one)."""
        self._guesses = (self.state[self._shift], self.state.copy())
        self._start = self._c[self._shift_c]

    def forget(self) -> None:
        """No guess for the next step."""
        self._guesses: tuple[np.ndarray, ...] = ()
        self._start = None

    def solve(self, q: np.ndarray, lo: np.ndarray, hi: np.ndarray, hold: Callable[[], np.ndarray]
              ) -> tuple[np.ndarray, np.ndarray | None] | None:
        """The optimum z (n,) and row duals y (m,) (OSQP's sign; None: all zero) for `q` (n,)
        and the row bounds `lo`, `hi` (m,), or None when no KKT point is found.

        First the unconstrained minimiser; then the equality-constrained optimum of the
        remembered states; then the primal active-set method, from the shifted previous
        inputs or, where they break a hard row, from `hold()` (nc,): inputs that meet every
        hard row (the previous command held). Only a point meeting every KKT condition is
        returned.
        """
        nc = self.nc
        qc = q[:nc]
        lh, uh, h = lo[self.hard], hi[self.hard], self._soft_bounds(lo, hi)
        c = -(self.P_inv @ qc)
        r, v = self.A_hard @ c, self.G @ c - h
        free_h, free_s = np.zeros(self.A_hard.shape[0], np.int8), np.zeros(self.G.shape[0], np.int8)
        if (r >= lh - KKT_TOL).all() and (r <= uh + KKT_TOL).all() and (v <= KKT_TOL).all():
            self.state[:] = FREE
            self._c = c
            return np.concatenate([c, np.zeros(q.size - nc)]), None
        w, sigma = q[nc + self._slack], self._sigma
        dual_tol = DUAL_TOL * (1.0 + np.abs(q).max())
        hard, soft = free_h, free_s
        for guess in self._guesses or (np.zeros(self.m, np.int8),):
            found = self._primal_dual(guess, q, qc, lh, uh, h, w, sigma, dual_tol)
            if found is not None:
                return found
        if self._guesses:
            hard, soft = self._guesses[0][self.hard].copy(), self._guesses[0][self.soft].copy()
        c = self._start
        if c is None or not self._primal_ok(free_h, np.full(free_s.size, -1, np.int8), self.A_hard @ c, v, lh, uh):
            c = hold()
        r, v = self.A_hard @ c, self.G @ c - h
        if not self._primal_ok(free_h, np.full(free_s.size, -1, np.int8), r, v, lh, uh):
            return None
        at_bound = np.where(hard == UPPER, np.abs(r - uh), np.abs(r - lh)) <= KKT_TOL
        hard = np.where((hard != FREE) & at_bound, hard, FREE).astype(np.int8)
        soft = np.where((soft == ON) & (np.abs(v) <= KKT_TOL), ON, np.where(v > KKT_TOL, OVER, FREE)).astype(np.int8)
        nh = self.A_hard.shape[0]
        for _ in range(ROUNDS if self.G.shape[0] else HARD_ROUNDS):
            found = self._kkt(qc, hard, soft, lh, uh, h, w, sigma)
            if found is None:
                return None
            target, lam, mu = found
            d = target - c
            dr, dv = self.A_hard @ d, self.G @ d
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.concatenate([
                    np.where(hard != FREE, np.inf, np.where(dr > 0, (uh - r) / dr, np.where(dr < 0, (lh - r) / dr, np.inf))),
                    np.where(((soft == FREE) & (dv > 0)) | ((soft == OVER) & (dv < 0)), -v / dv, np.inf)])
            block = int(np.argmin(ratio))
            if ratio[block] < 1.0:
                alpha = max(ratio[block], 0.0)
                c = c + alpha * d
                r, v = r + alpha * dr, v + alpha * dv
                if block < nh:
                    hard[block] = UPPER if dr[block] > 0 else LOWER
                else:
                    soft[block - nh] = ON
                continue
            c, r, v = target, self.A_hard @ target, self.G @ target - h
            wrong = self._wrong(hard, soft, lam, mu, w, dual_tol)
            worst = int(np.argmax(wrong))
            if wrong[worst] <= 0.0:
                return self._accept(q, c, hard, soft, lam, mu, v)
            if worst < nh:
                hard[worst] = FREE
            else:
                soft[worst - nh] = FREE if mu[worst - nh] < 0 else OVER
        return None

    def _primal_dual(self, guess, q, qc, lh, uh, h, w, sigma, dual_tol):
        """Up to :data:`PD_ROUNDS` primal-dual updates from the states `guess` (m,): every row
        out of place changes at once (violated rows enter, wrong multipliers leave). The
        optimum (z, y) at a KKT point, else None."""
        hard, soft = guess[self.hard].copy(), guess[self.soft].copy()
        for _ in range(PD_ROUNDS):
            found = self._kkt(qc, hard, soft, lh, uh, h, w, sigma)
            if found is None:
                return None
            c, lam, mu = found
            r, v = self.A_hard @ c, self.G @ c - h
            wrong = self._wrong(hard, soft, lam, mu, w, dual_tol) > 0.0
            if not wrong.any() and self._primal_ok(hard, soft, r, v, lh, uh):
                return self._accept(q, c, hard, soft, lam, mu, v)
            nh = hard.size
            new_h, new_s = hard.copy(), soft.copy()
            new_h[wrong[:nh]] = FREE
            new_s[wrong[nh:]] = np.where(mu[wrong[nh:]] < 0, FREE, OVER)
            new_s[(soft == OVER) & (v < -KKT_TOL)] = ON
            new_h[(hard == FREE) & (r > uh + KKT_TOL)] = UPPER
            new_h[(hard == FREE) & (r < lh - KKT_TOL)] = LOWER
            new_s[(soft == FREE) & (v > KKT_TOL)] = ON
            hard, soft = new_h, new_s
        return None

    @staticmethod
    def _primal_ok(hard, soft, r, v, lh, uh) -> bool:
        """Rows consistent with their states: hard rows within bounds (at them where active),
        free soft rows not violated, on rows at their bound, over rows violated; soft state -1:
        no check."""
        ok = (r >= lh - KKT_TOL).all() and (r <= uh + KKT_TOL).all()
        ok = ok and (np.abs(r - uh)[hard == UPPER] <= KKT_TOL).all() and (np.abs(r - lh)[hard == LOWER] <= KKT_TOL).all()
        return bool(ok and (v[soft == FREE] <= KKT_TOL).all() and (np.abs(v[soft == ON]) <= KKT_TOL).all()
                    and (v[soft == OVER] >= -KKT_TOL).all())

    def _wrong(self, hard, soft, lam, mu, w, tol) -> np.ndarray:
        """How wrong each row's multiplier is for its state (hard rows, then soft rows), scaled
        by the row's norm; <= 0 where right."""
        on = soft == ON
        score = np.concatenate([
            np.where(hard == UPPER, -lam, 0.0) + np.where(hard == LOWER, lam, 0.0),
            np.where(on, np.maximum(-mu, mu - w), 0.0)]) * self._norm
        return score - tol * self._norm

    def _kkt(self, qc, hard, soft, lh, uh, h, w, sigma):
        """Solve the equality-constrained QP of the states: c, hard-row and soft-row multipliers
        (zero where free; ``w + σ v`` where over), or None if its KKT matrix is singular."""
        ia, io, iv = np.nonzero(hard)[0], np.nonzero(soft == ON)[0], np.nonzero(soft == OVER)[0]
        H, g = self.P, qc
        if iv.size:
            Gv = self.G[iv]
            sv = sigma[iv]
            H = H + Gv.T @ (sv[:, None] * Gv)
            g = g + Gv.T @ (w[iv] - sv * h[iv])
        E = np.vstack([self.A_hard[ia], self.G[io]])
        k = E.shape[0]
        K = np.zeros((self.nc + k, self.nc + k))
        K[:self.nc, :self.nc] = H
        K[:self.nc, self.nc:] = E.T
        K[self.nc:, :self.nc] = E
        K[self.nc:, self.nc:] -= REGULARISE * np.eye(k)
        rhs = np.concatenate([-g, np.where(hard[ia] > 0, uh[ia], lh[ia]), h[io]])
        try:
            sol = np.linalg.solve(K, rhs)
        except np.linalg.LinAlgError:
            return None
        if not np.all(np.isfinite(sol)):
            return None
        c = sol[:self.nc]
        lam_h = np.zeros(hard.size)
        lam_h[ia] = sol[self.nc:self.nc + ia.size]
        mu = np.zeros(soft.size)
        mu[io] = sol[self.nc + ia.size:]
        if iv.size:
            mu[iv] = w[iv] + sigma[iv] * (self.G[iv] @ c - h[iv])
        return c, lam_h, mu

    def _accept(self, q, c, hard, soft, lam_h, mu, v):
        """z = [c, s] and the row duals y (m,) of the KKT point; its states and c for `keep`."""
        n_slack = q.size - self.nc
        s = np.zeros(n_slack)
        over = soft == OVER
        s[self._slack[over]] = v[over]
        y = np.zeros(self.m)
        y[self.hard] = lam_h
        y[self.soft] = self.sign * mu
        total = np.zeros(n_slack)
        np.add.at(total, self._slack, mu)
        sigma_s = np.zeros(n_slack)
        sigma_s[self._slack] = self._sigma
        y[self._bound_rows] = (total - q[self.nc:] - sigma_s * s)[self._bound_slack]
        self.state[self.hard] = hard
        self.state[self.soft] = soft
        self._c = c
        return np.concatenate([c, s]), y


def _index(rows: np.ndarray) -> np.ndarray | slice:
    """`rows` (increasing indices) as a slice when they are contiguous: a view, not a copy."""
    if rows.size and rows[-1] - rows[0] == rows.size - 1:
        return slice(int(rows[0]), int(rows[-1]) + 1)
    return rows
