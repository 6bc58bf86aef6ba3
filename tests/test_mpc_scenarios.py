"""The closed loop beyond a step: an input disturbance, a previewed reference, a plant apart
from the model; and ``lfjc-opt mpc`` with --plant, --reference, --disturbance, --offset-free,
--out and the settings and gains in --json."""

import dataclasses
import json

import numpy as np
import pytest

from lfjc_opt import Parameters, Plant, read_log
from lfjc_opt.cli.main import main
from lfjc_opt.io.matlog import load_mat
from mpc import MPC, KalmanFilter, LQRController, MPCError, lqr, simulate_closed_loop

P = Parameters.handout()


class OffsetPlant(Plant):
    """A 0.5 V offset at the amplifier's input, written as a plant of its own."""

    def step(self, x, u):
        return super().step(x, u + 0.5)


def test_disturbance_acts_at_the_amplifier_as_an_offset_plant_does():
    mpc = MPC(P, N=20, deadline=10.0)
    given = simulate_closed_loop(mpc, P, np.zeros(4), 0.05, 1.5, sensor=None, disturbance=0.5, offset_free=True)
    offset = simulate_closed_loop(mpc, OffsetPlant(P, 0.01), np.zeros(4), 0.05, 1.5, sensor=None, offset_free=True)
    np.testing.assert_array_equal(given.x, offset.x)
    np.testing.assert_array_equal(given.disturbance, np.full(150, 0.5))
    assert given.d_hat[-1] == pytest.approx(0.5, abs=1e-3)
    with pytest.raises(MPCError, match="disturbance must have one value per sample"):
        simulate_closed_loop(mpc, P, np.zeros(4), 0.05, 1.5, disturbance=np.zeros(3))


def test_preview_acts_before_the_target_moves():
    t = np.arange(150) * 0.01
    r = np.where(t >= 1.0, 0.05, 0.0)
    runs = {ahead: simulate_closed_loop(MPC(P, N=30, deadline=10.0), P, np.zeros(4), r, 1.5, full_state=True, preview=ahead)
            for ahead in (False, True)}
    before = t < 1.0
    assert np.all(runs[False].u[before] == 0.0) and np.max(np.abs(runs[True].u[before])) > 0.1
    iae = {ahead: np.sum(np.abs(run.x[:, 1] - r)) for ahead, run in runs.items()}
    assert iae[True] < iae[False]
    with pytest.raises(MPCError, match="preview needs a controller with a horizon N"):
        simulate_closed_loop(LQRController(P), P, np.zeros(4), r, 1.5, preview=True)


def test_a_target_trajectory_is_read_not_changed():
    r = np.array([0.5, 0.5, 0.2])                                 # beyond x_max: the MPC tracks 0.099 m
    MPC(P, N=10, x_max=0.1, deadline=10.0).step(np.zeros(4), r)
    np.testing.assert_array_equal(r, [0.5, 0.5, 0.2])


@pytest.fixture
def files(tmp_path):
    (tmp_path / "ref.csv").write_text("t,r\n0,0\n0.5,0.05\n1.0,0.05\n1.0,-0.02\n1.5,-0.02\n")
    soft = dataclasses.replace(P, Ks=140.0, Fcoul1=0.3)
    soft.save(tmp_path / "plant.json")
    return tmp_path, soft


