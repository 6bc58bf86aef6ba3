"""Leave-one-run-out cross-validation of fit configurations on the prediction metric, on short
synthetic runs (noise 2e-5 m, 22.75 µm quantisation, 1 kHz) where the right configuration is known:
the choice, test runs scored apart and never choosing, reference models, failed candidates and
why, a subset by name, and the same numbers in this process and on a process pool."""

import dataclasses

import numpy as np
import pytest
from test_estimation_common import HANDOUT, TRUE, driven

from estimation import EstimationError, cross_validate, fit
from estimation.fitting.prediction import moving_outputs, prediction_fit
from estimation.selection.candidates import RECIPES, peak_input, recipe_candidates, select_candidates
from estimation.selection.crossval import Fold, chained, fold_score, follows
from estimation.selection.options import FALLBACK_RECIPES
from lfjc_opt.parallel.executors import InProcess, ProcessPool
from lfjc_opt.rig.rig_model import RigModel

#: Three short runs of the true rig; the wrong candidate holds Ks at a value 25 % off.
RUNS = tuple(dataclasses.replace(driven(seed, duration=1.5), name=f"run{seed}") for seed in (7, 8, 9))
WRONG_KS = dataclasses.replace(HANDOUT, Ks=0.75 * TRUE.Ks)
CANDIDATES = {
    "Ks held wrong": {"params": WRONG_KS, "free": ("Beq1", "Beq2")},
    "Ks free": {"params": HANDOUT, "free": ("Ks", "Beq1", "Beq2")},
}
#: A test run of a rig whose spring is the "wrong" candidate's: that candidate predicts it best.
SOFT = dataclasses.replace(TRUE, Ks=WRONG_KS.Ks)
TEST_RUN = dataclasses.replace(driven(11, duration=1.5, rig=SOFT), name="soft")


@pytest.fixture(scope="module")
def cv():
    return cross_validate(RUNS, CANDIDATES, common={"objective": "prediction"}, test=[TEST_RUN],
                          references={"truth": RigModel(TRUE)}, executor=InProcess())


def test_cross_validation_picks_the_right_configuration_and_refits_it_on_every_run(cv):
    assert cv.best == "Ks free"
    assert cv.runs == ("run7", "run8", "run9")
    assert all(len(cv.scores[n]) == 3 and all(set(s) == {"xc", "x2"} for s in cv.scores[n]) for n in CANDIDATES)
    assert cv.mean["Ks free"] > 95 and cv.mean["Ks free"] > cv.mean["Ks held wrong"] + 5
    assert cv.refit.estimates["Ks"] == pytest.approx(TRUE.Ks, rel=0.02)
    assert len(cv.refit.logs) == 3  # the runs only: never the test run
    assert set(cv.to_dict()["candidates"]) == set(CANDIDATES) and cv.to_dict()["best"] == "Ks free"
    assert cv.table().splitlines()[1].startswith("* Ks free")


def test_a_test_run_is_scored_apart_and_never_chooses(cv):
    assert cv.test_runs == ("soft",)
    # on the test run the other candidate is far better, and the choice stays with the runs' scores
    assert cv.test_mean["Ks held wrong"] > cv.test_mean["Ks free"] + 5 and cv.best == "Ks free"
    assert all(len(cv.test_scores[n]) == 1 and set(cv.test_scores[n][0]) == {"xc", "x2"} for n in CANDIDATES)
    without = cross_validate(RUNS, CANDIDATES, common={"objective": "prediction"}, executor=InProcess())
    assert without.scores == cv.scores and without.best == cv.best and without.test_runs == ()
    assert without.refit.estimates == cv.refit.estimates  # the kept fit on all runs is the refit
    header = cv.table().splitlines()[0]
    assert "test soft" in header and "test soft" not in without.table()
    data = cv.to_dict()
    assert data["test_runs"] == ["soft"] and data["candidates"]["Ks free"]["test_mean"] == pytest.approx(
        cv.test_mean["Ks free"])


