"""Every controller on a force-input model (the lab's convention: the logged command in V read
as the cart force in volt units): the NMPC and the MHE, the linear MPC and the Kalman filter,
the C export and the robustness study, from Python and from the command line, each on a
fitted-model file; the NMPC of the force model against the same rig written as a voltage
input, and its model against the plant's."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from lfjc_opt import preset
from lfjc_opt.cli.main import main
from lfjc_opt.io.log import read_csv_table
from lfjc_opt.parallel.executors import InProcess
from lfjc_opt.rig.fit_info import FitInfo
from lfjc_opt.rig.model_files import load_model
from lfjc_opt.rig.rig_model import RigModel
from lfjc_opt.rig.sampling import with_values
from lfjc_opt.simulation.plant import Plant
from mpc import MHE, MPC, NMPC, KalmanFilter, SampleModel, export_c, run_robustness, simulate_closed_loop
from mpc.errors import WeightError
from mpc.export.binding import CController, ExportedLibrary, build, compiler
from mpc.nonlinear.sample_model import stage_linearisation
from mpc.robustness.scenario import Scenario
from mpc.robustness.study import RobustnessSettings

pytestmark = pytest.mark.filterwarnings("ignore::mpc.PlausibilityWarning")

LIMIT = 8.0                 # V: the force model's input limit
TARGET = 0.1                # m: the load-cart step
Ts = 0.01


@pytest.fixture(scope="module")
def fit_file(tmp_path_factory):
    """The lab's force-input model as a fitted-model file: limited to ±8 V, Ks and Mc2 fitted."""
    lab = preset("lab").with_limit(LIMIT)
    info = FitInfo(("Ks", "Mc2"), {"Ks": lab.params.Ks, "Mc2": lab.params.Mc2}, {"Ks": "V/m", "Mc2": "V·s²/m"},
                   np.diag([0.5, 2e-3]) ** 2)
    path = tmp_path_factory.mktemp("fit") / "lab_fit.json"
    dataclasses.replace(lab, fit=info).save(path)
    return path


def approaches(x2: np.ndarray, u: np.ndarray) -> None:
    """The commands within the model's limit, the load cart from rest to within 30 % of the target."""
    assert np.all(np.abs(u) <= LIMIT + 1e-12) and np.max(np.abs(u)) > 1.0
    assert abs(x2[-1] - TARGET) < 0.3 * TARGET and np.all(x2 > -0.01 * TARGET)


@pytest.mark.parametrize("estimator", ["mhe", "kalman"])
def test_the_nmpc_runs_a_fitted_force_model_with_either_estimator(fit_file, estimator):
    model = load_model(fit_file)
    assert model.input == "force" and model.limit == LIMIT
    nmpc = NMPC(model, Ts=Ts, N=10)
    assert nmpc.u_max == LIMIT and nmpc.sample_model.input == "force"
    est = MHE(model, Ts, M=10) if estimator == "mhe" else KalmanFilter(nmpc.model, Ts)
    run = simulate_closed_loop(nmpc, model, np.zeros(4), TARGET, 1.0, estimator=est)
    approaches(run.x[:, 1], run.u)
    assert nmpc.stats.backend_errors == 0 and nmpc.stats.fallbacks == 0


def test_the_linear_mpc_runs_a_fitted_force_model(fit_file):
    model = load_model(fit_file)
    mpc = MPC(model, Ts=Ts, N=10)
    run = simulate_closed_loop(mpc, model, np.zeros(4), TARGET, 1.0)
    approaches(run.x[:, 1], run.u)


def test_a_force_model_without_a_limit_needs_one_everywhere(capsys):
    """The same rule for the linear and the nonlinear MPC, from Python and on the command line."""
    lab = preset("lab")
    for kind in (MPC, NMPC):
        with pytest.raises(WeightError, match="a force without a limit"):
            kind(lab, Ts=Ts, N=5)
    assert NMPC(lab, Ts=Ts, N=5, u_max=LIMIT).u_max == LIMIT
    for extra in ([], ["--nonlinear"]):
        assert main(["mpc", "--params", "lab", "--N", "5", "--duration", "0.1", *extra]) == 2
        assert "its input has no limit" in capsys.readouterr().err


@pytest.mark.parametrize("options", [["--nonlinear"], ["--nonlinear", "--estimator", "kalman"],
                                     ["--estimator", "mhe"], []])
def test_the_mpc_command_runs_a_fitted_force_model(fit_file, tmp_path, capsys, options):
    out = tmp_path / "run.csv"
    assert main(["mpc", "--params", str(fit_file), "--N", "10", "--duration", "1", "--out", str(out), *options]) == 0
    header, data, _ = read_csv_table(out)
    approaches(data[:, header.index("x2")], data[:, header.index("vm")])
    assert ["backend_errors", "steps", "0"] in [line.split() for line in capsys.readouterr().out.splitlines()]


