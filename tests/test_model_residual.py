"""The residual force: a small learned force on each cart, a weighted sum of fixed bumps of its
velocity. Its weights are 0 in the plain model (whose numbers stay the same to the bit); it acts
in the one CasADi expression the fits, the plant, the NMPC and the export take; it travels in
the model files, a fit recovers it under its Gaussian prior, and bad weights are refused."""

import dataclasses
import json
import math

import numpy as np
import pytest

from estimation import fit
from estimation.errors import EstimationError
from estimation.fitting.assembly import DEFAULT_SCALE
from estimation.fitting.prior import DEFAULT_PRIOR_SD, prior_rows
from estimation.selection.candidates import EXTENDED_RECIPES, recipe_candidates
from lfjc_opt.cli.main import main
from lfjc_opt.errors import ParameterError
from lfjc_opt.model.eom import MODEL_PARAMETERS, dynamics, parameter_vector
from lfjc_opt.model.integrate import LINEAR_STEP, StepTerms, rk4_sample, sample_step, stick_slip_sample, substeps_for
from lfjc_opt.rig.model_files import load_model
from lfjc_opt.rig.parameters import RESIDUAL_FIELDS, RESIDUAL_SCALES, Parameters
from lfjc_opt.rig.presets import preset
from lfjc_opt.rig.rig_model import RigModel
from lfjc_opt.simulation.experiments import synthesize
from lfjc_opt.simulation.plant import Plant
from mpc import SampleModel

HANDOUT = Parameters.handout()
STICK = dataclasses.replace(HANDOUT, friction_law="stick-slip", Fcoul1=1.0, Fcoul2=0.2)
WEIGHTS = {"Fres1_1": 0.3, "Fres1_2": -0.2, "Fres2_1": 0.05, "Fres2_2": 0.02}


def closed_form(rig: Parameters, cart: int, v: float) -> float:
    """The residual force (N) on cart `cart` of `rig` at velocity `v` (m/s), by hand."""
    return -sum(getattr(rig, f"Fres{cart}_{k}") * (v / s) * math.exp(0.5 * (1.0 - (v / s) ** 2))
                for k, s in enumerate(RESIDUAL_SCALES, start=1))


def test_the_weights_are_model_parameters_in_newtons_and_zero_in_the_plain_rig():
    assert len(RESIDUAL_FIELDS) == 2 * len(RESIDUAL_SCALES) and set(RESIDUAL_FIELDS) <= set(MODEL_PARAMETERS)
    assert MODEL_PARAMETERS[-1] == "stick_softness" and len(MODEL_PARAMETERS) == len(set(MODEL_PARAMETERS))
    assert all(getattr(HANDOUT, n) == 0.0 for n in RESIDUAL_FIELDS)
    assert not StepTerms.of(HANDOUT).residual and StepTerms.of(HANDOUT, ("Fres2_2",)).residual
    assert StepTerms.of(dataclasses.replace(HANDOUT, Fres1_2=0.1)).residual
    rig = dataclasses.replace(STICK, **WEIGHTS)
    p = parameter_vector(rig)
    assert [p[MODEL_PARAMETERS.index(n)] for n in WEIGHTS] == list(WEIGHTS.values())
    assert not parameter_vector(rig, coulomb=False)[[MODEL_PARAMETERS.index(n) for n in RESIDUAL_FIELDS]].any()


@pytest.mark.parametrize("v1, v2", [(0.0, 0.0), (0.004, -0.03), (-0.12, 0.25), (0.9, -0.011)])
def test_the_force_in_the_expression_is_the_closed_form(v1, v2):
    rig = dataclasses.replace(HANDOUT, **WEIGHTS)
    f = dynamics("force", coulomb=False)
    x = np.array([0.0, 0.0, v1, v2])
    a = np.array(f(x, 0.0, parameter_vector(rig))).ravel()
    assert a[2] * rig.Mc + rig.Beq1 * v1 == pytest.approx(closed_form(rig, 1, v1), rel=1e-12, abs=1e-15)
    assert a[3] * rig.Mc2 + rig.Beq2 * v2 == pytest.approx(closed_form(rig, 2, v2), rel=1e-12, abs=1e-15)
    # the stick-slip step takes it with the drive, at the substep's starting velocity
    stick = dataclasses.replace(rig, friction_law="stick-slip", Fcoul1=0.0, Fcoul2=0.0)
    h = 1e-3
    v_next = np.array(stick_slip_sample(h, 1, "force")(x, 0.0, parameter_vector(stick))).ravel()[2]
    assert v_next == pytest.approx((v1 + h * closed_form(stick, 1, v1) / stick.Mc) / (1 + h * stick.Beq1 / stick.Mc),
                                   rel=1e-12, abs=1e-18)


