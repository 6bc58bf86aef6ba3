"""``lfjc-opt fit``: the prediction objective, the solver controls, bounds and ``--cv``."""

import dataclasses
import json

import pytest
from test_estimation_common import TRUE, driven

from lfjc_opt import Parameters
from lfjc_opt.cli.main import main


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("runs")
    paths = []
    for seed in (7, 8, 9):
        path = folder / f"run{seed}.csv"
        dataclasses.replace(driven(seed, duration=1.5), name=f"run{seed}").to_csv(path)
        paths.append(str(path))
    return paths


def test_prediction_objective_with_solver_controls(runs, tmp_path, capsys):
    out = tmp_path / "fitted.json"
    assert main(["fit", runs[0], "--objective", "prediction", "--horizon", "0.15", "--spacing", "0.05",
                 "--max-iter", "30", "--tol", "1e-9", "--substeps", "1", "--bounds", "Ks=50:400,Beq1=:20",
                 "--json", "--out", str(out)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["estimates"]["Ks"] == pytest.approx(TRUE.Ks, rel=0.02)
    assert Parameters.load(out).Ks == pytest.approx(result["estimates"]["Ks"])


def test_a_bound_the_fit_ends_on_is_not_written(runs, tmp_path, capsys):
    out = tmp_path / "fitted.json"
    assert main(["fit", runs[0], "--objective", "prediction", "--bounds", "Ks=150:400", "--out", str(out)]) != 0
    assert not out.exists()
    assert "bound" in capsys.readouterr().err


@pytest.mark.parametrize("option, message", [
    ("Ks=1", "'1' is not lower:upper"), ("Ks=a:b", "'a' is not a number"), ("Kspring=1:2", "not free"),
    ("Ks=5:1", "lower bound must be below the upper"),
])
def test_bad_bounds_are_clear_errors(runs, capsys, option, message):
    assert main(["fit", runs[0], "--bounds", option]) == 2
    assert message in capsys.readouterr().err


def test_cv_picks_and_refits_over_the_runs(runs, capsys, monkeypatch):
    from estimation.selection import candidates  # noqa: PLC0415

    # two candidates keep the test short; the command's own list is recipe_candidates()
    monkeypatch.setattr(candidates, "recipe_candidates", lambda **_: {
        "prediction 0.2 s": {"objective": "prediction"},
        "Ks held at 100": {"objective": "prediction", "free": ("Beq1", "Beq2"),
                           "params": dataclasses.replace(Parameters.handout(), Ks=100.0)}})
    assert main(["fit", *runs, "--cv", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["best"] == "prediction 0.2 s" and out["runs"] == ["run7", "run8", "run9"]
    assert out["candidates"]["prediction 0.2 s"]["mean"] > out["candidates"]["Ks held at 100"]["mean"]
    assert out["refit"]["estimates"]["Ks"] == pytest.approx(TRUE.Ks, rel=0.02)
    assert main(["fit", *runs[:2], "--cv"]) == 0
    text = capsys.readouterr().out
    assert "best: prediction 0.2 s" in text and "refit of prediction 0.2 s on all runs" in text


def test_cv_scores_a_test_run_and_a_reference_apart_on_a_subset_of_candidates(runs, tmp_path, capsys):
    reference = tmp_path / "truth.json"
    TRUE.save(reference)
    assert main(["fit", *runs[:2], "--cv", "--candidates", "stick-slip,smooth-coulomb", "--test", runs[2],
                 "--reference", str(reference), "--workers", "1", "--max-iter", "30"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "test run9 scored apart, never used to choose" in lines[0]
    assert "test run9" in lines[1] and lines[1].split()[:3] == ["mean", "xc", "x2"]
    names = [line[2:].split()[0] for line in lines[2:5]]
    assert sorted(names[:2]) == ["smooth-coulomb", "stick-slip"] and names[2] == str(reference)
    assert lines[4].split()[1] == "(reference)" and lines[5].startswith("best: ")


def test_cv_names_its_candidates_and_refuses_an_unknown_one(runs, capsys):
    assert main(["fit", *runs[:2], "--cv", "--candidates", "stick-slip,tanh"]) == 2
    assert "no candidate 'tanh'; candidates: stick-slip, saturation, stribeck, smooth-coulomb" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["fit", "--help"])
    assert ("then, only when none of them fits every fold: smooth-coulomb: stick-slip's fit with the smooth Coulomb law"
            in " ".join(capsys.readouterr().out.split()))


@pytest.mark.parametrize("option", [["--extra", "X"], ["--test", "X"], ["--candidates", "plain"],
                                    ["--reference", "lab"], ["--workers", "2"]])
def test_cv_options_need_cv(runs, capsys, option):
    assert main(["fit", runs[0], *option]) == 2
    assert f"{option[0]} goes with --cv" in capsys.readouterr().err


def test_windows_further_apart_than_their_horizon_fit_without_a_traceback(runs, capsys):
    assert main(["fit", runs[0], "--objective", "prediction", "--horizon", "0.1", "--spacing", "0.15"]) == 0
    assert "status: converged" in capsys.readouterr().out


def test_a_run_given_twice_and_unused_or_bad_windows(runs, capsys):
    for argv in (["fit", runs[0], runs[0], "--cv"], ["fit", runs[0], runs[1], "--cv", "--extra", runs[1]],
                 ["fit", runs[0], runs[0]]):
        assert main(argv) == 2
        assert "is given twice" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["fit", runs[0], "--horizon", "-1"])
    assert exit_.value.code == 2 and "argument --horizon: '-1' is not positive" in capsys.readouterr().err
    assert main(["fit", runs[0], "--horizon", "0.3", "-q"]) == 0
    assert "lfjc-opt: warning: --horizon ignored: the prediction windows are used only by" in capsys.readouterr().err


def test_an_input_limit_reaches_the_fit_and_the_written_rig(runs, tmp_path, capsys):
    out = tmp_path / "fitted.json"
    assert main(["fit", runs[0], "--objective", "prediction", "--input-limit", "2.5", "--json",
                 "--out", str(out)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["base_params"]["v_max"] == 2.5 and Parameters.load(out).v_max == 2.5
    assert main(["fit", runs[0], "--input-limit", "0"]) == 2
    assert "input_limit" in capsys.readouterr().err
