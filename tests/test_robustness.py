"""Monte-Carlo robustness: the same results on every executor, bad rigs and dying workers
reported per rig, the figures checked against single closed-loop runs, the CLI."""

import json
import os
import re

import numpy as np
import pytest

from lfjc_opt import LfjcError, Parameters, preset
from lfjc_opt.cli.main import main
from lfjc_opt.parallel.executors import InProcess, ProcessPool, WorkerLost
from lfjc_opt.rig.sampling import box_parameters
from mpc import MPC, simulate_closed_loop
from mpc.robustness.plotting import plot_robustness
from mpc.robustness.study import METRICS, RobustnessSettings, Scenario, run_robustness
from mpc.robustness.summary import TIMING_METRICS

P = Parameters.handout()
SHORT = Scenario.named("step", duration=1.5)


class Killer:
    """A rig that kills the worker process that reads it (as a crash in compiled code would)."""

    def __iter__(self):
        os._exit(3)


def _die_on_five(i):
    if i == 5:
        os._exit(3)
    return i * i


@pytest.fixture(scope="module")
def box_rigs():
    return box_parameters(P, {"Ks": 0.15, "Mc2": 0.2, "Beq1": 0.2}, 10, seed=2)


@pytest.fixture(scope="module")
def in_process(box_rigs):
    return run_robustness(P, box_rigs, SHORT, executor=InProcess(), seed=7, chunk_size=4)


def _deterministic(result):
    return [(s.index, s.status, {c: {k: v for k, v in m.items() if k not in TIMING_METRICS}
                                 for c, m in s.metrics.items()}) for s in result.samples]


def test_pool_gives_the_in_process_results_and_a_killed_worker_loses_one_rig(in_process, box_rigs):
    rigs = list(box_rigs)
    rigs.insert(5, Killer())
    with ProcessPool(2) as pool:
        pooled = run_robustness(P, rigs, SHORT, executor=pool, seed=7, chunk_size=4)
        squares = dict(pool.map_unordered(_die_on_five, list(range(8))))
    assert isinstance(squares.pop(5), WorkerLost) and squares == {i: i * i for i in range(8) if i != 5}
    assert pooled.samples[5].status == "worker lost" and "died" in pooled.samples[5].message
    kept = [s for s in pooled.samples if s.index != 5]
    assert all(s.status == "ok" for s in kept)
    # Rigs 0..3 form the first chunk, untouched by the killer in the second: the same figures.
    assert _deterministic(pooled)[:4] == _deterministic(in_process)[:4]
    with ProcessPool(2) as pool:
        again = run_robustness(P, box_rigs, SHORT, executor=pool, seed=7, chunk_size=4)
    assert _deterministic(again) == _deterministic(in_process)
    assert again.summary(timing=False) == in_process.summary(timing=False)


def test_dask_local_cluster_gives_the_same_summary(in_process, box_rigs):
    pytest.importorskip("distributed", reason="Dask is an optional extra: pip install 'lfjc-opt[dask]'")
    import dask

    from lfjc_opt.parallel.executors import DaskCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), DaskCluster(workers=2) as cluster:
        result = run_robustness(P, box_rigs, SHORT, executor=cluster, seed=7, chunk_size=4)
        rigs = list(box_rigs[:3]) + [Killer()]
        lost = run_robustness(P, rigs, SHORT, executor=cluster, seed=7, chunk_size=4)
    assert _deterministic(result) == _deterministic(in_process)
    assert result.summary(timing=False) == in_process.summary(timing=False)
    assert [s.status for s in lost.samples] == ["ok", "ok", "ok", "worker lost"]
    assert _deterministic(lost)[:3] == _deterministic(in_process)[:3]


def test_results_do_not_depend_on_chunks_but_on_the_seed(in_process, box_rigs):
    single = run_robustness(P, box_rigs, SHORT, executor=InProcess(), seed=7, chunk_size=1)
    assert _deterministic(single) == _deterministic(in_process)
    other = run_robustness(P, box_rigs[:2], SHORT, executor=InProcess(), seed=8)
    assert _deterministic(other)[0] != _deterministic(in_process)[0]       # another noise draw


