"""Exact rollout of the linear model (no Coulomb term) and its parameter derivatives, in numpy.

Without Coulomb friction the model is ``dx/dt = A(theta) x + B(theta) u`` and, with the input
held over each sample, ``x_{k+1} = Ad x_k + Bd u_k`` exactly. One matrix exponential of a
block upper-triangular matrix (Van Loan) gives ``Ad, Bd`` and their derivatives together:

    expm(Ts [[M, dM_1, ..., dM_p], [0, M, 0, ...], ..., [0, ..., M]])[0] = [E, dE_1, ..., dE_p],
    M = [[A, B], [0, 0]],  E = [[Ad, Bd], [0, 1]],  dE_i = dE/dtheta_i.

The state and its sensitivities then follow from linear recursions with the powers
``G_k = Ad^k``:

    x_k = G_k x_0 + Σ_{j<k} G_{k-1-j} Bd u_j,
    dx_k/dtheta_i = Σ_{j<k} G_{k-1-j} (dAd_i x_j + dBd_i u_j),     dx_k/dx_0 = G_k.

In modal coordinates (``Ad = V diag(lambda) V⁻¹``) each is a first-order recursion per mode,
``z_{k+1} = lambda z_k + b_k``, evaluated in blocks by cumulative sums (all modes, outputs and
parameters at once; a short loop carries the blocks). Where ``V`` is ill-conditioned (modes
close to a Jordan block) the recursions are convolutions with ``G_k`` computed by FFT instead.

:func:`linear_compiled` wraps this as a :class:`estimation.fitting.problem.Compiled` for a
single-shooting :class:`~estimation.fitting.problem.Structure` without Coulomb terms, with the same
inputs, outputs and residual order as the CasADi graph, so the solver and the result use it
unchanged. It is exact where RK4 is accurate to about 1e-9 m at 1 kHz.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from estimation.fitting.problem import N_STATES, Bound, Compiled, Structure
from lfjc_opt.lazy import lazy_import
from lfjc_opt.model.eom import MODEL_PARAMETERS, dynamics

linalg = lazy_import("scipy.linalg")

ca = lazy_import("casadi")

#: Powers of Ad are built in blocks of this many samples (a short Python loop, then products).
POWER_BLOCK = 64
#: Largest condition number of the eigenvector matrix for the modal recursion.
MODAL_CONDITION = 1e8
#: Smallest |lambda| for the modal recursion (a mode that decays by more within one sample).
MODAL_SMALLEST = 1e-8
#: Modal blocks are at most this long, and short enough that |lambda|^-L stays below e^BLOCK_GROWTH.
MODAL_BLOCK, BLOCK_GROWTH = 512, 40.0


def linear_eligible(structure: Structure) -> bool:
    """Whether the exact linear rollout serves `structure`: no Coulomb term, cubic spring, residual force or stick-slip step, no
    offsets, no data nodes or weights, and one segment per experiment covering all of it (single
    shooting). It is exact and faster than the graph's compiled step, so it serves such a fit
    whatever its `jit`."""
    terms = structure.terms
    return (not terms.coulomb and not terms.cubic and not terms.residual and terms.law != "stick-slip" and not structure.offsets
            and not structure.node_data and not structure.weighted
            and all(lay.starts == (0,) and lay.stops is None and lay.tiles is None for lay in structure.layouts))


@lru_cache(maxsize=32)
def _matrices(input: str, clamp: bool, free: tuple[int, ...]) -> ca.Function:
    """``p[30] -> (M (5, 5), dM (5, 5 p))``: the augmented ``[[A, B], [0, 0]]`` and its
    derivatives along ``p[free]``, side by side."""
    f = dynamics(input, clamp_cart=clamp, coulomb=False, saturation=False, residual=False)
    x, u, p = ca.SX.sym("x", N_STATES), ca.SX.sym("u"), ca.SX.sym("p", len(MODEL_PARAMETERS))
    xdot = f(x, u, p)
    at_rest = ca.substitute(ca.horzcat(ca.jacobian(xdot, x), ca.jacobian(xdot, u)), ca.vertcat(x, u),
                            ca.DM.zeros(N_STATES + 1))  # the same matrices (the spring's cubic term is 0 there)
    M = ca.vertcat(at_rest, ca.SX(1, N_STATES + 1))
    dM = ca.horzcat(*[ca.jacobian(ca.vec(M), p[i]).reshape((N_STATES + 1, N_STATES + 1)) for i in free]) \
        if free else ca.SX(N_STATES + 1, 0)
    return ca.Function("linear_matrices", [p], [ca.densify(M), ca.densify(dM)])


def zoh_derivatives(M: np.ndarray, dM: Sequence[np.ndarray], Ts: float) -> tuple[np.ndarray, list[np.ndarray]]:
    """``E = expm(M Ts)`` (m, m) and its derivatives ``dE_i`` along the directions ``dM_i`` (m, m),
    from one exponential of the block matrix of the module's docstring."""
    m, p = M.shape[0], len(dM)
    big = np.zeros((m * (p + 1), m * (p + 1)))
    for i in range(p + 1):
        big[i * m:(i + 1) * m, i * m:(i + 1) * m] = M
    for i, d in enumerate(dM):
        big[:m, (i + 1) * m:(i + 2) * m] = d
    top = linalg.expm(Ts * big)[:m]
    return top[:, :m], [top[:, (i + 1) * m:(i + 2) * m] for i in range(p)]


