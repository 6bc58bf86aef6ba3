"""The fit report (text, JSON, HTML), the fitted model as an object, residual analysis, figures."""

import copy
import dataclasses
import json
import pickle

import casadi as ca
import numpy as np
import pytest
from test_estimation_common import HANDOUT, TRUE, driven, released

from estimation import FittedModel, fit, free_oscillation
from estimation.results.report import FIT_METRIC, LEGEND, format_report
from lfjc_opt.cli.main import main
from lfjc_opt.model.eom import dynamics, parameter_units, parameter_vector


@pytest.fixture(scope="module")
def result():
    return fit(driven(0, duration=3.0), HANDOUT, ("Ks", "Beq1", "Beq2"))


def test_print_gives_the_table_quality_and_stop_reason(result):
    text = str(result)
    header = text.splitlines()[1]
    for column in ("parameter", "estimate", "unit", "std err", "95 % interval", "robust se", "rel %", "bound"):
        assert column in header
    for name, unit in (("Ks", "N/m"), ("Beq1", "N·s/m"), ("Beq2", "N·s/m")):
        row = next(line for line in text.splitlines() if line.startswith(name + " "))
        assert unit in row and f"{result.estimates[name]:.6g}" in row
    assert f"xc {result.fit_percent['xc']:.2f} %" in text and "normalised RMS error" in text
    assert f"{result.iterations} iterations" in text and "solver stop: converged" in text
    assert "UNUSABLE" not in text and "warning" not in text


def test_repr_is_one_readable_line_and_html_is_a_table(result):
    line = repr(result)
    assert "\n" not in line and "array(" not in line and "Ks=" in line and len(line) < 200
    html = result._repr_html_()
    assert html.count("<tr>") == 4 and "N·s/m" in html


def test_a_result_copies_with_its_robust_covariance(result):
    """Copying (and pickling, which takes the same state) keeps the robust covariance's value
    and drops its estimator, which holds CasADi buffers."""
    clone = copy.deepcopy(result)
    assert np.array_equal(clone.robust_covariance, result.robust_covariance) and clone.robust_estimator is None
    assert clone.estimates == result.estimates and str(clone) == str(result)


def test_force_input_units_are_in_volts(result):
    assert parameter_units(("Mc", "Mc2", "Ks", "Beq1", "Fcoul1"), "force") == {
        "Mc": "V·s²/m", "Mc2": "V·s²/m", "Ks": "V/m", "Beq1": "V·s/m", "Fcoul1": "V"}
    forced = dataclasses.replace(result, input="force")
    assert "V·s/m" in str(forced) and "N·s/m" not in str(forced)
    assert forced.to_dict()["units"]["Ks"] == "V/m"


def test_a_modest_fit_is_reported_with_a_warning(result):
    modest = dataclasses.replace(result, fit_percent={"xc": 80.0, "x2": 99.0})
    assert "warning: a modest fit (xc 80.0 %)" in str(modest)


def test_json_keeps_the_report_fields(result):
    data = json.loads(json.dumps(result.to_dict()))
    row = data["parameters"][0]
    assert set(row) >= {"name", "estimate", "unit", "stderr", "ci95", "robust_stderr", "robust_ci95",
                        "relative_percent", "bound_hit"}
    assert row["relative_percent"] == pytest.approx(100 * result.robust_stderr["Ks"] / result.estimates["Ks"])
    assert np.allclose(data["covariance"], result.robust_covariance)  # the honest one
    assert np.allclose(data["white_covariance"], result.white_covariance)
    assert data["base_params"]["Ks"] == HANDOUT.Ks and data["usable"] is True and data["fit_metric"] == FIT_METRIC
    assert {"cost", "iterations", "solver_status", "problems", "fit_percent"} <= set(data)


def test_the_model_simulates_and_predicts_the_fitted_rig(result):
    model = result.model()
    assert isinstance(model, FittedModel) and isinstance(model.function, ca.Function)
    x, u = np.array([0.01, -0.005, 0.1, -0.2]), 1.5
    expected = dynamics("voltage", v_coulomb=HANDOUT.v_coulomb)(x, u, parameter_vector(result.to_parameters()))
    assert np.allclose(np.asarray(model.function(x, u)).ravel(), np.asarray(expected).ravel())
    log = result.logs[0]
    states = result.simulate(log, result.initial_states[0])
    assert np.allclose(states, result.simulated[0], atol=1e-9)  # single shooting: the fitted trajectory
    assert np.allclose(model.plant.step(states[10], log.vm[10]), states[11], atol=1e-9)
    held_out = driven(5, duration=2.0)
    starts, measured, predicted = result.predict(held_out, horizon=0.2)
    assert predicted.shape == measured.shape == (starts.size, 201, 4)
    error = np.abs(predicted[:, -1, :2] - measured[:, -1, :2])
    assert np.median(error) < 2e-4  # m: 0.2 s ahead, within encoder noise and quantisation


