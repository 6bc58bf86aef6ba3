"""MATLAB's habits on results: ``simulate(model, u, t)`` as ``lsim`` returning a `Log`,
``lfjc-opt simulate --input FILE``, a ``.plot()`` on every result returning a labelled Figure
(an empty result refused), one Bode gain convention (m/V, dB on request), and the warning when
a model of the other input kind meets a log."""

from __future__ import annotations

import dataclasses
import math
import re
import warnings

import numpy as np
import pytest
from matplotlib.figure import Figure

from estimation import fit
from estimation.frequency.bode import bode_figure
from estimation.frequency.measure import Measurement, measure
from estimation.selection.comparison import compare_models
from estimation.selection.scores import CrossValidation
from lfjc_opt import (
    EmptyResultError,
    InputKindWarning,
    LinearModelError,
    Log,
    LogError,
    Parameters,
    RigModel,
    StateSpace,
    frequency_response,
    modes,
    pole_zero,
    preset,
    simulate,
    state_space,
    step_response,
    synthesize,
)
from lfjc_opt.analysis.gains import gain_db, gain_unit
from lfjc_opt.cli.main import main
from lfjc_opt.parallel.executors import InProcess
from lfjc_opt.simulation.plant import simulate_states
from mpc import MPC, simulate_closed_loop
from mpc.robustness.study import Scenario, run_robustness
from mpc.robustness.summary import RobustnessResult

P = Parameters.handout()
T = np.arange(0.0, 1.5, 1e-3)
U = np.where(T >= 0.1, 1.0, 0.0)


@pytest.fixture(scope="module")
def measured() -> Measurement:
    """The frequency response of a chirp of the handout's rig (Welch)."""
    return measure(synthesize("chirp", P, duration=5.0, amplitude=2.0, seed=1))


def _check_figure(fig: Figure) -> None:
    """Every panel names its y axis (a curve's with its unit in brackets), the figure has a
    legend, and every title lies inside the canvas."""
    assert isinstance(fig, Figure)
    fig.canvas.draw()
    panels = [ax for ax in fig.axes if ax.get_lines() or ax.patches or ax.collections]
    assert panels
    for ax in panels:
        if ax.get_label() == "<colorbar>" or ax.get_position().width < 0.3 * fig.axes[0].get_position().width:
            continue                                     # an inset: its parent panel carries the labels
        assert ax.get_ylabel(), "every panel names its axes"
        if ax.get_lines() and not ax.patches:             # a histogram counts (rigs, samples): no unit
            assert "(" in ax.get_ylabel() and ")" in ax.get_ylabel(), ax.get_ylabel()
        if ax.get_xlabel() or ax is panels[-1]:
            assert "(" in ax.get_xlabel() or ax.get_xlabel() == "", ax.get_xlabel()
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None] + list(fig.legends)
    assert legends, "a figure of several curves has a legend"
    renderer = fig.canvas.get_renderer()
    canvas = fig.bbox
    titles = [ax.title for ax in fig.axes if ax.get_title()] + ([fig._suptitle] if fig._suptitle else [])
    for title in titles:
        box = title.get_window_extent(renderer)
        assert box.x0 >= canvas.x0 - 1 and box.x1 <= canvas.x1 + 1, f"title {title.get_text()!r} is cut"


# ------------------------------------------------------------------ simulate as lsim
def test_simulate_returns_a_log_of_the_true_states_with_its_input_kind():
    log = simulate(P, U, T)
    assert isinstance(log, Log) and log.columns == ("t", "vm", "xc", "x2", "dxc", "dx2")
    assert log.input == "voltage"
    np.testing.assert_array_equal(log.vm, U)
    np.testing.assert_allclose(log.states(), simulate_states(P, T, U), rtol=0, atol=1e-15)
    assert log.x2[-1] > 0.01                                   # 1 V for 1.4 s moves the carts
    part = log.window(0.5, 1.0)                                # the Log's operations work on it
    assert part.n == 501 and part.input == "voltage"
    _check_figure(log.plot())


def test_simulate_takes_a_rig_model_or_a_preset_name_with_its_input_kind(tmp_path):
    lab = simulate("lab", U, T)
    assert lab.input == "force"
    np.testing.assert_allclose(lab.states(), simulate_states(preset("lab").params, T, U, input="force"), atol=1e-15)
    same = simulate(preset("lab"), U, T)
    np.testing.assert_array_equal(same.xc, lab.xc)
    lab.to_csv(tmp_path / "lab.csv")
    back = Log.from_csv(tmp_path / "lab.csv")
    assert back.input == "force" and back.description == lab.description
    with pytest.raises(ValueError, match="simulate needs Parameters, a RigModel, a model file, a StateSpace"):
        simulate(42, U, T)
    with pytest.raises(ValueError, match="u"):
        simulate(P, U[:-1], T)
    with pytest.raises(ValueError, match="input 'voltage', but .*lab.* takes a force input"):
        simulate("lab", U, T, input="voltage")
    assert simulate(P, U, T, input="force").input == "force"
    with pytest.raises(LogError, match="unknown input kind 'torque'"):
        Log(t=T, vm=U, xc=U, input="torque")


