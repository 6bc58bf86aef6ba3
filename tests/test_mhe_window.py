"""The MHE's window pass (the stage-by-stage Kalman filter and RTS smoother, the Cholesky
gains) against a straightforward dense solution of the same linearised window problem: on a
window of the friction rig driven by a square wave, with the default estimated parameters."""

import dataclasses

import numpy as np
import pytest

from lfjc_opt import Parameters
from lfjc_opt.simulation.plant import Plant, Sensor
from mpc import MHE
from mpc.nonlinear.sample_model import stage_linearisation

RIG = dataclasses.replace(Parameters.handout(), Fcoul1=0.8, Fcoul2=1.0, v_coulomb=1e-3)
Ts, M = 0.01, 20
#: The noise levels, given to the MHE and used by the dense solution: σ_u (V), the encoders' σ
#: (m), the additive state noise's σ, the parameters' random-walk steps per sample.
INPUT_STD, MEASUREMENT_STD, STATE_STD = 0.2, 3e-5, 1e-6
STEPS = {"Fcoul1": 0.02, "Fcoul2": 0.02, "Ks": 0.2, "input_offset": 0.005}


def window(mhe: MHE, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A linearisation trajectory Z~ (nz, M+1) near a real run (the true states with an offset
    and the nominal parameters perturbed), its inputs U (M,) and readings Y (2, M+1)."""
    rng = np.random.default_rng(seed)
    sensor, plant, x = Sensor(), Plant(RIG, Ts), np.array([0.01, 0.008, 0.0, 0.0])
    quantise, noise = sensor.quantiser(RIG), sensor.noise((M + 1, 2), rng)
    U = 3.0 * np.sign(np.sin(2 * np.pi * np.arange(M) / M)) + 0.3 * rng.normal(size=M)
    X, Y = np.zeros((4, M + 1)), np.zeros((2, M + 1))
    for k in range(M + 1):
        X[:, k], Y[:, k] = x, quantise(x[:2] + noise[k])
        if k < M:
            x = plant.step(x, U[k])
    theta = np.array([mhe.pe0[mhe.sample_model.index(n)] for n in mhe.names])
    Zt = np.vstack([X + rng.normal(0.0, [[1e-4], [1e-4], [1e-3], [1e-3]], X.shape),
                    np.repeat((theta * (1.0 + 0.05 * rng.normal(size=theta.size)) + 0.01)[:, None], M + 1, 1)])
    return Zt, U, Y


def dense_solution(mhe: MHE, Zt, U, Y, zbar, Pi) -> np.ndarray:
    """The minimiser of the window's linearised problem as one dense Gaussian conditioning:
    the prior of the stacked trajectory z_0 … z_M (mean and covariance from z̄, Π, A_j, c_j,
    W_j) updated by the position readings Y (2, n) of its first n samples at once."""
    nz, nth = mhe.nz, mhe.nz - 4
    theta = [mhe.sample_model.index(n) for n in mhe.names]
    L = stage_linearisation(mhe.sample_model, theta)
    su, W0, V = INPUT_STD, STATE_STD ** 2 * np.eye(4), MEASUREMENT_STD ** 2 * np.eye(2)
    Wth = np.diag([STEPS[n] for n in mhe.names]) ** 2
    n = Y.shape[1]
    mean, cov = [zbar], np.zeros((nz * (M + 1), nz * (M + 1)))
    cov[:nz, :nz] = Pi
    for j in range(M):
        pe = mhe.pe0.copy()
        pe[theta] = Zt[4:, j]
        F, A4, B, G = (np.array(v) for v in L(Zt[:4, j], U[j], pe))
        A = np.block([[A4, G], [np.zeros((nth, 4)), np.eye(nth)]])
        W = np.zeros((nz, nz))
        W[:4, :4], W[4:, 4:] = su ** 2 * B @ B.T + W0, Wth
        c = np.concatenate([F[:, 0], Zt[4:, j]]) - A @ Zt[:, j]
        mean.append(A @ mean[-1] + c)
        rows = slice(nz * j, nz * (j + 1))
        nxt = slice(nz * (j + 1), nz * (j + 2))
        cov[nxt, :nz * (j + 1)] = A @ cov[rows, :nz * (j + 1)]
        cov[:nz * (j + 1), nxt] = cov[nxt, :nz * (j + 1)].T
        cov[nxt, nxt] = A @ cov[rows, rows] @ A.T + W
    mu = np.concatenate(mean)
    H = np.zeros((2 * n, nz * (M + 1)))
    for j in range(n):
        H[2 * j:2 * j + 2, nz * j:nz * j + 2] = np.eye(2)
    S = H @ cov @ H.T + np.kron(np.eye(n), V)
    post = mu + cov @ H.T @ np.linalg.solve(S, Y.T.reshape(-1) - H @ mu)
    return post.reshape(M + 1, nz).T


@pytest.mark.parametrize("seed", [0, 1])
def test_the_window_pass_is_the_dense_solution_of_the_linearised_problem(seed):
    """forward then finish: every smoothed state and parameter within 1e-9 of the dense
    solution's, relative to each quantity's size over the window; the next window's arrival
    mean (the filter's first prediction) the dense mean of z_1 given the first reading; the
    newest sample's prediction the sample map's."""
    mhe = MHE(RIG, Ts, M, input_std=INPUT_STD, measurement_std=MEASUREMENT_STD, state_std=STATE_STD,
              parameter_std=STEPS)
    forward, finish = mhe.window_functions[:2]
    Zt, U, Y = window(mhe, seed)
    zbar = Zt[:, 0] + np.concatenate([[2e-5, -1e-5, 1e-4, 0.0], np.zeros(mhe.nz - 4)])
    m_prior, P_last, _, m_post, J, F_last = forward(Zt, U[None, :], Y[:, :M], zbar, mhe.Pi0, mhe.pe0)
    Z = np.array(finish(m_prior, P_last, Y[:, M], m_post, J))
    reference = dense_solution(mhe, Zt, U, Y, zbar, mhe.Pi0)
    scale = np.max(np.abs(reference), axis=1, keepdims=True)
    assert np.max(np.abs(Z - reference) / scale) < 1e-9
    assert np.max(np.abs(Z - Zt)[2:4]) > 1e-4                        # the step moves the trajectory
    first = dense_solution(mhe, Zt, U, Y[:, :1], zbar, mhe.Pi0)[:, 1]
    assert np.max(np.abs(np.array(m_prior)[:, 0] - first) / scale[:, 0]) < 1e-9
    pe = mhe.pe0.copy()
    pe[[mhe.sample_model.index(n) for n in mhe.names]] = Zt[4:, M - 1]
    predicted = np.array(mhe.sample_model.F(Zt[:4, M - 1], U[M - 1], pe))[:, 0]
    assert np.allclose(np.array(F_last)[:, 0], predicted, rtol=1e-12, atol=1e-15)
