"""The model's frequency response: transfer functions against their closed forms, the grid
evaluation, resonance / anti-resonance, the CasADi response function, python-control."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lfjc_opt import (
    LfjcError,
    Parameters,
    frequency_response,
    modes,
    parameter_vector,
    poles,
    state_space,
    transfer_function,
)
from lfjc_opt.analysis.frequency import response_function, transfer_functions
from lfjc_opt.errors import OutputNameError, ParameterError

RIG = dataclasses.replace(Parameters.handout(), Ks=185.0, Beq1=6.2, Beq2=0.9, Mc2_offset=0.05)


def _closed_form(p: Parameters, input: str):
    """xc and x2 over the input from the EOM by hand: D(s) = (Mc s + B1)(Mc2 s² + B2 s + K) + K (Mc2 s + B2)."""
    b1 = p.Beq1 + (p.emf_damping if input == "voltage" else 0.0)
    g = p.force_gain if input == "voltage" else 1.0
    load = np.array([p.Mc2, p.Beq2, p.Ks])
    D = np.polyadd(np.polymul([p.Mc, b1], load), p.Ks * np.array([p.Mc2, p.Beq2]))
    den = np.append(D, 0.0) / (p.Mc * p.Mc2)  # times s: the integrator
    return g * load / (p.Mc * p.Mc2), np.array([g * p.Ks]) / (p.Mc * p.Mc2), den


@pytest.mark.parametrize("input", ["voltage", "force"])
def test_transfer_functions_match_the_closed_form(input):
    num_xc, num_x2, den = _closed_form(RIG, input)
    G = transfer_functions(RIG, input)
    np.testing.assert_allclose(G["xc"].num, num_xc, rtol=1e-9)
    np.testing.assert_allclose(G["x2"].num, num_x2, rtol=1e-9)
    for tf in G.values():
        np.testing.assert_allclose(tf.den, den, rtol=1e-9, atol=1e-9)
        assert tf.den[-1] == 0.0 and tf.poles[0] == 0.0  # the integrator, exactly
    assert G["xc"].unit == "m/V"  # per V of the logged input, whatever its kind


def test_velocity_transfer_functions_cancel_the_integrator():
    xc, dxc = transfer_function(RIG, "xc"), transfer_function(RIG, "dxc")
    np.testing.assert_allclose(dxc.num, xc.num, rtol=1e-12)
    np.testing.assert_allclose(dxc.den, xc.den[:-1], rtol=1e-12)
    assert dxc.unit == "(m/s)/V" and abs(dxc.poles).min() > 1.0
    f = np.array([0.3, 3.0, 30.0])
    r = frequency_response(RIG, f, ("xc", "dxc"))
    np.testing.assert_allclose(r.response["dxc"], 2j * np.pi * f * r.response["xc"], rtol=1e-12)


@given(st.floats(50, 400), st.floats(1, 10), st.floats(0.2, 3), st.floats(-0.3, 0.3))
def test_grid_evaluation_matches_the_polynomials(Ks, Beq1, Beq2, dm):
    rig = dataclasses.replace(Parameters.handout(), Ks=Ks, Beq1=Beq1, Beq2=Beq2, Mc2_offset=dm)
    f = np.geomspace(0.05, 50, 25)
    r = frequency_response(rig, f)
    for name in ("xc", "x2"):
        np.testing.assert_allclose(r.response[name], transfer_function(rig, name)(2j * np.pi * f), rtol=1e-8)


def test_modes_are_the_poles_and_the_load_carts_zeros():
    m = modes(RIG)
    assert m.antiresonance.wn == pytest.approx(np.sqrt(RIG.Ks / RIG.Mc2), rel=1e-10)
    assert m.antiresonance.zeta == pytest.approx(RIG.Beq2 / (2 * np.sqrt(RIG.Ks * RIG.Mc2)), rel=1e-9)
    lam = poles(state_space(RIG))
    pair = lam[lam.imag > 0][0]
    assert m.resonance.wn == pytest.approx(abs(pair), rel=1e-10)
    assert m.resonance.zeta == pytest.approx(-pair.real / abs(pair), rel=1e-10)
    assert m.resonance.hz == pytest.approx(m.resonance.wn / (2 * np.pi))
    assert m.resonance.wd == pytest.approx(pair.imag, rel=1e-10)
    assert modes(RIG, "force").resonance.zeta < m.resonance.zeta  # the back-EMF damps the voltage-driven rig
    # a heavily damped rig has no complex zeros
    assert modes(dataclasses.replace(RIG, Beq2=40.0)).antiresonance is None


def test_casadi_response_function_matches_the_linearised_model():
    f = np.array([0.5, 3.1, 12.0])
    for input in ("voltage", "force"):
        expected = frequency_response(RIG, f, ("xc", "x2", "dxc", "dx2"), input)
        H = response_function(input)
        for k, fk in enumerate(f):
            re, im = (np.array(v).ravel() for v in H(parameter_vector(RIG, coulomb=False), 2 * np.pi * fk))
            for j, name in enumerate(("xc", "x2", "dxc", "dx2")):
                assert re[j] + 1j * im[j] == pytest.approx(expected.response[name][k], rel=1e-10)


def test_python_control_agrees():
    control = pytest.importorskip("control", reason="python-control (the optional 'control' extra) is not installed")
    f = np.geomspace(0.1, 30, 40)
    ours = frequency_response(RIG, f)
    for name in ("xc", "x2"):
        G = transfer_function(RIG, name)
        theirs = G.to_control()
        np.testing.assert_allclose(theirs(2j * np.pi * f), ours.response[name], rtol=1e-9)
        np.testing.assert_allclose(np.sort_complex(control.poles(theirs)), np.sort_complex(G.poles), atol=1e-9)
        np.testing.assert_allclose(np.sort_complex(control.zeros(theirs)), np.sort_complex(G.zeros), atol=1e-9)
    ss = state_space(RIG).to_control()
    mag, phase, omega = control.frequency_response(ss[0, 0], 2 * np.pi * f)
    np.testing.assert_allclose(mag, ours.gain("xc"), rtol=1e-9)


def test_bad_requests_are_our_errors():
    with pytest.raises(OutputNameError, match="valid outputs: xc, x2, dxc, dx2"):
        transfer_function(RIG, "x3")
    with pytest.raises(ParameterError, match="positive"):
        frequency_response(RIG, [0.0, 1.0])
    with pytest.raises(LfjcError, match="Parameters or a StateSpace"):
        frequency_response("rig", [1.0])
    with pytest.raises(OutputNameError, match="no output 'dx2'"):
        frequency_response(RIG, [1.0]).gain("dx2")
