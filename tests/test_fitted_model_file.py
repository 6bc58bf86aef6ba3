"""The fitted-model file (``fit --out``): what it carries, and every command that takes
``--params`` (or ``--fit``) honouring it or refusing what means nothing; positions in mm
caught before a fit; velocity-only runs that stick are refused."""

import dataclasses
import json

import numpy as np
import pytest

from estimation import EstimationError, fit
from lfjc_opt import Log, ParameterError, Parameters, load_model, preset, simulate, synthesize
from lfjc_opt.cli.main import main
from lfjc_opt.rig.fit_info import TOOLKIT, FitInfo
from lfjc_opt.rig.rig_model import RigModel
from mpc.cli.robustness import read_fit

LIMIT = 2.5


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """A force-input stick-slip fit of a run of the lab's rig, written by ``fit --out``."""
    folder = tmp_path_factory.mktemp("fitted")
    lab = dataclasses.replace(preset("lab").params, friction_law="stick-slip")
    log = synthesize("prbs", duration=2.0, amplitude=3.0, seed=4)
    x = simulate(lab, log.t, log.vm, input="force", input_limit=LIMIT)
    Log(t=log.t, vm=log.vm, xc=x[:, 0], x2=x[:, 1]).to_csv(folder / "run.csv")
    out = folder / "fitted.json"
    assert main(["fit", str(folder / "run.csv"), "--params", "lab", "--friction-law", "stick-slip", "--free", "Ks,Beq2",
                 "--objective", "prediction", "--input-limit", str(LIMIT), "--out", str(out), "-q"]) == 0
    return folder, out


def test_the_file_carries_input_limit_friction_law_and_the_fit_record(fitted, capsys):
    folder, out = fitted
    data = json.loads(out.read_text())
    assert data["input"] == "force" and data["input_limit"] == LIMIT and data["friction_law"] == "stick-slip"
    assert data["units"]["Ks"] == "V/m" and data["xc_max"] is None
    record = data["fit"]
    assert record["toolkit"] == TOOLKIT and record["status"] == "converged" and record["objective"] == "prediction"
    assert record["logs"] == [str(folder / "run.csv")] and record["free"] == ["Ks", "Beq2"]
    assert record["units"] == {"Ks": "V/m", "Beq2": "V·s/m"} and record["covariance_kind"] == "robust"
    assert np.array(record["covariance"]).shape == (2, 2) and set(record["fit_percent"]) == {"xc", "x2"}
    assert record["recipe"]["friction_law"] == "stick-slip" and record["recipe"]["input_limit"] == LIMIT
    model = load_model(out)
    assert model.input == "force" and model.input_limit == LIMIT and model.limit == LIMIT
    assert model.fit.sampleable and model.params.Ks == pytest.approx(25.0, rel=0.02)
    assert model.to_dict() == data  # it reads back as written


