"""The MPC as users of MATLAB and python-control expect it: a rig by its lumped values,
python-control models and model files, limits on any state (hard or soft), output feedback
with its estimator (`move`), and a reference on any quantity."""

from __future__ import annotations

import numpy as np
import pytest

control = pytest.importorskip("control")

from lfjc_opt import ParameterError, Parameters, Plant, RigModel, state_space  # noqa: E402
from lfjc_opt.rig.limits import StateLimit  # noqa: E402
from lfjc_opt.rig.rig_model import save_model  # noqa: E402
from mpc import MPC, KalmanFilter, ModelError, StepInputError, WeightError, simulate_closed_loop  # noqa: E402
from mpc.export.data import controller_data  # noqa: E402

P = Parameters(friction_law="viscous")
SS = state_space(P)


def _moves(controller, x0, r, n=40):
    """The moves of `controller` on its own discrete model from `x0` towards `r`."""
    x, out = np.asarray(x0, dtype=float), []
    for _ in range(n):
        u = controller.step(x, r)
        out.append(u)
        x = controller.Ad @ x + controller.Bd[:, 0] * u
    return np.array(out)


# ------------------------------------------------------------------ a rig by its lumped values
def test_the_wie_bernstein_benchmark_is_a_lumped_rig_and_the_mpc_brings_its_second_cart_to_the_target(tmp_path):
    wb = RigModel.lumped(Mc=1, Mc2=1, Ks=1)               # m1 = m2 = 1, k = 1, no damping, force input
    ss = state_space(wb.params, input=wb.input)
    np.testing.assert_allclose(ss.A, [[0, 0, 1, 0], [0, 0, 0, 1], [-1, 1, 0, 0], [1, -1, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(ss.B[:, 0], [0, 0, 1, 0], atol=1e-12)
    m = MPC(wb, Ts=0.1, N=40, Q=(10.0, 100.0, 0.0, 1.0), R=0.1, u_max=1.0)
    res = simulate_closed_loop(m, wb, np.zeros(4), 1.0, 30.0, full_state=True)
    assert np.max(np.abs(res.u)) <= 1.0 + 1e-12
    assert np.max(np.abs(res.x[-20:, :2] - 1.0)) < 1e-3 and np.max(np.abs(res.x[-20:, 2:])) < 1e-3
    wb.save(tmp_path / "wb.json")                          # its file, read back, is the same rig
    from_file = MPC(tmp_path / "wb.json", Ts=0.1, N=40, Q=(10.0, 100.0, 0.0, 1.0), R=0.1, u_max=1.0)
    np.testing.assert_allclose(_moves(from_file, np.zeros(4), 1.0), _moves(m, np.zeros(4), 1.0), rtol=1e-12, atol=1e-12)


def test_a_gain_scales_the_lumped_force_input():
    a, b = RigModel.lumped(2.0, 1.0, 3.0, 0.5, 0.1), RigModel.lumped(2.0, 1.0, 3.0, 0.5, 0.1, gain=2.0)
    np.testing.assert_allclose(state_space(a.params, "force").A, state_space(b.params, "force").A, rtol=1e-12)
    np.testing.assert_allclose(2.0 * state_space(a.params, "force").B, state_space(b.params, "force").B, rtol=1e-12)
    assert Parameters.lumped(1.5, 0.7, 120.0, 3.0, 0.4).Mc == pytest.approx(1.5, rel=1e-14)


# ------------------------------------------------------------------ python-control models and files
@pytest.mark.parametrize("kind", ["ss", "tf", "discrete ss", "discrete tf", "file", "preset"])
def test_a_python_control_model_or_a_file_gives_the_native_models_moves(kind, tmp_path):
    lti = control.ss(SS.A, SS.B, SS.C, SS.D)
    model = {"ss": SS.to_control(), "tf": control.ss2tf(lti), "discrete ss": control.c2d(lti, 0.01),
             "discrete tf": control.ss2tf(control.c2d(lti, 0.01)), "file": tmp_path / "rig.json",
             "preset": "handout"}[kind]
    native = P
    if kind == "file":
        save_model(P, model)
    if kind == "preset":
        native = Parameters.handout()
    m = MPC(model, u_max=10.0)
    ref = MPC(native)
    for x0, r in (([0.0, 0.0, 0.0, 0.0], 0.003), ([0.01, -0.004, 0.05, 0.0], 0.0), ([0.0, 0.0, 0.0, 0.0], 0.1)):
        np.testing.assert_allclose(_moves(m, x0, r), _moves(ref, x0, r), rtol=1e-6, atol=1e-7)


def test_a_python_control_plant_runs_as_the_rig_of_its_lumped_values():
    m = MPC(P)
    native = simulate_closed_loop(m, P, np.zeros(4), 0.05, 1.0, full_state=True)
    lti = control.ss2tf(control.ss(SS.A, SS.B, SS.C, SS.D))
    converted = simulate_closed_loop(m, lti, np.zeros(4), 0.05, 1.0, full_state=True)
    np.testing.assert_allclose(converted.x, native.x, atol=1e-7)


# ------------------------------------------------------------------ output feedback
def test_move_is_the_estimator_and_the_step_of_the_closed_loop_and_tracks_the_target():
    m = MPC(P, estimator=KalmanFilter(P, 0.01, disturbance=True))
    plant = Plant(P, 0.01)
    x, moves = np.zeros(4), []
    m.reset(np.zeros(4))
    for _ in range(300):
        u = m.move(x[:2], 0.05)
        moves.append(u)
        x = plant.step(x, u + 0.5)                      # an input disturbance the controller does not see
    assert abs(x[1] - 0.05) < 2e-4
    loop = simulate_closed_loop(m, P, np.zeros(4), 0.05, 3.0, sensor=None, estimator=KalmanFilter(P, 0.01, disturbance=True),
                                disturbance=0.5)
    np.testing.assert_array_equal(np.array(moves), loop.u)


def test_move_refuses_a_bad_measurement_and_keeps_its_estimate():
    m = MPC(P)
    m.move([0.0, 0.0], 0.05)
    with pytest.raises(StepInputError, match="measured positions"):
        m.move([0.0, np.nan], 0.05)
    with pytest.raises(StepInputError, match="measured positions"):
        m.move([0.0, 0.0, 0.0], 0.05)
    assert m.stats.steps == 1


# ------------------------------------------------------------------ state limits
def _speed_run(limit, soft, x0=np.zeros(4), **kwargs):
    m = MPC(P, state_limits=[StateLimit("dxc", -limit, limit, soft=soft), StateLimit("dx2", -limit, limit, soft=soft)],
            **kwargs)
    return m, simulate_closed_loop(m, P, x0, 0.1, 2.0, full_state=True)


def test_hard_velocity_limits_are_respected():
    free = simulate_closed_loop(MPC(P), P, np.zeros(4), 0.1, 2.0, full_state=True)
    assert np.max(np.abs(free.x[:, 2:])) > 0.25             # without the limit the carts go faster
    m, res = _speed_run(0.15, soft=False)
    assert np.max(np.abs(res.x[:, 2:])) <= 0.15 + 1e-6
    assert m.stats.fallback_lqr + m.stats.fallback_shifted == 0
    assert abs(res.x[-1, 1] - 0.1) < 1e-3


def test_a_soft_limit_that_can_be_met_is_met_as_the_hard_one_and_one_that_cannot_costs_instead_of_failing():
    _, hard = _speed_run(0.15, soft=False)
    _, soft = _speed_run(0.15, soft=True)
    np.testing.assert_allclose(soft.u, hard.u, atol=1e-6)
    fast = np.array([0.0, 0.0, 0.4, 0.4])                     # already beyond the limit: it cannot be met at once
    m_hard, _ = _speed_run(0.15, soft=False, x0=fast)
    m_soft, run = _speed_run(0.15, soft=True, x0=fast)
    assert m_hard.stats.fallback_lqr + m_hard.stats.fallback_shifted > 0      # infeasible: the fallback moves
    assert m_soft.stats.fallback_lqr + m_soft.stats.fallback_shifted == 0     # the slack's cost instead
    over = np.max(np.abs(run.x[:, 2:]), axis=1) - 0.15
    assert over[0] > 0.2 and np.all(over[run.t > 0.4] <= 1e-6)


# ------------------------------------------------------------------ references
def test_a_reference_on_the_drive_cart_or_on_a_combination_reaches_its_target():
    m = MPC(P, Q=(2000.0, 100.0, 1.0, 0.0), reference="xc")
    res = simulate_closed_loop(m, P, np.zeros(4), 0.08, 3.0, full_state=True)
    assert abs(res.x[-1, 0] - 0.08) < 1e-3
    total = MPC(P, reference=[1.0, 1.0, 0.0, 0.0])            # the sum of the positions
    res = simulate_closed_loop(total, P, np.zeros(4), 0.1, 3.0, full_state=True)
    np.testing.assert_allclose(res.x[-1, :2], [0.05, 0.05], atol=1e-3)


def test_a_deflection_reference_reaches_its_target_on_a_rig_that_can_hold_it():
    k, kw, m1, m2 = 160.0, 80.0, 1.1, 0.54                    # the load cart tied to the frame by a second spring
    A = [[0, 0, 1, 0], [0, 0, 0, 1], [-k / m1, k / m1, -5.0 / m1, 0], [k / m2, -(k + kw) / m2, 0, -1.0 / m2]]
    walled = control.ss(A, [[0], [0], [1 / m1], [0]], np.eye(4)[:2], np.zeros((2, 1)))
    m = MPC(walled, u_max=20.0, Q=(1e4, 1e4, 0.0, 0.0), R=1e-3, reference="deflection")
    x = np.zeros(4)
    for _ in range(300):
        x = m.Ad @ x + m.Bd[:, 0] * m.step(x, 0.01)
    assert abs((x[0] - x[1]) - 0.01) < 1e-5
    np.testing.assert_allclose(m.x_ref, [1 + k / kw, k / kw, 0.0, 0.0], rtol=1e-9, atol=1e-12)
    assert m.u_ref == pytest.approx(k, rel=1e-9)               # the spring's force, held by the input
    np.testing.assert_allclose(x, 0.01 * m.x_ref, atol=1e-5)
    with pytest.raises(ModelError, match="not a two-cart rig"):
        simulate_closed_loop(m, walled, np.zeros(4), 0.01, 1.0, full_state=True)
    with pytest.raises(ModelError, match="no equilibrium"):
        MPC(P, reference="deflection")


def test_only_the_load_cart_reference_is_exported():
    controller_data(MPC(P, reference="xc"))                   # the same equilibrium: exported
    with pytest.raises(Exception, match="LQR fallback holds the load-cart target"):
        controller_data(MPC(P, reference=[1.0, 1.0, 0.0, 0.0]))


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("model, match", [
    (control.ss(np.eye(3), np.ones((3, 1)), np.eye(3), np.zeros((3, 1))), r"4 states .* got 3 states"),
    (control.ss(SS.A, np.ones((4, 2)), SS.C, np.zeros((2, 2))), r"1 input: got 4 states and 2 inputs"),
    (control.ss(SS.A, SS.B, SS.C[:1], SS.D[:1]), r"got 1 output\(s\)"),
    (control.tf([1.0], [1.0, 2.0, 3.0, 4.0, 0.0]), r"2 outputs.*got 1 output\(s\)"),
    (control.tf([[[1.0]], [[2.0]]], [[[1.0, 2.0, 3.0, 4.0, 0.0]], [[1.0, 1.0, 3.0, 4.0, 0.0]]]), "share their denominator"),
    (control.ss(SS.A, SS.B, SS.C, np.ones((2, 1))), "direct feedthrough"),
    (control.ss(SS.A, SS.B, np.eye(4)[2:], np.zeros((2, 1))), "C B ="),
    (control.ss(np.eye(4), SS.B, SS.C, SS.D, True), "needs its sample time"),
    ("no-such-rig.json", "neither a preset .* nor a readable rig file"),
])
def test_a_model_of_the_wrong_kind_is_named(model, match):
    with pytest.raises(ModelError, match=match):
        MPC(model, u_max=10.0)


@pytest.mark.parametrize("kwargs, match", [
    ({"state_limits": [StateLimit("dxc", -1.0, 1.0)], "reference": "speed"}, "reference 'speed' is not a state quantity"),
    ({"reference": [0.0, 0.0, 0.0, 0.0]}, "nonzero row of 4"),
    ({"state_limits": ["dxc"]}, "sequence of StateLimit"),
    ({"estimator": KalmanFilter(P, 0.02)}, r"controller's Ts = 0.01 s"),
])
def test_bad_settings_are_weight_errors(kwargs, match):
    with pytest.raises(WeightError, match=match):
        MPC(P, **kwargs)


@pytest.mark.parametrize("make, match", [
    (lambda: StateLimit("speed", -1.0, 1.0), "valid names: xc, x2, dxc, dx2, deflection"),
    (lambda: StateLimit("dxc", 1.0, -1.0), "min .* must lie below its max"),
    (lambda: StateLimit("dxc"), "needs a finite min or max"),
    (lambda: StateLimit("dxc", -1.0, 1.0, soft="yes"), "soft must be True or False"),
    (lambda: RigModel.lumped(1.0, 1.0, 1.0, gain=2.0, input="voltage"), "voltage input's gain"),
    (lambda: RigModel.lumped(1.0, 1.0, 1.0, gain=0.0), "gain .* must be positive"),
    (lambda: RigModel.lumped(-1.0, 1.0, 1.0), "Mc must be at least"),
    (lambda: Parameters.lumped(1.0, 1.0, 0.0), "Ks must be positive"),
])
def test_bad_limits_and_lumped_values_are_parameter_errors(make, match):
    with pytest.raises(ParameterError, match=match):
        make()


def test_the_state_limits_are_accounted_in_the_runs_violations():
    from mpc.closedloop.violations import limit_violations

    m, run = _speed_run(0.15, soft=True, x0=np.array([0.0, 0.0, 0.4, 0.4]))
    found = {v.name: v for v in limit_violations(run, m.limits)}
    assert set(found) == {"dxc", "dx2"} and found["dxc"].unit == "m/s"
    assert found["dxc"].samples > 0 and found["dxc"].peak_excess == pytest.approx(0.25, abs=1e-9)


def test_the_figures_of_a_run_measure_the_referenced_quantity():
    from mpc.closedloop.metrics import steady_state

    m = MPC(P, Q=(2000.0, 100.0, 1.0, 0.0), reference="xc")
    res = simulate_closed_loop(m, P, np.zeros(4), 0.08, 3.0, full_state=True)
    np.testing.assert_array_equal(res.reference_row, [1.0, 0.0, 0.0, 0.0])
    Ts = res.t[1] - res.t[0]
    assert res.metrics.iae == pytest.approx(np.sum(np.abs(res.x[:, 0] - res.r)) * Ts, rel=1e-12)
    assert res.metrics.iae != pytest.approx(np.sum(np.abs(res.x[:, 1] - res.r)) * Ts, rel=1e-3)
    tail = res.t >= res.t[-1] - 0.5 + 1e-9
    assert steady_state(res, 0.5).error == pytest.approx(np.mean(res.r[tail] - res.x[tail, 0]), abs=1e-12)


# ------------------------------------------------------------------ the limits drawn
def test_the_figure_draws_each_state_limit_on_the_panel_of_its_quantity():
    import matplotlib

    matplotlib.use("Agg")
    from mpc import plot_closed_loop
    from mpc.closedloop.violations import limit_violations

    limits = [StateLimit("dx2", -0.15, 0.15, soft=False), StateLimit("x2", None, 0.105),
              StateLimit("deflection", -0.01, 0.01)]
    m = MPC(P, state_limits=limits)
    run = simulate_closed_loop(m, P, np.zeros(4), 0.1, 2.0, full_state=True)
    fig = plot_closed_loop([("MPC", run)], limits=m.limits)
    assert [ax.get_ylabel() for ax in fig.axes] == ["position (mm)", "deflection xc - x2 (mm)",
                                                    "motor voltage Vm (V)", "dx2 (m/s)"]
    legends = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes]
    assert "x2 ≤ 105 mm (soft)" in legends[0] and "deflection -10 … 10 mm (soft)" in legends[1]
    assert "dx2 -0.15 … 0.15 m/s (hard)" in legends[3]
    speed = {v.name: v for v in limit_violations(run, m.limits)}["dx2"]
    assert speed.peak_excess < 1e-6                              # the hard speed limit held on the plant (QP tolerance)
    assert legends[3][0] == (f"MPC: {speed.samples} samples over, peak +{speed.peak_excess:.2g} m/s" if speed.samples
                             else "MPC: within the limit")
    deflected = next(t for t in legends[1] if t.startswith("MPC: "))
    assert "samples over, peak +" in deflected                   # the soft 10 mm limit gives way
    speed = fig.axes[3].get_lines()[0].get_ydata()
    np.testing.assert_allclose(speed, run.x[:, 3])               # the quantity drawn, in m/s
    assert np.max(np.abs(run.x[:, 3])) <= 0.15 + 1e-6


# ------------------------------------------------------------------ the command line
def test_the_mpc_command_takes_state_limits_and_the_referenced_quantity(capsys, tmp_path):
    import json

    from lfjc_opt.cli.main import main

    assert main(["mpc", "--N", "20", "--duration", "1", "--state-limit", "dxc=-0.3:0.3",
                 "--state-limit-soft", "dx2=:0.25", "--reference-on", "xc", "--q", "200,10,0.5,0.5",
                 "--json", "--plot", str(tmp_path / "run.png")]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["settings"]["limits"]["states"] == [
        {"quantity": "dxc", "min": -0.3, "max": 0.3, "soft": False},
        {"quantity": "dx2", "min": None, "max": 0.25, "soft": True}]          # -inf as JSON's null
    assert report["settings"]["reference"]["quantity"] == "xc"
    assert abs(report["MPC"]["steady_state_error"]) < 1e-3 and (tmp_path / "run.png").is_file()


@pytest.mark.parametrize("options, message", [
    (["--state-limit", "speed=-1:1"], "--state-limit: 'speed' is not a state quantity; give one of xc, x2"),
    (["--state-limit-soft", "dxc=1:-1"], "--state-limit-soft: item 'dxc=1:-1'"),
    (["--state-limit", "dxc=:"], "sets no bound"),
    (["--state-limit", "dxc=-1:1", "--state-limit-soft", "dxc=-2:2"], "both limit dxc: give it one limit"),
    (["--reference-on", "xc", "--compare-lqr"], "the clipped LQR sets the load cart's target only"),
    (["--nonlinear", "--state-limit", "dxc=-1:1"], "the nonlinear MPC takes neither"),
    (["--reference-on", "deflection"], "no equilibrium holding the referenced quantity"),
])
def test_the_mpc_commands_bad_state_options_are_named(options, message, capsys):
    from lfjc_opt.cli.main import main

    assert main(["mpc", "--N", "10", "--duration", "0.2", *options]) == 2
    assert message in capsys.readouterr().err
