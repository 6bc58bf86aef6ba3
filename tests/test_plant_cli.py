"""The command line of the plant: model report, synthetic logs, errors without tracebacks."""

import json
import subprocess
import sys

import numpy as np
import pytest

from lfjc_opt import Log, Parameters
from lfjc_opt.cli.main import main


def test_model_json(capsys):
    assert main(["model", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report) >= {"Mc", "Mc2", "A", "B", "poles", "stable", "verdict", "type", "observability_rank"}
    assert report["stable"] is False and report["type"] == 1
    assert report["observability_rank"] == {"C1": 4, "C2": 3}
    assert report["A"][3][0] == pytest.approx(294.931, abs=1e-3)
    assert sorted(re for re, _ in report["poles"])[0] == pytest.approx(-8.790, abs=1e-3)


def test_model_text(capsys):
    assert main(["model"]) == 0
    out = capsys.readouterr().out
    assert "294.931" in out and "-8.790" in out and "type: one" in out and "rank 3" in out


def test_model_with_params_file(tmp_path, capsys):
    Parameters(Ks=200.0).save(tmp_path / "rig.json")
    assert main(["model", "--params", str(tmp_path / "rig.json"), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["A"][3][0] == pytest.approx(200.0 / 0.5425)


@pytest.mark.parametrize("kind", ["free-oscillation", "prbs", "chirp", "square", "step"])
def test_simulate_writes_a_log(tmp_path, kind, capsys):
    out = tmp_path / f"{kind}.csv"
    assert main(["simulate", "--kind", kind, "--duration", "1.5", "--seed", "2", "--out", str(out)]) == 0
    log = Log.from_csv(out)
    assert log.n == 1501
    if kind == "free-oscillation":
        assert np.max(np.abs(log.xc)) < 1e-4 and log.x2[0] == pytest.approx(0.01, abs=1e-4)
    else:
        assert np.ptp(log.vm) > 0 and np.ptp(log.xc) > 0


def test_bad_input_exits_nonzero_without_traceback(tmp_path):
    (tmp_path / "bad.json").write_text('{"Ks": -3}')
    proc = subprocess.run([sys.executable, "-m", "lfjc_opt", "model", "--params", str(tmp_path / "bad.json")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Ks must be positive" in proc.stderr and "Traceback" not in proc.stderr
