"""The extended model's terms: per-direction Coulomb levels, a cubic spring, position-dependent
forces. Each is 0 in the plain model (whose numbers stay the same to the bit), acts in the
CasADi expression every user takes, travels in the rig file, and a fit recovers it."""

import dataclasses
import warnings

import numpy as np
import pytest

from estimation import fit
from estimation.selection.candidates import EXTENDED_RECIPES, RECIPES, recipe_candidates
from lfjc_opt.errors import ParameterError
from lfjc_opt.model.eom import MODEL_PARAMETERS, dynamics, parameter_vector
from lfjc_opt.model.integrate import StepTerms, stick_slip_sample
from lfjc_opt.rig.model_files import load_model
from lfjc_opt.rig.parameters import EXTENDED_FIELDS, Parameters
from lfjc_opt.simulation.experiments import synthesize

HANDOUT = Parameters.handout()
STICK = dataclasses.replace(HANDOUT, friction_law="stick-slip", Fcoul1=1.0, Fcoul2=0.2)


def test_every_extended_term_is_a_model_parameter_and_zero_in_the_plain_rig():
    assert set(EXTENDED_FIELDS) <= set(MODEL_PARAMETERS) and MODEL_PARAMETERS[-1] == "stick_softness"
    p = parameter_vector(HANDOUT)
    assert all(p[MODEL_PARAMETERS.index(n)] == 0.0 for n in EXTENDED_FIELDS)


def test_the_coulomb_level_differs_by_direction_in_the_stick_slip_step():
    F = stick_slip_sample(1e-3, 1, "force")
    rig = dataclasses.replace(STICK, dFcoul1=0.5)  # forward 1.5 N, backward 0.5 N
    p = parameter_vector(rig)
    at_rest = np.zeros(4)
    assert abs(float(F(at_rest, 1.0, p)[2])) < 1e-15  # a push of 1 N forward stays within 1.5 N: held
    assert float(F(at_rest, -1.0, p)[2]) < 0.0  # backward it exceeds 0.5 N: the cart slides
    # sliding, the friction's impulse is the level of the direction of motion
    h, damping = 1e-3, 1.0 + 1e-3 * rig.Beq1 / rig.Mc
    for sign, level in ((1.0, 1.5), (-1.0, 0.5)):
        v_next = float(F(np.array([0.0, 0.0, 0.1 * sign, 0.0]), 0.0, p)[2])
        assert v_next == pytest.approx(sign * (0.1 - h * level / rig.Mc) / damping, rel=1e-12)


def test_the_smooth_law_takes_the_same_per_direction_levels():
    f = dynamics("force", v_coulomb=1e-3)
    rig = dataclasses.replace(STICK, friction_law="smooth-coulomb", dFcoul1=0.5)
    p = parameter_vector(rig)
    forward = float(f([0, 0, 0.05, 0], 0.0, p)[2]) * rig.Mc + rig.Beq1 * 0.05
    backward = float(f([0, 0, -0.05, 0], 0.0, p)[2]) * rig.Mc - rig.Beq1 * 0.05
    assert forward == pytest.approx(-1.5, rel=1e-6) and backward == pytest.approx(0.5, rel=1e-6)
    below = dataclasses.replace(rig, dFcoul1=-1.5)  # backward level 2.5 N, forward max(-0.5, 0) = 0
    assert float(f([0, 0, 0.05, 0], 0.0, parameter_vector(below))[2]) * rig.Mc == pytest.approx(-rig.Beq1 * 0.05)


def test_the_cubic_spring_and_the_track_forces_act_on_the_carts():
    f = dynamics("force", coulomb=False)
    rig = dataclasses.replace(HANDOUT, Ks3=2e5, Ktrack1=3.0, Ktrack2=7.0)
    x = np.array([0.02, -0.01, 0.0, 0.0])
    d = 0.03
    spring = rig.Ks * d + rig.Ks3 * d ** 3
    a = np.array(f(x, 0.0, parameter_vector(rig))).ravel()
    assert a[2] * rig.Mc == pytest.approx(-spring - 3.0 * 0.02, rel=1e-9)
    assert a[3] * rig.Mc2 == pytest.approx(spring + 7.0 * 0.01, rel=1e-9)


def test_the_extended_terms_travel_in_the_rig_file(tmp_path):
    rig = dataclasses.replace(STICK, dFcoul1=0.1, dFcoul2=-0.05, Ks3=1e4, Ktrack1=0.5, Ktrack2=-0.2)
    rig.save(tmp_path / "rig.json")
    assert Parameters.load(tmp_path / "rig.json") == rig
    assert Parameters.from_dict({"Ks": 100.0}).dFcoul1 == 0.0  # an older file: the plain model
    with pytest.raises(ParameterError, match="viscous"):
        Parameters(friction_law="viscous", dFcoul1=0.1)


def test_a_cubic_spring_is_no_longer_linear_and_a_fit_recovers_it_into_the_model_file(tmp_path):
    true = dataclasses.replace(HANDOUT, Ks=120.0, Ks3=4e5, Ktrack1=2.0)
    assert StepTerms.of(true).cubic and not StepTerms.of(HANDOUT).cubic and StepTerms.of(HANDOUT, ("Ks3",)).cubic
    assert StepTerms.of(true).extended and not StepTerms.of(HANDOUT).extended
    log = synthesize("chirp", true, duration=2.0, amplitude=3.0, seed=1, signal_options={"f0": 1.0, "f1": 8.0})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain = fit(log, HANDOUT, ("Ks", "Beq1", "Beq2"))
    extended = fit(log, HANDOUT, ("Ks", "Beq1", "Beq2", "Ks3", "Ktrack1"))
    assert extended.usable and extended.estimates["Ks3"] == pytest.approx(4e5, rel=0.1)
    assert extended.estimates["Ktrack1"] == pytest.approx(2.0, rel=0.1)
    assert extended.estimates["Ks"] == pytest.approx(120.0, rel=0.02) and extended.cost < 0.5 * plain.cost
    path = tmp_path / "fitted.json"
    extended.to_model(str(path), [log.name]).save(path)
    read = load_model(path, "voltage").params
    assert (read.Ks3, read.Ktrack1) == (extended.estimates["Ks3"], extended.estimates["Ktrack1"])


def test_the_extended_recipes_are_named_options_outside_the_default_list():
    default, every = recipe_candidates(), recipe_candidates(extended=True)
    assert list(default) == list(RECIPES) and list(every) == list(RECIPES) + list(EXTENDED_RECIPES)
    for name, (_, terms) in EXTENDED_RECIPES.items():
        assert set(terms) <= set(every[name]["also_free"]) and every[name]["friction_law"] == "stick-slip"
    assert not any(set(EXTENDED_FIELDS) & set(opts["also_free"]) for opts in default.values())
