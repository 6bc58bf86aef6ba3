"""The moving-horizon estimator's window pass as CasADi Functions: the model linearised along
the window and the resulting least-squares problem solved exactly by a Kalman filter and a
Rauch-Tung-Striebel smoother.

The augmented state is ``z = [x (4); θ (nθ)]``, θ chosen entries of the extended parameter
vector pe held as random walks: ``f(z, u) = [F(x, u, pe(θ)); θ]``. Linearised at the window's
trajectory z̃_j, ``z_{j+1} ≈ A_j z_j + c_j + w_j`` with the process covariance

    W_j = blkdiag(σ_u² b_j b_j' + W_0, W_θ),   b_j = dF/du at stage j,

so the process noise is a force (an input-referred voltage) that acts *through* the model,
friction included: a small force cannot move a stuck cart, whereas an additive velocity noise
would bypass the friction and let the estimate follow the encoder noise. On a linear model
b_j = Bd and W_j is the Kalman filter's ``σ_u² Bd Bd' + W_0``.

The linear-Gaussian problem over the window is solved by a forward Kalman filter from the
arrival prior (z̄, Π) and a backward RTS pass, in covariance form (no inverse of W or Π: the
Kalman filter's nearly singular W is fine). The forward pass's first update and prediction
are an EKF step from (z̄, Π) with the sample that leaves the window: its result is the next
window's arrival prior. The pass is two Functions: :meth:`AugmentedModel.forward`, all that
does not need the window's newest measurement (the linearisation, the filter up to the
newest sample's prior, the smoother's gains), and :meth:`AugmentedModel.finish`, the newest
measurement's update and the smoother's O(M nz²) backward pass. Each runs one per-sample
Function over the window (:meth:`AugmentedModel.stage`, :meth:`AugmentedModel.smoother`; the
C export loops over the same two), so the work is O(M): M linearisations of the sample map
(at M = 50 about four fifths of the forward pass's time) and M filter steps of 8 × 8 products.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from lfjc_opt.lazy import lazy_import
from mpc.control.model import NX
from mpc.nonlinear.condensing import block_reversal
from mpc.nonlinear.sample_model import SampleModel, stage_linearisation

ca = lazy_import("casadi")

#: Measured outputs: the two encoder positions.
NY = 2


class AugmentedModel:
    """The window's model ``z+ = f(z, u)`` over ``z = [x; θ]`` and its noise (module docstring).

    Parameters
    ----------
    model : the sample map ``F(x, u, pe)`` (:class:`mpc.nonlinear.sample_model.SampleModel`).
    theta : indices in pe of the estimated parameters (may be empty).
    input_std : σ_u (V); W0 : (4, 4) additive state noise; theta_std : (nθ,) random-walk step
        per sample (parameter units); V : (2, 2) measurement covariance (m²).
    """

    def __init__(self, model: SampleModel, theta: Sequence[int], input_std: float, W0: np.ndarray,
                 theta_std: Sequence[float], V: np.ndarray) -> None:
        self.theta = [int(i) for i in theta]
        self.nz = NX + len(self.theta)
        self.n_pe = model.pe.size
        self.input_std, self.V = float(input_std), np.asarray(V, dtype=float)
        self.W = np.zeros((self.nz, self.nz))
        self.W[:NX, :NX] = W0
        self.W[NX:, NX:] = np.diag(np.square(np.asarray(theta_std, dtype=float)))
        # the model is driven by u + offset: dF/d(offset) is B, so the offset needs no sensitivity of its own
        offset = self.n_pe - 1
        self._sensitive = [i for i in self.theta if i != offset]
        self._L = stage_linearisation(model, self._sensitive)
        self._update, self._cov, self._mean, self._gain = self._kernels()

    def _kernels(self) -> tuple[ca.Function, ca.Function, ca.Function, ca.Function]:
        """The scalar (SX) pieces of a filter step, shared by the EKF and the window pass:
        ``update(m, P, y) -> (m+, P+)``; ``cov(P, A, B, G) -> (T = A P, A P A' + W)`` with
        ``A = [A, G; 0, I]``; ``mean(m+, z~, F, A, G, P-) -> (A m+ + c, R)`` with
        ``c = [F; θ~] - A z~`` and R the Cholesky factor of P- (``_cholesky``); and
        ``gain(R, T) -> J = T' P-⁻¹``, one column's substitution mapped over the columns (the
        generated code holds it once)."""
        nz = self.nz
        m, P, y, z = ca.SX.sym("m", nz), ca.SX.sym("P", nz, nz), ca.SX.sym("y", NY), ca.SX.sym("z", nz)
        F, A4, B, G = ca.SX.sym("F", NX), ca.SX.sym("A", NX, NX), ca.SX.sym("B", NX), ca.SX.sym("G", NX, len(self.theta))
        Pn = ca.SX.sym("Pn", nz, nz)
        update = ca.Function(f"ekf_update_{nz}", [m, P, y], list(_measurement_update(m, P, y, self.V)),
                             ["m", "P", "y"], ["m_post", "P_post"], {"cse": True})
        A, W = self._transition(A4, B, G)
        AP = ca.mtimes(A, P)
        cov = ca.Function(f"mhe_cov_{nz}", [P, A4, B, G], [AP, _predicted_covariance(AP, A, W)], {"cse": True})
        mean = ca.Function(f"mhe_mean_{nz}", [m, z, F, A4, G, Pn],
                           [ca.mtimes(A, m) + ca.vertcat(F, z[NX:]) - ca.mtimes(A, z), _cholesky(Pn)], {"cse": True})
        R, T = ca.MX.sym("R", nz, nz), ca.MX.sym("T", nz, nz)
        solve = _cholesky_solve(nz).map("columns", "serial", nz, [0], [])
        gain = ca.Function(f"mhe_gain_{nz}", [R, T], [solve(R, T).T])
        return update, cov, mean, gain

    def _stage_pe(self, z: ca.MX, pe: ca.MX) -> ca.MX:
        """pe (npe,) with θ taken from the augmented state `z`."""
        return ca.vertcat(*[z[NX + self.theta.index(i)] if i in self.theta else pe[i] for i in range(self.n_pe)])

    def ekf(self) -> tuple[ca.Function, ca.Function]:
        """The EKF's two steps as Functions (what the estimator runs while its window fills and
        when a window pass fails): ``update(m, P, y) -> (m+, P+)``, the measurement update of
        the positions y (2), and ``predict(z, u, pe, P) -> (f(z, u), A P A' + W)``, linearised
        at z (both covariances symmetric, each entry computed once); the window pass runs the
        same update and covariance prediction at every sample."""
        nz = self.nz
        z, u, pe, P = ca.MX.sym("z", nz), ca.MX.sym("u"), ca.MX.sym("pe", self.n_pe), ca.MX.sym("P", nz, nz)
        F, A4, B, G = self._linearised(z, u, pe)
        predict = ca.Function(f"ekf_predict_{nz}", [z, u, pe, P], [ca.vertcat(F, z[NX:]), self._cov(P, A4, B, G)[1]],
                              ["z", "u", "pe", "P"], ["z_next", "P_next"])
        return self._update, predict

    def stage(self) -> ca.Function:
        """Sample j of the window's forward pass: ``stage(m-_j, P-_j, y_j, z~_j, u_j, pe) ->
        (m-_{j+1}, P-_{j+1}, m+_j, J_j, F_j)``: the model linearised at z~_j, the Kalman
        filter's measurement update and prediction (``z_{j+1} = A_j z_j + c_j + w_j``), the RTS
        gain ``J_j = P+_j A_j' (P-_{j+1})⁻¹`` (by the Cholesky factor of the positive definite
        ``P-_{j+1}``) and ``F_j = F(x~_j, u_j)`` (4), the model's own prediction.

        After the linearisation, three scalar (SX) functions (the EKF's update and covariance
        prediction, and the gain) that skip the structural zeros and ones of
        ``A_j = [A, G; 0, I]`` and ``W_j`` and compute each entry of the symmetric covariances
        once (about a quarter of the linearisation's time).
        """
        nz = self.nz
        m, P, y = ca.MX.sym("m", nz), ca.MX.sym("P", nz, nz), ca.MX.sym("y", NY)
        z, u, pe = ca.MX.sym("z", nz), ca.MX.sym("u"), ca.MX.sym("pe", self.n_pe)
        F, A4, B, G = self._linearised(z, u, pe)
        m_post, P_post = self._update(m, P, y)
        T, P_next = self._cov(P_post, A4, B, G)
        m_next, R = self._mean(m_post, z, F, A4, G, P_next)
        J = self._gain(R, T)
        return ca.Function(f"mhe_stage_{nz}", [m, P, y, z, u, pe], [m_next, P_next, m_post, J, F],
                           ["m", "P", "y", "z", "u", "pe"], ["m_next", "P_next", "m_post", "J", "F"])

    def smoother(self) -> ca.Function:
        """One step of the RTS smoother's backward pass: ``smoother(z_{j+1}, m+_j, J_j, m-_{j+1})
        -> z_j = m+_j + J_j (z_{j+1} - m-_{j+1})``."""
        nz = self.nz
        z1, m, J, mp = ca.SX.sym("z1", nz), ca.SX.sym("m", nz), ca.SX.sym("J", nz, nz), ca.SX.sym("mp", nz)
        return ca.Function(f"mhe_rts_{nz}", [z1, m, J, mp], [m + ca.mtimes(J, z1 - mp)], ["z1", "m", "J", "mp"],
                           ["z"])

    def forward(self, M: int) -> ca.Function:
        """``forward(Z~ (nz, M+1), U (1, M), Y (2, M), zbar (nz), Pi (nz, nz), pe) -> (m- (nz, M),
        P-_M (nz, nz), Pi_1 (nz, nz), m+ (nz, M), J (nz, nz M), F_M (4))``: the part of a
        window's Gauss-Newton step that does not need its newest measurement, :meth:`stage` run
        by ``mapaccum`` over the window's first M samples Y from the arrival prior (z̄, Π): the
        priors m- of samples 1 … M (the first is the next window's z̄), the last prior's
        covariance, the next window's Π, the posteriors m+ of samples 0 … M-1, the smoother's
        gains ``J_j`` side by side and the model's prediction ``F(x~_{M-1}, u_{M-1})`` of the
        newest sample. The compiled code does not grow with M."""
        nz = self.nz
        Zt, U, Y = ca.MX.sym("Zt", nz, M + 1), ca.MX.sym("U", 1, M), ca.MX.sym("Y", NY, M)
        zbar, Pi, pe = ca.MX.sym("zbar", nz), ca.MX.sym("Pi", nz, nz), ca.MX.sym("pe", self.n_pe)
        m_prior, P_prior, m_post, J, F = self.stage().mapaccum("filter", M, 2)(zbar, Pi, Y, Zt[:, :M], U,
                                                                               ca.repmat(pe, 1, M))
        outs = (m_prior, P_prior[:, nz * (M - 1):], P_prior[:, :nz], m_post, J, F[:, M - 1])
        return ca.Function(f"mhe_forward{M}_{nz}", [Zt, U, Y, zbar, Pi, pe], [ca.densify(v) for v in outs],
                           ["Zt", "U", "Y", "zbar", "Pi", "pe"], ["m_prior", "P_last", "Pi1", "m_post", "J", "F_last"])

    def finish(self, M: int) -> ca.Function:
        """``finish(m- (nz, M), P-_M (nz, nz), y_M (2), m+ (nz, M), J (nz, nz M)) -> Z^ (nz, M+1)``:
        the rest of the window's step, from :meth:`forward`'s results and the newest
        measurement y_M: its measurement update (the estimate of now, Z^'s last column) and
        :meth:`smoother`'s backward pass (O(M nz²): the gains are the forward pass's)."""
        nz = self.nz
        m_prior, P_last, y = ca.MX.sym("m_prior", nz, M), ca.MX.sym("P_last", nz, nz), ca.MX.sym("y", NY)
        m_post, J = ca.MX.sym("m_post", nz, M), ca.MX.sym("J", nz, nz * M)
        m_last, _ = self._update(m_prior[:, M - 1], P_last, y)
        flip, block_flip = block_reversal(M), block_reversal(M, nz)
        z_back = self.smoother().mapaccum("smoother", M)(
            m_last, ca.mtimes(m_post, flip), ca.mtimes(J, block_flip), ca.mtimes(m_prior, flip))
        Z = ca.horzcat(ca.mtimes(z_back, flip), m_last)
        return ca.Function(f"mhe_finish{M}_{nz}", [m_prior, P_last, y, m_post, J], [ca.densify(Z)],
                           ["m_prior", "P_last", "y", "m_post", "J"], ["Z"])

    def _linearised(self, z: ca.MX, u: ca.MX, pe: ca.MX) -> list[ca.MX]:
        """(F (4), A (4, 4), B (4), G (4, nθ)) of the sample map at the augmented state z."""
        out = self._L(z[:NX], u, self._stage_pe(z, pe))
        B = out[2]
        G = [B if i not in self._sensitive else out[3][:, self._sensitive.index(i)] for i in self.theta]
        return [out[0], out[1], B, ca.horzcat(*G) if G else ca.MX(NX, 0)]

    def _transition(self, A4: ca.SX, B: ca.SX, G: ca.SX) -> tuple[ca.SX, ca.SX]:
        """The augmented model's ``A = [A4, G; 0, I]`` and ``W = blkdiag(σ_u² B B' + W0, W_θ)``
        (the structural zeros and ones kept: products skip them)."""
        nth = len(self.theta)
        A = A4 if not nth else ca.blockcat([[A4, G], [ca.SX(nth, NX), ca.SX.eye(nth)]])
        W = ca.SX(ca.DM(self.W)) + ca.diagcat(self.input_std ** 2 * ca.mtimes(B, B.T), ca.SX(nth, nth))
        return A, W

def _measurement_update(m: ca.SX, P: ca.SX, y: ca.SX, V: np.ndarray) -> tuple[ca.SX, ca.SX]:
    """The Kalman filter's update of (m (nz), P (nz, nz)) with ``y = [I 0] z + v`` (cov V):
    ``K = P[:, :2] S⁻¹``, ``S = P[:2, :2] + V``, ``m+ = m + K (y - m[:2])``,
    ``P+ = P - K P[:2, :]`` (each entry of the symmetric P+ computed once)."""
    S = P[:NY, :NY] + ca.DM(V)
    K = ca.mtimes(P[:, :NY], ca.inv(S))
    return m + ca.mtimes(K, y - m[:NY]), _symmetric(lambda i, j: P[i, j] - ca.dot(K[i, :], P[j, :NY]), m.numel())


def _predicted_covariance(T: ca.SX, A: ca.SX, W: ca.SX) -> ca.SX:
    """``A P A' + W`` from ``T = A P`` (P symmetric), each entry of the symmetric result once."""
    return _symmetric(lambda i, j: ca.dot(T[i, :], A[j, :]) + W[i, j], T.size1())


def _symmetric(entry, n: int) -> ca.SX:
    """The symmetric (n, n) matrix whose lower triangle is ``entry(i, j)``, i >= j."""
    S = ca.SX(n, n)
    for j in range(n):
        for i in range(j, n):
            S[i, j] = S[j, i] = entry(i, j)
    return ca.densify(S)


def _cholesky(S: ca.SX) -> ca.SX:
    """The Cholesky factor L L' = S of a symmetric positive definite S (n, n) (its lower
    triangle read) as one matrix: L below the diagonal, the reciprocals of L's diagonal on it."""
    n = S.size1()
    R = ca.SX(n, n)
    for j in range(n):
        R[j, j] = 1.0 / ca.sqrt(S[j, j] - sum((R[j, k] * R[j, k] for k in range(j)), ca.SX(0)))
        for i in range(j + 1, n):
            R[i, j] = (S[i, j] - sum((R[i, k] * R[j, k] for k in range(j)), ca.SX(0))) * R[j, j]
    return ca.densify(R)


def _cholesky_solve(n: int) -> ca.Function:
    """``solve(R, x) -> S⁻¹ x`` (n,) by forward and back substitution, R = ``_cholesky(S)``."""
    R, x = ca.SX.sym("R", n, n), ca.SX.sym("x", n)
    v = [None] * n
    for i in range(n):
        v[i] = (x[i] - sum((R[i, k] * v[k] for k in range(i)), ca.SX(0))) * R[i, i]
    for i in reversed(range(n)):
        v[i] = (v[i] - sum((R[k, i] * v[k] for k in range(i + 1, n)), ca.SX(0))) * R[i, i]
    return ca.Function(f"cholesky_solve_{n}", [R, x], [ca.vertcat(*v)])
