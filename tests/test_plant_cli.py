"""The command line of the plant: model report, synthetic logs, errors without tracebacks."""

import io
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


@pytest.mark.parametrize("kind", ["free-oscillation", "prbs", "chirp", "square", "sine", "step"])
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


def test_what_the_terminal_cannot_encode_is_escaped(monkeypatch):
    """Under ``PYTHONIOENCODING=ascii`` the force model's units (V·s²/m) print as escapes; the
    stream's own error handling is restored afterwards."""
    raw = io.BytesIO()
    ascii_out = io.TextIOWrapper(raw, encoding="ascii")
    monkeypatch.setattr(sys, "stdout", ascii_out)
    assert main(["model", "--params", "lab"]) == 0
    ascii_out.flush()
    assert "Mc  = 0.3123 V\\xb7s\\xb2/m" in raw.getvalue().decode("ascii") and ascii_out.errors == "strict"


def test_a_closed_standard_output_that_loses_output_is_an_error(monkeypatch, capsys):
    monkeypatch.setattr(sys, "stdout", None)  # as Python sets it when the process starts with fd 1 closed
    assert main(["model", "--json"]) == 2
    err = capsys.readouterr().err
    assert "lfjc-opt: error: standard output is closed: what the command printed (" in err and "was lost" in err
    assert sys.stdout is None


def _peak_frequency(log: Log) -> float:
    spectrum = np.abs(np.fft.rfft(log.vm))
    return float(np.fft.rfftfreq(log.n, log.Ts)[np.argmax(spectrum)])


def test_simulate_a_sine_sweep_into_a_folder_or_by_a_pattern(tmp_path, capsys):
    sweep = tmp_path / "sweep"
    argv = ["simulate", "--kind", "sine", "--frequencies", "0.5,2,5", "--duration", "4", "--amplitude", "2",
            "--seed", "7", "--out", str(sweep)]
    assert main(argv) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == [f"wrote {sweep / f'sine_{f}Hz.csv'}: sine, {f} Hz, 4001 samples at 1000 Hz" for f in ("0.5", "2", "5")]
    logs = [Log.from_csv(sweep / f"sine_{f}Hz.csv") for f in ("0.5", "2", "5")]
    for log, f in zip(logs, (0.5, 2.0, 5.0)):
        np.testing.assert_allclose(log.vm, 2.0 * np.sin(2 * np.pi * f * log.t), atol=1e-8)
        assert _peak_frequency(log) == pytest.approx(f, abs=0.25)
        assert log.description.startswith(f"sine ±2 V at {f:g} Hz; 4 s at 1000 Hz")
    assert not np.array_equal(logs[0].x2 - logs[0].x2.mean(), logs[1].x2 - logs[1].x2.mean())  # own seeds
    assert main(argv) == 0  # again: each replaced file is noted
    assert capsys.readouterr().err.count("replaced the existing file") == 3
    pattern = str(tmp_path / "run_{frequency}Hz.mat")
    assert main(["simulate", "--kind", "sine", "--frequencies", "1,3", "--duration", "2", "--out", pattern]) == 0
    assert {p.name for p in tmp_path.glob("run_*")} == {"run_1Hz.mat", "run_3Hz.mat"}


@pytest.mark.parametrize("argv, message", [
    (["--kind", "chirp", "--frequencies", "1,2"], "use it with --kind sine"),
    (["--kind", "sine", "--frequency", "2", "--frequencies", "1,2"], "without --frequency"),
    (["--kind", "sine", "--frequencies", "1,1"], "--frequencies names 1 more than once"),
    (["--kind", "sine", "--frequencies", "1,-2"], "--frequencies: item '-2': '-2' is not positive"),
    (["--kind", "sine", "--frequencies", "1,600"], "a sine of 600 Hz is not below half the sample rate"),
    (["--kind", "chirp", "--frequency", "2", "--out", "run.csv"], "--frequency sets the square or sine input, "
                                                                   "but --kind is chirp"),
])
def test_simulate_sweep_errors(tmp_path, argv, message, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--out", "sweep", *argv]) == 2
    assert message in capsys.readouterr().err


def test_simulate_sweep_output_checks(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    assert main(["simulate", "--kind", "sine", "--frequencies", "1", "--out", str(tmp_path / "file")]) == 2
    assert "is a file; it must be a folder" in capsys.readouterr().err
    assert main(["simulate", "--kind", "sine", "--frequencies", "1", "--out", str(tmp_path / "no" / "dir")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["simulate", "--kind", "sine", "--frequencies", "1", "--out", str(tmp_path / "r_{frequency}.txt")]) == 2
    assert "unsupported format '.txt'" in capsys.readouterr().err
