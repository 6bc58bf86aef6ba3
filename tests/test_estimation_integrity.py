"""A fit is reported usable only when it is one: garbage data, a start on a bound, nothing free.

Each case is a way a fit used to be reported "converged" and written as the fitted rig.
"""

import dataclasses
import json
import warnings

import numpy as np
import pytest
from test_estimation_common import HANDOUT, driven, released

from estimation import FitWarning, PlausibilityWarning, UnusableFitError, fit, free_oscillation, identify
from estimation.errors import EstimationError
from estimation.results.integrity import ESTIMATE_PROBLEMS, Problem, assess, overall_status
from lfjc_opt import Parameters
from lfjc_opt.cli.main import main
from lfjc_opt.errors import ParameterError


def _quiet_fit(*args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        return fit(*args, **kwargs)


@pytest.fixture(scope="module")
def chirp():
    return driven(2, duration=2.0)


@pytest.fixture(scope="module")
def dead(chirp):
    """A dead encoder: both positions read zero while the input drives the carts."""
    return dataclasses.replace(chirp, xc=np.zeros(chirp.n), x2=np.zeros(chirp.n), name="dead")


def _codes(result):
    return {p.code for p in result.problems}


def test_a_good_fit_is_usable_and_says_so(chirp):
    r = fit(chirp, HANDOUT)
    assert r.usable and r.status == "converged" and not r.problems and r.bound_hits == ()
    assert r.start == {"Ks": HANDOUT.Ks, "Beq1": HANDOUT.Beq1, "Beq2": HANDOUT.Beq2}


def test_dead_encoder_is_not_a_fit(dead):
    with pytest.warns(FitWarning, match="not usable"):
        r = fit(dead, HANDOUT)
    assert not r.usable and r.status != "converged"
    assert "poor_fit" in _codes(r)
    with pytest.raises(UnusableFitError, match=r"status .*fit below the 50 % floor"):
        r.to_parameters()
    with pytest.raises(UnusableFitError):
        r.model()


def test_pure_noise_positions_are_not_a_fit(chirp):
    rng = np.random.default_rng(0)
    noise = dataclasses.replace(chirp, xc=1e-3 * rng.standard_normal(chirp.n), x2=1e-3 * rng.standard_normal(chirp.n))
    r = _quiet_fit(noise, HANDOUT)
    assert not r.usable and "poor_fit" in _codes(r)
    assert r.status != "converged" and len(_codes(r)) >= 2  # and it is unidentifiable or non-physical


def test_all_zero_free_oscillation_did_not_move_and_is_unidentifiable():
    log = released(0)
    zero = dataclasses.replace(log, x2=np.zeros(log.n), xc=np.zeros(log.n))
    r = _quiet_fit(zero, HANDOUT, ("Ks", "Beq2"), experiment="free-oscillation")
    assert r.status == "not_moved" and {"not_moved", "unidentifiable"} <= _codes(r)
    assert r.fit_percent["x2"] == 100.0  # the fit % alone would have passed it
    assert "no information on Ks" in r.why_unusable()


def test_a_fit_that_ends_on_a_bound_is_flagged(chirp):
    r = _quiet_fit(chirp, HANDOUT, ("Ks", "Beq1", "Beq2"), start=dataclasses.replace(HANDOUT, Ks=0.001))
    assert r.status == "on_bound" and r.bound_hits == ("Ks",)
    assert r.estimates["Ks"] == pytest.approx(r.bounds["Ks"][0])
    assert r.start["Ks"] == 0.001
    row = next(row for row in r.to_dict()["parameters"] if row["name"] == "Ks")
    assert row["bound_hit"] is True
    assert "HIT" in str(r)


@pytest.mark.parametrize("stop", ["converged", "max_iterations", "stalled", "non_finite"])
def test_status_names_the_estimates_problem_whatever_the_solvers_stop(stop):
    """The precedence that keeps a status off the last bits of the iteration path: a problem with
    the estimates first, then the solver's stop, then a poor fit."""
    bound, poor = Problem("on_bound", "Ks on its bound"), Problem("poor_fit", "fit below the floor")
    assert overall_status(stop, (bound, Problem("unidentifiable", "…"), poor)) == "on_bound"
    assert overall_status(stop, (poor,)) == ("poor_fit" if stop == "converged" else stop)
    assert overall_status(stop, ()) == stop
    for code in ESTIMATE_PROBLEMS:
        assert overall_status(stop, (Problem(code, ""), poor)) == code


def test_nothing_free_is_not_a_fit(chirp):
    r = fit(chirp, HANDOUT, ())
    assert r.status == "no_free_parameters" and not r.usable
    with pytest.raises(UnusableFitError, match="nothing was fitted"):
        r.to_parameters()


def test_a_start_that_is_already_optimal_is_said_not_flagged():
    theta = np.array([160.0, 1.1])
    problems, notes = assess(("Ks", "Beq2"), theta, theta, np.zeros(2), np.full(2, np.inf), theta,
                             np.array([0.1, 0.01]), np.diag([1e-6, 1e-6]), {"x2": 99.0}, True)
    assert problems == () and "start already passed" in notes[0]
    problems, _ = assess(("Ks", "Beq2"), theta, theta, np.zeros(2), np.full(2, np.inf), theta,
                         np.array([0.1, 0.01]), np.diag([1e-6, 1e-6]), {"x2": 20.0}, True)
    assert [p.code for p in problems] == ["not_moved", "poor_fit"]


def test_cli_unusable_fit_exits_1_and_writes_nothing_unless_forced(tmp_path, dead, capsys):
    dead.to_csv(tmp_path / "dead.csv")
    out = tmp_path / "fitted.json"
    assert main(["fit", str(tmp_path / "dead.csv"), "--out", str(out)]) == 1
    captured = capsys.readouterr()
    assert not out.exists() and "not written" in captured.err and "UNUSABLE FIT" in captured.out
    assert main(["fit", str(tmp_path / "dead.csv"), "--out", str(out), "--force", "--json"]) == 1
    data = json.loads(out.read_text())
    assert data["unusable_fit"]["status"] != "converged"
    assert json.loads(capsys.readouterr().out)["usable"] is False
    with pytest.raises(ParameterError, match="unusable"):
        Parameters.load(out)


def test_cli_free_with_no_names_is_a_clear_error(tmp_path, chirp, capsys):
    chirp.to_csv(tmp_path / "run.csv")
    assert main(["fit", str(tmp_path / "run.csv"), "--free", ","]) == 2
    assert "--free ',' has an empty item" in capsys.readouterr().err


def test_identify_warns_when_the_inputs_look_like_mm_and_ms(capsys):
    with pytest.warns(PlausibilityWarning) as record:
        identify(6.95, 4.79, 366.3)
    messages = [str(w.message) for w in record]
    assert len(messages) == 2 and "given in mm" in messages[0] and "in ms" in messages[1]
    assert main(["identify", "--p1", "6.95", "--p2", "4.79", "--period", "366.3"]) == 0
    err = capsys.readouterr().err
    assert "lfjc-opt: warning: peak p1 = 6.95 m" in err and "0.3663 s" in err
    with warnings.catch_warnings():
        warnings.simplefilter("error", PlausibilityWarning)
        identify(0.00695, 0.00479, 0.3663)  # the same in metres and seconds: no warning


def test_identify_with_no_finite_result_is_a_clear_error():
    with pytest.raises(EstimationError, match="no finite stiffness"), pytest.warns(PlausibilityWarning, match="period"):
        identify(1e-300, 1e-301, 1e-300)


def test_free_oscillation_rejects_a_wide_peak_window_and_positions_not_in_metres():
    log = released(0)
    with pytest.raises(EstimationError, match="quarter of the oscillation's period"):
        free_oscillation(log, half_window=0.2)
    with pytest.raises(EstimationError, match="in m"):
        free_oscillation(dataclasses.replace(log, x2=1e3 * log.x2))
    with pytest.raises(EstimationError, match="is driven"):
        free_oscillation(driven(0, duration=2.0))