def test_a_reference_model_is_scored_the_same_way_and_never_chosen(cv):
    truth = cv.references["truth"]
    assert len(truth) == 3 and all(v > 95 for d in truth for v in d.values())
    assert cv.best in CANDIDATES and "truth (reference)" in cv.table().splitlines()[-1]
    assert cv.reference_test["truth"][0]["xc"] < cv.test_scores["Ks held wrong"][0]["xc"]  # the soft rig's run
    with pytest.raises(EstimationError, match="force-input model"):
        cross_validate(RUNS, CANDIDATES, references={"lab": RigModel(HANDOUT, "force")}, executor=InProcess())
    with pytest.raises(EstimationError, match="RigModel"):
        cross_validate(RUNS, CANDIDATES, references={"lab": HANDOUT}, executor=InProcess())


def test_a_failed_candidate_says_why():
    candidates = {"ok": {"free": ("Ks", "Beq1", "Beq2")},
                  "one iteration": {"free": ("Ks", "Beq1", "Beq2"), "max_iter": 1},
                  "windows too long": {"free": ("Ks", "Beq1", "Beq2"), "horizon": 5.0}}
    cv = cross_validate(RUNS[:2], candidates, common={"objective": "prediction", "params": HANDOUT},
                        executor=InProcess())
    assert cv.best == "ok" and cv.failures["ok"] == {}
    assert set(cv.failures["one iteration"]) == {"held out run7", "held out run8"}
    assert all("did not converge" in why for why in cv.failures["one iteration"].values())
    assert "horizon 5.0 s" in cv.failures["windows too long"]["held out run7"]
    lines = {line.split()[0]: line for line in cv.table().splitlines()[1:]}
    assert "failed: held out run7: the fit did not converge" in lines["one"]
    assert "failed: held out run7: horizon 5.0 s" in lines["windows"]
    assert cv.to_dict()["candidates"]["one iteration"]["mean"] is None
    with pytest.raises(EstimationError, match="no candidate gave a usable fit.*one iteration: held out run7"):
        cross_validate(RUNS[:2], {"one iteration": candidates["one iteration"]},
                       common={"objective": "prediction", "params": HANDOUT}, executor=InProcess())


def test_a_fallback_is_fitted_only_when_no_candidate_fits_every_fold():
    common = {"objective": "prediction", "params": HANDOUT}
    failing = {"one iteration": {"free": ("Ks", "Beq1", "Beq2"), "max_iter": 1}}
    spare = {"Ks free": {"free": ("Ks", "Beq1", "Beq2")}}
    rescued = cross_validate(RUNS[:2], failing, common=common, fallback=spare, executor=InProcess())
    assert rescued.best == "Ks free" and rescued.fallback == ("Ks free",)
    assert list(rescued.candidates) == ["one iteration", "Ks free"] and rescued.mean["Ks free"] > 95
    assert rescued.recipe == spare["Ks free"] and rescued.refit.estimates["Ks"] == pytest.approx(TRUE.Ks, rel=0.02)
    assert rescued.to_dict()["fallback"] == ["Ks free"]
    unneeded = cross_validate(RUNS[:2], spare, common=common, fallback=failing, executor=InProcess())
    assert unneeded.fallback == () and list(unneeded.scores) == ["Ks free"]  # never fitted
    with pytest.raises(EstimationError, match="no candidate gave a usable fit.*one iteration: held out run7"):
        cross_validate(RUNS[:2], failing, common=common, fallback={"also one": failing["one iteration"]},
                       executor=InProcess())
    with pytest.raises(EstimationError, match="'Ks free' is both a candidate and a fallback"):
        cross_validate(RUNS[:2], spare, common=common, fallback=spare, executor=InProcess())


def test_its_own_pool_starts_one_worker_per_chain_of_fits_up_to_its_share_of_the_cores(monkeypatch):
    from estimation.selection import crossval  # noqa: PLC0415

    sizes = []

    class Recorded(InProcess):
        def __init__(self, workers):
            sizes.append(workers)

    monkeypatch.setattr(crossval, "ProcessPool", Recorded)
    candidates = {"Ks free": CANDIDATES["Ks free"], "u_sat too": {**CANDIDATES["Ks free"], "also_free": ("u_sat",)}}
    for cores in (1, 8):
        monkeypatch.setattr(crossval, "default_workers", lambda cores=cores: cores)
        cross_validate(RUNS, candidates, common={"objective": "prediction"})
    # the fit on all runs and one chain per held-out run (the u_sat fit follows the other's)
    assert sizes == [min(4, crossval.WORKERS_PER_CORE), 4]


