"""Experiment design: the information matches the fit, the design keeps its limits and beats
the standard inputs, its predicted precision is what fits on noisy encoder data achieve."""

import dataclasses
import json
import re

import numpy as np
import pytest

from estimation import STANDARD_INPUTS, box_rigs, design, fit, information, scaled_input, to_parameters
from estimation.errors import DesignConvergenceError, DesignError
from estimation.experiment_design.fisher import quadratic_information, sensor_noise
from estimation.experiment_design.optimal import REST_DEFLECTION, REST_SPEED, _basis, _check_identifiable
from lfjc_opt import Log, Parameters, Sensor
from lfjc_opt.cli.main import main
from lfjc_opt.rig.limits import Limits
from lfjc_opt.simulation.plant import simulate_states

HANDOUT = Parameters.handout()
FREE = ("Ks", "Beq1", "Beq2")
DURATION, HOLD = 2.0, 0.05
SHORT = {"duration": DURATION, "hold": HOLD}


@pytest.fixture(scope="module")
def optimal():
    return design(HANDOUT, FREE, **SHORT)


@pytest.fixture(scope="module")
def baselines():
    limits = Limits.for_rig(HANDOUT)
    options = {"prbs": {"hold": HOLD}, "chirp": {"f0": 0.5, "f1": 10.0}, "square": {"frequency": 2.0}}
    return {kind: scaled_input(kind, HANDOUT, limits, DURATION, **options[kind])[0] for kind in STANDARD_INPUTS}


def _fits(vm, seeds):
    """Relative errors (seeds, 3) of fits to noisy, quantised logs of the handout's rig under `vm`."""
    t = np.arange(vm.size) * 1e-3
    states = simulate_states(HANDOUT, t, vm)
    start = to_parameters(HANDOUT, {n: 1.05 * getattr(HANDOUT, n) for n in FREE})
    errors = []
    for seed in seeds:
        y = Sensor().measure(states[:, :2], HANDOUT, np.random.default_rng(seed))
        result = fit(Log(t=t, vm=vm, xc=y[:, 0], x2=y[:, 1]), HANDOUT, FREE, noise=sensor_noise(HANDOUT), start=start)
        assert result.converged
        errors.append([result.estimates[n] / getattr(HANDOUT, n) - 1 for n in FREE])
    return np.array(errors)


def test_quadratic_information_is_the_fits_information():
    step, L, M = 5e-3, 4, 40
    P = _basis("holds", np.arange(L * M) * step, L, M, np.array([]))
    Q = quadratic_information(HANDOUT, HANDOUT, FREE, ("xc", "x2"), sensor_noise(HANDOUT), P, step)
    z = np.random.default_rng(3).uniform(-4, 4, M)
    F = np.einsum("m,ijmn,n->ij", z, Q, z)
    direct = information(np.append(P @ z, 0.0), HANDOUT, FREE, Ts=step).fisher
    np.testing.assert_allclose(F, direct, rtol=1e-9)


def test_information_is_the_covariance_a_fit_reports():
    t = np.arange(2001) * 1e-3
    vm = 3.0 * np.sign(np.sin(2 * np.pi * 1.5 * t))
    states = simulate_states(HANDOUT, t, vm)
    y = Sensor().measure(states[:, :2], HANDOUT, np.random.default_rng(0))
    result = fit(Log(t=t, vm=vm, xc=y[:, 0], x2=y[:, 1]), HANDOUT, FREE, noise=sensor_noise(HANDOUT))
    predicted = information(vm, HANDOUT, FREE).stderr
    for name in FREE:  # the fit scales its covariance by the residual variance, ≈ 1 here
        assert result.stderr[name] == pytest.approx(predicted[name], rel=0.05)


def test_design_keeps_every_limit(optimal):
    assert optimal.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert np.max(np.abs(optimal.vm)) <= optimal.limits.u_max + 1e-9
    assert np.max(np.abs(optimal.states[:, :2])) <= optimal.limits.position * (1 + 1e-6)
    assert np.allclose(optimal.states[0], 0.0)
    end = optimal.states[-1]
    assert np.all(np.abs(end[2:]) <= REST_SPEED * 1.05) and abs(end[0] - end[1]) <= REST_DEFLECTION * 1.05
    assert optimal.grid_error < 0.02 and 0.9 < optimal.shrink <= 1.0
    assert isinstance(optimal.log, Log) and optimal.log.n == int(DURATION / 1e-3) + 1
    np.testing.assert_allclose(optimal.envelope["xc"], (optimal.states[:, 0].min(), optimal.states[:, 0].max()))


def test_design_beats_standard_inputs_in_prediction(optimal, baselines):
    infos = [information(vm, HANDOUT, FREE) for vm in baselines.values()]
    assert optimal.information.d_value >= 2 * max(i.d_value for i in infos)
    assert optimal.information.worst_relative_stderr * 1.5 <= min(i.worst_relative_stderr for i in infos)


