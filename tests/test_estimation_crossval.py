"""Leave-one-run-out cross-validation of fit configurations on the prediction metric, on short
synthetic runs (noise 2e-5 m, 22.75 µm quantisation, 1 kHz) where the right configuration is known."""

import dataclasses

import pytest
from test_estimation_common import HANDOUT, TRUE, driven

from estimation import EstimationError, cross_validate
from estimation.selection.crossval import peak_input, recipe_candidates

#: Three short runs of the true rig; the wrong candidate holds Ks at a value 25 % off.
RUNS = tuple(dataclasses.replace(driven(seed, duration=1.5), name=f"run{seed}") for seed in (7, 8, 9))
WRONG_KS = dataclasses.replace(HANDOUT, Ks=0.75 * TRUE.Ks)
CANDIDATES = {
    "Ks held wrong": {"params": WRONG_KS, "free": ("Beq1", "Beq2")},
    "Ks free": {"params": HANDOUT, "free": ("Ks", "Beq1", "Beq2")},
}


@pytest.fixture(scope="module")
def cv():
    return cross_validate(RUNS, CANDIDATES, common={"objective": "prediction"})


def test_cross_validation_picks_the_right_configuration_and_refits_it_on_every_run(cv):
    assert cv.best == "Ks free"
    assert cv.runs == ("run7", "run8", "run9")
    assert all(len(cv.scores[n]) == 3 and all(set(s) == {"xc", "x2"} for s in cv.scores[n]) for n in CANDIDATES)
    assert cv.mean["Ks free"] > 95 and cv.mean["Ks free"] > cv.mean["Ks held wrong"] + 5
    assert cv.refit.estimates["Ks"] == pytest.approx(TRUE.Ks, rel=0.02)
    assert len(cv.refit.logs) == 3
    assert set(cv.to_dict()["candidates"]) == set(CANDIDATES) and cv.to_dict()["best"] == "Ks free"
    assert cv.table().splitlines()[0].startswith("* Ks free")


def test_a_near_tie_goes_to_the_first_listed_candidate():
    same = {"first": {"free": ("Ks", "Beq1", "Beq2")}, "second": {"free": ("Ks", "Beq1", "Beq2"), "horizon": 0.21}}
    cv = cross_validate(RUNS[:2], same, common={"objective": "prediction", "params": HANDOUT}, tie=50.0)
    assert cv.best == "first"


@pytest.mark.parametrize("runs, candidates, message", [
    (RUNS[:1], CANDIDATES, "at least two"),
    (RUNS, {}, "at least one candidate"),
    (RUNS, {"bad": {"segments": 3}}, "unknown fit option"),
    (["a.csv", "b.csv"], CANDIDATES, r"takes Log objects \(read files with lfjc_opt.read_log\), got str 'a.csv'"),
    ((RUNS[0], RUNS[0]), CANDIDATES, "a Log is given twice"),
])
def test_bad_cross_validation_input_is_a_clear_error(runs, candidates, message):
    with pytest.raises(EstimationError, match=message):
        cross_validate(runs, candidates)


def test_recipe_candidates_try_input_limits_below_the_largest_command():
    plain, limited = recipe_candidates(), recipe_candidates(8.0)
    assert not any("input_limit" in opts for opts in plain.values())
    limits = [opts["input_limit"] for opts in limited.values() if "input_limit" in opts]
    assert set(limits) == {4.0, 6.0} and len(limited) == len(plain) + 2
    first, options = next(iter(limited.items()))  # the physical law is the preferred one
    assert first == "stick-slip, spring zero, input limit 4" and options["friction_law"] == "stick-slip"
    assert options["also_free"] == ("x2_offset",) and next(iter(plain)) == "stick-slip, spring zero"
    assert peak_input(RUNS) == pytest.approx(max(float(abs(log.vm).max()) for log in RUNS))
    with pytest.raises(EstimationError, match="peak_input"):
        recipe_candidates(0.0)
