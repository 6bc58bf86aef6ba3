"""The condensed MPC quadratic program, built once; only its vectors depend on the step's data.

Decision ``z = [v_0 … v_{N-1}, s]``: the inputs over the horizon (V) and, with soft limits, one
slack (m) per limited quantity and predicted step. ``v = u + d`` is the net input, where `d` is
the estimated input disturbance (V, 0 without one); with ``d = 0`` it is the voltage itself. The
QP is

    minimise   ½ z' P z + q' z      subject to   l <= A z <= u

with ``q = Qx x + Qr r_{1..N} + q0`` and ``l = l0 + Lt θ``, ``u = u0 + Ut θ`` affine in
``θ = [x (4), u_prev, d]``. Eliminating the states (``x_k = Φ_k x + Γ_k v``) gives a dense
P (n, n), n = N + slacks, instead of the sparse form's 5N variables and 4N equality rows: at
N = 50 OSQP factors a ~100-row KKT system instead of ~450, and it avoids the equality rows
that are ill-conditioned for ADMM at small Ts (see `mpc.controller`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpc.model import NX

__all__ = ["Limits", "CondensedQP", "build_qp", "prediction_matrices", "THETA_SIZE"]

#: Size of ``θ = [xc, x2, dxc, dx2, u_prev, d]``.
THETA_SIZE = NX + 2
#: Quadratic weight on each slack relative to its L1 weight (1/m): the penalty on a violation
#: s is ``soft_weight (s + SOFT_QUADRATIC s²)``. Its gradient is zero at s = 0, so the penalty
#: stays exact (a satisfiable limit is met exactly), while the curvature conditions the QP:
#: with a pure L1 penalty OSQP hit max_iter on most steps with an active deflection limit
#: (the near-parallel condensed rows make the duals ill-conditioned); with 1000 it converged
#: on every step of the same run (and DAQP too; at 1e4 DAQP failed).
SOFT_QUADRATIC = 1e3


@dataclass(frozen=True)
class Limits:
    """Constraints of the MPC problem.

    Attributes
    ----------
    u_max : voltage limit (V), hard: ``|u_k| <= u_max``.
    du_max : input-rate limit per sample (V), hard: ``|u_k - u_{k-1}| <= du_max``; None = off.
    x_max : soft limit on both cart positions (m), ``|xc_k|, |x2_k| <= x_max``; None = off.
    deflection_max : soft limit on the spring deflection (m), ``|xc_k - x2_k|``; None = off.
    soft_weight : exact L1 penalty on a soft-limit violation (cost per metre per step), plus
        the conditioning term of :data:`SOFT_QUADRATIC`.
    """

    u_max: float
    du_max: float | None = None
    x_max: float | None = None
    deflection_max: float | None = None
    soft_weight: float = 1e4

    def soft_rows(self) -> list[tuple[np.ndarray, float]]:
        """The softly limited quantities as ``(c (4,), bound)``: ``|c' x_k| <= bound``."""
        rows = []
        if self.x_max is not None:
            rows += [(np.array([1.0, 0.0, 0.0, 0.0]), self.x_max), (np.array([0.0, 1.0, 0.0, 0.0]), self.x_max)]
        if self.deflection_max is not None:
            rows.append((np.array([1.0, -1.0, 0.0, 0.0]), self.deflection_max))
        return rows


