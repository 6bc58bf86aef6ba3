"""Models against one log (MATLAB's compare): the scores are validate's, the true rig beats a
wrong one, the figure and ``lfjc-opt compare``; a real recording."""

import dataclasses
import json

import numpy as np
import pytest

from estimation import EstimationError, compare_models, fit, validate
from lfjc_opt import InputKindWarning, Log, Parameters, RigModel, synthesize
from lfjc_opt.cli.main import main

P = Parameters.handout()
SOFT = dataclasses.replace(P, Ks=130.0)


@pytest.fixture(scope="module")
def log():
    return synthesize("chirp", P, duration=3.0, amplitude=3.0, seed=7, signal_options={"f0": 0.5, "f1": 6.0})


def test_scores_are_validates_and_the_true_rig_wins(log):
    free = compare_models(log, {"true": P, "soft": SOFT})
    for name, rig in (("true", P), ("soft", SOFT)):
        assert free.fit[name] == pytest.approx(validate(rig, log).free_run_fit)
    assert all(free.fit["true"][n] > 99.0 > free.fit["soft"][n] for n in ("xc", "x2"))
    ahead = compare_models(log, {"true": P, "soft": SOFT}, horizon=0.1)
    assert ahead.fit["soft"] == pytest.approx(validate(SOFT, log, horizon=0.1).prediction_fit)
    assert all(ahead.fit["true"][n] > ahead.fit["soft"][n] for n in ("xc", "x2"))
    starts, predicted = ahead.predictions["true"]
    assert predicted.shape == (starts.size, 101, 4) and ahead.horizon == pytest.approx(0.1)
    assert "0.1 s-ahead prediction" in ahead.measure and ahead.table().splitlines()[0].split() == ["model", "xc", "x2"]


def test_a_fit_result_compares_with_its_own_settings(log):
    result = fit(log, P, free=("Ks", "Beq1"))
    both = compare_models(log, {"fit": result, "soft": SOFT})
    assert both.fit["fit"] == pytest.approx(validate(result, log).free_run_fit)
    fig = both.plot()
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels[0] == "measured" and labels[1].startswith("fit: fit 99.")
    assert [ax.get_ylabel() for ax in fig.axes][:2] == ["xc (IP02 cart) (mm)", "measured - model\n(mm)"]


def test_a_stick_slip_rig_compares_too():
    """A stick-slip model's free run is a fit of its initial state alone through the softness
    schedule (nothing else free between the stages)."""
    sticky = dataclasses.replace(P, friction_law="stick-slip", Fcoul1=0.5, Fcoul2=0.2)
    run = synthesize("chirp", sticky, duration=1.0, amplitude=3.0, seed=7, signal_options={"f0": 0.5, "f1": 6.0})
    result = compare_models(run, {"true": sticky, "viscous": P})
    assert all(result.fit["true"][n] > 95.0 for n in ("xc", "x2"))
    assert result.fit["true"]["xc"] > result.fit["viscous"]["xc"]


def test_bad_comparisons_are_refused(log):
    with pytest.raises(EstimationError, match="at least one model"):
        compare_models(log, {})
    with pytest.raises(EstimationError, match="model 'x' is a dict, not a FitResult, RigModel or Parameters"):
        compare_models(log, {"x": {"Ks": 1.0}})
    velocities = Log(t=log.t, vm=log.vm, dx2=np.gradient(log.x2, log.t), name="v")
    with pytest.raises(EstimationError, match="has no positions"):
        compare_models(velocities, {"true": P}, horizon=0.2)
    with pytest.raises(EstimationError, match="model 'true': horizon 5.0 s is 5000 samples"):
        compare_models(log, {"true": P}, horizon=5.0)


def test_compare_command(log, tmp_path, capsys):
    log.to_csv(tmp_path / "run.csv")
    P.save(tmp_path / "true.json")
    SOFT.save(tmp_path / "soft.json")
    args = ["compare", str(tmp_path / "run.csv"), "--params", str(tmp_path / "true.json"),
            "--params", str(tmp_path / "soft.json")]
    assert main(args + ["--plot", str(tmp_path / "c.png")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "free-run simulation from a fitted initial state" in lines[0]
    assert [line.split()[0] for line in lines[1:]] == ["model", "true", "soft"]
    assert (tmp_path / "c.png").stat().st_size > 0
    assert main(args + ["--horizon", "0.2", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["horizon"] == pytest.approx(0.2) and set(report["fit"]) == {"true", "soft"}
    assert report["fit"]["true"]["x2"] > report["fit"]["soft"]["x2"]
    assert main(["compare", str(tmp_path / "run.csv"), "--params", "lab", "--input", "voltage"]) == 2
    assert "--input voltage, but --params lab is lab (input: cart force Fc" in capsys.readouterr().err


def test_a_rig_file_keeps_its_input_kind(log):
    force = RigModel(P, "force", "as force")
    with pytest.warns(InputKindWarning, match="model 'f' takes a force input, but log 'chirp' records a voltage"):
        compared = compare_models(log, {"f": force})
    assert compared.fit["f"] == pytest.approx(validate(P, log, input="force").free_run_fit)
    with pytest.raises(EstimationError, match="input 'voltage', but as force"):
        compare_models(log, {"f": force}, input="voltage")


def test_compare_on_a_real_recording(real_data, capsys):
    run = real_data / "2-2" / "2_2_0-265.mat"
    assert main(["compare", str(run), "--columns", "t=t_exp,vm=u,xc=x1,x2=x2", "--units", "xc=mm,x2=mm",
                 "--params", "lab", "--horizon", "0.2", "--json"]) == 0
    fits = json.loads(capsys.readouterr().out)["fit"]["lab"]
    # The lab group's hand model (a force input with Coulomb friction) predicts this run's 0.2 s
    # motion, though not well: the README's cross-validation table puts it near 63 %.
    assert set(fits) == {"xc", "x2"} and all(30.0 < v < 95.0 for v in fits.values())
