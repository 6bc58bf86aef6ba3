"""The estimation subcommands: identify, free-oscillation, fit (JSON shapes, files, errors)."""

import json

import pytest
from test_estimation_common import HANDOUT, TRUE, driven, released

from estimation import identify
from lfjc_opt import Parameters
from lfjc_opt.cli.main import main


def _json(capsys):
    return json.loads(capsys.readouterr().out)


def test_identify_json(capsys):
    assert main(["identify", "--p1", "0.01", "--p2", "0.007", "--period", "0.366", "--json"]) == 0
    out = _json(capsys)
    assert {"Ks", "Beq2", "zeta", "wn", "wd"} <= set(out)
    assert (out["Ks"], out["Beq2"]) == pytest.approx(identify(0.01, 0.007, 0.366))


def test_identify_with_mass_and_text(capsys):
    assert main(["identify", "--p1", "0.01", "--p2", "0.007", "--period", "0.366", "--mc2", "0.6"]) == 0
    assert f"{identify(0.01, 0.007, 0.366, 0.6)[0]:.6g} N/m" in capsys.readouterr().out


def test_identify_bad_peaks_is_a_clear_error(capsys):
    assert main(["identify", "--p1", "0.007", "--p2", "0.01", "--period", "0.366"]) == 2
    assert "do not decay" in capsys.readouterr().err


def test_free_oscillation_json_and_plot(tmp_path, capsys):
    released(0).to_csv(tmp_path / "fo.csv")
    assert main(["free-oscillation", str(tmp_path / "fo.csv"), "--json", "--plot", str(tmp_path / "fo.png")]) == 0
    out = _json(capsys)
    assert {"Ks", "Beq2", "zeta", "wn", "wd"} <= set(out)
    assert out["Ks"] == pytest.approx(HANDOUT.Ks, rel=0.02)
    assert (tmp_path / "fo.png").stat().st_size > 0


def test_fit_json_out_and_params_round_trip(tmp_path, capsys):
    driven(0, duration=3.0).to_csv(tmp_path / "run.csv")
    out_file = tmp_path / "fitted.json"
    assert main(["fit", str(tmp_path / "run.csv"), "--free", "Ks,Beq1,Beq2", "--json",
                 "--out", str(out_file), "--plot", str(tmp_path / "fit.png")]) == 0
    out = _json(capsys)
    assert set(out) >= {"estimates", "stderr", "ci95", "fit_percent", "status", "iterations", "seconds"}
    assert set(out["fit_percent"]) == {"xc", "x2"} and out["status"] == "converged"
    assert len(out["ci95"]["Ks"]) == 2
    fitted = Parameters.load(out_file)
    assert fitted.Ks == pytest.approx(TRUE.Ks, rel=0.01)
    # the written file is accepted by --params (here: a free-oscillation fit starting from it)
    released(0).to_csv(tmp_path / "fo.csv")
    assert main(["fit", str(tmp_path / "fo.csv"), "--experiment", "free-oscillation", "--params", str(out_file),
                 "--json"]) == 0
    assert set(_json(capsys)["estimates"]) == {"Ks", "Beq2"}


def test_multiple_shooting_shows_progress_on_stderr(tmp_path, capsys, monkeypatch):

    from estimation.cli import fit as commands  # noqa: PLC0415
    from lfjc_opt.cli.messages import Progress  # noqa: PLC0415

    # as if the fit ran over the display's one-second delay: one line, not one per iteration
    monkeypatch.setattr(commands, "Progress", lambda label, **kw: Progress(label, **{**kw, "delay": 0.0, "interval": 1e6}))
    driven(0, duration=2.0).to_csv(tmp_path / "run.csv")
    assert main(["fit", str(tmp_path / "run.csv"), "--shooting", "multiple", "--segment", "0.25"]) == 0
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.startswith("fit: ")]
    assert len(lines) == 1 and "converged" in captured.out
    assert lines[0].startswith(("fit: reading 1 log(s)", "fit: setting up the fit of Ks, Beq1, Beq2 to 1 log(s), 2001 "
                                "samples", "fit: iteration 1"))


def test_fit_unknown_free_name_is_a_clear_error(tmp_path, capsys):
    driven(0, duration=1.0).to_csv(tmp_path / "run.csv")
    assert main(["fit", str(tmp_path / "run.csv"), "--free", "Ks,Kspring"]) == 2
    err = capsys.readouterr().err
    assert "Kspring" in err and "valid:" in err


def test_fit_reads_a_mat_log_with_mapped_names_and_units(tmp_path, capsys):
    import numpy as np
    import scipy.io

    log = driven(duration=4.0)
    scipy.io.savemat(tmp_path / "lab.mat", {"time": log.t, "volts": log.vm, "cart_mm": 1e3 * log.xc,
                                            "load_mm": 1e3 * log.x2})
    assert main(["fit", str(tmp_path / "lab.mat"), "--columns", "t=time,vm=volts,xc=cart_mm,x2=load_mm",
                 "--units", "xc=mm,x2=mm", "--json"]) == 0
    estimates = _json(capsys)["estimates"]
    assert estimates["Ks"] == pytest.approx(TRUE.Ks, rel=5e-3)
    assert np.isfinite(estimates["Beq1"])
    assert main(["fit", str(tmp_path / "lab.mat")]) == 2
    assert "has none of the signals" in capsys.readouterr().err