def test_figures_match_a_single_closed_loop_run(in_process, box_rigs):
    sample = in_process.samples[3]
    from mpc import KalmanFilter

    mpc_run = simulate_closed_loop(MPC(P), box_rigs[3], np.zeros(4), 0.1, 1.5,
                                   estimator=KalmanFilter(P), seed=int(np.random.SeedSequence([7, 3]).generate_state(1)[0]))
    m = sample.metrics["MPC"]
    assert m["overshoot"] == pytest.approx(mpc_run.metrics.overshoot, abs=1e-9)
    assert m["peak_deflection"] == pytest.approx(mpc_run.metrics.peak_deflection, abs=1e-12)
    assert m["time_saturated"] == pytest.approx(mpc_run.metrics.fraction_saturated * 1.5, abs=1e-9)
    assert m["peak_position"] == pytest.approx(np.max(np.abs(mpc_run.x[:, :2])))
    assert m["unstable"] == 0.0 and m["fallbacks"] == 0.0 and m["limit_violations"] == 0.0
    assert sample.values == {k: getattr(box_rigs[3], k) for k in ("Beq1", "Ks", "Mc2")}
    assert set(m) == set(METRICS) and np.allclose(sample.x2["MPC"], mpc_run.x[:, 1], atol=1e-6)
    summary = in_process.summary()
    ks = in_process.values("MPC", "overshoot")
    assert summary["MPC"]["overshoot"]["worst"] == ks.max()
    assert summary["MPC"]["overshoot"]["median"] in ks                  # an order statistic
    assert in_process.worst("overshoot", "MPC", 1)[0]["value"] == ks.max()


def test_bad_rigs_are_results_not_crashes(monkeypatch):
    import mpc.robustness.study as rob

    real = rob.simulate_closed_loop

    def flaky(controller, plant, *args, **kwargs):
        if plant.params.Ks == 123.0:
            raise RuntimeError("solver library crashed")
        return real(controller, plant, *args, **kwargs)

    monkeypatch.setattr(rob, "simulate_closed_loop", flaky)
    rigs = [P, {"Mc": 5.0}, {"Ks": -1.0}, {"Ks": 123.0}, {}]
    result = run_robustness(P, rigs, "step", executor=InProcess())
    assert [s.status for s in result.samples] == ["ok", "ok", "nonphysical", "error", "ok"]
    assert "Ks must be positive" in result.samples[2].message
    assert "solver library crashed" in result.samples[3].message
    heavy = result.samples[1].metrics
    # A 4.4 times heavier IP02 cart: the oscillation grows under both controllers.
    assert heavy["MPC"]["unstable"] == 1.0 and heavy["LQR (clipped)"]["unstable"] == 1.0
    assert result.samples[0].metrics["MPC"]["unstable"] == 0.0
    assert result.samples[4].values == {}                    # {}: the nominal rig, nothing varied
    counts = result.counts()
    assert counts["ok"] == 3 and counts["nonphysical"] == 1 and counts["error"] == 1 and counts["unstable MPC"] == 1
    assert result.worst("settling_time")[0]["index"] == 1
    # A typo or a value that is not a number is bad input, not a rig: refused before any work, by name.
    for rig, message in (({"Kss": 1.0}, r"rig 1: cannot vary \['Kss'\]"), ({"Ks": "160"}, "rig 1: Ks must be a number"),
                         ({"Ks": True}, "rig 1: Ks must be a number, got True")):
        with pytest.raises(LfjcError, match=message):
            run_robustness(P, [P, rig], "step", executor=InProcess())


