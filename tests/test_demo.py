"""`make demo`'s job, end to end: every figure and the fitted parameters are written and right."""

import pytest

from lfjc_opt import Parameters
from workflows.demo import run_demo


def test_demo_writes_figures_and_fitted_parameters(tmp_path, capsys):
    figures = tmp_path / "figures"
    assert run_demo(tmp_path, figures=figures) == 0
    out = capsys.readouterr().out
    for name in ("free_oscillation.csv", "driven_chirp.csv"):
        assert (tmp_path / name).stat().st_size > 1000, name
    for name in ("free_oscillation_log.png", "driven_log.png", "free_oscillation_peaks.png", "fit.png", "mpc_vs_lqr.png"):
        assert (figures / name).stat().st_size > 1000 and not (tmp_path / name).exists(), name
    assert f"wrote to {figures}/: free_oscillation_log.png" in out
    fitted = Parameters.load(tmp_path / "fitted_parameters.json")
    truth = Parameters.handout()
    assert fitted.Ks == pytest.approx(truth.Ks, rel=5e-3)
    assert fitted.Beq1 == pytest.approx(truth.Beq1, rel=2e-2)
    assert fitted.Beq2 == pytest.approx(truth.Beq2, rel=5e-2)
    assert "two peaks" in out and "all peaks" in out and "LQR (clipped)" in out
    assert "solver fallbacks: 0" in out
    # One units convention: SI, every value with its unit (no mm or µs in the printed report).
    assert " m·s " in out and " mm" not in out and "µs" not in out
