"""The stick-slip law: a cart at rest holds until its breakaway force, the time-stepping step
against an independent event-based simulator (tests/stick_slip_reference.py), stops, the
softness of a fit, and the rig fields that state the law."""

import dataclasses
import json

import casadi as ca
import numpy as np
import pytest
import stick_slip_reference as reference

from lfjc_opt import ParameterError, Parameters, load_model
from lfjc_opt.model.eom import MODEL_PARAMETERS, dynamics, parameter_vector
from lfjc_opt.model.integrate import StepTerms, sample_step, stick_slip_sample
from lfjc_opt.rig.sampling import with_values
from lfjc_opt.simulation.plant import Plant, simulate_states

STICK = dataclasses.replace(Parameters.handout(), friction_law="stick-slip")
#: A force-input rig in the lab's volt units, and the same for the event-based simulator.
RIG = dict(Mc=0.97, Mc2=0.57, Ks=150.0, Beq1=5.0, Beq2=3.7, Fcoul1=0.6, Fcoul2=0.8, dF1=0.2, dF2=0.3, vs1=0.01,
           vs2=0.01, x2_offset=1.5e-3)
NAMES = {"dF1": "dFstatic1", "dF2": "dFstatic2", "vs1": "v_stribeck1", "vs2": "v_stribeck2"}


def rig(values: dict = RIG, **extra) -> Parameters:
    """The toolkit's rig of the simulator's `values`."""
    return with_values(dataclasses.replace(STICK, **extra), {NAMES.get(k, k): v for k, v in values.items()
                                                              if k not in ("xc_max", "xc_min")})