def test_the_robustness_study_runs_a_fitted_force_model_with_the_nmpc_and_the_mhe(fit_file):
    model = load_model(fit_file)
    settings = RobustnessSettings(N=10, nonlinear=True, estimator="mhe")
    result = run_robustness(model, [{}, {"Ks": 1.05 * model.params.Ks}], Scenario.named("step", duration=0.8),
                            settings, executor=InProcess())
    assert [s.status for s in result.samples] == ["ok", "ok"]
    assert result.settings.input == "force" and result.settings.input_limit == LIMIT
    for sample in result.samples:
        for label in result.controllers:
            approaches(sample.x2[label].astype(float), sample.u[label].astype(float))


def test_the_robustness_command_runs_a_fitted_force_model(fit_file, tmp_path, capsys):
    assert main(["robustness", "--fit", str(fit_file), "--n", "2", "--N", "10", "--duration", "0.8",
                 "--executor", "inprocess", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["counts"]["ok"] == 2


@pytest.mark.skipif(compiler() is None, reason="no C compiler (cc, gcc or clang) to build the export")
def test_the_export_of_a_fitted_force_model_builds_and_controls_the_force_plant(fit_file, tmp_path, capsys):
    """``export --build`` on the file, then the same export loaded as the controller of the loop."""
    assert main(["export", "--params", str(fit_file), "--N", "10", "--build", "--out", str(tmp_path / "cli")]) == 0
    assert f"|u| <= {LIMIT:g} V" in capsys.readouterr().out
    model = load_model(fit_file)
    py = MPC(model, Ts=Ts, N=10)
    export_c(py, tmp_path / "py", estimator=KalmanFilter(model, Ts))
    c = CController(ExportedLibrary(build(tmp_path / "py", "shared")), py)
    run = simulate_closed_loop(c, model, np.zeros(4), TARGET, 1.0, estimator=c.estimator)
    approaches(run.x[:, 1], run.u)


def _as_voltage(force: RigModel) -> RigModel:
    """The rig of the force model `force` as a voltage input: its force in volt units times
    the motor's force gain, the back-EMF taken out of the viscous damping, so that u (V) moves
    the carts as the force model's command does."""
    p, g = force.params, force.params.force_gain
    values = {"Mc": g * p.Mc, "Mc2": g * p.Mc2, "Ks": g * p.Ks, "Beq1": g * p.Beq1 - p.emf_damping,
              "Beq2": g * p.Beq2, "Fcoul1": g * p.Fcoul1, "Fcoul2": g * p.Fcoul2}
    return RigModel(dataclasses.replace(with_values(p, values), v_max=force.limit))


def test_the_nmpc_of_a_force_model_is_that_of_the_same_rig_as_a_voltage_input():
    """The force model and its voltage twin (every force scaled by the force gain): the same
    moves along a closed loop, within the rounding of the scaled numbers."""
    lab = preset("lab").with_limit(LIMIT)
    twin = _as_voltage(lab)
    force = NMPC(lab, Ts=Ts, N=10)
    # the same substeps (the substep rule counts the back-EMF's damping in the force model's too)
    voltage = NMPC(twin, Ts=Ts, N=10, sample_model=SampleModel.of_rig(twin, Ts, substeps=force.sample_model.substeps))
    plant, x, gap = Plant.of(lab, Ts), np.zeros(4), []
    for k in range(60):
        u = force.step(x, TARGET)
        gap.append(abs(voltage.step(x, TARGET) - u))
        x = plant.step(x, u)
    assert max(gap) < 1e-6 and abs(x[1] - TARGET) < 0.3 * TARGET


def test_the_force_sample_model_and_its_linearisation_are_the_force_dynamics():
    """F is the plant's step under the force input (not the motor's), and L's Jacobians are
    those CasADi takes of F; the offset d adds to the command in volt units."""
    import casadi as ca

    lab = preset("lab").with_limit(LIMIT)
    sm = SampleModel.of_rig(lab, Ts)
    plant = Plant.of(lab, Ts)
    x, u = np.array([0.01, -0.005, 0.2, -0.1]), 3.0
    assert np.allclose(np.array(sm.F(x, u, sm.pe)).ravel(), plant.step(x, u), rtol=0.0, atol=1e-5)
    pe = sm.pe.copy()
    pe[-1] = 0.5
    assert np.allclose(np.array(sm.F(x, u - 0.5, pe)).ravel(), np.array(sm.F(x, u, sm.pe)).ravel(), atol=1e-15)
    X, U = ca.SX.sym("x", 4), ca.SX.sym("u")
    jac = ca.Function("J", [X, U], [ca.jacobian(sm.F(X, U, sm.pe), X), ca.jacobian(sm.F(X, U, sm.pe), U)])
    A_ref, B_ref = (np.array(m) for m in jac(x, u))
    _, A, B = (np.array(m) for m in stage_linearisation(sm)(x, u, sm.pe))
    assert np.allclose(A, A_ref, rtol=1e-9, atol=1e-12) and np.allclose(B, B_ref, rtol=1e-9, atol=1e-14)
    voltage = SampleModel.of_rig(RigModel(lab.params), Ts)          # the same numbers read as a motor voltage
    assert np.max(np.abs(np.array(voltage.F(x, u, voltage.pe)) - np.array(sm.F(x, u, sm.pe)))) > 1e-4
