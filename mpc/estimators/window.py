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
measurement's update and the smoother's O(M nz²) backward pass.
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
        self._L = stage_linearisation(model, self.theta)

    def _stage_pe(self, z: ca.MX, pe: ca.MX) -> ca.MX:
        """pe (npe,) with θ taken from the augmented state `z`."""
        return ca.vertcat(*[z[NX + self.theta.index(i)] if i in self.theta else pe[i] for i in range(self.n_pe)])

    def step(self) -> ca.Function:
        """``step(z, u, pe) -> (f(z, u) (nz), A = df/dz (nz, nz), W (nz, nz), c = f - A z (nz))``."""
        nth = len(self.theta)
        z, u, pe = ca.MX.sym("z", self.nz), ca.MX.sym("u"), ca.MX.sym("pe", self.n_pe)
        out = self._L(z[:NX], u, self._stage_pe(z, pe))
        f, A, b = out[0], out[1], out[2]
        W = ca.DM(self.W) + ca.diagcat(self.input_std ** 2 * ca.mtimes(b, b.T), ca.MX(nth, nth))
        if nth:
            A = ca.vertcat(ca.horzcat(A, out[3]), ca.horzcat(ca.MX(nth, NX), ca.MX.eye(nth)))
            f = ca.vertcat(f, z[NX:])
        return ca.Function(f"mhe_step_{self.nz}", [z, u, pe], [ca.densify(v) for v in (f, A, W, f - ca.mtimes(A, z))],
                           ["z", "u", "pe"], ["f", "A", "W", "c"])

    def ekf(self) -> tuple[ca.Function, ca.Function]:
        """The EKF's two steps as Functions (what the estimator runs while its window fills and
        when a window pass fails): ``update(m, P, y) -> (m+, P+)``, the measurement update of
        the positions y (2), and ``predict(z, u, pe, P) -> (f(z, u), A P A' + W)`` (both
        covariances symmetrised), linearised at z."""
        update, _ = _kalman_steps(self.nz, ca.DM(self.V))
        z, u, pe, P = ca.MX.sym("z", self.nz), ca.MX.sym("u"), ca.MX.sym("pe", self.n_pe), ca.MX.sym("P", self.nz, self.nz)
        f, A, W, _ = self.step()(z, u, pe)
        Pn = ca.mtimes([A, P, A.T]) + W
        m, Pm, y = ca.MX.sym("m", self.nz), ca.MX.sym("P", self.nz, self.nz), ca.MX.sym("y", NY)
        mu, Pu = update(m, Pm, y)
        return (ca.Function(f"ekf_update_{self.nz}", [m, Pm, y], [ca.densify(mu), ca.densify(Pu)], ["m", "P", "y"],
                            ["m_post", "P_post"]),
                ca.Function(f"ekf_predict_{self.nz}", [z, u, pe, P], [ca.densify(f), ca.densify(0.5 * (Pn + Pn.T))],
                            ["z", "u", "pe", "P"], ["z_next", "P_next"]))

    def forward(self, M: int) -> ca.Function:
        """``forward(Z~ (nz, M+1), U (1, M), Y (2, M), zbar (nz), Pi (nz, nz), pe) -> (m- (nz, M),
        P-_M (nz, nz), Pi_1 (nz, nz), m+ (nz, M), J (nz, nz M))``: the part of a window's
        Gauss-Newton step that does not need its newest measurement, the model linearised along
        Z~ and the Kalman filter over the window's first M samples Y from the arrival prior
        (z̄, Π): the priors m- of samples 1 … M (the first is the next window's z̄), the last
        prior's covariance, the next window's Π, the posteriors m+ of samples 0 … M-1 and the
        smoother's gains ``J_j = P+_j A_j' (P-_{j+1})⁻¹`` side by side.

        The filter is one step function run by ``mapaccum`` and the gains one mapped function,
        so the compiled code does not grow with M.
        """
        nz = self.nz
        Zt, U, Y = ca.MX.sym("Zt", nz, M + 1), ca.MX.sym("U", 1, M), ca.MX.sym("Y", NY, M)
        zbar, Pi, pe = ca.MX.sym("zbar", nz), ca.MX.sym("Pi", nz, nz), ca.MX.sym("pe", self.n_pe)
        _, A, W, c = self.step().map(M, "serial")(Zt[:, :M], U, ca.repmat(pe, 1, M))
        _, predict = _kalman_steps(nz, ca.DM(self.V))
        m_prior, P_prior, m_post, P_post = predict.mapaccum("filter", M, 2)(zbar, Pi, Y, A, c, W)
        # sample j's posterior with sample j+1's prior (m_prior/P_prior: samples 1 … M)
        J = _smoother_gain(nz).map(M, "serial")(P_post, A, P_prior)
        outs = (m_prior, P_prior[:, nz * (M - 1):], P_prior[:, :nz], m_post, J)
        return ca.Function(f"mhe_forward{M}_{nz}", [Zt, U, Y, zbar, Pi, pe], [ca.densify(v) for v in outs],
                           ["Zt", "U", "Y", "zbar", "Pi", "pe"], ["m_prior", "P_last", "Pi1", "m_post", "J"])

    def finish(self, M: int) -> ca.Function:
        """``finish(m- (nz, M), P-_M (nz, nz), y_M (2), m+ (nz, M), J (nz, nz M)) -> Z^ (nz, M+1)``:
        the rest of the window's step, from :meth:`forward`'s results and the newest
        measurement y_M: its measurement update (the estimate of now, Z^'s last column) and
        the RTS smoother's backward pass (O(M nz²): the gains are the forward pass's)."""
        nz = self.nz
        m_prior, P_last, y = ca.MX.sym("m_prior", nz, M), ca.MX.sym("P_last", nz, nz), ca.MX.sym("y", NY)
        m_post, J = ca.MX.sym("m_post", nz, M), ca.MX.sym("J", nz, nz * M)
        update, _ = _kalman_steps(nz, ca.DM(self.V))
        m_last, _ = update(m_prior[:, M - 1], P_last, y)
        flip, block_flip = block_reversal(M), block_reversal(M, nz)
        z_back = _smoother_step(nz).mapaccum("smoother", M)(
            m_last, ca.mtimes(m_post, flip), ca.mtimes(J, block_flip), ca.mtimes(m_prior, flip))
        Z = ca.horzcat(ca.mtimes(z_back, flip), m_last)
        return ca.Function(f"mhe_finish{M}_{nz}", [m_prior, P_last, y, m_post, J], [ca.densify(Z)],
                           ["m_prior", "P_last", "y", "m_post", "J"], ["Z"])