def prbs(n: int, hold: int, amplitude: float, seed: int) -> np.ndarray:
    levels = np.random.default_rng(seed).uniform(-amplitude, amplitude, n // hold + 1)
    return np.repeat(levels, hold)[:n]


@pytest.mark.parametrize("input", ["force", "voltage"])
def test_a_cart_at_rest_stays_until_its_breakaway_force_and_starts_within_1_percent_of_it(input):
    # a slow ramp on the IP02 cart, the load cart all but uncoupled (the spring at 1 µN/m), the
    # lab rig's 4.66 µm encoders
    params = dataclasses.replace(STICK, Ks=1e-6, Fcoul1=0.6, dFstatic1=0.2, Fcoul2=0.1, enc_res_c=4.66e-6)
    gain = params.force_gain if input == "voltage" else 1.0
    t = np.arange(0.0, 12.0, 1e-3)
    u = 0.07 * t / gain  # a force rising 0.07 N/s: 0.01 % of the breakaway force per 10 ms
    x = simulate_states(params, t, u, input=input)[:, 0]
    force = gain * np.concatenate([[0.0], u[:-1]])  # the force that acted up to each sample
    below = force <= params.Fstatic1
    assert np.max(np.abs(x[below])) < 1e-12  # at rest, exactly, up to the breakaway force
    first = np.flatnonzero(np.abs(x) > 1e-9)[0]
    assert params.Fstatic1 < force[first] <= 1.001 * params.Fstatic1
    count = np.flatnonzero(np.abs(x) >= params.enc_res_c)[0]  # the encoder sees it move
    assert force[count] <= 1.01 * params.Fstatic1


def test_the_step_agrees_with_an_event_based_simulator():
    u = prbs(2500, 50, 2.5, seed=1)
    exact = reference.simulate(RIG, 1e-3, u)
    stepped = simulate_states(rig(), np.arange(u.size) * 1e-3, u, input="force")
    span = np.ptp(exact[:, :2], axis=0)
    assert np.all(span > 2e-3)  # both carts move, and stick
    assert np.all(np.max(np.abs(stepped[:, :2] - exact[:, :2]), axis=0) < 0.01 * span)
    stuck = [np.mean(exact[:, 2 + i] == 0.0) for i in range(2)]
    assert 0.05 < stuck[0] < 0.95 and 0.05 < stuck[1] < 0.95
    assert np.allclose([np.mean(np.abs(stepped[:, 2 + i]) < 1e-12) for i in range(2)], stuck, atol=0.02)


def test_a_stop_holds_the_cart_inelastically_and_agrees_with_the_event_based_simulator():
    stop = 4e-3
    u = np.concatenate([np.full(400, 3.0), np.full(300, 3.5), np.full(500, -3.0), np.full(300, 3.0)])
    exact = reference.simulate({**RIG, "xc_max": stop}, 1e-3, u)
    stepped = Plant(rig(xc_max=stop), 1e-3, input="force").run(np.zeros(4), u[:-1])
    assert np.max(exact[:, 0]) == pytest.approx(stop, abs=1e-12) and np.max(stepped[:, 0]) <= stop + 1e-12
    held = slice(250, 700)  # pushed into the stop at 3 V and more: held there
    assert np.all(np.abs(stepped[held, 0] - stop) < 1e-12) and np.all(np.abs(stepped[held, 2]) < 1e-12)
    assert np.min(stepped[700:1200, 0]) < stop - 2e-3  # pulled off it
    assert np.max(np.abs(stepped[:, :2] - exact[:, :2])) < 0.01 * np.ptp(exact[:, :2])
    # a rig without the stop goes through where it stands
    assert np.max(simulate_states(rig(), np.arange(u.size) * 1e-3, u, input="force")[:, 0]) > stop + 1e-3


def test_the_softness_smooths_the_step_and_vanishes_at_zero():
    F = stick_slip_sample(1e-3, 1, "force", coulomb=True, stribeck=True, stops=(False, True, False, False))
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u")
    p = parameter_vector(rig(xc_max=0.01))
    at_rest = np.zeros(4)
    within = 0.5 * 0.8  # half the IP02 cart's breakaway force
    soft = [float(F(at_rest, within, np.r_[p[:-1], delta])[2]) for delta in (1.0, 0.1, 0.01, 0.0)]
    assert soft[0] > soft[1] > soft[2] > soft[3] == 0.0  # a soft step creeps, less the sharper it is
    jac = ca.Function("J", [x, u], [ca.jacobian(F(x, u, np.r_[p[:-1], 0.3]), ca.vertcat(x, u))])
    frictionless = parameter_vector(dataclasses.replace(STICK, xc_max=0.01), softness=0.0)
    J_free = ca.Function("J", [x, u], [ca.jacobian(F(x, u, frictionless), ca.vertcat(x, u))])
    assert np.all(np.isfinite(np.array(jac(at_rest, within)))) and np.all(np.isfinite(np.array(J_free(at_rest, 0.0))))


def test_the_rig_chooses_its_step_and_the_smooth_form_has_the_same_parameters():
    assert StepTerms.of(Parameters.handout()) == StepTerms(coulomb=False)
    terms = StepTerms.of(rig(xc_max=0.01))
    assert terms.law == "stick-slip" and terms.stribeck and terms.stops == (False, True, False, False)
    assert StepTerms.of(STICK, free=("dFstatic1",)).stribeck
    viscous = rig({k: v for k, v in RIG.items() if k not in ("Fcoul1", "Fcoul2", "dF1", "dF2")})
    t = np.arange(0.0, 1.0, 1e-3)
    u = 2.0 * np.sin(6.0 * t)
    rk4 = sample_step(1e-3, 1, "force", StepTerms(coulomb=False))
    smooth = np.asarray(rk4.mapaccum(t.size - 1)(np.zeros(4), u[:-1], parameter_vector(viscous)))
    # the semi-implicit step is first order: within 0.2 % of the motion at 1 kHz
    assert np.max(np.abs(simulate_states(viscous, t, u, input="force")[1:, :2] - smooth[:2].T)) < 2e-3 * np.ptp(smooth[0])
    f = dynamics("force", v_coulomb=5e-3, stribeck=True)
    v = 2e-3
    p = parameter_vector(rig())
    expected = (-5.0 * v - (0.6 + 0.2 * np.exp(-(v / 0.01) ** 2)) * np.tanh(v / 5e-3) - 150.0 * (-1.5e-3)) / 0.97
    assert float(f([0, 0, v, 0], 0.0, p)[2]) == pytest.approx(expected, rel=1e-12)
    assert len(MODEL_PARAMETERS) == p.size


def test_rig_fields_state_the_law_and_refuse_what_it_does_not_have(tmp_path):
    with pytest.raises(ParameterError, match="friction_law must be one of viscous, smooth-coulomb, stick-slip"):
        Parameters(friction_law="lugre")
    with pytest.raises(ParameterError, match="'viscous' has no Coulomb"):
        Parameters(friction_law="viscous", Fcoul1=0.2)
    with pytest.raises(ParameterError, match="stick-slip law's step only"):
        Parameters(xc_max=0.1)
    with pytest.raises(ParameterError, match="xc_min .* must lie below xc_max"):
        dataclasses.replace(STICK, xc_min=0.1, xc_max=0.05)
    with pytest.raises(ParameterError, match="Fstatic1 is derived"):
        Parameters.from_dict({"Fstatic1": 0.5})
    params = rig(xc_max=0.04)
    assert params.Fstatic1 == pytest.approx(0.8) and params.xc_min == -np.inf
    params.save(tmp_path / "rig.json")
    data = json.loads((tmp_path / "rig.json").read_text())
    assert data["friction_law"] == "stick-slip" and data["xc_max"] == 0.04 and data["xc_min"] is None
    assert Parameters.load(tmp_path / "rig.json") == params == load_model(tmp_path / "rig.json").params