def test_fits_achieve_the_predicted_precision_and_the_gain(optimal, baselines):
    seeds = range(6)
    designed = _fits(optimal.vm, seeds)
    predicted = np.array([optimal.relative_stderr[n] for n in FREE])
    z = designed / predicted
    assert 0.6 < np.sqrt(np.mean(z**2)) < 1.5  # 18 normalised errors: their RMS is 1 ± 0.17 (1 sd)
    square = _fits(baselines["square"], seeds)  # the best standard input here
    assert np.sqrt(np.mean(designed**2, axis=0)).max() * 1.5 < np.sqrt(np.mean(square**2, axis=0)).max()


def test_deflection_limit_and_csv(optimal, tmp_path):
    limited = design(HANDOUT, FREE, **SHORT, deflection_max=0.02)
    deflection = limited.states[:, 0] - limited.states[:, 1]
    assert np.max(np.abs(deflection)) <= 0.02 * (1 + 1e-6)
    assert limited.information.d_value < optimal.information.d_value  # a tighter limit costs information
    path = tmp_path / "input.csv"
    limited.to_csv(path)
    assert path.read_text().splitlines()[0] == "t,vm"
    np.testing.assert_allclose(np.loadtxt(path, delimiter=",", skiprows=1), np.column_stack([limited.t, limited.vm]))
    with pytest.raises(DesignError, match=".csv"):
        limited.to_csv(tmp_path / "input.txt")


@pytest.mark.parametrize("criterion, better", [("A", lambda i: -i.a_value), ("E", lambda i: i.e_value)])
def test_each_criterion_wins_at_its_own_measure(optimal, criterion, better):
    other = design(HANDOUT, FREE, **SHORT, criterion=criterion)
    assert better(other.information) >= better(optimal.information) * (1 - 1e-3)
    assert other.information.d_value <= optimal.information.d_value * (1 + 1e-3)


def test_robust_design_is_better_on_average_over_the_box(optimal):
    rigs = box_rigs(HANDOUT, ("Ks", "Beq2"), spread=0.3)
    robust = design(HANDOUT, FREE, **SHORT, rigs=rigs)
    assert len(robust.rig_information) == len(rigs)

    def mean_log_d(vm):
        return np.mean([np.log(information(vm, rig, FREE).d_value) for rig in rigs])

    assert mean_log_d(robust.vm) >= mean_log_d(optimal.vm) - 1e-3


def test_multisine_design():
    result = design(HANDOUT, FREE, duration=DURATION, hold=HOLD, parametrisation="multisine", band=(0.5, 8.0))
    ms = result.multisine
    assert ms.frequencies.min() >= 0.5 and ms.frequencies.max() <= 8.0
    rebuilt = np.sum(ms.amplitudes * np.cos(2 * np.pi * np.outer(result.t, ms.frequencies) + ms.phases), axis=1)
    np.testing.assert_allclose(rebuilt[:-1], result.vm[:-1], atol=1e-9)
    assert np.max(np.abs(result.vm)) <= 10.0 + 1e-9


@pytest.mark.parametrize("kwargs, message", [
    ({"duration": 0.6}, "too short to excite"),
    ({"margin": 0.3}, "no room"),
    ({"v_max": 24.0}, "amplifier limit"),
    ({"x_max": 0.5}, "beyond the track"),
    ({"hold": 0.03}, "whole number of"),
    ({"free": ("Ks", "Beq1"), "clamped": True}, "Beq1 cannot be identified with the IP02 cart clamped"),
    ({"free": ("Ks", "Beq2"), "clamped": True}, "does not reach the load cart"),
    ({"free": ("Ks", "Fcoul1")}, r"unknown parameter\(s\) in free: \['Fcoul1'\]"),
    ({"criterion": "G"}, "unknown criterion"),
    ({"duration": 30.0, "hold": 0.02}, "input variables exceed"),
    ({"noise": {"xc": 1e-5}}, "noise must give a level"),
    ({"parametrisation": "steps"}, "unknown parametrisation"),
    ({"max_iter": -1}, r"max_iter must be an integer within \[1, "),       # not IPOPT's option dump
    ({"seed": -1}, r"seed must be an integer within \[0, "),
    ({"Ts": 1e-7, "duration": 2.0}, "implausibly short"),                      # checked before 16 GB
    ({"duration": 2000.0, "hold": 2.0}, r"2000001 x 1000 input basis \(16 GB\)"),
])
def test_bad_input_is_a_clear_error(kwargs, message):
    settings = {"free": FREE, **SHORT, **kwargs}
    with pytest.raises(DesignError, match=message):
        design(HANDOUT, **settings)


def test_unidentifiable_and_unconverged_are_errors():
    with pytest.raises(DesignError, match="Beq2 cannot be identified"):
        _check_identifiable(np.diag([1.0, 1.0, 0.0]), FREE)
    with pytest.raises(DesignConvergenceError, match="IPOPT did not find a design"):
        design(HANDOUT, FREE, **SHORT, max_iter=2)
    with pytest.raises(DesignError, match="Coulomb"):
        design(dataclasses.replace(HANDOUT, Fcoul1=0.3), FREE, **SHORT)