def _kalman_steps(nz: int, V: ca.DM) -> tuple[ca.Function, ca.Function]:
    """The Kalman filter's measurement update ``(m, P, y) -> (m+, P+)`` and one whole step
    ``(m, P, y, A, c, W) -> (m_next, P_next, m+, P+)`` (update, then predict with
    ``z_{j+1} = A z_j + c + w``, cov W), for ``y = [I 0] z + v`` (cov V)."""
    m, P, y = ca.MX.sym("m", nz), ca.MX.sym("P", nz, nz), ca.MX.sym("y", NY)
    A, c, W = ca.MX.sym("A", nz, nz), ca.MX.sym("c", nz), ca.MX.sym("W", nz, nz)
    S = P[:NY, :NY] + V
    K = ca.mtimes(P[:, :NY], ca.inv(S))
    m_post = m + ca.mtimes(K, y - m[:NY])
    P_post = P - ca.mtimes([K, S, K.T])
    P_post = 0.5 * (P_post + P_post.T)
    update = ca.Function("update", [m, P, y], [m_post, P_post])
    P_next = ca.mtimes([A, P_post, A.T]) + W
    step = ca.Function("kalman", [m, P, y, A, c, W],
                       [ca.mtimes(A, m_post) + c, 0.5 * (P_next + P_next.T), m_post, P_post])
    return update, step


def _smoother_gain(nz: int) -> ca.Function:
    """The RTS gain ``(P+_j, A_j, P-_{j+1}) -> J = P+_j A_j' (P-_{j+1})⁻¹``."""
    P, A, Pp = ca.MX.sym("P", nz, nz), ca.MX.sym("A", nz, nz), ca.MX.sym("Pp", nz, nz)
    return ca.Function("rts_gain", [P, A, Pp], [ca.solve(Pp, ca.mtimes(A, P)).T])


def _smoother_step(nz: int) -> ca.Function:
    """One RTS step ``(z_{j+1}, m+_j, J_j, m-_{j+1}) -> z_j = m+_j + J_j (z_{j+1} - m-_{j+1})``."""
    z1, m, J, mp = ca.MX.sym("z1", nz), ca.MX.sym("m", nz), ca.MX.sym("J", nz, nz), ca.MX.sym("mp", nz)
    return ca.Function("rts", [z1, m, J, mp], [m + ca.mtimes(J, z1 - mp)])
