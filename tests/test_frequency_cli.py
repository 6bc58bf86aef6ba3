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
    assert "transient" in text and "handout (transfer function): gain RMS" in text
    assert "handout (simulated): gain RMS" in text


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
