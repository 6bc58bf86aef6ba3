"""Closed loop on the continuous plant: limits, MPC vs clipped LQR, offset-free, long runs, CLI."""

import dataclasses
import json
import tracemalloc

import numpy as np
import pytest
from mpc_reference import reference_move

from lfjc_opt import Parameters, Plant, Sensor
from lfjc_opt.cli.main import main
from mpc import MPC, KalmanFilter, LQRController, simulate_closed_loop, step_metrics
from mpc.errors import MPCError

P = Parameters.handout()


class Checked:
    """The MPC `m` with each move compared to the independent reference as it is made."""

    def __init__(self, m: MPC) -> None:
        self.m, self.errors, self._prev = m, [], 0.0

    def __getattr__(self, name):
        return getattr(self.m, name)

    def reset(self) -> None:
        self.m.reset()
        self._prev = 0.0

    def step(self, x, r=0.0, d=0.0) -> float:
        u = self.m.step(x, r, d)
        self.errors.append(abs(u - reference_move(self.m, x, r, d, self._prev)))
        self._prev = u
        return u


@pytest.fixture(scope="module")
def step_runs():
    mpc, lqr_c = Checked(MPC(P)), LQRController(P)
    return {name: simulate_closed_loop(c, P, np.zeros(4), 0.1, 3.0)
            for name, c in (("mpc", mpc), ("lqr", lqr_c))} | {"stats": mpc.stats, "errors": mpc.errors}


def test_every_step_is_the_optimum_within_the_limits(step_runs):
    for name in ("mpc", "lqr"):
        run = step_runs[name]
        assert np.all(np.abs(run.u) <= P.v_max) and np.all(np.isfinite(run.u))
        assert run.metrics.fraction_saturated > 0.0            # the limit is active
    assert max(step_runs["errors"]) < 1e-7                     # every move, measured states and all
    stats = step_runs["stats"]
    assert stats.fallbacks == 0 and stats.backend_errors == 0


def test_mpc_no_worse_than_clipped_lqr(step_runs):
    m, l = step_runs["mpc"].metrics, step_runs["lqr"].metrics
    # Measured (handout rig, defaults, 0.1 m): MPC overshoot 5.4 %, settling 0.31 s, peak
    # deflection 39.7 mm; clipped LQR 8.1 %, 0.39 s, 47.3 mm.
    assert m.overshoot <= l.overshoot + 1e-6
    assert m.peak_deflection <= l.peak_deflection + 1e-6
    assert m.settling_time <= l.settling_time + 0.05
    assert m.settling_time < 1.0 and abs(step_runs["mpc"].x[-1, 1] - 0.1) < 1e-3


class BiasedPlant(Plant):
    """The rig with a 0.5 V amplifier offset: a constant input disturbance."""

    def step(self, x, u):
        return super().step(x, u + 0.5)


def test_offset_free_estimator_removes_input_disturbance_offset():
    # The plant's Coulomb friction is smooth (tanh, zero at rest), so it leaves no steady-state
    # error to remove; a constant input offset does.
    runs = {of: simulate_closed_loop(MPC(P), BiasedPlant(P, 0.01, substeps=10), np.zeros(4), 0.05, 3.0,
                                     sensor=None, offset_free=of) for of in (False, True)}
    err = {of: np.mean(np.abs(run.x[-50:, 1] - 0.05)) for of, run in runs.items()}
    assert err[False] > 2e-4 and err[True] < 1e-6
    assert runs[True].d_hat[-1] == pytest.approx(0.5, abs=1e-3)


def test_coulomb_friction_plant_runs_offset_free():
    rig = dataclasses.replace(P, Fcoul1=1.0, Fcoul2=0.2)
    run = simulate_closed_loop(MPC(P), rig, np.zeros(4), 0.05, 2.0, offset_free=True)
    assert abs(run.x[-1, 1] - 0.05) < 1e-3 and np.all(np.abs(run.u) <= P.v_max)


def test_kalman_filter_recovers_velocities():
    kf = KalmanFilter(P, disturbance=True)
    plant = Plant(P, 0.01, substeps=10)
    rng = np.random.default_rng(3)
    x, errors = np.zeros(4), []
    kf.reset(x)
    for k in range(300):
        u = 3.0 * np.sin(0.05 * k)
        y = Sensor().measure(x[:2].reshape(1, 2), P, rng)[0]
        x_hat, _ = kf.correct(y)
        errors.append(np.abs(x_hat[2:] - x[2:]))
        kf.predict(u)
        x = plant.step(x, u)
    assert np.max(errors[100:]) < 0.02                      # m/s