def test_the_scores_are_the_same_on_a_process_pool():
    candidates = {"Ks free": CANDIDATES["Ks free"], "one iteration": {**CANDIDATES["Ks free"], "max_iter": 1}}
    kw = dict(common={"objective": "prediction"}, test=[TEST_RUN])
    serial = cross_validate(RUNS, candidates, executor=InProcess(), **kw)
    seen = []
    with ProcessPool(2) as pool:
        parallel = cross_validate(RUNS, candidates, executor=pool, callback=lambda *a: seen.append(a), **kw)
    assert parallel.scores == serial.scores and parallel.test_scores == serial.test_scores
    assert parallel.failures == serial.failures and parallel.best == serial.best
    assert parallel.refit.estimates == serial.refit.estimates
    assert parallel.refit.robust_stderr == serial.refit.robust_stderr  # the kept fit travels whole
    assert sorted(done for done, *_ in seen) == list(range(1, 9)) and {total for _, total, *_ in seen} == {8}


def test_a_near_tie_goes_to_the_first_listed_candidate():
    same = {"first": {"free": ("Ks", "Beq1", "Beq2")}, "second": {"free": ("Ks", "Beq1", "Beq2"), "horizon": 0.21}}
    cv = cross_validate(RUNS[:2], same, common={"objective": "prediction", "params": HANDOUT}, tie=50.0,
                        executor=InProcess())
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


def test_recipe_candidates_set_no_input_limit_and_list_every_recipe_in_order():
    recipes = recipe_candidates(fallback=True)
    assert list(recipe_candidates()) == list(RECIPES)  # every recipe described, in the tie order
    assert list(recipes) == list(RECIPES) + list(FALLBACK_RECIPES)  # the fallbacks after them
    assert not any("input_limit" in opts for opts in recipes.values())  # a limit is the rig's, never a rule of the logs
    first, options = next(iter(recipes.items()))  # the physical law is the preferred one
    assert first == "stick-slip" and options["friction_law"] == "stick-slip"
    assert options["also_free"] == ("x2_offset",) and options["weighting"] == "noise"
    assert recipes["smooth-coulomb"] == {**options, "friction_law": "smooth-coulomb", "v_coulomb": 5e-3}
    assert recipes["saturation"] == {**options, "also_free": ("x2_offset", "u_sat")}  # identified, not a rule
    assert recipes["stribeck"] == {**options, "also_free": ("x2_offset", "dFstatic1", "dFstatic2"), "v_stribeck": 0.05}
    assert peak_input(RUNS) == pytest.approx(max(float(abs(log.vm).max()) for log in RUNS))


def test_a_subset_of_candidates_by_name_keeps_their_order():
    recipes = recipe_candidates(fallback=True)
    assert list(select_candidates(recipes, ["smooth-coulomb", "stick-slip"])) == ["stick-slip", "smooth-coulomb"]
    with pytest.raises(EstimationError, match="no candidate 'tanh'; candidates: stick-slip, saturation, stribeck, smooth-coulomb"):
        select_candidates(recipes, ["stick-slip", "tanh"])
    with pytest.raises(EstimationError, match="at least one"):
        select_candidates(recipes, [])


def test_group_folds_hold_out_whole_groups_and_score_every_run_by_the_fit_without_its_group():
    groups = ["a", "b", "b"]
    cv = cross_validate(RUNS, {"Ks free": CANDIDATES["Ks free"]}, common={"objective": "prediction"},
                        groups=groups, executor=InProcess())
    assert cv.groups == tuple(groups) and cv.best == "Ks free"
    # run8 and run9 were held out together: each is scored by the one fit on run7 alone
    alone = fit([RUNS[0]], HANDOUT, ("Ks", "Beq1", "Beq2"), objective="prediction")
    for i in (1, 2):
        assert cv.scores["Ks free"][i] == pytest.approx(fold_score(alone, RUNS[i]), abs=1e-9)
    both = fit(list(RUNS[1:]), HANDOUT, ("Ks", "Beq1", "Beq2"), objective="prediction")
    assert cv.scores["Ks free"][0] == pytest.approx(fold_score(both, RUNS[0]), abs=1e-9)
    for bad, message in ((["a", "a", "a"], "at least two groups"), (["a", "b"], "one label per run")):
        with pytest.raises(EstimationError, match=message):
            cross_validate(RUNS, CANDIDATES, groups=bad, executor=InProcess())