def test_design_command(tmp_path, capsys):
    out = tmp_path / "input.csv"
    assert main(["design", "--duration", "2", "--hold", "0.05", "--out", str(out), "--json", "--compare"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(FREE) == set(data["stderr"]) and data["status"].startswith("Solve")
    assert data["d_value"] > 2 * max(v["d_value"] for v in data["compared"].values())
    assert out.read_text().startswith("t,vm\n")
    assert main(["design", "--duration", "0.5"]) == 2
    assert "too short" in capsys.readouterr().err


def test_plot_has_units_limits_in_its_legend_and_the_comparison(optimal, baselines):
    import matplotlib.pyplot as plt

    fig = optimal.plot()
    labels = [ax.get_ylabel() for ax in fig.axes] + [fig.axes[-1].get_xlabel()]
    assert all("(" in label for label in labels) and "time (s)" in labels
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert {"±u_max = ±10 V", "±x_max = ±300 mm", "±280 mm kept (20 mm margin)"} <= set(legend)
    # Two significant digits, in ppm when tiny: no "±0.000259 %".
    title = fig.axes[0].get_title()
    assert re.search(r"Ks \d(\.\d)?\d? (ppm|%)", title) and "0.000" not in title, title
    plt.close(fig)
    compared = {kind: information(vm, HANDOUT, FREE) for kind, vm in baselines.items()}
    fig = optimal.plot(compared=compared)
    bars = next(ax for ax in fig.axes if "Cramér–Rao" in ax.get_ylabel())
    assert len(bars.patches) == 4 * len(FREE) and bars.get_yscale() == "log"
    scale = 1e6 if "ppm" in bars.get_ylabel() else 100.0
    heights = sorted(round(p.get_height(), 9) for p in bars.patches)
    expected = sorted(round(scale * info.relative_stderr[n], 9) for info in [optimal.information, *compared.values()]
                      for n in FREE)
    assert heights == pytest.approx(expected)
    entries = [t.get_text() for t in bars.get_legend().get_texts()]
    ratio = optimal.information.d_value / compared["prbs"].d_value
    assert f"prbs: the design's det(F)^(1/3) is ×{ratio:.2g}" in entries
    plt.close(fig)


def test_scaled_input_fills_the_limits_and_checks_its_options():
    limits = Limits.for_rig(HANDOUT, deflection_max=0.03)
    vm, amplitude = scaled_input("chirp", HANDOUT, limits, DURATION, f0=0.5, f1=10.0)
    assert limits.usage(simulate_states(HANDOUT, np.arange(vm.size) * 1e-3, vm)) == pytest.approx(0.999, abs=1e-3)
    assert 0 < amplitude < limits.u_max and np.max(np.abs(vm)) == pytest.approx(amplitude, rel=1e-3)
    with pytest.raises(DesignError, match="chirp"):
        scaled_input("chirp", HANDOUT, limits, DURATION, frequency=2.0)
    with pytest.raises(DesignError, match="unknown standard input"):
        scaled_input("sine", HANDOUT, limits, DURATION)


def test_box_rigs_checks_its_input():
    with pytest.raises(DesignError, match="spread"):
        box_rigs(HANDOUT, FREE, spread=1.5)
    assert len(box_rigs(HANDOUT, FREE)) == 8
    assert sorted(r.Ks for r in box_rigs(HANDOUT, ("Ks",), 0.1)) == pytest.approx([144.0, 176.0])


def test_design_compare_prints_the_ratio_to_the_best_standard_input(capsys):
    from estimation.experiment_design.options import STANDARD_VARIANTS  # noqa: PLC0415

    argv = ["design", "--duration", "2", "--hold", "0.05", "--compare", "--x-max", "0.05", "--margin", "0.01"]
    assert main(argv + ["--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data["compared"]) == set(STANDARD_VARIANTS)  # the benchmark's seven inputs
    best = max(data["compared"], key=lambda k: data["compared"][k]["d_value"])
    ratio = data["d_value"] / data["compared"][best]["d_value"]
    assert data["against_best"]["d_best"] == best and data["against_best"]["d_ratio"] == pytest.approx(ratio)
    worst = min(v["relative_stderr"][n] for v in data["compared"].values() for n in FREE
                if max(v["relative_stderr"].values()) == v["relative_stderr"][n])
    assert data["against_best"]["worst_ratio"] == pytest.approx(worst / max(data["relative_stderr"].values()))
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert f"the design against the best of them: D value x{ratio:.2g} ({best})," in captured.out
    assert "compared with 7 standard inputs" in captured.out and "mm" not in captured.out
    assert "envelope: xc " in captured.out and " m (position limit ±0.04 m)" in captured.out
    # an optimal input fills the room it is given: the warning says how to keep a margin
    assert "from the safety limit ±0.05 m" in captured.err and "--margin (now 0.01 m)" in captured.err