@dataclass(frozen=True)
class CondensedQP:
    """The QP data; see the module docstring. `A`'s first `n` rows are the identity (bounds on z).

    Attributes
    ----------
    P : (n, n)   q0 : (n,)   Qx : (n, 4)   Qr : (n, N)   qr1 : (n,) = Qr summed over columns
    A : (m, n)   l0, u0 : (m,)   Lt, Ut : (m, 6)
    N : horizon (number of inputs); n_slack : number of slacks.
    bounds_vary : whether l or u depend on x or u_prev (else they change only with d).
    """

    P: np.ndarray
    q0: np.ndarray
    Qx: np.ndarray
    Qr: np.ndarray
    qr1: np.ndarray
    A: np.ndarray
    l0: np.ndarray
    u0: np.ndarray
    Lt: np.ndarray
    Ut: np.ndarray
    N: int
    n_slack: int
    bounds_vary: bool

    @property
    def n(self) -> int:
        """Number of decision variables."""
        return self.P.shape[0]

    def shift_index(self, length: int) -> np.ndarray:
        """Indices (length,) that shift a vector of z or of the rows by one step.

        Both are stacked in blocks of N entries indexed by the step k (inputs, slacks of
        each limit; each row group), so ``v[index]`` moves every block one step earlier and
        repeats its last entry: the warm start for the next sample.
        """
        k = np.minimum(np.arange(self.N) + 1, self.N - 1)
        return (np.arange(length // self.N)[:, None] * self.N + k[None, :]).reshape(-1)


def prediction_matrices(Ad: np.ndarray, Bd: np.ndarray, N: int) -> tuple[np.ndarray, np.ndarray]:
    """``Φ`` (4N, 4) and ``Γ`` (4N, N) with ``[x_1; …; x_N] = Φ x_0 + Γ [u_0; …; u_{N-1}]``."""
    Phi = np.zeros((NX * N, NX))
    Gamma = np.zeros((NX * N, N))
    Ak = np.eye(NX)
    AkB = [Bd.reshape(NX)]
    for k in range(N):
        Ak = Ad @ Ak
        Phi[NX * k:NX * (k + 1)] = Ak
        if k:
            AkB.append(Ad @ AkB[-1])
    for k in range(N):
        for j in range(k + 1):
            Gamma[NX * k:NX * (k + 1), j] = AkB[k - j]
    return Phi, Gamma


def build_qp(Ad: np.ndarray, Bd: np.ndarray, Q: np.ndarray, R: float, P_term: np.ndarray,
             N: int, limits: Limits) -> CondensedQP:
    """The condensed QP of the MPC problem (the module docstring states it).

    The cost is ``sum_{k=0}^{N-1} e_k' Q e_k + R v_k² + e_N' P_term e_N`` with
    ``e_k = x_k - [r_k, r_k, 0, 0]``, times 2 (OSQP's ½ convention), plus the slack penalty.
    """
    Phi, Gamma = prediction_matrices(Ad, Bd, N)
    Qbar = np.kron(np.eye(N), Q)
    Qbar[-NX:, -NX:] = P_term
    GtQ = Gamma.T @ Qbar
    S = np.kron(np.eye(N), np.array([[1.0], [1.0], [0.0], [0.0]]))     # r_{1..N} -> x_ref stacked
    soft = limits.soft_rows()
    n_slack = N * len(soft)
    n = N + n_slack
    P = np.zeros((n, n))
    P[:N, :N] = 2.0 * (GtQ @ Gamma + R * np.eye(N))
    P[N:, N:] = 2.0 * SOFT_QUADRATIC * limits.soft_weight * np.eye(n_slack)
    q0 = np.concatenate([np.zeros(N), np.full(n_slack, limits.soft_weight)])
    Qx = np.vstack([2.0 * GtQ @ Phi, np.zeros((n_slack, NX))])
    Qr = np.vstack([-2.0 * GtQ @ S, np.zeros((n_slack, N))])

    # Bounds on z: |v_k - d| <= u_max, s >= 0.
    rows = [np.eye(n)]
    l0 = [np.concatenate([np.full(N, -limits.u_max), np.zeros(n_slack)])]
    u0 = [np.concatenate([np.full(N, limits.u_max), np.full(n_slack, np.inf)])]
    Lt = [np.zeros((n, THETA_SIZE))]
    Lt[0][:N, NX + 1] = 1.0
    Ut = [Lt[0].copy()]
    if limits.du_max is not None:                       # |v_k - v_{k-1}| <= du_max, v_{-1} = u_prev + d
        D = np.zeros((N, n))
        D[np.arange(N), np.arange(N)] = 1.0
        D[np.arange(1, N), np.arange(N - 1)] = -1.0
        rows.append(D)
        l0.append(np.full(N, -limits.du_max))
        u0.append(np.full(N, limits.du_max))
        T = np.zeros((N, THETA_SIZE))
        T[0, NX] = T[0, NX + 1] = 1.0
        Lt.append(T)
        Ut.append(T.copy())
    for j, (c, bound) in enumerate(soft):               # |c' x_k| <= bound + s_jk, k = 1..N
        Cg = np.kron(np.eye(N), c.reshape(1, NX))
        CG, CPhi = Cg @ Gamma, Cg @ Phi
        Is = np.zeros((N, n_slack))
        Is[:, N * j:N * (j + 1)] = np.eye(N)
        rows += [np.hstack([CG, -Is]), np.hstack([CG, Is])]
        l0 += [np.full(N, -np.inf), np.full(N, -bound)]
        u0 += [np.full(N, bound), np.full(N, np.inf)]
        T = np.zeros((N, THETA_SIZE))
        T[:, :NX] = -CPhi
        Lt += [np.zeros((N, THETA_SIZE)), T]
        Ut += [T, np.zeros((N, THETA_SIZE))]
    Lt_all, Ut_all = np.vstack(Lt), np.vstack(Ut)
    return CondensedQP(
        P=0.5 * (P + P.T), q0=q0, Qx=Qx, Qr=Qr, qr1=Qr.sum(axis=1), A=np.vstack(rows),
        l0=np.concatenate(l0), u0=np.concatenate(u0), Lt=Lt_all, Ut=Ut_all, N=N, n_slack=n_slack,
        bounds_vary=bool(np.any(Lt_all[:, :NX + 1]) or np.any(Ut_all[:, :NX + 1])))
