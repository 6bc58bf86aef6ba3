"""A nominal model as a Gaussian prior (a MAP fit): its rows pull the estimates as the
precisions say, the intervals include it, the report shows prior, posterior and the shift;
and an estimate on a bound reports a one-sided interval."""

import dataclasses
import math

import pytest
from test_estimation_common import HANDOUT, driven, released

from estimation import EstimationError, fit
from estimation.results.integrity import one_sided
from estimation.results.report import prior_shifts, report_rows
from lfjc_opt.cli.main import main
from lfjc_opt.io.labset import LabSetError, read_lab_set
from lfjc_opt.io.readers import write_log

LOG = driven(3, duration=2.0)


@pytest.fixture(scope="module")
def plain():
    return fit(LOG, HANDOUT, ("Ks",))


def _prior_file(folder, Ks):
    path = folder / "nominal.json"
    dataclasses.replace(HANDOUT, Ks=Ks).save(path)
    return str(path)


def test_a_prior_as_precise_as_the_data_meets_them_halfway(plain, tmp_path):
    """One parameter, a prior 3 standard errors off the data's estimate with the data's own
    precision: the posterior lies halfway (1.5 se from each) and its standard error is 1/√2 of
    the data's, as for two Gaussian measurements."""
    ks, se = plain.estimates["Ks"], plain.stderr["Ks"]
    centre = ks + 3 * se
    r = fit(LOG, HANDOUT, ("Ks",), prior=_prior_file(tmp_path, centre), prior_sd=se / centre)
    assert r.usable
    assert r.estimates["Ks"] == pytest.approx(ks + 1.5 * se, abs=0.15 * se)
    assert r.stderr["Ks"] == pytest.approx(se / math.sqrt(2), rel=0.1)
    assert r.prior["Ks"] == pytest.approx((centre, se))
    assert prior_shifts(r)["Ks"] == pytest.approx(-1.5, abs=0.15)
    text = str(r)
    assert f"moved {prior_shifts(r)['Ks']:+.2f} prior sd" in text and "-> posterior" in text
    assert r.to_dict()["prior"]["Ks"]["shift"] == pytest.approx(prior_shifts(r)["Ks"])


def test_a_tight_prior_holds_the_estimate_and_a_loose_one_leaves_the_data(plain, tmp_path):
    nominal = _prior_file(tmp_path, 150.0)
    tight = fit(LOG, HANDOUT, ("Ks",), prior=nominal, prior_sd=1e-8)
    loose = fit(LOG, HANDOUT, ("Ks",), prior=nominal, prior_sd=100.0)
    assert tight.estimates["Ks"] == pytest.approx(150.0, rel=1e-4)
    assert tight.stderr["Ks"] < plain.stderr["Ks"] / 10  # the interval includes the prior
    assert loose.estimates["Ks"] == pytest.approx(plain.estimates["Ks"], abs=0.05 * plain.stderr["Ks"])


def test_a_preset_is_a_prior_and_the_recipe_records_it():
    r = fit(LOG, HANDOUT, ("Ks", "Beq2"), prior="handout", prior_sd={"Ks": 0.1})
    assert r.prior["Ks"] == pytest.approx((HANDOUT.Ks, 0.1 * HANDOUT.Ks))
    assert r.prior["Beq2"] == pytest.approx((HANDOUT.Beq2, 0.3 * HANDOUT.Beq2))  # the default 30 %
    assert r.settings["prior"] == "handout" and r.settings["prior_sd"] == {"Ks": 0.1}


def test_a_prior_fixes_the_direction_the_data_do_not_determine():
    """A release with the IP02 cart clamped gives the load cart's Ks/Mc2 and Beq2/Mc2 only: its
    mass is refused as unidentifiable, the fix named; with a prior on it the fit is usable, the
    mass stays at the prior, the ratios come from the data and the prior's spread carries into
    Ks's interval."""
    truth = dataclasses.replace(HANDOUT, Mc2_offset=0.1 * HANDOUT.Mc2)  # the prior (handout) 9 % light
    log = released(rig=truth)
    with pytest.raises(EstimationError, match="Mc2 with a prior"):
        fit(log, HANDOUT, ("Mc2", "Ks", "Beq2"), experiment="free-oscillation")
    r = fit(log, HANDOUT, ("Mc2", "Ks", "Beq2"), prior="handout", prior_sd={"Mc2": 0.02},
            experiment="free-oscillation")
    assert r.usable, r.why_unusable()
    est, se = r.estimates, r.stderr
    assert est["Mc2"] == pytest.approx(HANDOUT.Mc2, abs=0.1 * se["Mc2"])  # the data cannot move it
    assert est["Ks"] / est["Mc2"] == pytest.approx(truth.Ks / truth.Mc2, rel=5e-3)
    assert est["Beq2"] / est["Mc2"] == pytest.approx(truth.Beq2 / truth.Mc2, rel=2e-2)
    assert se["Ks"] / est["Ks"] == pytest.approx(0.02, rel=0.2)  # the scale's spread is the prior's


@pytest.mark.parametrize("options, message", [
    ({"prior": "no-such-rig"}, "not a preset or a readable model file"),
    ({"prior": "handout", "prior_sd": {"Mc": 0.1}}, "not free"),
    ({"prior": "handout", "prior_sd": -1.0}, "positive number"),
])
def test_a_bad_prior_is_refused_naming_it(options, message):
    with pytest.raises(EstimationError, match=message):
        fit(LOG, HANDOUT, ("Ks",), **options)


def test_a_lab_set_names_its_prior_and_the_command_line_takes_it(tmp_path, capsys):
    write_log(LOG, tmp_path / "run.csv")
    (tmp_path / "lab.toml").write_text('[rig]\nparams = "handout"\nprior = "handout"\n[[log]]\npath = "run.csv"\n'
                                       'columns = {t = "t", vm = "vm", xc = "xc", x2 = "x2"}\nrole = "train"\n',
                                       encoding="utf-8")
    assert read_lab_set(tmp_path / "lab.toml").prior == "handout"
    assert main(["fit", "--set", str(tmp_path / "lab.toml"), "--free", "Ks", "--input", "voltage",
                 "--prior-sd", "0.2"]) == 0
    out = capsys.readouterr().out
    assert "prior handout" in out and "moved" in out
    (tmp_path / "bad.toml").write_text('[rig]\nprior = 3\n[[log]]\npath = "run.csv"\ncolumns = {t = "t", vm = "vm", '
                                       'xc = "xc"}\nrole = "train"\n', encoding="utf-8")
    with pytest.raises(LabSetError, match="prior"):
        read_lab_set(tmp_path / "bad.toml")


def test_an_estimate_on_a_bound_has_a_one_sided_interval(plain):
    assert one_sided(0.0, 0.2, 0.0, math.inf) == pytest.approx((0.0, 1.6448536 * 0.2))
    assert one_sided(5.0, 0.2, 0.5, 5.0) == pytest.approx((5.0 - 1.6448536 * 0.2, math.inf))
    at_zero = dataclasses.replace(plain, estimates={"Ks": 0.0}, bound_hits=("Ks",), bounds={"Ks": (0.0, math.inf)})
    row = report_rows(at_zero)[0]
    assert row["ci95"] == pytest.approx([0.0, 1.6448536 * plain.stderr["Ks"]])
