"""NMPC + MHE against the linear MPC + Kalman filter on a rig whose carts stick: the
steady-state error, the limit cycle, and the figures the comparison reports."""

import dataclasses
import json

import numpy as np
import pytest

from lfjc_opt import Parameters
from mpc import MPCError, steady_state
from mpc.closedloop.comparison import CONTENDERS, FIGURES, compare_on_friction

RIG = dataclasses.replace(Parameters.handout(), Fcoul1=0.8, Fcoul2=1.0, v_coulomb=1e-3)


@pytest.fixture(scope="module")
def runs():
    return {r.label: r for r in compare_on_friction(RIG, contenders=("NMPC + MHE", "MPC + KF", "MPC + KF(d)"),
                                                    duration=3.0)}


def test_nmpc_with_mhe_ends_where_the_linear_controllers_stop_short(runs):
    """50 mm step, 3 s: the linear MPC stops about 6 mm short whether or not its filter
    estimates an input disturbance (the load cart's friction is not one); NMPC + MHE ends
    within 0.1 mm without hunting, at least 20× closer."""
    nl = runs["NMPC + MHE"].figures
    for label in ("MPC + KF", "MPC + KF(d)"):
        linear = runs[label].figures
        assert linear["steady_state_error"] > 2e-3
        assert abs(nl["steady_state_error"]) * 20 < linear["steady_state_error"]
    assert abs(nl["steady_state_error"]) < 1e-4 and nl["limit_cycle_amplitude"] < 5e-5
    assert nl["overshoot"] < 15.0 and nl["iae"] < runs["MPC + KF"].figures["iae"]
    run = runs["NMPC + MHE"].run
    assert np.all(np.abs(run.u) <= RIG.v_max) and np.max(np.abs(np.diff(run.u))) <= 1.0 + 1e-9


def test_the_figures_are_those_of_the_run(runs):
    r = runs["MPC + KF"]
    assert set(r.figures) == set(FIGURES)
    ends = steady_state(r.run, 0.5)
    tail = r.run.x[-50:, 1]
    assert ends.error == pytest.approx(0.05 - tail.mean()) and ends.amplitude == pytest.approx(np.ptp(tail) / 2)
    assert r.figures["time_saturated"] == pytest.approx(r.run.metrics.fraction_saturated * 3.0)
    with pytest.raises(MPCError, match="window"):
        steady_state(r.run, 10.0)
    with pytest.raises(MPCError, match="unknown contender"):
        compare_on_friction(RIG, contenders=("MPC + EKF",))
    assert "NMPC + KF" in CONTENDERS and "LQR + KF" in CONTENDERS


def test_a_robustness_study_takes_the_nmpc_and_the_mhe():
    """The study runs the NMPC (fed by the MHE) in place of the MPC, on rigs whose friction
    is off the nominal one, and reports it under its own label."""
    from lfjc_opt.parallel.executors import InProcess
    from mpc.robustness.study import RobustnessSettings, Scenario, run_robustness
    rigs = [RIG, dataclasses.replace(RIG, Fcoul1=1.2, Fcoul2=1.5)]
    settings = RobustnessSettings(N=20, x_max=0.3, deflection_max=0.02, nonlinear=True, estimator="mhe",
                                  trajectories=False)
    result = run_robustness(RIG, rigs, Scenario.named("step", step=0.05, duration=2.0), settings, executor=InProcess())
    assert result.controllers == ("NMPC", "LQR (clipped)")
    assert all(s.status == "ok" for s in result.samples)
    for s in result.samples:
        assert s.metrics["NMPC"]["iae"] < s.metrics["LQR (clipped)"]["iae"]
        assert s.metrics["NMPC"]["fallbacks"] == 0 and s.metrics["NMPC"]["unstable"] == 0
    with pytest.raises(MPCError, match="unknown estimator"):
        RobustnessSettings(estimator="ekf")


def test_cli_runs_the_nmpc_with_either_estimator(tmp_path, capsys):
    from lfjc_opt.cli.main import main
    rig = tmp_path / "rig.json"
    RIG.save(rig)
    common = ["mpc", "--params", str(rig), "--json", "--step", "0.05", "--duration", "1.0", "--N", "20", "--du-max", "1",
              "--x-max", "0.3", "--deflection-max", "0.02"]
    assert main([*common, "--nonlinear", "--rti-iterations", "2"]) == 0
    report = json.loads(capsys.readouterr().out)["NMPC"]
    assert report["estimator"] == "mhe" and report["rti_iterations"] == 2 and report["peak_voltage"] <= RIG.v_max
    assert {"steady_state_error", "limit_cycle_amplitude", "fallbacks", "late_steps", "realtime"} <= set(report)
    assert report["realtime"] is False and report["fallbacks"] == 0
    assert main([*common, "--nonlinear", "--estimator", "kalman", "--realtime", "--deadline", "1"]) == 0
    report = json.loads(capsys.readouterr().out)["NMPC"]
    assert report["estimator"] == "kalman" and report["realtime"] is True and report["deadline"] == 1.0
    assert main([*common, "--estimator", "mhe"]) == 0
    assert json.loads(capsys.readouterr().out)["MPC"]["estimator"] == "mhe"
    assert main([*common, "--rti-iterations", "2"]) == 2
    assert "give --nonlinear with it" in capsys.readouterr().err
    assert main(["mpc", "--nonlinear", "--N", "300"]) == 2
    assert "at most 200" in capsys.readouterr().err