def powers(Ad: np.ndarray, n: int) -> np.ndarray:
    """``G_k = Ad^k`` for ``k = 0 .. n-1`` (n, s, s): a block of powers by repeated products,
    then each further block as the previous one times ``Ad^POWER_BLOCK``."""
    s = Ad.shape[0]
    L = min(POWER_BLOCK, n)
    G = np.empty((n, s, s))
    G[0] = np.eye(s)
    for k in range(1, L):
        G[k] = Ad @ G[k - 1]
    step = Ad @ G[L - 1]
    for a in range(L, n, L):
        b = min(L, n - a)
        G[a:a + b] = step @ G[a - L:a - L + b]
    return G


def _delayed_convolution(kernel_f: np.ndarray, signal: np.ndarray, n: int, nfft: int) -> np.ndarray:
    """``out_k = Σ_{j<k} kernel_{k-1-j} signal_j`` for ``k < n`` along axis 0, from the kernel's
    rfft `kernel_f` (nfft // 2 + 1, a, b) and `signal` (n, b, c): (n, a, c)."""
    conv = np.fft.irfft(np.einsum("fab,fbc->fac", kernel_f, np.fft.rfft(signal, nfft, axis=0)), nfft, axis=0)
    out = np.zeros((n,) + conv.shape[1:])
    out[1:] = conv[:n - 1]
    return out


def _powers_of(lam: np.ndarray, n: int) -> np.ndarray:
    """``lam^k`` (m, n) for ``k < n``: real for positive real `lam` (m,) (the real eigenvalues
    of a matrix exponential), complex otherwise."""
    k = np.arange(n)[None, :]
    if np.isrealobj(lam) and np.all(lam > 0.0):
        return np.exp(np.log(lam)[:, None] * k)
    return np.exp(np.log(lam.astype(complex))[:, None] * k)


def _modal(lam: np.ndarray, V: np.ndarray, Vi: np.ndarray, rows: list[int] | slice, b: np.ndarray) -> np.ndarray:
    """``Re(V[rows] z)`` (rows, c, n) for the recursion ``z_{k+1} = lam z_k + Vi b_k`` from
    ``z_0 = 0``, `b` (s, c, n): the real modes in real arithmetic, each complex pair once (its
    column of `V` doubled)."""
    s, c, n = b.shape
    out = 0.0
    for group in (lam.imag == 0.0, lam.imag > 0.0):
        if np.any(group):
            l, Vg, Vig = lam[group], V[rows][:, group], Vi[group]
            if not np.any(l.imag):
                l, Vg, Vig = l.real, Vg.real, Vig.real
            z = first_order(l, (Vig @ b.reshape(s, c * n)).reshape(-1, c, n))
            out = out + np.real(Vg @ z.reshape(-1, c * n)).reshape(-1, c, n)
    return out


