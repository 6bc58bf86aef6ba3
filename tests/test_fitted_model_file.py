"""The fitted-model file (``fit --out``): what it carries, and every command that takes
``--params`` (or ``--fit``) honouring it or refusing what means nothing; positions in mm
caught before a fit; velocity-only runs that stick are refused."""

import dataclasses
import json
import warnings
from importlib.metadata import PackageNotFoundError

import numpy as np
import pytest

from estimation import EstimationError, fit
from lfjc_opt import Log, ParameterError, Parameters, load_model, preset, synthesize
from lfjc_opt.cli.main import main
from lfjc_opt.errors import FitStatusWarning
from lfjc_opt.rig import fit_info
from lfjc_opt.rig.fit_info import FitInfo, toolkit
from lfjc_opt.rig.rig_model import RigModel
from lfjc_opt.simulation.plant import simulate_states
from mpc.cli.robustness import read_fit

LIMIT = 2.5


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """A force-input stick-slip fit of a run of the lab's rig, written by ``fit --out``."""
    folder = tmp_path_factory.mktemp("fitted")
    lab = dataclasses.replace(preset("lab").params, friction_law="stick-slip")
    log = synthesize("prbs", duration=2.0, amplitude=3.0, seed=4)
    x = simulate_states(lab, log.t, log.vm, input="force", input_limit=LIMIT)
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
    assert record["toolkit"] == toolkit() and record["status"] == "converged" and record["objective"] == "prediction"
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
    with pytest.raises(ParameterError, match=r"fit.estimates must give one value per free parameter \['Ks'\]; lacks"):
        FitInfo(("Ks",), {}, {"Ks": "N/m"}, np.eye(1))
    with pytest.raises(ParameterError, match=r"fit.units .* are not those of a force-input model's \['Ks'\]"):
        RigModel(lab, "force", fit=FitInfo(("Ks",), {"Ks": 25.0}, {"Ks": "N/m"}, np.eye(1)))
    with pytest.raises(ParameterError, match="'fit' has unknown entries"):
        FitInfo.from_dict({"free": [], "colour": 1})
    assert RigModel(lab, "force").limit == np.inf and RigModel(lab, "force").with_limit(3.0).input_limit == 3.0


def _edited(fitted, tmp_path, edit):
    """The fitted-model file of `fitted` with ``edit(data)`` applied to its JSON, in `tmp_path`."""
    data = json.loads(fitted[1].read_text())
    edit(data)
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(data))
    return path


def _set_fit(**entries):
    return lambda data: data["fit"].update(entries)


