"""``lfjc-opt bode``: sine-run logs against several models, with the fit, the figure and JSON."""

import json

import pytest
from test_frequency_common import HANDOUT, TRUE, sine_run

from estimation.frequency.measure import measure
from lfjc_opt.cli.main import main

FREQS = (1.0, 2.5, 3.0, 3.5, 5.0, 8.0)


@pytest.fixture
def sweep_files(tmp_path):
    paths = []
    for k, f in enumerate(FREQS):
        path = tmp_path / f"sine_{k}.csv"
        sine_run(f, k).to_csv(path)
        paths.append(str(path))
    return paths


def test_bode_json_plot_and_fit(sweep_files, tmp_path, capsys):
    HANDOUT.save(tmp_path / "handout.json")
    TRUE.save(tmp_path / "truth.json")
    argv = ["bode"] + sweep_files + ["--params", str(tmp_path / "handout.json"),
                                     "--params", str(tmp_path / "truth.json"),
                                     "--fit", "Ks,Beq1,Beq2", "--out", str(tmp_path / "fitted.json"),
                                     "--plot", str(tmp_path / "bode.png"), "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["frequency"] for r in out["runs"]] == pytest.approx(FREQS, rel=1e-6)
    assert all(r["transient"] >= 0 and r["periods"] >= 2 for r in out["runs"])
    assert set(out["points"]) == {"xc", "x2"} and len(out["points"]["xc"]["gain"]) == len(FREQS)
    models = out["models"]
    assert set(models) == {"handout", "truth", "frequency fit"}
    assert models["truth"]["chi2"] < 5 < models["handout"]["chi2"]
    assert models["truth"]["gain_rms_db"] < 0.1 < models["handout"]["gain_rms_db"]
    assert out["fit"]["status"] == "converged"
    assert out["fit"]["estimates"]["Ks"] == pytest.approx(TRUE.Ks, rel=0.01)
    assert json.loads((tmp_path / "fitted.json").read_text())["Ks"] == pytest.approx(TRUE.Ks, rel=0.01)
    assert (tmp_path / "bode.png").stat().st_size > 10_000


def test_bode_text_with_simulation(sweep_files, capsys):
    assert main(["bode"] + sweep_files[:3] + ["--simulate"]) == 0
    text = capsys.readouterr().out
    rows = [line.split() for line in text.splitlines()]
    assert "transient" in text and ["model", "response", "gain", "RMS", "(dB)", "phase", "RMS", "(°)", "chi2",
                                    "points"] in rows
    assert [row[1] for row in rows if row[:1] == ["handout"]] == ["transfer", "simulated"]   # one row each


def test_bode_bad_input_exits_2_with_a_clear_message(sweep_files, tmp_path, capsys):
    short = sine_run(1.0)
    short.window(0.0, 1.2).to_csv(tmp_path / "short.csv")
    assert main(["bode", str(tmp_path / "short.csv")]) == 2
    assert "at least two" in capsys.readouterr().err
    assert main(["bode"] + sweep_files + ["--out", str(tmp_path / "p.json")]) == 2
    assert "needs --fit" in capsys.readouterr().err
    assert main(["bode"] + sweep_files + ["--outputs", "dxc"]) == 2
    assert "has no dxc" in capsys.readouterr().err
    assert main(["bode"] + sweep_files + ["--fit", "Fcoul1"]) == 2
    assert "unknown parameter(s) in free: ['Fcoul1']; valid: Mc, Mc2, Ks, Beq1, Beq2" in capsys.readouterr().err
    (tmp_path / "no_input.csv").write_text("t,xc,x2\n0,0,0\n0.001,0,0\n0.002,0,0\n")
    assert main(["bode", str(tmp_path / "no_input.csv")]) == 2
    assert "no column 'vm'" in capsys.readouterr().err
    assert main(["bode", sweep_files[0], "--columns", "vm=xc"]) == 2
    assert "is the input vm itself" in capsys.readouterr().err


def test_measure_matches_the_cli_reader(sweep_files):
    from lfjc_opt import read_log  # noqa: PLC0415

    m = measure([read_log(p) for p in sweep_files])
    assert m.points["xc"].frequency.size == len(FREQS)


@pytest.fixture(scope="module")
def simulated_sweep(tmp_path_factory):
    """A sweep written by ``simulate --kind sine --frequencies`` (the README's way)."""
    folder = tmp_path_factory.mktemp("sweep") / "sweep"
    assert main(["simulate", "--kind", "sine", "--frequencies", "1,2.5,3.5,5", "--duration", "8",
                 "--amplitude", "2", "--seed", "3", "--out", str(folder), "-q"]) == 0
    return sorted(str(p) for p in folder.glob("*.csv"))


def test_bode_compares_models_of_either_input_kind_in_si_units(simulated_sweep, tmp_path, capsys):
    capsys.readouterr()
    assert main(["bode", *simulated_sweep, "--params", "handout", "--params", "lab", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["model_inputs"] == {"handout": "voltage", "lab": "force"}
    # the handout's rig made the sweep; the lab's model is of another (softer) rig
    assert out["models"]["handout"]["chi2"] < 5 < out["models"]["lab"]["chi2"]
    assert main(["bode", *simulated_sweep, "--params", "handout", "--params", "lab"]) == 0
    text = capsys.readouterr().out
    assert "models: handout: input motor voltage Vm; lab: input cart force Fc in the lab's volt units" in text
    assert " m/V, " in text and "mm" not in text and "/N" not in text
    assert main(["bode", *simulated_sweep, "--params", "lab", "--input", "voltage"]) == 2
    assert "--input voltage, but --params lab is lab (input: cart force" in capsys.readouterr().err


def test_bode_with_an_unusable_fit_exits_1_and_keeps_what_was_measured(simulated_sweep, tmp_path, capsys):
    capsys.readouterr()
    # the lab's volt-unit masses are far from what the handout's rig gives per volt: Ks, Beq1, Beq2
    # cannot make up for them, so the fit is not usable
    argv = ["bode", *simulated_sweep, "--params", "lab", "--fit", "Ks,Beq1,Beq2", "--out", str(tmp_path / "f.json"),
            "--plot", str(tmp_path / "bode.png")]
    assert main(argv + ["--json"]) == 1
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["fit"]["status"] != "converged" and len(out["points"]["xc"]["gain"]) == 4 and out["runs"]
    assert (tmp_path / "bode.png").stat().st_size > 10_000
    assert not (tmp_path / "f.json").exists() and "f.json not written: the frequency fit is not usable" in captured.err
    assert main(argv) == 1
    text = capsys.readouterr().out
    assert "sine_1Hz: 1 Hz" in text and "frequency fit: " in text and " V/m " in text  # the fit's units: volt units
