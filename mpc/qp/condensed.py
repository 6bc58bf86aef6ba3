"""The condensed MPC quadratic program, built once; only its vectors depend on the step's data.

Decision ``z = [c_0 … c_{N-1}, s]``: one input coordinate per predicted step (or, with move
blocking, per block of steps: ``mpc.qp.blocking``) and, with soft limits, one slack (m) per
limited quantity and step. The QP is

    minimise   ½ z' P z + q' z      subject to   l <= A z <= u

with ``q = Qp p + q0``, ``l = l0 + Lp p``, ``u = u0 + Up p`` and the input plan
``[u_0 … u_{N-1}] = out_z z + out_p p``, all affine in the step's data

    p = [x (4), r_0 … r_N (N + 1), u_prev, d]

(state, load-cart targets, previous command, estimated input disturbance). The states are
eliminated (condensed: ``x_k = Φ_k x + Γ_k v``, v the net inputs ``u + d``). With a gain K
(``prestabilise``), the inputs are ``v_k = -K (x_k - x_ref,k) + c_k``: for the LQR gain and the
DARE terminal weight, P on c is ``2 (R + Bd' P_dare Bd) I``, perfectly conditioned, and c = 0
is the unconstrained optimum (the LQR); without, ``c = v`` and P = ``2 (Γ' Q̄ Γ + R I)``
(condition number ~5e3 for the default weights). Same problem, same optimum: only the
coordinates differ, which is what ADMM's iteration count depends on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfjc_opt.rig.limits import Limits
from mpc.control.model import NX
from mpc.control.weights import RIGID_REFERENCE
from mpc.errors import WeightError
from mpc.qp.blocking import block_starts, blocking_matrix, shifted_blocks

#: Quadratic weight on each slack relative to its L1 weight (1/m): the penalty on a violation
#: s is ``soft_weight (s + SOFT_QUADRATIC s²)``. Its gradient is zero at s = 0, so the penalty
#: stays exact (a satisfiable limit is met exactly), while the curvature conditions the QP:
#: with a pure L1 penalty OSQP hit max_iter on most steps with an active deflection limit
#: (the near-parallel condensed rows make the duals ill-conditioned); with 1000 it converged
#: on every step of the same run (and DAQP too; at 1e4 DAQP failed).
SOFT_QUADRATIC = 1e3


def parameter_size(N: int) -> int:
    """Length of ``p = [x (4), r_0 … r_N, u_prev, d]``."""
    return NX + N + 3


@dataclass(frozen=True)
class CondensedQP:
    """The QP data; see the module docstring.

    Attributes
    ----------
    P : (n, n)   q0 : (n,)   Qp : (n, np)
    A : (m, n)   l0, u0 : (m,)   Lp, Up : (m, np)
    out_z : (N, n)   out_p : (N, np)   the input plan ``u = out_z z + out_p p`` (V)
    N : horizon; n_slack : number of slacks; np = 4 + N + 3.
    blocks : the input blocks' lengths (samples), None for one input per step.
    row_groups : the number of rows of each group of rows, in order (N, or the number of
        blocks for the input's box and rate rows).
    """

    P: np.ndarray
    q0: np.ndarray
    Qp: np.ndarray
    A: np.ndarray
    l0: np.ndarray
    u0: np.ndarray
    Lp: np.ndarray
    Up: np.ndarray
    out_z: np.ndarray
    out_p: np.ndarray
    N: int
    n_slack: int
    blocks: tuple[int, ...] | None = None
    row_groups: tuple[int, ...] = ()

    @property
    def n(self) -> int:
        """Number of decision variables."""
        return self.P.shape[0]

    def parameters(self, x: np.ndarray, r: np.ndarray | float, u_prev: float = 0.0, d: float = 0.0) -> np.ndarray:
        """``p`` (np,) for state x (4,), targets r (scalar or (N + 1,)), u_prev and d (V)."""
        return np.concatenate([x, np.broadcast_to(np.asarray(r, dtype=float), (self.N + 1,)), [u_prev, d]])

    def shift_index(self, length: int) -> np.ndarray:
        """Indices (length,) that shift a vector of z or of the rows by one step.

        Both are stacked in groups of N entries indexed by the step k (inputs, slacks of
        each limit; each row group), so ``v[index]`` moves every group one step earlier and
        repeats its last entry: the warm start for the next sample. With move blocking the
        inputs and their box and rate rows are one per block: such a group takes, for each
        block, the entry of the block that holds the sample after its start
        (:func:`mpc.qp.blocking.shifted_blocks`).
        """
        k = np.minimum(np.arange(self.N) + 1, self.N - 1)

        def by_step(size: int) -> np.ndarray:
            return (np.arange(size // self.N)[:, None] * self.N + k[None, :]).reshape(-1)

        if self.blocks is None:
            return by_step(length)
        nb = len(self.blocks)
        groups = self.row_groups if length == self.A.shape[0] else (nb, self.n_slack)
        offsets = np.concatenate([[0], np.cumsum(groups)[:-1]]).astype(int)
        return np.concatenate([o + (shifted_blocks(self.blocks) if g == nb else by_step(g))
                               for o, g in zip(offsets, groups)])


def unit_rows(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which rows of `A` (m, n) bound one variable (a single entry, equal to 1), boolean (m,),
    and each row's first nonzero column (m,), that variable where the row is one."""
    nonzero = A != 0.0
    return (nonzero.sum(axis=1) == 1) & (A.sum(axis=1) == 1.0), np.argmax(nonzero, axis=1)


def scalar_r(M: np.ndarray) -> np.ndarray:
    """The p-map `M` (rows, 4 + N + 3) with its N + 1 target columns summed: (rows, 7), the map of
    ``p_s = [x (4), r, u_prev, d]`` for a constant target r."""
    return np.hstack([M[:, :NX], M[:, NX:-2].sum(axis=1, keepdims=True), M[:, -2:]])


def prediction_matrices(Ad: np.ndarray, Bd: np.ndarray, N: int) -> tuple[np.ndarray, np.ndarray]:
    """``Φ`` (4N, 4) and ``Γ`` (4N, N) with ``[x_1; …; x_N] = Φ x_0 + Γ [u_0; …; u_{N-1}]``
    for the discrete model `Ad` (4, 4), `Bd` (4, 1) over `N` steps."""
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
             N: int, limits: Limits, soft_weight: float = 1e4, prestabilise: np.ndarray | None = None,
             reference: tuple[np.ndarray, float] = (RIGID_REFERENCE, 0.0),
             blocks: tuple[int, ...] | None = None) -> CondensedQP:
    """The condensed QP of the MPC problem (the module docstring states it).

    The cost is ``sum_{k=0}^{N-1} e_k' Q e_k + R (v_k - v_ref r_k)² + e_N' P_term e_N`` with
    ``e_k = x_k - x_ref r_k`` (``x_ref = [1, 1, 0, 0]``, ``v_ref = 0`` by default: the load-cart
    target), times 2 (OSQP's ½ convention), plus the slack penalty.

    Parameters
    ----------
    Ad, Bd : (4, 4), (4, 1)
        Exact ZOH model.
    Q : (4, 4)
        State weight (PSD); R : voltage weight (1/V², > 0).
    P_term : (4, 4)
        Terminal weight (the DARE solution for the default problem).
    N : int
        Horizon (samples).
    limits : Limits
        Voltage and rate limits (hard); position and deflection limits (soft) and any state
        limits (:meth:`Limits.state_limits`, hard or soft), on the predicted states x_1 … x_N.
    soft_weight : float
        Exact L1 penalty on a soft-limit violation (cost per metre per step), plus the
        conditioning term of :data:`SOFT_QUADRATIC`.
    prestabilise : (1, 4) or None
        A gain K for the coordinates ``v_k = -K (x_k - x_ref,k) + c_k``; None: c = v.
    reference : ((4,), float)
        The equilibrium per unit target, ``(x_ref, v_ref)``: state and net input (see
        :func:`mpc.control.model.reference_equilibrium`).
    blocks : tuple of int, or None
        Move blocking: the lengths (samples, summing to N) of the blocks over which the input
        is held (``v = T c``, ``mpc.qp.blocking``), one box row per block and, with a rate
        limit, one rate row per block (from the previous block, the first from u_prev); None:
        one input per step. Not with `prestabilise`.

    Returns
    -------
    CondensedQP
    """
    npar = parameter_size(N)
    ix, iu, idist = slice(0, NX), NX + N + 1, NX + N + 2
    Phi, Gamma = prediction_matrices(Ad, Bd, N)
    Qbar = np.kron(np.eye(N), Q)
    Qbar[-NX:, -NX:] = P_term
    GtQ = Gamma.T @ Qbar
    x_ref, v_ref = reference
    unit_ref = np.asarray(x_ref, dtype=float).reshape(NX, 1)
    # Cost over v: ½ v' H v + v' (Qv p).
    H = 2.0 * (GtQ @ Gamma + R * np.eye(N))
    Qv = np.zeros((N, npar))
    Qv[:, ix] = 2.0 * GtQ @ Phi
    Qv[:, NX + 1:NX + N + 1] = -2.0 * GtQ @ np.kron(np.eye(N), unit_ref)      # r_1 … r_N
    if v_ref != 0.0:
        Qv[:, NX:NX + N] -= 2.0 * R * v_ref * np.eye(N)                        # r_0 … r_{N-1}

    # v = T c + Tp p; E picks each input coordinate's first step out of v.
    nb = N if blocks is None else len(blocks)
    if blocks is not None and prestabilise is not None:
        raise WeightError("move blocking holds the inputs constant over each block; it does not combine with "
                          "prestabilise (whose coordinates are not the inputs)")
    if prestabilise is None:
        T, Tp = (np.eye(N), np.zeros((N, npar))) if blocks is None else (blocking_matrix(blocks), np.zeros((N, npar)))
    else:
        Kbig = np.kron(np.eye(N), prestabilise.reshape(1, NX))
        PhiA = np.vstack([np.eye(NX), Phi[:-NX]])                          # x_0 … x_{N-1}
        GamA = np.vstack([np.zeros((NX, N)), Gamma[:-NX]])
        T = np.linalg.inv(np.eye(N) + Kbig @ GamA)
        Tp = np.zeros((N, npar))
        Tp[:, ix] = -T @ Kbig @ PhiA
        Tp[:, NX:NX + N] = T @ (Kbig @ np.kron(np.eye(N), unit_ref) + v_ref * np.eye(N))   # r_0 … r_{N-1}

    # Rows over [v, s] with bounds l0 + Lv p, u0 + Uv p, then mapped to z = [c, s].
    states = limits.state_limits()
    soft = [s for s in states if s.soft]
    n_slack = N * len(soft)
    n = nb + n_slack
    E = np.eye(N) if blocks is None else np.eye(N)[block_starts(blocks)]
    Av, Sv, l0, u0, Lv, Uv = [], [], [], [], [], []

    def add(v_rows, s_rows, lo, hi, lo_p, hi_p):
        Av.append(v_rows), Sv.append(s_rows), l0.append(lo), u0.append(hi), Lv.append(lo_p), Uv.append(hi_p)

    zeros_p = np.zeros((N, npar))
    box_p = np.zeros((nb, npar))
    box_p[:, idist] = 1.0                                                  # |v_k - d| <= u_max
    add(E, np.zeros((nb, n_slack)), np.full(nb, -limits.u_max), np.full(nb, limits.u_max), box_p, box_p)
    if n_slack:
        add(np.zeros((n_slack, N)), np.eye(n_slack), np.zeros(n_slack), np.full(n_slack, np.inf),
            np.zeros((n_slack, npar)), np.zeros((n_slack, npar)))
    if limits.du_max is not None:                       # |v_k - v_{k-1}| <= du_max, v_{-1} = u_prev + d
        D = np.eye(nb) - np.eye(nb, k=-1)                # between blocks with blocking
        rate_p = np.zeros((nb, npar))
        rate_p[0, iu] = rate_p[0, idist] = 1.0
        add(D if blocks is None else D @ E, np.zeros((nb, n_slack)), np.full(nb, -limits.du_max),
            np.full(nb, limits.du_max), rate_p, rate_p)
    for limit in [s for s in states if not s.soft]:     # min <= c' x_k <= max, k = 1..N
        Cg = np.kron(np.eye(N), limit.row.reshape(1, NX))
        state_p = zeros_p.copy()
        state_p[:, ix] = -Cg @ Phi
        add(Cg @ Gamma, np.zeros((N, n_slack)), np.full(N, limit.min), np.full(N, limit.max), state_p, state_p)
    for j, limit in enumerate(soft):                   # min - s_jk <= c' x_k <= max + s_jk, k = 1..N
        Cg = np.kron(np.eye(N), limit.row.reshape(1, NX))
        Is = np.zeros((N, n_slack))
        Is[:, N * j:N * (j + 1)] = np.eye(N)
        soft_p = zeros_p.copy()
        soft_p[:, ix] = -Cg @ Phi
        add(Cg @ Gamma, -Is, np.full(N, -np.inf), np.full(N, limit.max), zeros_p, soft_p)
        add(Cg @ Gamma, Is, np.full(N, limit.min), np.full(N, np.inf), soft_p, zeros_p)
    Av_all = np.vstack(Av)
    shift_p = Av_all @ Tp                                  # rows' dependence on p through v
    A = np.hstack([Av_all @ T, np.vstack(Sv)])

    P = np.zeros((n, n))
    P[:nb, :nb] = T.T @ H @ T
    P[nb:, nb:] = 2.0 * SOFT_QUADRATIC * soft_weight * np.eye(n_slack)
    Qp = np.zeros((n, npar))
    Qp[:nb] = T.T @ (H @ Tp + Qv)
    out_z = np.hstack([T, np.zeros((N, n_slack))])
    out_p = Tp.copy()
    out_p[:, idist] -= 1.0                                                 # u_k = v_k - d
    A[np.abs(A) < 1e-14 * np.max(np.abs(A))] = 0.0                         # exact zeros: sparse A
    return CondensedQP(
        P=0.5 * (P + P.T), q0=np.concatenate([np.zeros(nb), np.full(n_slack, soft_weight)]),
        Qp=Qp, A=A, l0=np.concatenate(l0), u0=np.concatenate(u0),
        Lp=np.vstack(Lv) - shift_p, Up=np.vstack(Uv) - shift_p, out_z=out_z, out_p=out_p,
        N=N, n_slack=n_slack, blocks=blocks, row_groups=tuple(len(lo) for lo in l0))
