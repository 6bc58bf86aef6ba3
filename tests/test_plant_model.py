"""The CasADi model: Jacobian-derived A, B against the closed form; ZOH; simulation."""

import dataclasses

import numpy as np
import pytest
import scipy.signal
from hypothesis import given
from hypothesis import strategies as st

from lfjc_opt import (
    Parameters,
    Plant,
    c2d_zoh,
    dynamics,
    oscillation_from_physical,
    parameter_vector,
    physical_from_oscillation,
    state_space,
)
from lfjc_opt.simulation.plant import simulate_states


def closed_form(p: Parameters, input: str) -> tuple[np.ndarray, np.ndarray]:
    """The handout's A and B (6.2 questions 1 and 2), typed by hand from the equations."""
    Mc, M2 = p.Mc, p.Mc2
    emf = p.emf_damping if input == "voltage" else 0.0
    gain = p.force_gain if input == "voltage" else 1.0
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                  [-p.Ks / Mc, p.Ks / Mc, -(p.Beq1 + emf) / Mc, 0],
                  [p.Ks / M2, -p.Ks / M2, 0, -p.Beq2 / M2]])
    return A, np.array([[0], [0], [gain / Mc], [0]])


rigs = st.builds(
    Parameters,
    Ks=st.floats(1.0, 1000.0), Beq1=st.floats(0.0, 20.0), Beq2=st.floats(0.0, 10.0),
    M_cart_IP02=st.floats(0.1, 3.0), M_cart_LFJ=st.floats(0.1, 3.0),
    Kg=st.floats(1.0, 10.0), Rm=st.floats(0.5, 10.0), Fcoul1=st.floats(0.0, 3.0),
)


@given(rigs, st.sampled_from(["voltage", "force"]))
def test_jacobian_equals_closed_form(p, input):
    A, B = closed_form(p, input)
    m = state_space(p, input=input)
    np.testing.assert_allclose(m.A, A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(m.B, B, rtol=1e-12, atol=1e-12)


def test_coulomb_friction_opposes_motion():
    p = Parameters(Fcoul1=1.0, Fcoul2=0.5)
    f = dynamics("force", v_coulomb=p.v_coulomb)
    moving = np.array(f([0, 0, 0.1, -0.1], 0.0, parameter_vector(p))).ravel()
    viscous_only = np.array(f([0, 0, 0.1, -0.1], 0.0, parameter_vector(p, coulomb=False))).ravel()
    assert moving[2] == pytest.approx(viscous_only[2] - 1.0 / p.Mc, rel=1e-9)
    assert moving[3] == pytest.approx(viscous_only[3] + 0.5 / p.Mc2, rel=1e-9)


@pytest.mark.parametrize("Ts", [1e-3, 0.01, 0.05])
def test_zoh_matches_scipy(Ts):
    m = state_space()
    Ad, Bd = c2d_zoh(m.A, m.B, Ts)
    ref = scipy.signal.cont2discrete((m.A, m.B, m.C, m.D), Ts, method="zoh")
    np.testing.assert_allclose(Ad, ref[0], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Bd, ref[1], rtol=1e-10, atol=1e-14)


def test_free_oscillation_matches_analytic_solution():
    p = Parameters.handout()
    t = np.arange(5001) / 1000
    x = simulate_states(p, t, np.zeros_like(t), [0, 0.01, 0, 0], clamp_cart=True)
    wn, z = oscillation_from_physical(p.Ks, p.Beq2, p.Mc2)
    wd = wn * np.sqrt(1 - z**2)
    x2 = 0.01 * np.exp(-z * wn * t) * (np.cos(wd * t) + z * wn / wd * np.sin(wd * t))
    np.testing.assert_allclose(x[:, 1], x2, atol=1e-9)  # RK4, one substep per ms
    assert np.all(x[:, 0] == 0) and np.all(x[:, 2] == 0)


def test_driven_simulation_matches_exact_zoh():
    p = Parameters.handout()
    Ts = 1e-3
    rng = np.random.default_rng(1)
    u = rng.uniform(-3, 3, 2000)
    x = Plant(p, Ts).run(np.zeros(4), u)
    m = state_space(p)
    Ad, Bd = c2d_zoh(m.A, m.B, Ts)
    xe = np.zeros((u.size + 1, 4))
    for k, uk in enumerate(u):
        xe[k + 1] = Ad @ xe[k] + Bd[:, 0] * uk
    np.testing.assert_allclose(x, xe, atol=1e-9)


def test_plant_saturates_voltage():
    p = Parameters(v_max=2.0)
    plant = Plant(p, 0.01)
    assert np.array_equal(plant.step(np.zeros(4), 50.0), plant.step(np.zeros(4), 2.0))
    assert plant.applied(-7.0) == -2.0


def test_oscillation_relations_invert():
    p = dataclasses.replace(Parameters.handout(), Ks=87.0, Beq2=2.3)
    wn, zeta = oscillation_from_physical(p.Ks, p.Beq2, p.Mc2)
    Ks, Beq2 = physical_from_oscillation(wn, zeta, p.Mc2)
    assert (Ks, Beq2) == (pytest.approx(87.0, rel=1e-12), pytest.approx(2.3, rel=1e-12))


def test_plant_step_rejects_bad_state_and_nan_input():
    from lfjc_opt import LfjcError, ShapeError
    plant = Plant(Parameters.handout(), 0.01)
    with pytest.raises(ShapeError, match=r"shape \(4,\)"):
        plant.step(np.zeros(3), 0.0)
    with pytest.raises(LfjcError, match="NaN"):
        plant.step(np.zeros(4), float("nan"))


def test_default_substeps_follow_the_dynamics():
    from lfjc_opt.model.integrate import substeps_for
    p = Parameters.handout()
    assert substeps_for(1e-3, p) == 1 and substeps_for(0.01, p) == 5
    assert substeps_for(1e-3, dataclasses.replace(p, Fcoul1=2.0)) > 3  # stiff smooth friction
    x_fine = Plant(p, 0.01, substeps=50).run(np.zeros(4), np.ones(100))
    np.testing.assert_allclose(Plant(p, 0.01).run(np.zeros(4), np.ones(100)), x_fine, atol=1e-8)