def test_simulate_takes_a_python_control_model_as_the_rig_of_its_lumped_values():
    control = pytest.importorskip("control")
    viscous = Parameters(friction_law="viscous")                 # linear below the amplifier's limit
    ss = state_space(viscous)
    G = control.ss(ss.A, ss.B, ss.C, ss.D)
    np.testing.assert_allclose(simulate(G, U, T).states(), simulate(viscous, U, T).states(), atol=1e-12)
    wb = RigModel.lumped(Mc=1.0, Mc2=1.0, Ks=1.0)                # the Wie-Bernstein benchmark, a force input
    t = np.arange(0.0, 10.0, 0.01)
    u = np.sin(t)
    exact = simulate(wb, u, t)
    lin = state_space(wb.params, input=wb.input)
    continuous = control.ss(lin.A, lin.B, lin.C, lin.D)
    for model in (control.c2d(continuous, 0.1), control.ss2tf(continuous)):      # discrete, transfer function
        run = simulate(model, u, t)
        assert run.input == "force"
        np.testing.assert_allclose(run.states(), exact.states(), atol=1e-9 * np.max(np.abs(exact.x2)))
    with pytest.raises(LinearModelError, match=r"4 states .* got 3 states"):
        simulate(control.ss(np.eye(3), np.ones((3, 1)), np.eye(3), np.zeros((3, 1))), U, T)
    with pytest.raises(LinearModelError, match=r"A \(4, 4\) and B \(4, 1\), got A \(2, 2\)"):
        simulate(StateSpace(np.eye(2), np.ones((2, 1)), np.eye(2), np.zeros((2, 1))), U, T)
    with pytest.raises(LinearModelError, match="not a two-cart rig"):
        simulate(control.ss(-np.eye(4), ss.B, np.eye(4), np.zeros((4, 1))), U, T)         # no spring, no carts


