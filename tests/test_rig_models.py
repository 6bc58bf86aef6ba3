"""Rigs with their input kind: presets, rig files that say what their numbers mean, and the
commands that take them (a force-input model in volt units is never read as an SI rig)."""

import json

import pytest

from lfjc_opt import ParameterError, Parameters
from lfjc_opt.cli.main import main
from lfjc_opt.model.eom import INPUT_UNITS, parameter_units
from lfjc_opt.rig.model_files import load_model
from lfjc_opt.rig.presets import PRESETS, preset
from lfjc_opt.rig.rig_model import RigModel, field_units, save_model


def test_the_lab_preset_is_the_lab_groups_force_model():
    lab = preset("lab")
    assert lab.input == "force" and lab.name == "lab"
    p = lab.params
    # the lab's m1 = 3.1231e-4 V·s²/mm ... per metre, and its Coulomb sign smoothed over 5 mm/s
    assert (p.Mc, p.Mc2, p.Ks, p.Beq1, p.Beq2) == pytest.approx((0.31231, 0.16865, 25.0, 25.7, 2.6))
    assert (p.Fcoul1, p.Fcoul2, p.v_coulomb) == pytest.approx((0.5431, 0.0543, 5e-3))
    assert "volt units" in lab.description
    assert preset("handout") == RigModel(Parameters.handout(), "voltage", "handout")
    assert set(PRESETS) == {"handout", "lab"}
    with pytest.raises(ParameterError, match="no preset rig 'lap'; presets: handout: .*; lab: "):
        preset("lap")


def test_force_units_follow_the_input_kind():
    assert INPUT_UNITS == {"voltage": "V", "force": "V"}  # a log's vm is in V whatever it stands for
    assert parameter_units(("Mc", "Ks", "Beq1", "Fcoul1"), "force") == {
        "Mc": "V·s²/m", "Ks": "V/m", "Beq1": "V·s/m", "Fcoul1": "V"}
    units = field_units("force")
    assert units["Ks"] == "V/m" and units["M_cart_LFJ"] == "V·s²/m" and units["v_max"] == "V" and units["Rm"] == "ohm"
    assert field_units("voltage")["Ks"] == "N/m"


def test_a_force_model_file_round_trips_and_parameters_load_refuses_it(tmp_path):
    path = tmp_path / "lab.json"
    preset("lab").save(path)
    data = json.loads(path.read_text())
    assert data["input"] == "force" and data["units"]["Ks"] == "V/m"
    back = load_model(path)
    assert back.params == preset("lab").params and back.input == "force"
    with pytest.raises(ParameterError, match="input is 'force', not the motor voltage"):
        Parameters.load(path)
    # a voltage file states its kind and still loads as plain Parameters
    save_model(Parameters(Ks=150.0), tmp_path / "v.json")
    assert Parameters.load(tmp_path / "v.json").Ks == 150.0
    assert load_model(tmp_path / "v.json").input == "voltage"
    # a plain file (no input entry) takes the caller's default
    Parameters(Ks=150.0).save(tmp_path / "plain.json")
    assert load_model(tmp_path / "plain.json", "force").input == "force"


def test_a_file_whose_units_contradict_its_input_kind_is_refused(tmp_path):
    data = {"input": "force", "units": {"Ks": "N/m"}, "Ks": 25.0}
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(ParameterError, match="'units' gives Ks as 'N/m', but its unit is 'V/m'"):
        load_model(tmp_path / "bad.json")
    (tmp_path / "odd.json").write_text(json.dumps({"input": "torque"}))
    with pytest.raises(ParameterError, match="'input' is 'torque'; valid kinds: voltage, force"):
        load_model(tmp_path / "odd.json")


def test_a_preset_name_shadowed_by_a_file_is_an_error(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Parameters().save("lab")
    with pytest.raises(ParameterError, match="names both the preset rig and a file"):
        load_model("lab")
    assert load_model("./lab").input == "voltage"


def test_commands_take_presets_with_their_input_and_refuse_what_means_nothing(capsys):
    assert main(["model", "--params", "handout"]) == 0
    assert "Mc  = 1.1456 kg" in capsys.readouterr().out
    assert main(["model", "--params", "lab"]) == 0
    assert "Mc  = 0.3123 V·s²/m" in capsys.readouterr().out
    assert main(["simulate", "--params", "lab", "--out", "never.csv"]) == 2  # it synthesises a motor voltage
    assert "this command drives the motor voltage" in capsys.readouterr().err
    assert main(["mpc", "--params", "lab", "--duration", "0.2"]) == 2  # the lab's model states no limit
    err = capsys.readouterr().err
    assert "--params lab: lab (input: cart force Fc in the lab's volt units)" in err and "--vmax" in err
    assert main(["mpc", "--params", "lab", "--vmax", "4", "--duration", "0.5"]) == 0
    assert ["peak_voltage", "V", "4"] in [line.split() for line in capsys.readouterr().out.splitlines()]


def test_fit_takes_the_input_kind_of_its_start_and_writes_it(tmp_path, capsys):
    from lfjc_opt import synthesize  # noqa: PLC0415
    from lfjc_opt.simulation.plant import simulate_states  # noqa: PLC0415

    log = synthesize("prbs", duration=2.0, amplitude=2.0, seed=4)
    lab = preset("lab").params
    force = log.__class__(t=log.t, vm=log.vm, **dict(zip(("xc", "x2"), simulate_states(lab, log.t, log.vm, input="force")[:, :2].T)))
    force.to_csv(tmp_path / "run.csv")
    out = tmp_path / "fitted.json"
    code = main(["fit", str(tmp_path / "run.csv"), "--params", "lab", "--free", "Ks,Beq2", "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0 and "(force input" in text and "V/m" in text
    assert load_model(out).input == "force" and load_model(out).params.Ks == pytest.approx(25.0, rel=1e-3)
    # a force model fitted without a limit is known up to the largest command it was fitted on: its limit
    assert load_model(out).limit == pytest.approx(float(abs(log.vm).max()))
    assert main(["mpc", "--params", str(out), "--duration", "0.5"]) == 0
    peak = ["peak_voltage", "V", f"{float(abs(log.vm).max()):.4g}"]
    assert peak in [line.split() for line in capsys.readouterr().out.splitlines()]