def test_scenarios_and_settings():
    t = np.arange(400) * 0.01
    r = Scenario.named("switches").reference(t)
    assert r[0] == 0.1 and r[100] == -0.1 and r[200] == 0.1 and r[99] == 0.1
    result = run_robustness(P, [P], Scenario.named("disturbance", duration=3.0),
                            RobustnessSettings(x_max=0.3), executor=InProcess())
    m = result.samples[0].metrics["MPC"]
    # Offset-free by default with a disturbance: the 1 V offset from 2 s on is rejected.
    assert m["settling_time"] < 3.0 and m["limit_violations"] == 0.0
    with pytest.raises(LfjcError, match="unknown scenario 'ramp'"):
        Scenario.named("ramp")
    with pytest.raises(LfjcError, match="N .horizon"):
        run_robustness(P, [P], settings=RobustnessSettings(N=0), executor=InProcess())
    with pytest.raises(LfjcError, match="rigs is empty"):
        run_robustness(P, [], executor=InProcess())
    with pytest.raises(LfjcError, match="workers must be an integer within"):
        ProcessPool(0)


def test_dask_missing_is_a_clear_error(monkeypatch):
    import sys

    from lfjc_opt.parallel.executors import DaskCluster

    monkeypatch.setitem(sys.modules, "distributed", None)           # as if the extra were not installed
    with pytest.raises(LfjcError, match=r'pip install "lfjc-opt\[dask\]"'):
        DaskCluster()


def test_plot_has_units_integer_counts_distinct_histograms_and_a_fitted_time_axis(in_process):
    from mpc.robustness.plotting import plot_robustness

    fig = plot_robustness(in_process)
    labels = {ax.get_xlabel() for ax in fig.axes} | {ax.get_ylabel() for ax in fig.axes}
    assert {"overshoot (%)", "settling time (s)", "peak deflection |xc - x2| (mm)", "time (s)",
            "load-cart position x2 (mm)", "motor voltage Vm (V)"} <= labels
    hist_axes = [ax for ax in fig.axes if ax.get_ylabel() == "rigs"]
    assert len(hist_axes) == 4
    for ax in hist_axes:
        assert all(float(v).is_integer() for v in ax.get_yticks())          # no "0.25 rigs"
        # The two controllers' bars stand side by side (never on top of each other), outlined.
        lefts = {}
        for patch in ax.patches:
            lefts.setdefault(patch.get_facecolor(), set()).add(round(patch.get_x(), 12))
        assert len(lefts) == 2 and not set.intersection(*lefts.values())
        assert all(patch.get_linewidth() > 0 for patch in ax.patches)
    fans = [ax for ax in fig.axes if ax.get_xlabel() == "time (s)"]
    worst = max(in_process.summary()[c]["settling_time"]["worst"] for c in in_process.controllers)
    for ax in fans:   # the axis ends where things have happened, not at the run's end
        assert 0.5 <= ax.get_xlim()[1] <= max(0.5, 2.0 * worst) + 1e-9 < in_process.scenario.duration
    voltage = next(ax for ax in fans if ax.get_ylabel() == "motor voltage Vm (V)")
    assert [t.get_text() for t in voltage.get_legend().get_texts()] == ["±u_max = ±10 V"]