def test_a_cart_at_rest_keeps_its_breakaway_force():
    rig = dataclasses.replace(STICK, Fres1_1=2.0, Fres1_2=-2.0)
    p = parameter_vector(rig)
    step = sample_step(1e-3, 1, "force", StepTerms.of(rig))
    assert abs(float(step(np.zeros(4), 0.99, p)[2])) < 1e-15 and float(step(np.zeros(4), 1.01, p)[2]) > 1e-6


@pytest.mark.parametrize("law", ["stick-slip", "smooth-coulomb"])
def test_zero_weights_give_the_plain_model_to_the_bit(law):
    rig = dataclasses.replace(STICK, friction_law=law, dFstatic1=0.3)
    p = parameter_vector(rig)
    rng = np.random.default_rng(3)
    terms = StepTerms.of(rig)
    plain = sample_step(1e-3, 2, "voltage", terms)
    with_term = sample_step(1e-3, 2, "voltage", dataclasses.replace(terms, residual=True))
    for x, u in zip(rng.normal(0.0, [0.02, 0.02, 0.2, 0.2], (20, 4)), rng.normal(0.0, 3.0, 20)):
        assert np.array_equal(np.array(plain(x, u, p)), np.array(with_term(x, u, p)))
    assert np.array_equal(np.array(rk4_sample(1e-3, 2, residual=False)(x, u, p)),
                          np.array(rk4_sample(1e-3, 2)(x, u, p)))


def test_the_weights_round_trip_through_a_rig_and_a_fitted_model_file(tmp_path):
    rig = dataclasses.replace(STICK, **WEIGHTS)
    rig.save(tmp_path / "rig.json")
    assert Parameters.load(tmp_path / "rig.json") == rig
    assert Parameters.from_dict({"Ks": 100.0}).Fres1_1 == 0.0  # an older file: no residual force
    lab = preset("lab")
    model = dataclasses.replace(lab, params=dataclasses.replace(lab.params, Fres1_2=0.12, Fres2_1=-0.01))
    model.save(tmp_path / "model.json")
    read = load_model(tmp_path / "model.json")
    assert read.input == "force" and read.params == model.params


def test_the_nmpc_model_and_the_plant_take_the_same_force():
    lab = preset("lab")
    rig = RigModel(dataclasses.replace(lab.params, friction_law="smooth-coulomb", Fres1_2=0.3, Fres2_2=0.04),
                   input="force")
    Ts = 0.01
    sm, plant = SampleModel.of_rig(rig, Ts), Plant.of(rig, Ts)
    plain = SampleModel.of_rig(RigModel(dataclasses.replace(rig.params, Fres1_2=0.0, Fres2_2=0.0), input="force"), Ts)
    x, u = np.array([0.01, -0.005, 0.03, -0.02]), 1.0
    moved = np.array(sm.F(x, u, sm.pe)).ravel()
    assert np.allclose(moved, plant.step(x, u), rtol=0.0, atol=1e-5)
    assert np.max(np.abs(moved - np.array(plain.F(x, u, plain.pe)).ravel())) > 1e-4


def test_a_fit_recovers_the_residual_force_under_its_prior():
    true = dataclasses.replace(STICK, Fres1_1=0.6, Fres2_1=0.1)
    log = synthesize("chirp", true, duration=2.0, amplitude=3.0, seed=1, signal_options={"f0": 0.5, "f1": 6.0})
    free = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2")
    plain = fit(log, STICK, free, objective="prediction")
    learned = fit(log, STICK, free + RESIDUAL_FIELDS, objective="prediction")
    assert learned.usable and learned.cost < 0.5 * plain.cost
    assert learned.prior["Fres1_1"] == (0.0, 0.5) and learned.prior["Fres2_2"] == (0.0, 0.05)
    fitted = learned.to_parameters()
    speeds = np.linspace(0.01, 0.1, 10)  # the sliding friction where the chirp drives the carts
    for cart in (1, 2):
        def drag(rig: Parameters, v: float) -> float:
            return getattr(rig, f"Fcoul{cart}") + getattr(rig, f"Beq{cart}") * v - closed_form(rig, cart, v)
        def error(rig: Parameters) -> float:
            return max(abs(drag(rig, v) - drag(true, v)) for v in speeds)
        peak = max(abs(closed_form(true, cart, v)) for v in speeds)
        assert error(fitted) < 0.25 * peak < error(plain.to_parameters())
    assert learned.estimates["Fres1_1"] == pytest.approx(0.6, rel=0.15)