def test_residual_analysis_tells_white_residuals_from_model_error(result):
    white = result.residuals()
    assert set(white.autocorrelation) == {"xc", "x2"}
    assert white.autocorrelation["xc"][0] == pytest.approx(1.0)
    assert white.cross_lags.size == 2 * white.lags.size - 1
    assert max(white.outside_band().values()) < 0.05
    viscous_on_coulomb = fit(driven(0, duration=3.0, rig=dataclasses.replace(TRUE, Fcoul1=0.3, v_coulomb=5e-3)),
                             HANDOUT, ("Ks", "Beq1", "Beq2"))
    assert min(viscous_on_coulomb.residuals().outside_band().values()) > 0.3
    fig = white.plot()
    assert all(ax.get_xlabel() == "lag (s)" for ax in fig.axes)


def test_fit_plot_shows_traces_residuals_correlation_and_histogram_and_names_the_metric(result):
    fig = result.plot()
    axes = np.array(fig.axes).reshape(4, 2)
    assert [ax.get_ylabel() for ax in axes.ravel()] == [
        "xc (mm)", "x2 (mm)", "xc residual (mm)", "x2 residual (mm)", "xc residual auto-correlation (1)",
        "x2 residual auto-correlation (1)", "samples", "samples"]
    assert [ax.get_xlabel() for ax in axes[1]] == ["time (s)", "time (s)"]
    # The auto-correlation starts at lag 1 (one sample), not at the lag-0 spike of 1.
    line = axes[2, 0].get_lines()[0]
    assert line.get_xdata()[0] == pytest.approx(result.logs[0].Ts) and max(line.get_ydata()) < 0.5
    title = fig._suptitle.get_text()                                            # noqa: SLF001
    assert "100 (1 - |y - ŷ|" in title and "simulation, single shooting" in title
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["measured", "fitted model, simulated"]
    assert axes[0, 0].get_title() == f"xc: fit {result.fit_percent['xc']:.1f} %"


def test_fit_plot_of_a_prediction_fit_over_several_logs_draws_them_all_and_says_what_it_fitted():
    logs = [dataclasses.replace(driven(seed, duration=1.5), name=f"run {seed}") for seed in (1, 2)]
    result = fit(logs, HANDOUT, ("Ks", "Beq1", "Beq2"), objective="prediction")
    assert (result.objective, result.horizon, result.spacing) == ("prediction", 0.2, 0.05)
    fig = result.plot()
    title = fig._suptitle.get_text()                                            # noqa: SLF001
    assert title.startswith("run 1, run 2: fit by prediction, 0.2 s windows every 50 ms")
    assert "0.2 s predictions from the measured state, stitched" in [t.get_text() for t in fig.legends[0].get_texts()]
    trace = fig.axes[0]
    traces = [line for line in trace.get_lines() if len(line.get_xdata()) > 2]
    assert len(traces) == 4                                          # measured and model, for each log
    assert {t.get_text() for t in trace.texts} == {"run 1", "run 2"}
    assert trace.get_xlim()[1] > 2.9                                 # one after another, not overlaid
    single = result.plot(index=1)._suptitle.get_text()               # noqa: SLF001
    assert single.startswith("run 2 (log 2 of the 2 fitted)")
    with pytest.raises(ValueError, match="out of range"):
        result.plot(index=2)


def test_free_oscillation_plot_marks_the_handouts_two_peaks():
    fig = free_oscillation(released(0)).plot()
    ax = fig.axes[0]
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(text.startswith("handout's two peaks: p1 = ") for text in legend)
    assert {t.get_text() for t in ax.texts} >= {"p1", "p2"}
    assert "free-oscillation" not in ax.get_title() and "clamped IP02" in ax.get_title()
    result = free_oscillation(released(0))
    two = result.to_dict()["two_peak"]
    assert (two["p1"], two["p2"]) == (result.peak_heights[0], result.peak_heights[1])
    assert two["Rp"] == pytest.approx(two["p1"] / two["p2"]) and two["period"] == pytest.approx(two["t2"] - two["t1"])