def test_mpc_builds_its_model_with_the_files_input_and_caps_at_its_limit(fitted, capsys):
    _, out = fitted
    assert main(["mpc", "--params", str(out), "--duration", "0.6", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)["MPC"]
    assert report["peak_voltage"] == pytest.approx(LIMIT) and report["fraction_saturated"] > 0
    assert main(["mpc", "--params", str(out), "--duration", "0.6", "--vmax", "1.5", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["MPC"]["peak_voltage"] == pytest.approx(1.5)


def test_robustness_draws_from_the_stored_covariance_with_the_files_input(fitted, capsys):
    folder, out = fitted
    names, mean, cov, model = read_fit(str(out))
    assert names == ["Ks", "Beq2"] and np.array_equal(cov, load_model(out).fit.covariance) and model.input == "force"
    assert main(["robustness", "--fit", str(out), "--n", "3", "--duration", "0.5", "--executor", "inprocess",
                 "--out", str(folder / "study"), "-q"]) == 0
    rows = (folder / "study" / "samples.csv").read_text().splitlines()
    header, values = rows[0].split(","), [r.split(",") for r in rows[1:]]
    assert len(values) == 3 and all(v[header.index("status")] == "ok" for v in values)
    assert len({v[header.index("Ks")] for v in values}) == 3  # each rig its own draw around the estimate
    assert main(["robustness", "--fit", str(out), "--params", "handout", "--n", "2", "--executor", "inprocess"]) == 2
    assert "give a rig of the fit's input kind" in capsys.readouterr().err


def test_bode_and_model_take_the_files_input_and_design_refuses_it(fitted, capsys):
    folder, out = fitted
    assert main(["bode", str(folder / "run.csv"), "--params", str(out), "--simulate", "--outputs", "xc"]) == 0
    assert "input cart force Fc in the lab's volt units" in capsys.readouterr().out
    assert main(["model", "--params", str(out)]) == 0
    assert "V·s²/m" in capsys.readouterr().out
    assert main(["design", "--params", str(out), "--duration", "2"]) == 2
    assert "this command drives the motor voltage" in capsys.readouterr().err


def test_a_refit_from_the_file_keeps_its_input_and_limit(fitted, capsys):
    folder, out = fitted
    assert main(["fit", str(folder / "run.csv"), "--params", str(out), "--free", "Beq1", "--objective", "prediction"]) == 0
    assert f"force input, input saturating at ±{LIMIT:g}, stick-slip friction" in capsys.readouterr().out


def test_a_voltage_fit_writes_its_limit_as_the_rigs_v_max(tmp_path, capsys):
    log = synthesize("chirp", duration=2.0, seed=1)
    result = fit(log, free=("Ks",), input_limit=6.0)
    path = tmp_path / "volt.json"
    result.to_model(str(path)).save(path)
    assert Parameters.load(path).v_max == 6.0 == load_model(path).limit and load_model(path).fit.free == ("Ks",)
    assert main(["design", "--params", str(path), "--duration", "1", "--free", "Ks", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["limits"]["u_max"] == 6.0


def test_what_a_model_file_means_is_checked():
    lab = preset("lab").params
    with pytest.raises(ParameterError, match="input_limit must be a positive number"):
        RigModel(lab, "force", input_limit=-1.0)
    with pytest.raises(ParameterError, match="a voltage input's limit is its v_max"):
        RigModel(Parameters(), "voltage", input_limit=3.0)
    with pytest.raises(ParameterError, match="needs an estimate of each of"):
        FitInfo(("Ks",), {}, {}, np.eye(1))
    with pytest.raises(ParameterError, match="'fit' has unknown entries"):
        FitInfo.from_dict({"free": [], "colour": 1})
    assert RigModel(lab, "force").limit == np.inf and RigModel(lab, "force").with_limit(3.0).input_limit == 3.0


def test_positions_in_mm_are_caught_before_the_fit():
    log = synthesize("chirp", duration=1.0, seed=1)
    with pytest.raises(EstimationError, match=r"xc spans .* more than the rig's track .*--units xc=mm"):
        fit(dataclasses.replace(log, xc=log.xc * 1e3, x2=log.x2 * 1e3))
    small = synthesize("chirp", duration=1.0, seed=1, amplitude=0.02)  # inside the track even in mm
    with pytest.raises(EstimationError, match=r"xc never changes by less than .* 1000 counts of the .* encoder"):
        fit(dataclasses.replace(small, xc=small.xc * 1e3, x2=small.x2 * 1e3))


def test_a_velocity_only_run_whose_carts_mostly_stick_is_refused():
    lab = dataclasses.replace(preset("lab").params, friction_law="stick-slip")
    t = np.arange(3000) * 1e-3
    u = np.where((t % 1.0) < 0.3, 1.5, 0.0)  # pushes, then rests: the carts stand still most of the time
    x = simulate(lab, t, u, input="force")
    log = Log(t=t, vm=u, dxc=x[:, 2], dx2=x[:, 3], name="sticky")
    with pytest.raises(EstimationError, match=r"log 'sticky' is stick-dominated: its carts move the IP02 cart \d+ %"):
        fit(log, lab, ("Ks", "Beq1"), input="force", objective="prediction")