def test_a_run_whose_carts_never_move_is_fitted_but_never_scored():
    """A stable loop whose friction held both carts: nothing to predict. It is in every fit and
    never held out (its score would measure the encoder: -inf or a perfect 100 %); a cart that
    stays still in a scored run has no score of its own."""
    quiet = RUNS[0]
    held = dataclasses.replace(quiet, name="held", vm=0.0 * quiet.vm + 1e-3, xc=0.0 * quiet.xc + 1e-3, x2=0.0 * quiet.x2)
    assert moving_outputs(held) == () and moving_outputs(quiet) == ("xc", "x2")
    one = dataclasses.replace(quiet, x2=0.0 * quiet.x2 + quiet.x2[0])
    assert moving_outputs(one) == ("xc",)
    assert set(prediction_fit(TRUE, one)) == {"xc"}
    flicker = quiet.x2[0] + 22.75e-6 * (np.arange(quiet.n) % 97 == 0)  # one count now and then
    assert moving_outputs(dataclasses.replace(quiet, x2=flicker)) == ("xc",)
    cv = cross_validate((held, *RUNS[1:]), {"Ks free": CANDIDATES["Ks free"]}, common={"objective": "prediction"},
                        groups=["g0", "g1", "g2"], executor=InProcess())
    assert cv.runs == ("run8", "run9") and cv.still == ("held",) and "held" in cv.extra
    assert cv.groups == ("g1", "g2") and len(cv.refit.logs) == 3 and cv.mean["Ks free"] > 95
    assert cv.to_dict()["still"] == ["held"]
    with pytest.raises(EstimationError, match="at least two runs in which a cart moves"):
        cross_validate((held, RUNS[1]), CANDIDATES, executor=InProcess())


def test_without_a_c_compiler_the_scores_stay_and_the_warning_comes_once(cv, monkeypatch, tmp_path):
    from estimation.fitting import problem  # noqa: PLC0415
    from lfjc_opt.errors import CompilationWarning  # noqa: PLC0415

    monkeypatch.setenv("CC", "no-such-compiler")
    monkeypatch.setenv("LFJC_OPT_CACHE", str(tmp_path))
    for cached in (problem.compiled_step, problem.compiled):
        cached.cache_clear()
    try:
        with pytest.warns(CompilationWarning) as said:
            interpreted = cross_validate(RUNS, {"Ks free": CANDIDATES["Ks free"]}, common={"objective": "prediction"},
                                         executor=InProcess())
    finally:
        for cached in (problem.compiled_step, problem.compiled):
            cached.cache_clear()
    assert len([w for w in said if issubclass(w.category, CompilationWarning)]) == 1
    assert interpreted.scores["Ks free"] == cv.scores["Ks free"]


def test_a_candidate_that_frees_only_the_saturation_or_the_excesses_besides_follows_the_other():
    stick = recipe_candidates()["stick-slip"]
    saturation, stribeck = recipe_candidates()["saturation"], recipe_candidates()["stribeck"]
    assert follows(stick, saturation) and follows(stick, stribeck)
    assert not follows(saturation, stribeck) and not follows(stick, stick) and not follows(saturation, stick)
    assert not follows(stick, {**saturation, "horizon": 0.1})  # another recipe besides
    assert not follows(stick, {**stick, "v_stribeck": 0.05})  # no excess freed: another model
    assert not follows(stick, {**stick, "also_free": tuple(stick["also_free"]) + ("Mc",)})
    train, other = RUNS[:2], RUNS[1:]

    def fold(name, options, runs, held, points=None):
        return Fold(name, options, runs, (), 0.2, 0.05, held, points)

    folds = [fold("saturation", saturation, train, (2,)), fold("stick-slip", stick, train, (2,)),
             fold("stick-slip", stick, other, (0,)), fold("saturation", saturation, other, (0,)),
             fold("smooth", recipe_candidates(fallback=True)["smooth-coulomb"], train, (2,)),
             fold("saturation", saturation, other, (0,), points=object()),
             fold("stribeck", stribeck, train, (2,))]
    assert chained(folds) == [(1, 0, 6), (2, 3), (4,), (5,)]