def test_cli_fit_prints_the_report(tmp_path, capsys):
    driven(0, duration=2.0).to_csv(tmp_path / "run.csv")
    assert main(["fit", str(tmp_path / "run.csv")]) == 0
    out = capsys.readouterr().out
    assert "robust se" in out and "N/m" in out and "status: converged" in out


@pytest.mark.parametrize("velocities, noted", [("estimated", True), ("free", False)])
def test_prediction_windows_from_estimated_velocities_carry_a_note_on_their_intervals(velocities, noted):
    log = driven(3, duration=2.0)
    result = fit(log, HANDOUT, objective="prediction", velocities=velocities)
    assert result.usable
    assert any("errors in variables" in n for n in result.notes) is noted
    assert ("errors in variables" in str(result)) is noted


def test_the_report_says_what_cost_sigma2_and_rel_mean(result):
    text = str(result)
    assert f"({LEGEND})" in text and "cost = ½ Σ (residual / noise level)²" in LEGEND
    # sigma² is what the legend says: twice the cost over the degrees of freedom
    n_residuals = sum(log.n for log in result.logs) * len(result.fit_percent)
    assert result.sigma2 == pytest.approx(2 * result.cost / (n_residuals - len(result.free)), rel=1e-3)
    assert result.to_dict()["legend"] == LEGEND


def test_an_estimate_at_zero_has_no_relative_error(result):
    """An estimate on its bound at 0 (4.4e22 % before): "—" in the table, null in the JSON."""
    at_zero = dataclasses.replace(result, estimates={**result.estimates, "Beq2": 1e-22})
    row = next(line for line in str(at_zero).splitlines() if line.startswith("Beq2 "))
    assert row.split()[-2:] == ["—", "-"] and "e+" not in row
    assert json.loads(json.dumps(at_zero.to_dict(), allow_nan=False))["parameters"][2]["relative_percent"] is None
    large = dataclasses.replace(result, estimates={**result.estimates, "Beq2": 1e-5})  # tiny, but not 0
    assert next(line for line in str(large).splitlines() if line.startswith("Beq2 ")).split()[-2] == \
        f"{100 * result.robust_stderr['Beq2'] / 1e-5:.3g}"


def test_notes_name_the_keyword_in_python_and_the_option_on_the_command_line(tmp_path, capsys):
    log = driven(3, duration=2.0)
    result = fit(log, HANDOUT, objective="prediction")
    (note,) = [n for n in result.notes if "errors in variables" in n]
    assert "velocities='free'" in note and "--window-velocities free" in note.cli
    assert "velocities='free'" in str(result) and "--window-velocities" not in str(result)
    assert "--window-velocities free" in format_report(result, cli=True)
    assert pickle.loads(pickle.dumps(note)).cli == note.cli
    log.to_csv(tmp_path / "run.csv")
    assert main(["fit", str(tmp_path / "run.csv"), "--objective", "prediction"]) == 0
    out = capsys.readouterr().out
    assert "(--window-velocities free," in out and "velocities='free'" not in out
    assert main(["fit", str(tmp_path / "run.csv"), "--objective", "prediction", "--json"]) == 0
    assert any("--window-velocities free" in n for n in json.loads(capsys.readouterr().out)["notes"])


@pytest.mark.parametrize("argv, gap", [([], False), (["--shooting", "multiple"], True),
                                       (["--shooting", "multiple", "--unjoined"], False)])
def test_progress_shows_continuity_gaps_only_for_joined_multiple_shooting(tmp_path, capsys, monkeypatch, argv, gap):
    from estimation.cli import fit as commands  # noqa: PLC0415
    from lfjc_opt.cli.messages import Progress  # noqa: PLC0415

    monkeypatch.setattr(commands, "Progress", lambda label, **kw: Progress(label, **{**kw, "delay": 0.0, "interval": 0.0}))
    driven(0, duration=1.0).to_csv(tmp_path / "run.csv")
    main(["fit", str(tmp_path / "run.csv"), *argv])
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("fit: iteration")]
    assert lines and all(("max gap" in line) is gap for line in lines)