@pytest.mark.parametrize("edit, message", [
    (_set_fit(covariance=[4.0]), r"fit.covariance\[0\] must be a list of numbers or null, got 4.0"),
    (_set_fit(covariance=4.0), r"fit.covariance must be a list of rows .*got 4.0 \(float\)"),
    (_set_fit(covariance=None), r"fit.covariance must be a list of rows .*got None"),
    (_set_fit(covariance=[[1.0]]), r"fit.covariance must be 2x2, one row and column per free parameter \['Ks', "),
    (_set_fit(covariance=[[1.0, 0.0], [1.0]]), r"fit.covariance must be a 2x2 matrix of numbers"),
    (_set_fit(covariance=[[1.0, "0"], ["0", 1.0]]), r"fit.covariance must hold numbers"),
    (_set_fit(covariance=[[1.0, 0.5], [0.0, 1.0]]), r"fit.covariance must be symmetric"),
    (_set_fit(covariance=[[1.0, 2.0], [2.0, 1.0]]), r"must be positive semidefinite, got smallest eigenvalue -1"),
    (_set_fit(estimates={"Ks": 25.0}), r"fit.estimates must give one value per free parameter .*; lacks \['Beq2'\]"),
    (_set_fit(estimates={"Ks": 25.0, "Beq2": 0.3, "Beq1": 1.0}), r"fit.estimates .*; has \['Beq1'\], not free"),
    (_set_fit(estimates={"Ks": "160", "Beq2": 0.3}), r"fit.estimates\['Ks'\] must be a number, got '160' \(str\)"),
    (_set_fit(estimates={"Ks": True, "Beq2": 0.3}), r"fit.estimates\['Ks'\] must be a number, got True"),
    (_set_fit(free="Ks,Beq2"), r"fit.free must be a list of parameter names .*got 'Ks,Beq2' \(str\)"),
    (_set_fit(free=3), r"fit.free must be a list of parameter names"),
    (_set_fit(free=["Ks", "Colour"]), r"fit.free holds \['Colour'\], which are not parameters a fit frees"),
    (_set_fit(free=["Ks", "Ks"]), r"fit.free names a parameter twice"),
    (_set_fit(logs=3), r"fit.logs must be a list of file names, got 3"),
    (_set_fit(logs="run.csv"), r"fit.logs must be a list of file names, got 'run.csv'"),
    (_set_fit(stops=[1]), r"fit.stops\[0\] must be an object"),
    (_set_fit(stops="abc"), r"fit.stops must be a list of objects"),
    (_set_fit(units={"Ks": "N/m", "Beq2": "N·s/m"}), r"fit.units .* are not those of a force-input model's"),
    (_set_fit(units={"Ks": "V/m"}), r"fit.units must give one value per free parameter .*; lacks \['Beq2'\]"),
    (_set_fit(covariance_kind="pink"), r"fit.covariance_kind is 'pink'; valid: robust, white"),
    (_set_fit(status=5), r"fit.status must be a string, got 5"),
    (_set_fit(fit_percent={"xc": "99"}), r"fit.fit_percent\['xc'\] must be a number"),
    (_set_fit(recipe=[]), r"fit.recipe must be an object"),
    (lambda data: data["fit"].pop("covariance"), r"'fit' lacks \['covariance'\]"),
    (lambda data: data.update(format=2), r"the file is in format 2, newer than this lfjc-opt reads .*update lfjc-opt"),
    (lambda data: data.update(format="1"), r"'format' must be a positive integer .*got '1'"),
])
def test_every_entry_of_a_fitted_model_file_is_checked_by_name(fitted, tmp_path, capsys, edit, message):
    path = _edited(fitted, tmp_path, edit)
    with pytest.raises(ParameterError, match=message):
        load_model(path)
    assert main(["model", "--params", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"lfjc-opt: error: parameter file {str(path)!r}: ") and "Traceback" not in err


def test_a_file_that_json_reads_loosely_is_refused(fitted, tmp_path):
    text = fitted[1].read_text()
    twice = tmp_path / "twice.json"
    twice.write_text(text.replace('"Ks": ', '"Ks": 1e9, "Ks": ', 1))  # the first key of the rig's fields
    with pytest.raises(ParameterError, match=r"gives the key 'Ks' twice in one object"):
        load_model(twice)
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 200_000 + "]" * 200_000)
    with pytest.raises(ParameterError, match=r"deep.json' nests its values too deeply to read"):
        load_model(deep)
    constant = tmp_path / "nan.json"
    constant.write_text(text.replace('"Ks": ', '"Ks": NaN, "ignored": ', 1))
    with pytest.raises(ParameterError, match=r"holds NaN, which is not a JSON number"):
        load_model(constant)


def test_the_file_states_its_format_and_one_without_is_format_1(fitted, tmp_path):
    _, out = fitted
    assert json.loads(out.read_text())["format"] == 1
    older = _edited(fitted, tmp_path, lambda data: data.pop("format"))
    assert load_model(older).to_dict() == json.loads(out.read_text())


def test_a_model_whose_fit_did_not_converge_is_read_with_a_warning_naming_its_status(fitted, tmp_path, capsys):
    path = _edited(fitted, tmp_path, _set_fit(status="on_bound"))
    with pytest.warns(FitStatusWarning, match=r"fit did not converge \(status 'on_bound'\)"):
        model = load_model(path)
    assert model.fit.status == "on_bound" and not model.fit.sampleable
    assert main(["mpc", "--params", str(path), "--duration", "0.2", "--json"]) == 0
    assert "lfjc-opt: warning: " in (err := capsys.readouterr().err) and "status 'on_bound'" in err
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_model(fitted[1])  # a converged one: no warning


def test_the_toolkit_version_is_read_when_a_record_is_made(monkeypatch):
    assert toolkit().startswith("lfjc-opt ") and toolkit() != "lfjc-opt unknown"

    def not_installed(name):
        raise PackageNotFoundError(name)

    monkeypatch.setattr(fit_info, "version", not_installed)
    assert toolkit() == "lfjc-opt unknown"
    assert FitInfo(("Ks",), {"Ks": 160.0}, {"Ks": "N/m"}, np.eye(1)).toolkit == "lfjc-opt unknown"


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
    x = simulate_states(lab, t, u, input="force")
    log = Log(t=t, vm=u, dxc=x[:, 2], dx2=x[:, 3], name="sticky")
    with pytest.raises(EstimationError, match=r"log 'sticky' is stick-dominated: its carts move the IP02 cart \d+ %"):
        fit(log, lab, ("Ks", "Beq1"), input="force", objective="prediction")
