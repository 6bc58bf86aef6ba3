"""An independent reference for the MPC's first move: the MPC problem written out from its
definition (states predicted by plain recursion, inputs and slacks as the variables, every
limit as its own row) and solved by quadprog. It shares no code with `mpc.qp` but the
documented slack-conditioning constant."""

from __future__ import annotations

import numpy as np
import qpsolvers

from mpc import MPC
from mpc.qp.condensed import SOFT_QUADRATIC


def _targets(m: MPC, r, N: int) -> np.ndarray:
    r = np.atleast_1d(np.asarray(r, dtype=float))
    padded = np.concatenate([r, np.full(N + 1 - r.size, r[-1])])
    return np.clip(padded, -m.r_max, m.r_max)


def reference_plan(m: MPC, x, r=0.0, d: float = 0.0, u_prev: float = 0.0) -> np.ndarray:
    """The optimal input plan u_0 … u_{N-1} (V) of the MPC problem of `m` from state `x` (4,),
    targets `r` (scalar or trajectory, m), input disturbance `d` (V) and previous command
    `u_prev` (V): minimise ``Σ_k e_k' Q e_k + R (u_k + d)² + e_N' P e_N + Σ w (s + c s²)`` with
    ``e_k = x_k - [r_k, r_k, 0, 0]``, ``x_{k+1} = Ad x_k + Bd (u_k + d)``, subject to
    ``|u_k| <= u_max``, ``|u_k - u_{k-1}| <= du_max`` and ``|c' x_k| <= bound + s`` for the soft
    limits, k = 1 … N; with move blocking (``m.blocks``, the block lengths), also
    ``u_k = u_{k-1}`` for every k inside a block."""
    N, Ad, Bd = m.N, m.Ad, m.Bd[:, 0]
    lim = m.limits
    soft = lim.soft_rows()
    ns = N * len(soft)
    n = N + ns
    refs = _targets(m, r, N)
    # x_k = a_k + M_k z, z = [u, s], by recursion
    a, M = [np.asarray(x, dtype=float)], [np.zeros((4, n))]
    for k in range(N):
        e = np.zeros(n)
        e[k] = 1.0
        a.append(Ad @ a[-1] + Bd * d)
        M.append(Ad @ M[-1] + np.outer(Bd, e))
    H, g = np.zeros((n, n)), np.zeros(n)
    for k in range(1, N + 1):
        W = m.lqr.P if k == N else m.Q
        err = a[k] - np.array([refs[k], refs[k], 0.0, 0.0])
        H += 2.0 * M[k].T @ W @ M[k]
        g += 2.0 * M[k].T @ W @ err
    for k in range(N):
        H[k, k] += 2.0 * m.R
        g[k] += 2.0 * m.R * d
    w = m.soft_weight
    H[N:, N:] += 2.0 * w * SOFT_QUADRATIC * np.eye(ns)
    g[N:] += w
    G, h = [], []

    def row(coeffs: np.ndarray, bound: float) -> None:
        G.append(coeffs)
        h.append(bound)

    for k in range(N):
        e = np.zeros(n)
        e[k] = 1.0
        row(e, lim.u_max)
        row(-e, lim.u_max)
        if lim.du_max is not None:
            diff = e.copy()
            if k > 0:
                diff[k - 1] = -1.0
            prev = u_prev if k == 0 else 0.0
            row(diff, lim.du_max + prev)
            row(-diff, lim.du_max - prev)
    for j, (c, bound) in enumerate(soft):
        for k in range(1, N + 1):
            s = np.zeros(n)
            s[N + j * N + (k - 1)] = 1.0
            row(c @ M[k] - s, bound - c @ a[k])
            row(-c @ M[k] - s, bound + c @ a[k])
            row(-s, 0.0)
    starts = set(np.cumsum(m.blocks).tolist()) if getattr(m, "blocks", None) else set(range(N))
    held = [k for k in range(1, N) if k not in starts]          # the samples inside a block
    A_eq = np.zeros((len(held), n))
    for i, k in enumerate(held):
        A_eq[i, k], A_eq[i, k - 1] = 1.0, -1.0
    z = qpsolvers.solve_qp(0.5 * (H + H.T), g, np.array(G), np.array(h), A_eq if held else None,
                           np.zeros(len(held)) if held else None, solver="quadprog")
    if z is None:
        raise AssertionError("the reference QP was not solved")
    return z[:N]


def reference_move(m: MPC, x, r=0.0, d: float = 0.0, u_prev: float = 0.0) -> float:
    """The first move of :func:`reference_plan`."""
    return float(reference_plan(m, x, r, d, u_prev)[0])