def test_cli_runs_the_controller_on_another_plant_and_writes_what_it_did(files, capsys):
    tmp, soft = files
    # A deadline no step misses, however loaded the machine: the moves are the exact solutions.
    assert main(["mpc", "--N", "20", "--deadline", "10", "--plant", str(tmp / "plant.json"), "--reference", str(tmp / "ref.csv"),
                 "--reference-interp", "previous", "--disturbance", "0.4@0.8", "--offset-free", "--compare-lqr",
                 "--out", str(tmp / "run.csv")]) == 0
    out = capsys.readouterr().out
    assert "plant: " in out and "disturbance: 0.4 V at the amplifier from 0.8 s" in out
    run = read_log(tmp / "run.csv")                               # the run's file reads as a log
    assert run.n == 150 and run.Ts == pytest.approx(0.01) and run.signals == ("xc", "x2", "dxc", "dx2")
    header = (tmp / "run.csv").read_text().splitlines()[2].split(",")
    table = np.loadtxt(tmp / "run.csv", delimiter=",", skiprows=3)
    col = {name: table[:, j] for j, name in enumerate(header)}
    t = col["t"]
    np.testing.assert_array_equal(col["r"], np.where(t < 0.5, 0.0, np.where(t < 1.0, 0.05, -0.02)))
    np.testing.assert_array_equal(col["disturbance"], np.where(t >= 0.8, 0.4, 0.0))
    assert np.max(np.abs(col["vm"])) <= P.v_max and "lqr_vm" in col and "d_hat" in col
    # The same loop, built here on the same plant, gives the same trajectory (to the CSV's digits).
    mpc = MPC(P, N=20, deadline=10.0)
    direct = simulate_closed_loop(mpc, soft, np.zeros(4), col["r"], 1.5, estimator=KalmanFilter(P, disturbance=True),
                                  disturbance=col["disturbance"])
    np.testing.assert_allclose(col["x2"], direct.x[:, 1], rtol=1e-8, atol=1e-12)


def test_cli_json_carries_settings_and_gains_and_mat_and_json_runs(tmp_path, capsys):
    assert main(["mpc", "--N", "20", "--duration", "0.5", "--offset-free", "--du-max", "2", "--json",
                 "--out", str(tmp_path / "run.mat")]) == 0
    settings = json.loads(capsys.readouterr().out)["settings"]
    np.testing.assert_allclose(settings["lqr"]["K"], lqr(P).K)
    np.testing.assert_allclose(settings["kalman"]["L"], KalmanFilter(P, disturbance=True).L)
    assert settings["N"] == 20 and settings["limits"]["du_max"] == 2.0 and settings["kalman"]["offset_free"]
    assert settings["reference"] == {"step": 0.1, "quantity": "x2", "preview": False}
    mat = load_mat(tmp_path / "run.mat")
    assert mat.n == 50 and mat.signals == ("xc", "x2", "dxc", "dx2")
    assert main(["mpc", "--N", "20", "--duration", "0.5", "--out", str(tmp_path / "run.json")]) == 0
    stored = json.loads((tmp_path / "run.json").read_text())
    assert stored["units"]["dx2_hat"] == "m/s" and len(stored["columns"]["t"]) == 50


def test_cli_refuses_bad_scenarios(files, capsys):
    tmp, _ = files
    (tmp / "bad.csv").write_text("t,x\n0,0\n")
    (tmp / "back.csv").write_text("t,r\n0,0\n1,0.1\n0.5,0\n")
    for args, message in ((["--reference", str(tmp / "bad.csv")], "has no column r; it has t, x"),
                          (["--reference", str(tmp / "back.csv")], "time goes back from t = 1 s to 0.5 s (row 3)"),
                          (["--out", str(tmp / "run.txt")], "unsupported format '.txt'"),
                          (["--reference", str(tmp / "ref.csv"), "--out", str(tmp / "ref.csv")],
                           "is one of the input files"),
                          (["--plant", "lab"], "--plant lab is lab (input: cart force Fc in the lab's volt units), but "
                                               "the controllers' model is handout (input: motor voltage Vm): give a "
                                               "plant of the model's input kind")):
        assert main(["mpc", "--N", "10", "--duration", "0.2", *args]) == 2
        assert message in capsys.readouterr().err
    for args, message in ((["--disturbance", "0.5@x"], "'0.5@x': 'x' is not a number"),
                          (["--step", "0.1", "--reference", str(tmp / "ref.csv")], "not allowed with argument")):
        with pytest.raises(SystemExit):
            main(["mpc", *args])
        assert message in capsys.readouterr().err
