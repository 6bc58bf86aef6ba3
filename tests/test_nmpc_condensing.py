"""The RTI's compiled preparation against the condensed QP written out densely: Γ, Φ and γ
stacked stage by stage from the stage linearisations, and the QP's data, the prediction and a
target trajectory's linear term as the products of their definition (the O(N³) way, kept here
only)."""

import dataclasses
import math

import numpy as np
import pytest

from lfjc_opt import Parameters
from mpc import NMPC
from mpc.nonlinear.condensing import condensing, prediction, tracking
from mpc.nonlinear.sample_model import stage_linearisation

pytestmark = pytest.mark.filterwarnings("ignore::mpc.PlausibilityWarning")

RIG = dataclasses.replace(Parameters.handout(), Fcoul1=0.8, Fcoul2=1.0, v_coulomb=1e-3)
N = 12


def dense(controller: NMPC, Xbar: np.ndarray, Ubar: np.ndarray, pe: np.ndarray) -> dict[str, np.ndarray]:
    """The QP's data from Γ (4N, N), Φ (4N, 4) and γ (4N,) built stage by stage."""
    L = stage_linearisation(controller.sample_model)
    Gam, Phi, gam = np.zeros((4 * N, N)), np.zeros((4 * N, 4)), np.zeros(4 * N)
    G, F, g = np.zeros((4, N)), np.eye(4), np.zeros(4)
    stages = []
    for k in range(N):
        xn, A, B = (np.array(v) for v in L(Xbar[:, k], Ubar[k], pe))
        B, c = B[:, 0], xn[:, 0] - A @ Xbar[:, k] - B[:, 0] * Ubar[k]
        G, F, g = A @ G, A @ F, A @ g + c
        G[:, k] += B
        Gam[4 * k:4 * k + 4], Phi[4 * k:4 * k + 4], gam[4 * k:4 * k + 4] = G, F, g
        stages.append((A, B, c))
    W = np.kron(np.eye(N), controller.Q)
    W[-4:, -4:] = controller.lqr.P
    C = np.kron(np.eye(N), np.array([row for row, _ in controller.limits.soft_rows()]))
    e = np.tile([1.0, 1.0, 0.0, 0.0], N)
    H = 2.0 * (Gam.T @ W @ Gam + controller.R * np.eye(N))
    return {"H": H, "Hx": 2.0 * Gam.T @ W @ Phi, "qg": 2.0 * Gam.T @ W @ gam, "qr": 2.0 * Gam.T @ W @ e,
            "AsT": (C @ Gam).T, "Sx": C @ Phi, "Sg": C @ gam, "Hsum": H.sum(axis=1), "Assum": (C @ Gam).sum(axis=1),
            "A": np.hstack([s[0] for s in stages]), "B": np.column_stack([s[1] for s in stages]),
            "c": np.column_stack([s[2] for s in stages]), "Gam": Gam, "Phi": Phi, "gam": gam, "W": W, "e": e}


@pytest.fixture(scope="module")
def case():
    """An NMPC (rate limit, three soft rows per stage), random stage points near the limits, and
    the compiled preparation's outputs there beside the dense ones."""
    controller = NMPC(RIG, 0.01, N, du_max=1.0, x_max=0.3, deflection_max=0.02, deadline=math.inf)
    rng = np.random.default_rng(4)
    Xbar = rng.uniform(-1, 1, (4, N)) * np.array([[0.2], [0.2], [0.3], [0.3]])
    Ubar = rng.uniform(-5, 5, N)
    pe = controller.sample_model.pe.copy()
    pe[-1] = 0.3                                           # an input offset
    C = np.array([row for row, _ in controller.limits.soft_rows()])
    fun = condensing(controller.sample_model, N, controller.Q, controller.lqr.P, controller.R, C)
    out = {name: np.array(v) for name, v in zip(fun.name_out(), fun(Xbar, Ubar[None, :], pe))}
    return controller, out, dense(controller, Xbar, Ubar, pe), rng


@pytest.mark.parametrize("name", ["H", "Hx", "qg", "qr", "AsT", "Sx", "Sg", "Hsum", "Assum", "A", "B", "c"])
def test_the_condensed_data_are_the_dense_products(case, name):
    """Every output of the preparation within 1e-12 (relative to its largest entry) of the product of its definition."""
    _, out, ref, _ = case
    got, want = out[name].reshape(ref[name].shape), ref[name]
    assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))


def test_the_prediction_is_phi_x_plus_gamma_u_plus_gamma(case):
    """The forward recursion on the stages' A, B, c: ``Φ x + Γ (U + δ) + γ`` (inputs δ V higher)."""
    _, out, ref, rng = case
    x, U, shift = rng.normal(size=4) * 0.1, rng.uniform(-5, 5, N), 0.2
    X = np.array(prediction(N)(out["A"], out["B"], out["c"], x, U, shift))[:, 0]
    want = ref["Phi"] @ x + ref["Gam"] @ (U + shift) + ref["gam"]
    assert np.max(np.abs(X - want)) <= 1e-12 * np.max(np.abs(want))


def test_a_target_trajectory_adds_two_gamma_w_x_ref(case):
    """The adjoint recursion on the stages' A, B: ``2 Γ' W X_r``, X_r the states [r_k, r_k, 0, 0]."""
    controller, out, ref, rng = case
    r = rng.uniform(-0.1, 0.1, N)
    t = np.array(tracking(N, controller.Q, controller.lqr.P)(out["A"], out["B"], r))[:, 0]
    want = 2.0 * ref["Gam"].T @ ref["W"] @ (np.repeat(r, 4) * ref["e"])
    assert np.max(np.abs(t - want)) <= 1e-12 * np.max(np.abs(want))


@pytest.mark.parametrize("horizon", [1, 2, N])
def test_a_held_trajectory_is_the_scalar_target(horizon):
    """A trajectory holding one value (through the adjoint recursion) and that value as a scalar
    (through q_r) give the same plan within 1e-9 V, also prepared at a shifted trajectory."""
    scalar, held = (NMPC(RIG, 0.01, horizon, du_max=1.0, x_max=0.3, deflection_max=0.02, compile=False)
                    for _ in range(2))
    x = np.array([0.01, 0.012, 0.05, -0.02])
    for k in range(5):
        u = scalar.step(x, 0.04)
        v = held.step(x, np.full(horizon + 1, 0.04))
        assert abs(u - v) <= 1e-9 and np.max(np.abs(scalar.plan - held.plan)) <= 1e-9
        x = scalar.trajectory[0]


def test_the_per_stage_functions_do_not_grow_with_the_horizon():
    """What the C export runs stage by stage: the same work array and instruction count at any
    N (the horizon is the loops' length, not the functions' size)."""
    def sizes(n: int) -> list[tuple[int, int]]:
        steps = NMPC(RIG, 0.01, n, du_max=1.0, x_max=0.3, deflection_max=0.02, compile=False).condensing_steps
        return [(getattr(steps, f.name).sz_w(), getattr(steps, f.name).n_instructions()) for f in dataclasses.fields(steps)]
    assert sizes(5) == sizes(40)