def test_ten_thousand_steps_with_noise_no_fallback_no_memory_growth():
    controller = MPC(P)
    plant = Plant(P, 0.01, substeps=10)
    kf = KalmanFilter(P)
    sensor, rng = Sensor(), np.random.default_rng(0)
    x = np.zeros(4)
    kf.reset(x)
    tracemalloc.start()
    for k in range(10_000):
        if k == 1000:
            base = tracemalloc.take_snapshot()
        r = 0.1 if (k // 300) % 2 == 0 else -0.1
        x_hat, d = kf.correct(sensor.measure(x[:2].reshape(1, 2), P, rng)[0])
        u = controller.step(x_hat, r, d)
        assert abs(u) <= controller.u_max
        kf.predict(u)
        x = plant.step(x, u)
    growth = sum(s.size_diff for s in tracemalloc.take_snapshot().compare_to(base, "filename"))
    tracemalloc.stop()
    s = controller.stats
    # Offline the deadline is only counted: no step falls back, however loaded the machine.
    assert s.steps == 10_000 and s.backend_errors == 0 and s.fallbacks == 0 and s.solved == 10_000
    assert growth < 50_000, f"memory grew by {growth} bytes over 9000 steps"


def test_step_metrics_on_a_known_response():
    t = np.arange(0, 2.0, 0.01)
    x2 = 0.1 * (1 - np.exp(-t / 0.1)) + 0.01 * np.exp(-t / 0.2) * np.sin(20 * t)
    x = np.column_stack([x2, x2, 0 * t, 0 * t])
    m = step_metrics(t, x, np.full(t.size, 10.0), np.full(t.size, 0.1), 10.0, np.ones(t.size))
    assert m.overshoot == pytest.approx((x2.max() - 0.1) / 0.1 * 100)
    assert m.fraction_saturated == 1.0 and m.peak_deflection == 0.0
    inside = np.abs(x2 - 0.1) <= 0.002
    assert inside[int(round(m.settling_time / 0.01)):].all() and not inside[int(round(m.settling_time / 0.01)) - 1]


def test_plot_closed_loop(step_runs, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from mpc import plot_closed_loop

    fig = plot_closed_loop([("MPC", step_runs["mpc"]), ("LQR", step_runs["lqr"])])
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == ["position (mm)", "deflection xc - x2 (mm)", "motor voltage Vm (V)"]
    assert fig.axes[2].get_xlabel() == "time (s)"
    # One colour per controller in every panel, and distinct line styles.
    for ax in fig.axes:
        by_name = {}
        for line in ax.get_lines():
            name = line.get_label().split(":")[0]
            if name in ("MPC", "LQR"):
                by_name.setdefault(name, set()).add((line.get_color(), line.get_linestyle()))
        assert len(by_name["MPC"]) == len(by_name["LQR"]) == 1 and by_name["MPC"] != by_name["LQR"]
        assert {c for c, _ in by_name["MPC"]} != {c for c, _ in by_name["LQR"]}
    legend = [t.get_text() for t in fig.axes[2].get_legend().get_texts()]
    assert "±u_max = ±10 V" in legend
    title = fig._suptitle.get_text()                                       # noqa: SLF001
    assert title.startswith("MPC vs LQR: +100 mm step") and "±10 V" in title
    # The window shows the transient, not 3 s of flat lines (both settle within 0.4 s).
    assert 0.5 <= fig.axes[2].get_xlim()[1] < 1.0
    fig.savefig(tmp_path / "f.png")


def test_cli_mpc_json_compare_lqr(capsys, tmp_path):
    assert main(["mpc", "--json", "--compare-lqr", "--N", "20", "--duration", "1.5",
                 "--plot", str(tmp_path / "mpc.png")]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report) == {"MPC", "LQR (clipped)", "settings"} and report["MPC"]["peak_voltage"] <= 10.0
    assert report["MPC"]["fallbacks"] == 0 and report["MPC"]["realtime"] is False and (tmp_path / "mpc.png").exists()
    assert report["MPC"]["solver"] == "daqp" and report["MPC"]["deadline"] == 0.005


def test_cli_mpc_vmax_and_bad_input(capsys):
    assert main(["mpc", "--vmax", "4", "--duration", "1.0"]) == 0
    assert ["peak_voltage", "V", "4"] in [line.split() for line in capsys.readouterr().out.splitlines()]
    for bad, message in ((["--N", "0"], "argument --N: 0 is outside [1, 1000]"),
                         (["--duration", "nan"], "argument --duration: 'nan' is not a finite number"),
                         ):
        with pytest.raises(SystemExit) as exit_:
            main(["mpc", *bad])
        assert exit_.value.code == 2 and message in capsys.readouterr().err
    assert main(["mpc", "--q", "1,2"]) == 2
    assert "--q takes 4 comma-separated values" in capsys.readouterr().err
    assert main(["mpc", "--duration", "1e9"]) == 2
    assert "at most 1000000 per run" in capsys.readouterr().err


def test_cli_mpc_warns_on_a_limit_above_the_dac_and_a_target_off_the_track(capsys):
    assert main(["mpc", "--vmax", "20", "--step", "1e9", "--duration", "0.3", "--N", "10"]) == 0
    err = capsys.readouterr().err
    assert "lfjc-opt: warning: --vmax 20 V is above the rig's v_max = 10 V" in err
    assert "lfjc-opt: warning: --step 1e+09 m is beyond the track's end" in err
    assert main(["mpc", "--vmax", "5", "--step", "0.2", "--duration", "0.3", "--N", "10"]) == 0
    assert "warning" not in capsys.readouterr().err           # within the rig: no word


@pytest.mark.parametrize("duration", [float("nan"), float("inf"), -1.0, "3"])
def test_closed_loop_duration_must_be_a_finite_positive_number(duration):
    with pytest.raises(MPCError, match="duration must be"):
        simulate_closed_loop(MPC(P, N=10), P, np.zeros(4), 0.1, duration)


def test_cli_mpc_options_reach_the_controller(capsys):
    assert main(["mpc", "--json", "--vmax", "5", "--q", "10,200,0.5,0.5", "--r", "0.05", "--du-max", "1",
                 "--x-max", "0.102", "--solver", "osqp", "--deadline", "0.004", "--realtime", "--ts", "0.01",
                 "--N", "30", "--duration", "1.0"]) == 0
    report = json.loads(capsys.readouterr().out)["MPC"]
    assert report["solver"] == "osqp" and report["deadline"] == 0.004 and report["peak_voltage"] <= 5.0
    assert report["realtime"] is True
    assert {"step_time_p99", "step_time_max", "late_steps", "backend_errors"} <= set(report)


def test_limit_violations_count_samples_and_peak_excess():
    """On a hand-made run: the IP02 cart 5 mm past x_max for 3 samples and the load cart 10 mm
    past it for one, the spring 2 mm past its limit for 2, one jump of the command 1.5 V over
    the rate limit (and steps of exactly the limit, which are within it)."""
    from lfjc_opt.rig.limits import Limits
    from mpc.closedloop.loop import ClosedLoopResult
    from mpc.closedloop.violations import limit_violations

    n = 10
    t = np.arange(n) * 0.01
    xc = np.array([0.0, 0.1, 0.2, 0.3, 0.305, 0.305, 0.305, 0.3, 0.3, 0.3])
    x2 = xc - np.array([0.0, 0.0, 0.022, 0.022, 0.0, 0.0, 0.0, 0.0, -0.01, 0.0])
    x = np.column_stack([xc, x2, np.zeros(n), np.zeros(n)])
    u = np.array([0.5, 1.0, 3.0, 3.0, 2.5, 2.0, 1.5, 1.0, 0.5, 0.0])
    run = ClosedLoopResult(t, x, x, np.zeros(n), x[:, :2], u, np.full(n, 0.3), np.ones(n), np.ones(n), 10.0,
                           step_metrics(t, x, u, np.full(n, 0.3), 10.0, np.ones(n)))
    found = {v.name: v for v in limit_violations(run, Limits(10.0, du_max=0.5, x_max=0.3, deflection_max=0.02))}
    assert list(found) == ["position", "deflection", "rate"]
    assert (found["position"].samples, found["position"].peak_excess) == (4, pytest.approx(0.01))
    assert (found["deflection"].samples, found["deflection"].peak_excess) == (2, pytest.approx(0.002))
    assert found["rate"].samples == 1 and found["rate"].peak_excess == pytest.approx(1.5)
    assert limit_violations(run, Limits(10.0)) == ()


def test_plot_closed_loop_draws_the_limits_and_counts_violations(step_runs, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from lfjc_opt.rig.limits import Limits
    from mpc import plot_closed_loop

    limits = Limits(10.0, du_max=0.5, x_max=0.102, deflection_max=0.015)
    fig = plot_closed_loop([("MPC", step_runs["mpc"]), ("LQR", step_runs["lqr"])], limits=limits)
    assert [ax.get_ylabel() for ax in fig.axes][:4] == [
        "position (mm)", "deflection xc - x2 (mm)", "motor voltage Vm (V)", "change of Vm per sample (V)"]
    legends = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes[:4]]
    assert "±x_max = ±102 mm" in legends[0] and "±deflection_max = ±15 mm" in legends[1]
    assert "±u_max = ±10 V" in legends[2] and "±du_max = ±0.5 V per sample" in legends[3]
    # The clipped LQR of the step fixture swings the spring past 15 mm: its entry says by how much.
    assert any(t.startswith("LQR: ") and "samples over, peak +" in t for t in legends[1]), legends[1]
    assert len(fig.axes[0].child_axes) == 1          # the close-up at the position limit
    fig.savefig(tmp_path / "f.png")