def first_order(lam: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``z_k = Σ_{j<k} lam^{k-1-j} b_k`` (so ``z_0 = 0``, ``z_{k+1} = lam z_k + b_k``) for every
    mode: `lam` (m,) and `b` (m, c, n) (time last), both real or complex; returns (m, c, n).

    Within a block of L samples starting at a, ``z_{a+i} = lam^i z_a + lam^(i-1) Σ_{j<i} lam^-j b_{a+j}``
    (an exclusive cumulative sum); the block starts ``z_a`` follow by a loop over the blocks.
    """
    m, c, n = b.shape
    rate = float(np.max(np.abs(np.log(np.abs(lam)))))
    L = int(min(MODAL_BLOCK, max(1, BLOCK_GROWTH // rate) if rate > 0 else MODAL_BLOCK, n))
    nb = -(-n // L)
    kind = np.result_type(lam, b)  # real for real modes (positive: see _rollout), else complex
    padded = np.zeros((m, c, nb * L), dtype=kind)
    padded[:, :, :n] = b
    local = padded.reshape(m, c, nb, L)
    up = _powers_of(lam, L + 1)[:, None, None, :]  # (m, 1, 1, L + 1)
    # local[i] = lam^i Σ_{j<=i} lam^-j b_{a+j}: the block's own part of z_{a+i+1} (in place)
    local /= up[..., :L]
    np.cumsum(local, axis=3, out=local)
    local *= up[..., :L]
    starts = np.zeros((m, c, nb), dtype=kind)
    carry = up[:, :, 0, L]
    for a in range(1, nb):
        starts[:, :, a] = carry * starts[:, :, a - 1] + local[:, :, a - 1, L - 1]
    z = up[..., :L] * starts[..., None]
    z[..., 1:] += local[..., :L - 1]
    return z.reshape(m, c, nb * L)[:, :, :n]


class LinearFunction:
    """A numpy evaluation with the calling convention of the CasADi Functions of
    :class:`estimation.fitting.problem.Compiled`: ``f(w, p_base, theta_scale, state_scale, u_1, y_1, iw_1,
    ...)`` returning a tuple of arrays (column vectors as 1-D).

    Parameters
    ----------
    structure
        A :func:`linear_eligible` structure.
    kind
        ``"residuals"`` (r, g), ``"jacobians"`` (r, JᵀJ, Jᵀr, g, G), ``"trajectories"``
        (X_1 (4, n_1), ...) or ``"jacobian"`` (r, J (m, n_w)): J itself, for a solver that takes it.
    """

    def __init__(self, structure: Structure, kind: str) -> None:
        self._s, self._kind = structure, kind
        self._matrices = Bound(_matrices(structure.input, structure.clamp, structure.free), [])

    def __call__(self, w: np.ndarray, p_base: np.ndarray, theta_scale: np.ndarray, state_scale: np.ndarray,
                 *data: np.ndarray) -> tuple[np.ndarray, ...]:
        """The outputs at `w` (n_w,) for the fixed inputs (see :class:`Compiled`); a trial point
        whose rollout diverges gives inf or NaN entries (the solver rejects it), without warnings."""
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return self._evaluate(w, p_base, theta_scale, state_scale, data)

    def _evaluate(self, w: np.ndarray, p_base: np.ndarray, theta_scale: np.ndarray, state_scale: np.ndarray,
                  data: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
        s, nt, ns = self._s, self._s.n_theta, len(self._s.state_free)
        p = np.array(p_base, dtype=float).ravel()
        p[list(s.free)] = np.asarray(w[:nt]) * theta_scale
        M, dM = self._matrices(p)
        sensitivities = self._kind in ("jacobians", "jacobian")
        r_all, J_all, trajectories = [], [], []
        H, g = np.zeros((s.n_w, s.n_w)), np.zeros(s.n_w)
        for e, lay in enumerate(s.layouts):
            u, y, iw = (np.asarray(v, dtype=float) for v in data[3 * e:3 * e + 3])
            u, y, iw = u.reshape(-1), y.reshape(len(lay.rows), -1), iw.reshape(-1)
            node = np.zeros(N_STATES)
            node[list(s.state_free)] = w[nt + e * ns:nt + (e + 1) * ns] * state_scale
            E, dE = zoh_derivatives(M, [dM[:, 5 * i:5 * i + 5] for i in range(nt)] if sensitivities else [], lay.Ts)
            rows = list(lay.rows)
            Xt, S, S0 = _rollout(E, dE, u, node, lay.n, rows, list(s.state_free) if sensitivities else [])
            if self._kind == "trajectories":
                trajectories.append(Xt)
                continue
            R = iw[:, None] * (Xt[rows] - y)  # (rows, n)
            r_all.append(R.T.ravel())  # sample-major, as the CasADi graph stacks them
            if sensitivities:  # J's nonzero columns: theta's, then this experiment's node's
                cols = np.r_[0:nt, nt + e * ns:nt + (e + 1) * ns]
                A = np.concatenate([S * (iw[:, None] * theta_scale)[:, :, None],
                                    S0 * (iw[:, None] * state_scale)[:, :, None]], axis=1)  # (rows, nt + ns, n)
                At = A.transpose(1, 0, 2).reshape(len(cols), -1)  # their rows of Jᵀ, row-major over (rows, n)
                H[np.ix_(cols, cols)] += At @ At.T
                g[cols] += At @ R.ravel()
                if self._kind == "jacobian":  # J's rows in r's order: sample-major
                    J = np.zeros((lay.n, len(rows), s.n_w))
                    J[:, :, cols] = A.transpose(2, 0, 1)
                    J_all.append(J.reshape(-1, s.n_w))
        if self._kind == "trajectories":
            return tuple(trajectories)
        r = np.concatenate(r_all)
        if self._kind == "residuals":
            return r, np.zeros(0)
        if self._kind == "jacobian":
            return r, np.vstack(J_all)
        return r, H, g, np.zeros(0), np.zeros((0, s.n_w))


def _rollout(E: np.ndarray, dE: list[np.ndarray], u: np.ndarray, x0: np.ndarray, n: int, rows: list[int],
             free_rows: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The states X (4, n) from `x0` (4,) under `u` (n,), and for the measured `rows` the
    sensitivities to the parameters (rows, p, n; along `dE`) and to ``x0[free_rows]`` (rows, f, n)."""
    Ad, Bd = E[:N_STATES, :N_STATES], E[:N_STATES, N_STATES]
    if not (np.all(np.isfinite(E)) and all(np.all(np.isfinite(d)) for d in dE)):  # an exploding trial point
        nan = np.full(n, np.nan)
        return (np.broadcast_to(nan, (N_STATES, n)), np.broadcast_to(nan, (len(rows), len(dE), n)),
                np.broadcast_to(nan, (len(rows), len(free_rows), n)))
    lam, V = np.linalg.eig(Ad)
    # modes near a Jordan block, or decayed to nothing within a sample (a stiff trial step)
    if np.linalg.cond(V) > MODAL_CONDITION or np.any(np.abs(lam) < MODAL_SMALLEST) \
            or np.any((lam.imag == 0.0) & (lam.real <= 0.0)):
        return _rollout_fft(Ad, Bd, dE, u, x0, n, rows, free_rows)
    Vi = np.linalg.inv(V)
    # a complex pair's two modes are conjugate: keep the upper one, its real part counted twice
    keep = lam.imag >= 0.0
    lam, V, Vi = lam[keep], V[:, keep] * np.where(lam[keep].imag > 0.0, 2.0, 1.0), Vi[keep]
    p = len(dE)
    up = _powers_of(lam.astype(complex), n)
    free = np.real(V @ (up * (Vi @ x0)[:, None]))  # G_k x0
    Xt = free + _modal(lam, V, Vi, slice(None), (Bd[:, None] * u[None, :])[:, None, :])[:, 0, :]
    S = np.zeros((len(rows), p, n))
    if p:  # driven by q_k = dAd_i x_k + dBd_i u_k (4, p, n)
        q = np.stack([d[:N_STATES, :N_STATES] @ Xt + d[:N_STATES, N_STATES:] * u[None, :] for d in dE], axis=1)
        S = _modal(lam, V, Vi, rows, q)
    S0 = np.zeros((len(rows), len(free_rows), n))
    if free_rows:  # dx_k/dx0 = G_k: the free response of each free initial entry
        S0 = np.stack([np.real((Vi[:, free_rows].T * V[row][None, :]) @ up) for row in rows])
    return Xt, S, S0


def _rollout_fft(Ad: np.ndarray, Bd: np.ndarray, dE: list[np.ndarray], u: np.ndarray, x0: np.ndarray, n: int,
                 rows: list[int], free_rows: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_rollout` by convolutions with the powers of `Ad` (any Ad, diagonalisable or not)."""
    G = powers(Ad, n)
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    G_f = np.fft.rfft(G, nfft, axis=0)
    X = G @ x0 + _delayed_convolution(G_f, Bd[None, :, None] * u[:, None, None], n, nfft)[:, :, 0]
    S = np.zeros((len(rows), len(dE), n))
    if dE:
        q = np.stack([X @ d[:N_STATES, :N_STATES].T + u[:, None] * d[:N_STATES, N_STATES] for d in dE], axis=2)
        S = _delayed_convolution(G_f, q, n, nfft)[:, rows, :].transpose(1, 2, 0)
    return X.T.copy(), S, G[:, rows][:, :, free_rows].transpose(1, 2, 0)


@lru_cache(maxsize=16)
def linear_compiled(structure: Structure) -> Compiled:
    """The residual, Jacobian and trajectory evaluations of `structure` (which must be
    :func:`linear_eligible`) by the exact linear rollout, as a :class:`Compiled`."""
    return Compiled(*(LinearFunction(structure, kind) for kind in ("residuals", "jacobians", "trajectories")))