def test_cli_fit_and_spread(tmp_path, capsys):
    fit = tmp_path / "fit.json"
    fit.write_text(json.dumps({"estimates": {"Ks": 158.0, "Beq2": 1.15}, "stderr": {"Ks": 3.0, "Beq2": 0.02},
                               "correlation": [[1.0, 0.3], [0.3, 1.0]], "converged": True}))
    out = tmp_path / "study"
    assert main(["robustness", "--fit", str(fit), "--n", "4", "--duration", "1.0", "--executor", "inprocess",
                 "--out", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["counts"]["ok"] == 4 and set(report["summary"]) == {"MPC", "LQR (clipped)"}
    assert {p.name for p in out.iterdir()} == {"summary.json", "samples.csv", "robustness.png"}
    rows = (out / "samples.csv").read_text().splitlines()
    assert len(rows) == 5 and rows[0].startswith("index,status,message,Beq2,Ks,MPC:overshoot")
    assert main(["robustness", "--spread", "Ks=5%,Mc2=10%", "--n", "3", "--duration", "1.0",
                 "--executor", "inprocess"]) == 0
    text = capsys.readouterr().out
    assert "3 rigs: 3 ok" in text and "overshoot (%)" in text and "worst settling_time (MPC)" in text
    # printed in SI units, each with its unit (the figures may use mm)
    assert "IAE x2 (m·s)" in text and "peak deflection (m)" in text and "peak position (m)" in text and "mm" not in text
    assert re.search(r"worst peak_deflection \(MPC\): 0\.0\d+ m at rig \d \(Ks = [\d.]+ N/m, Mc2 = [\d.]+ kg\)", text)
    cells = [c for row in rows[1:] for c in row.split(",")]
    assert "-0" not in cells and max(len(c.split("e")[0].lstrip("-").replace(".", "").lstrip("0")) for c in cells) <= 9
    rigs = tmp_path / "rigs.json"
    rigs.write_text(json.dumps([{"Ks": 140.0, "M_extra_weight_LFJ": 0.1}, {"Beq2": -1.0}]))
    assert main(["robustness", "--rigs", str(rigs), "--duration", "1.0", "--executor", "inprocess", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["counts"]["ok"] == 1 and report["failures"][0]["status"] == "nonphysical"
    assert report["worst_rigs"]["overshoot"][0]["values"]["Mc2"] == pytest.approx(P.Mc2 + 0.2)


@pytest.mark.parametrize("argv, message", [
    (["--spread", "Ks=abc"], "--spread: item 'Ks=abc': 'abc' is not a number"),
    (["--spread", "Ks=10%,Ks=50%"], "--spread gives Ks more than once"),
    (["--spread", ""], "--spread is empty"),
    (["--spread", "Kx=5%"], "cannot vary ['Kx']"),
    (["--fit", "missing.json"], "cannot read fit file"),
    (["--spread", "Ks=5%", "--coulomb", "1"], "--coulomb takes 2 comma-separated values"),
    (["--spread", "Ks=5%", "--coulomb=-1,0"], "--coulomb: item '-1': '-1' is negative"),
    (["--spread", "Ks=5%", "--coulomb", "-1,0"], "--coulomb: item '-1': '-1' is negative"),   # no argparse message
    (["--spread", "Ks=5%", "--scheduler", "tcp://h:1", "--executor", "process"], "--scheduler is a Dask"),
])
def test_cli_bad_input(argv, message, capsys):
    assert main(["robustness", "--n", "2", *argv]) == 2
    assert message in capsys.readouterr().err


def test_cli_refuses_unconverged_fit_and_output_over_input(tmp_path, capsys):
    fit = tmp_path / "fit.json"
    fit.write_text(json.dumps({"estimates": {"Ks": 1.0}, "stderr": {"Ks": 1.0}, "correlation": [[1.0]],
                               "converged": False, "status": "max iterations"}))
    assert main(["robustness", "--fit", str(fit), "--n", "2"]) == 2
    assert "did not converge" in capsys.readouterr().err
    rigs = tmp_path / "summary.json"
    rigs.write_text(json.dumps([{"Ks": 150.0}]))
    assert main(["robustness", "--rigs", str(rigs), "--executor", "inprocess", "--out", str(tmp_path)]) == 2
    assert "holds the input" in capsys.readouterr().err
    assert json.loads(rigs.read_text()) == [{"Ks": 150.0}]


def test_the_figure_of_a_force_input_study_labels_its_input_and_draws_its_limit():
    """A force model's command is drawn as that force, with the model's input limit, and a
    settling panel where no rig settled says so instead of an empty histogram."""
    lab = preset("lab").with_limit(2.0)
    result = run_robustness(lab, [{}, {"Ks": 1.05 * lab.params.Ks}], Scenario.named("step", duration=0.3),
                            executor=InProcess(), seed=1)
    fig = plot_robustness(result)
    voltage = fig.axes[5]
    assert voltage.get_ylabel() == "cart force Fc in the lab's volt units (V)"
    assert sorted(line.get_ydata()[0] for line in voltage.get_lines() if line.get_linestyle() == ":") == [-2.0, 2.0]
    assert fig.axes[1].texts[0].get_text() == "no rig settled within the run"  # 0.3 s is too short to settle