def test_cli_simulate_input_drives_the_model_with_a_files_command(tmp_path, capsys):
    command = tmp_path / "command.csv"
    command.write_text("t,u\n" + "".join(f"{t:.3f},{u:g}\n" for t, u in zip(T, U)))
    out = tmp_path / "run.csv"
    assert main(["simulate", "--input", str(command), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "command.csv" in err and "no command column 'vm'" in err and "--columns vm=NAME" in err
    assert main(["simulate", "--input", str(command), "--columns", "vm=u", "--params", "lab", "--noise", "0",
                 "--no-quantise", "--out", str(out)]) == 0
    run = Log.from_csv(out)
    assert run.input == "force"
    np.testing.assert_allclose(run.x2, simulate("lab", U, T).x2, rtol=1e-8, atol=1e-12)
    assert main(["simulate", "--input", str(out), "--out", str(tmp_path / "again.csv")]) == 0
    assert re.search(r"warning: model 'handout' takes a voltage input, but --input \S*run.csv records a force",
                     capsys.readouterr().err)


# ------------------------------------------------------------------ Bode convention
def test_one_bode_gain_convention_in_the_api_the_text_and_the_figures(measured, capsys):
    f = np.geomspace(0.5, 20.0, 50)
    bode = frequency_response(P, f)
    assert gain_unit("xc") == "m/V" and gain_unit("dx2") == "(m/s)/V" and gain_unit("x2", db=True) == "dB re 1 m/V"
    np.testing.assert_allclose(bode.gain("x2", db=True), 20.0 * np.log10(bode.gain("x2")))
    np.testing.assert_allclose(gain_db(bode.gain("xc")), bode.gain("xc", db=True))
    fig = bode.plot(modes=modes(P))
    gain_ax = fig.axes[0]
    assert gain_ax.get_ylabel() == "gain (m/V)" and gain_ax.get_yscale() == "log"
    np.testing.assert_allclose(gain_ax.get_lines()[1].get_ydata(), bode.gain("x2"))
    assert bode.plot(db=True).axes[0].get_ylabel() == "gain (dB re 1 m/V)"
    _check_figure(fig)
    assert main(["model", "--bode"]) == 0
    text = capsys.readouterr().out
    assert " m/V there" in text and "dB" not in text
    assert main(["model", "--bode", "--db"]) == 0
    assert "dB re 1 m/V there" in capsys.readouterr().out
    fig = bode_figure(measured, {"handout": P, "again": P})
    assert [ax.get_ylabel() for ax in fig.axes[:2]] == ["|xc / Vm| (m/V)", "|x2 / Vm| (m/V)"]
    styles = {line.get_linestyle() for line in fig.axes[0].get_lines() if "transfer function" in line.get_label()}
    assert len(styles) == 2, "two models' curves that coincide are drawn in different line styles"
    assert bode_figure(measured, {"handout": P}, db=True).axes[0].get_ylabel() == "|xc / Vm| (dB re 1 m/V)"


# ------------------------------------------------------------------ .plot() on every result
def test_every_linear_analysis_and_measurement_plots(measured):
    for result in (step_response(P), pole_zero(P), frequency_response(P, np.geomspace(0.5, 20, 40))):
        _check_figure(result.plot())
    _check_figure(measured.plot({"handout": P}))


def test_fit_and_comparison_results_plot():
    log = synthesize("chirp", P, duration=3.0, amplitude=2.0, seed=3)
    result = fit(log, dataclasses.replace(P, Ks=1.1 * P.Ks), ("Ks",))
    _check_figure(result.plot())
    _check_figure(compare_models(log, {"fitted": result, "handout": P}).plot())


def _cross_validation(**changes) -> CrossValidation:
    fields = dict(candidates={"plain": {}, "soft": {}}, scores={"plain": [{"xc": 90.0}, {"xc": 80.0}],
                                                                 "soft": [{"xc": 85.0}, {}]},
                  failures={"plain": {}, "soft": {"held out b": "did not converge"}}, test_runs=("c",),
                  test_scores={"plain": [{"xc": 70.0}], "soft": [{"xc": 60.0}]},
                  references={"lab": [{"xc": 50.0}, {"xc": 40.0}]}, reference_test={"lab": [{"xc": 30.0}]},
                  seconds={"plain": 1.0, "soft": 1.0}, best="plain", refit=None, runs=("a", "b"), horizon=0.2,
                  spacing=0.05, tie=0.5)
    return CrossValidation(**(fields | changes))


def test_cross_validation_plots_its_scores_and_refuses_an_empty_one():
    fig = _cross_validation().plot()
    _check_figure(fig)
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert "plain (chosen): mean 85.0 %" in labels and any(label.startswith("lab (reference)") for label in labels)
    assert "soft: fit failed on that run" in labels
    with pytest.raises(EmptyResultError, match="candidates is empty"):
        _cross_validation(candidates={}, scores={}, test_scores={}, seconds={}).plot()


def test_closed_loop_and_robustness_results_plot_and_refuse_empty_ones():
    run = simulate_closed_loop(MPC(P, N=10), P, np.zeros(4), 0.05, 1.0)
    _check_figure(run.plot())
    empty = dataclasses.replace(run, **{k: getattr(run, k)[:0] for k in ("t", "x", "x_hat", "d_hat", "y", "u", "r",
                                                                          "step_time", "step_cpu")})
    with pytest.raises(EmptyResultError, match="closed-loop run"):
        empty.plot()
    study = run_robustness(P, [{}, {"Ks": 1.1 * P.Ks}], Scenario.named("step", duration=0.6), executor=InProcess(),
                           seed=1)
    _check_figure(study.plot())
    nothing = dataclasses.replace(study, samples=())
    with pytest.raises(EmptyResultError, match="robustness study"):
        nothing.plot()
    assert isinstance(study, RobustnessResult)


def test_empty_frequency_results_are_refused():
    with pytest.raises(EmptyResultError, match="frequency-response measurement is empty"):
        Measurement({}, ()).plot()
    with pytest.raises(EmptyResultError, match="no output"):
        frequency_response(P, [1.0], outputs=()).plot()


# ------------------------------------------------------------------ input kinds
def test_a_model_of_the_other_input_kind_against_a_log_warns():
    log = synthesize("chirp", P, duration=2.0, amplitude=2.0, seed=2)
    assert log.input == "voltage"
    with pytest.warns(InputKindWarning, match="model 'lab' takes a force input, but log 'chirp' records a voltage"):
        compare_models(log, {"lab": preset("lab"), "handout": P})
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputKindWarning)
        compare_models(log, {"handout": P})
        compare_models(dataclasses.replace(log, input=None), {"lab": preset("lab")})   # a log that does not say
    force = simulate("lab", U, T)
    with pytest.warns(InputKindWarning, match="takes a voltage input, but log 'simulated' records a force"):
        compare_models(force, {"handout": P})
    assert math.isfinite(float(force.x2[-1]))