def test_bad_weights_are_refused_naming_them():
    with pytest.raises(ParameterError, match="Fres1_2 must be a number"):
        Parameters(Fres1_2="0.1")
    with pytest.raises(ParameterError, match="Fres2_1"):
        Parameters(Fres2_1=math.nan)
    with pytest.raises(ParameterError, match="unknown parameter.*Fres1_3"):  # one weight too many
        Parameters.from_dict({"Fres1_3": 0.1})
    log = synthesize("chirp", STICK, duration=0.5, amplitude=3.0, seed=2)
    with pytest.raises(EstimationError, match="prior_sd of Fres1_1"):
        fit(log, STICK, ("Ks", "Fres1_1"), objective="prediction", prior_sd={"Fres1_1": -1.0})


def test_the_residual_recipe_is_a_named_option_outside_the_default_list():
    every = recipe_candidates(extended=True)
    assert "residual-force" in EXTENDED_RECIPES and "residual-force" not in recipe_candidates()
    assert set(RESIDUAL_FIELDS) <= set(every["residual-force"]["also_free"])
    assert every["residual-force"]["friction_law"] == "stick-slip"
    assert not any(set(RESIDUAL_FIELDS) & set(opts["also_free"]) for opts in recipe_candidates().values())


@pytest.mark.parametrize("command", [["mpc", "--nonlinear", "--estimator", "mhe", "--N", "10", "--duration", "0.3",
                                      "--step", "0.02", "--json"],
                                     ["export", "--nonlinear", "--N", "10", "--json"]])
def test_the_nmpc_and_its_export_take_a_model_file_with_the_residual_force(tmp_path, capsys, command):
    lab = preset("lab").with_limit(8.0)
    path = tmp_path / "model.json"
    dataclasses.replace(lab, params=dataclasses.replace(lab.params, Fres1_1=0.3, Fres2_2=0.05)).save(path)
    out = ["--out", str(tmp_path / "c")] if command[0] == "export" else []
    assert main([command[0], "--params", str(path), *command[1:], *out]) == 0
    report = json.loads(capsys.readouterr().out)
    if command[0] == "mpc":
        assert report["NMPC"]["fallbacks"] == 0 and report["NMPC"]["backend_errors"] == 0
    else:
        assert (tmp_path / "c" / "lfjc_mpc_model.c").stat().st_size > 0


def test_a_steep_residual_force_asks_for_shorter_substeps():
    steep = dataclasses.replace(HANDOUT, Fres1_1=30.0)  # slope 30 e^½ / 0.03 N·s/m on the IP02 cart
    rate = 30.0 * math.exp(0.5) / RESIDUAL_SCALES[0] / steep.Mc
    assert substeps_for(0.01, HANDOUT) < substeps_for(0.01, steep) == math.ceil(0.01 * rate / LINEAR_STEP)


def test_the_weights_prior_is_at_the_nominal_models_weights_with_the_typical_scale():
    nominal = dataclasses.replace(STICK, Fres1_1=0.2)
    free = ("Ks", "Fres1_1", "Fres2_2")
    _, alone = prior_rows(None, free, np.ones(3), 2.0, DEFAULT_PRIOR_SD, DEFAULT_SCALE)
    assert alone == {"Fres1_1": (0.0, 0.5), "Fres2_2": (0.0, 0.05)}  # no nominal model: only the weights, at 0
    _, both = prior_rows(nominal, free, np.ones(3), 2.0, {"Fres2_2": 2.0}, DEFAULT_SCALE)
    assert both == {"Ks": (STICK.Ks, DEFAULT_PRIOR_SD * STICK.Ks), "Fres1_1": (0.2, 0.5), "Fres2_2": (0.0, 0.1)}
