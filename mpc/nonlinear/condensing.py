"""The RTI's preparation as one CasADi Function: the model linearised along a trajectory and
condensed into the QP in the N inputs.

At stage points ``(x̄_k, ū_k)``, k = 0 … N-1, the sample map is linearised,
``x_{k+1} ≈ A_k x_k + B_k u_k + c_k`` with ``c_k = F(x̄_k, ū_k) - A_k x̄_k - B_k ū_k``, and the
states are eliminated: ``[x_1; …; x_N] = Φ x_0 + Γ U + γ``. With the stage weights
``W_k = Q`` (k < N), ``W_N = P`` and the input weight R, the QP's data are

    H = 2 (Γ' W Γ + R I)   (N, N)        H_x = 2 Γ' W Φ   (N, 4)
    q_γ = 2 Γ' W γ          (N,)          q_r = 2 Γ' W e    (N,),  e = [1, 1, 0, 0] per stage

computed by the O(N²) backward recursion ``P̃_k = W_k + A_k' P̃_{k+1} A_k`` (row i of H's
lower triangle is ``2 (P̃_{i+1} B_i)' Γ_{i+1}``), never the O(N³) product; and the soft rows
``C x_k`` (C (n_c, 4)), stage-major: ``A_s'`` (N, n_c N), ``S_x`` (n_c N, 4), ``S_γ`` (n_c N,);
and the row sums ``H 1`` and ``A_s 1`` (what an offset shift at the feedback moves: the
feedback's data are then O(N)). What the feedback needs after the solve is handed on as the
stages' ``A_k``, ``B_k``, ``c_k`` (24 N doubles, not Γ's 4 N²): the prediction
(:func:`prediction`) and a target trajectory's linear term (:func:`tracking`) are O(N)
recursions on them.

Every recursion is a small scalar (SX) per-stage function (:func:`condensing_steps`, none of a
size that grows with N) run by ``mapaccum`` / ``map``, and the stages are never sliced one by
one (the free response runs on transposes so that its result is already stacked; reversals
are permutation products; a stage's place in the horizon is a number, the unit vectors it
selects built inside the step), so the generated C is a few tight loops: it compiles in
seconds. Γ's columns and H's row entries are per-column functions, inlined into one
straight-line function per stage for the mapped Function (as fast as when they were written
per stage). Each step writes its results where the next one reads them, and no N x N
constant is made: the mapped Function's work array is about the outputs' size (N = 50 with
three soft rows per stage: 38 k doubles, against 81 k when the forward states were copied
and transposed; H and A_s column by column, u_j's effect run forward per column, needed the
stages' data repeated per column (108 k doubles, 1.25× slower); an MX graph of 4×4 products
ran 1.3× slower; straight-line SX code of the whole horizon ran slightly faster but took
minutes of compilation). The C export runs the per-stage functions in its own loops, stage by
stage and column by column, each result written where it is read: the same operations in the
same order, so its results equal the mapped Function's bit for bit, with a work array of one
stage's (197 doubles, the linearisation's) and the recursions' O(N) values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfjc_opt.lazy import lazy_import
from mpc.control.model import NX
from mpc.nonlinear.sample_model import SampleModel, stage_linearisation

ca = lazy_import("casadi")

#: The outputs of :func:`condensing`, in order.
CONDENSED_OUTPUTS = ("H", "Hx", "qg", "qr", "AsT", "Sx", "Sg", "A", "B", "c", "Hsum", "Assum")


@dataclass(frozen=True)
class CondensingSteps:
    """The per-stage functions of :func:`condensing` (scalar SX but `stage`), none of a size
    that grows with N: what its mapped Function runs over the horizon (and over Γ_k's columns),
    and what the C export runs stage by stage in its own loops.

    Attributes
    ----------
    stage : ``(x̄_k (4), ū_k, pe) -> (A_k (4, 4), B_k (4), c_k (4))``.
    gamma : ``(g_j (4), A_k, B_k, j, k) -> A_k g_j + [j = k] B_k``: column j of Γ_{k+1} (4, N)
        from Γ_k's, the effect of u_j on x_{k+1}.
    free : ``(Φ_k' (4, 4), γ_k' (1, 4), A_k, c_k) -> (Φ_{k+1}', γ_{k+1}')``, the free response.
    terminal : ``γ_N (4) -> S_N (24)``: ``S = [vec P̃; p̃; ẽ]`` of x_N.
    backward : ``(S_{k+1} (24), A_k, γ_k) -> S_k``.
    row : ``(P̃_{i+1}, p̃_{i+1}, ẽ_{i+1}, B_i, Φ_{i+1}', γ_{i+1}') -> (g = P̃_{i+1} B_i (4), Hx's
        row i (4), qg_i, qr_i[, S_x' (4, n_c), S_γ (n_c)])``: stage i's rows but Γ's part.
    element : ``(g_j (Γ_{i+1}'s column j), g, j, i) -> (H's entry (j, i) up to the diagonal[,
        A_s' row j of stage i (n_c)])``.
    """

    stage: ca.Function
    gamma: ca.Function
    free: ca.Function
    terminal: ca.Function
    backward: ca.Function
    row: ca.Function
    element: ca.Function


def condensing_steps(model: SampleModel, N: int, Q: np.ndarray, P: np.ndarray, R: float,
                     C: np.ndarray) -> CondensingSteps:
    """The per-stage functions of :func:`condensing` (the same arguments)."""
    nc = C.shape[0]
    L = stage_linearisation(model)
    x, u, p = ca.MX.sym("x", NX), ca.MX.sym("u"), ca.MX.sym("pe", model.pe.size)
    Fx, Ax, Bx = L(x, u, p)
    stage = ca.Function(f"cstage{N}", [x, u, p], [Ax, Bx, Fx - ca.mtimes(Ax, x) - Bx * u])   # A_k, B_k, c_k
    # Forward: Γ_k (4, N) column by column, its column j the effect of u_j on x_k
    # (Γ_{k+1} = A_k Γ_k + B_k e_k', e_k the unit vector of stage k: its index k a number, no
    # N x N identity as data); transposed for the free response, so that its stacked results
    # need no re-arranging: Φ_k' (4, 4), γ_k' (1, 4).
    g1, PhT1, gmT1 = ca.SX.sym("g", NX), ca.SX.sym("PhT", NX, NX), ca.SX.sym("gmT", 1, NX)
    A1, B1, c1, j1, k1 = ca.SX.sym("A", NX, NX), ca.SX.sym("B", NX), ca.SX.sym("c", NX), ca.SX.sym("j"), ca.SX.sym("k")
    e1 = j1 == k1
    gamma = ca.Function(f"cgamma{N}", [g1, A1, B1, j1, k1], [ca.mtimes(A1, g1) + e1 * B1])
    free = ca.Function(f"cfree{N}", [PhT1, gmT1, A1, c1], [ca.mtimes(PhT1, A1.T), ca.mtimes(gmT1, A1.T) + c1.T])
    # Backward: (P̃, p̃, ẽ) of x_k from those of x_{k+1}, with A_k and γ_k.
    Pt1, pt1, et1, gam1 = ca.SX.sym("Pt", NX, NX), ca.SX.sym("pt", NX), ca.SX.sym("et", NX), ca.SX.sym("gam", NX)
    Qd, Pd, eref = ca.DM(Q), ca.DM(P), ca.DM([1.0, 1.0, 0.0, 0.0])
    terminal = ca.Function(f"cterm{N}", [gam1], [ca.vertcat(ca.vec(Pd), ca.mtimes(Pd, gam1), ca.mtimes(Pd, eref))])
    backward = ca.Function(f"cback{N}", [ca.vertcat(ca.vec(Pt1), pt1, et1), A1, gam1],
                           [ca.vertcat(ca.vec(Qd + ca.mtimes([A1.T, Pt1, A1])), ca.mtimes(Qd, gam1) + ca.mtimes(A1.T, pt1),
                                       ca.mtimes(Qd, eref) + ca.mtimes(A1.T, et1))])
    # Rows: stage i's input u_i against x_{i+1}: H's row i entry by entry (its diagonal entry
    # d = (h_ii + 2R) / 2: H is that matrix plus its transpose), Hx's row, qg_i, qr_i, the soft rows.
    gi = ca.mtimes(Pt1, B1)
    row_out = [gi, 2.0 * ca.mtimes(PhT1, gi), 2.0 * ca.mtimes(B1.T, pt1), 2.0 * ca.mtimes(B1.T, et1)]
    gs = ca.SX.sym("gi", NX)
    h = 2.0 * ca.mtimes(g1.T, gs)
    element_out = [ca.if_else(e1, 0.5 * (h + 2.0 * R), h)]
    if nc:
        Cd = ca.DM(C)
        row_out += [ca.mtimes(PhT1, Cd.T), ca.mtimes(Cd, gmT1.T)]
        element_out.append(ca.mtimes(Cd, g1))
    row = ca.Function(f"crow{N}", [Pt1, pt1, et1, B1, PhT1, gmT1], [ca.densify(o) for o in row_out])
    element = ca.Function(f"celem{N}", [g1, gs, j1, k1], [ca.densify(o) for o in element_out])
    return CondensingSteps(stage, gamma, free, terminal, backward, row, element)


def condensing(model: SampleModel, N: int, Q: np.ndarray, P: np.ndarray, R: float, C: np.ndarray,
               steps: CondensingSteps | None = None) -> ca.Function:
    """``cond(Xbar (4, N), Ubar (1, N), pe) -> (H, Hx, qg, qr, AsT, Sx, Sg, A, B, c, Hsum, Assum)``.

    Parameters
    ----------
    model : the sample map ``F(x, u, pe)`` and its substeps.
    N : horizon (samples).
    Q, P : (4, 4) stage and terminal weights; R : input weight (1/V²).
    C : (n_c, 4) the soft-limited quantities (rows of ``C x``), n_c may be 0.
    steps : its per-stage functions (:func:`condensing_steps` of the same arguments; None: built).

    Returns
    -------
    casadi.Function
        Dense outputs (see the module docstring): H (N, N), Hx (N, 4), qg (N, 1), qr (N, 1),
        AsT (N, n_c N), Sx (n_c N, 4), Sg (n_c N, 1), the stages' A (4, 4N), B (4, N), c (4, N),
        Hsum = H 1 (N, 1), Assum = A_s 1 (n_c N, 1).
    """
    nc = C.shape[0]
    st = condensing_steps(model, N, Q, P, R, C) if steps is None else steps
    Xb, Ub, pe = ca.MX.sym("Xbar", NX, N), ca.MX.sym("Ubar", 1, N), ca.MX.sym("pe", model.pe.size)
    A, B, c = st.stage.map(N, "serial")(Xb, Ub, ca.repmat(pe, 1, N))
    index = ca.DM(range(N)).T                             # the stages' places 0 … N-1, and Γ's columns
    # a stage's Γ columns and H's row entries in one SX Function each, the column steps inlined
    # (straight-line code as fast as Python's own; the C export runs the steps one by one)
    Gk, Ak, Bk, kk = ca.SX.sym("G", NX, N), ca.SX.sym("A", NX, NX), ca.SX.sym("B", NX), ca.SX.sym("k")
    gamma = ca.Function("gstage", [Gk, Ak, Bk, kk], [ca.horzcat(*[st.gamma(Gk[:, j], Ak, Bk, j, kk) for j in range(N)])])
    G = gamma.mapaccum("gamma", N)(ca.DM(NX, N), A, B, index)              # Γ_1 … Γ_N
    PhT, gmT = st.free.mapaccum("free", N, 2)(ca.DM.eye(NX), ca.DM(1, NX), A, c)
    gam_k = ca.reshape(gmT, NX, N)                        # γ_1 … γ_N as columns
    last = st.terminal(gam_k[:, N - 1])
    if N > 1:                                             # x_{N-1} … x_1 from A_{N-1} … A_1, γ_{N-1} … γ_1
        flip = block_reversal(N - 1)
        back = st.backward.mapaccum("backward", N - 1)(last, ca.mtimes(A[:, NX:], block_reversal(N - 1, NX)),
                                                       ca.mtimes(gam_k[:, :N - 1], flip))
        S = ca.horzcat(ca.mtimes(back, flip), last)       # x_1 … x_N
    else:
        S = last
    Pts = ca.reshape(S[:NX * NX, :], NX, NX * N)
    Pk, pk, ek, PhTk, gmTk = (ca.SX.sym(n, *st.row.sparsity_in(i).shape)
                              for i, n in ((0, "Pt"), (1, "pt"), (2, "et"), (4, "PhT"), (5, "gmT")))
    head = st.row(Pk, pk, ek, Bk, PhTk, gmTk)
    entries = [st.element.call([Gk[:, j], head[0], j, kk]) for j in range(N)]
    row = ca.Function("rstage", [Pk, pk, ek, Bk, Gk, PhTk, gmTk, kk],
                      list(head[1:]) + [ca.vertcat(*[e[i].T for e in entries]) for i in range(len(entries[0]))])
    rows = row.map(N, "serial")(Pts, S[NX * NX:NX * NX + NX, :], S[NX * NX + NX:, :], B, G, PhT, gmT, index)
    Hx, qg, qr = rows[:3]
    Hup = rows[5 if nc else 3]                            # column i: H's row i up to its diagonal, d_i there
    if nc:
        AsT, Sx, Sg = rows[6], rows[3].T, ca.vec(rows[4])
    else:
        AsT, Sx, Sg = ca.DM(N, 0), ca.DM(0, NX), ca.DM(0, 1)
    H = Hup + Hup.T
    outs = [H, Hx.T, qg.T, qr.T, AsT, Sx, Sg, A, B, c, ca.sum2(H), ca.sum1(AsT).T]
    return ca.Function(f"cond{N}", [Xb, Ub, pe], [ca.densify(o) for o in outs], ["Xbar", "Ubar", "pe"],
                       list(CONDENSED_OUTPUTS))


def feedback_data(N: int, n_soft: int, R: float) -> ca.Function:
    """``fbk(Hx, qg, qr, Hsum, Sx, Sg, Assum, x, r, d, δ) -> (q (N, 1), s (max(n_soft, 1), 1))``:
    the feedback's QP data from :func:`condensing`'s outputs for the state x (4), target r (m),
    offset d and its shift δ above the prepared one (V):

        q = Hx x + qg - r qr + 2 R d + δ (H 1 - 2 R),   s = Sx x + Sg + δ A_s 1

    (s: the soft rows' values at U = 0; 0 without soft rows): O(N) work, the sums prepared.
    One Function for the Python NMPC (compiled) and its C export (generated): the same
    arithmetic in the same order."""
    m = max(n_soft, 1)
    Hx, qg, qr, Hsum = ca.MX.sym("Hx", N, NX), ca.MX.sym("qg", N), ca.MX.sym("qr", N), ca.MX.sym("Hsum", N)
    Sx, Sg, Assum = ca.MX.sym("Sx", n_soft, NX), ca.MX.sym("Sg", n_soft), ca.MX.sym("Assum", n_soft)
    x, r, d, shift = ca.MX.sym("x", NX), ca.MX.sym("r"), ca.MX.sym("d"), ca.MX.sym("shift")
    q = ca.mtimes(Hx, x) + qg - r * qr + 2.0 * R * d + shift * (Hsum - 2.0 * R)
    s = ca.mtimes(Sx, x) + Sg + shift * Assum if n_soft else ca.DM.zeros(m, 1)
    return ca.Function(f"fbk{N}_{n_soft}", [Hx, qg, qr, Hsum, Sx, Sg, Assum, x, r, d, shift],
                       [ca.densify(q), ca.densify(s)],
                       ["Hx", "qg", "qr", "Hsum", "Sx", "Sg", "Assum", "x", "r", "d", "shift"], ["q", "s"])


def prediction(N: int) -> ca.Function:
    """``pred(A, B, c, x, U, δ) -> X (4N, 1)``: the QP's prediction x_1 … x_N stacked, the
    linearised model ``x_{k+1} = A_k x_k + B_k (u_k + δ) + c_k`` run forward from x_0 = x
    (:func:`condensing`'s A (4, 4N), B (4, N), c (4, N)) for the inputs U (N) seen δ V higher
    by the model: O(N) work, equal to ``Φ x + Γ (U + δ) + γ`` but for rounding."""
    step = prediction_step().mapaccum("predict", N)
    A, B, c = ca.MX.sym("A", NX, NX * N), ca.MX.sym("B", NX, N), ca.MX.sym("c", NX, N)
    x, U, shift = ca.MX.sym("x", NX), ca.MX.sym("U", N), ca.MX.sym("shift")
    X = step(x, A, B, c, (U + shift).T)
    return ca.Function(f"pred{N}", [A, B, c, x, U, shift], [ca.densify(ca.vec(X))],
                       ["A", "B", "c", "x", "U", "shift"], ["X"])


def prediction_step() -> ca.Function:
    """``pstep(x_k (4), A_k (4, 4), B_k (4), c_k (4), u_k) -> x_{k+1}``: :func:`prediction`'s
    stage (what the C export runs stage by stage)."""
    x1, A1, B1, c1, u1 = ca.SX.sym("x", NX), ca.SX.sym("A", NX, NX), ca.SX.sym("B", NX), ca.SX.sym("c", NX), ca.SX.sym("u")
    return ca.Function("cpstep", [x1, A1, B1, c1, u1], [ca.mtimes(A1, x1) + B1 * u1 + c1])


def tracking(N: int, Q: np.ndarray, P: np.ndarray) -> ca.Function:
    """``track(A, B, r) -> t (N, 1)``: ``2 Γ' W X_r`` for the targets r_1 … r_N (N) of the
    stages x_1 … x_N (``X_r`` their reference states ``[r_k, r_k, 0, 0]``), by the adjoint
    recursion ``λ_N = P e r_N``, ``λ_k = Q e r_k + A_k' λ_{k+1}``, ``t_j = 2 B_j' λ_{j+1}``
    (:func:`condensing`'s A and B): O(N) work, the linear term a target trajectory adds."""
    lam1, A1, B1, r1 = ca.SX.sym("lam", NX), ca.SX.sym("A", NX, NX), ca.SX.sym("B", NX), ca.SX.sym("r")
    Qe = ca.mtimes(ca.DM(Q), ca.DM([1.0, 1.0, 0.0, 0.0]))
    # from λ_{k+1} with A_k, B_k and r_k: (λ_k, t_k); the stages reversed (k = N-1 … 0)
    back = ca.Function("tstep", [lam1, A1, B1, r1], [Qe * r1 + ca.mtimes(A1.T, lam1), 2.0 * ca.mtimes(B1.T, lam1)])
    A, B, r = ca.MX.sym("A", NX, NX * N), ca.MX.sym("B", NX, N), ca.MX.sym("r", N)
    lam = ca.mtimes(ca.DM(P), ca.DM([1.0, 1.0, 0.0, 0.0])) * r[N - 1]
    flip = block_reversal(N)
    rk = ca.vertcat(0.0, r[:N - 1]).T if N > 1 else ca.DM(1, 1)   # r_k of λ_k, k = 0 … N-1 (λ_0 unused)
    _, t = back.mapaccum("tracking", N, [0], [0])(lam, ca.mtimes(A, block_reversal(N, NX)), ca.mtimes(B, flip),
                                                 ca.mtimes(rk, flip))
    return ca.Function(f"track{N}", [A, B, r], [ca.densify(ca.mtimes(t, flip).T)], ["A", "B", "r"], ["t"])


def block_reversal(n: int, size: int = 1) -> ca.DM:
    """The sparse permutation (n size, n size) that, right-multiplied, reverses the order of
    n blocks of `size` columns each (a product the generated code runs in O(n size) work)."""
    cols = np.arange(n * size)
    rows = ((n - 1 - cols // size) * size + cols % size).tolist()
    return ca.DM(ca.Sparsity.triplet(n * size, n * size, rows, cols.tolist()), 1.0)
