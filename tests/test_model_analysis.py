"""The linear model's step response, damping table, poles and zeros, and ``lfjc-opt model
--bode --step --pzmap --damp``: against closed forms and python-control."""

import json
import math

import numpy as np
import pytest

from lfjc_opt import Parameters, damp, modes, pole_zero, state_space, step_info, step_response
from lfjc_opt.analysis.figures import model_figure
from lfjc_opt.cli.main import main
from lfjc_opt.errors import OutputNameError, ParameterError

P = Parameters.handout()
#: Both carts' steady velocity per volt: the motor force against all the viscous damping.
V_SS = P.force_gain / (P.Beq1 + P.emf_damping + P.Beq2)


def test_step_info_matches_first_and_second_order_closed_forms():
    tau = 0.2
    t = np.linspace(0.0, 3.0, 30001)
    first = step_info(t, 2.0 * (1 - np.exp(-t / tau)), 2.0)
    assert first.rise_time == pytest.approx(tau * math.log(9.0), abs=1e-6)
    assert first.settling_time == pytest.approx(tau * math.log(50.0), abs=1e-6)
    assert first.overshoot == 0.0
    zeta, wn = 0.3, 10.0
    wd = wn * math.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    second = step_info(t, y, 1.0)
    assert second.overshoot == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), abs=1e-4)
    assert second.peak_time == pytest.approx(math.pi / wd, abs=2e-4)
    with pytest.raises(ParameterError, match="final must be non-zero"):
        step_info(t, y, 0.0)


def test_step_response_velocities_settle_where_the_damping_says_and_positions_ramp():
    step = step_response(P)
    for name in ("dxc", "dx2"):
        assert step.info[name].final == pytest.approx(V_SS, rel=1e-9)
        assert step.response[name][-1] == pytest.approx(V_SS, rel=1e-4)
    for name in ("xc", "x2"):
        assert math.isinf(step.info[name].final) and step.info[name].slope == pytest.approx(V_SS, rel=1e-9)
    assert step_response(P, amplitude=-2.0).info["dx2"].final == pytest.approx(-2 * V_SS, rel=1e-9)
    with pytest.raises(OutputNameError, match="unknown output"):
        step_response(P, outputs=("x3",))
    with pytest.raises(ParameterError, match="amplitude"):
        step_response(P, amplitude=0.0)


def test_step_figures_agree_with_python_control():
    control = pytest.importorskip("control")
    from lfjc_opt.analysis.frequency import transfer_function

    step = step_response(P)
    dt = step.t[1] - step.t[0]
    for name in ("dxc", "dx2"):
        theirs = control.step_info(transfer_function(P, name).to_control(), T=np.linspace(0, step.t[-1], 40001))
        ours = step.info[name]
        assert ours.rise_time == pytest.approx(theirs["RiseTime"], abs=2 * dt)
        assert ours.settling_time == pytest.approx(theirs["SettlingTime"], abs=2 * dt)
        assert ours.overshoot == pytest.approx(theirs["Overshoot"], abs=0.01)


def test_damping_table_matches_the_modes_and_python_control():
    rows = damp(P)
    origin, pair, _, real = rows
    assert origin.wn == 0.0 and math.isnan(origin.zeta) and math.isinf(origin.time_constant)
    resonance = modes(P).resonance
    assert pair.wn == pytest.approx(resonance.wn) and pair.zeta == pytest.approx(resonance.zeta)
    assert pair.time_constant == pytest.approx(1 / (resonance.zeta * resonance.wn))
    assert real.zeta == pytest.approx(1.0) and real.time_constant == pytest.approx(1 / real.wn)
    control = pytest.importorskip("control")
    wn, zeta, _ = control.damp(state_space(P).to_control(), doprint=False)
    assert sorted(r.wn for r in rows[1:]) == pytest.approx(sorted(wn[wn > 1e-6]))


def test_zeros_are_the_antiresonance():
    pz = pole_zero(P)
    assert np.abs(pz.zeros["xc"]) == pytest.approx([math.sqrt(P.Ks / P.Mc2)] * 2, rel=1e-9)
    assert pz.zeros["x2"].size == 0 and pz.poles.size == 4


def test_model_command_prints_and_draws_the_analyses(tmp_path, capsys):
    assert main(["model", "--damp", "--pzmap", "--step", "--bode", "--plot", str(tmp_path / "m.png")]) == 0
    out = capsys.readouterr().out
    assert "zeros of x2/Vm (1/s): none" in out and "(an integrator)" in out
    assert f"dx2  final {V_SS:.4g} m/s" in out and "resonance: 20.41 rad/s (3.248 Hz), zeta 0.115" in out
    assert (tmp_path / "m.png").stat().st_size > 0
    assert main(["model", "--step", "--damp", "--input", "force", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report) == {"damp", "step"} and report["step"]["input"] == "force"
    assert report["step"]["outputs"]["dx2"]["final"] == pytest.approx(1 / (P.Beq1 + P.Beq2), rel=1e-9)
    assert main(["model", "--params", "lab", "--step"]) == 0           # the preset's own input: the force
    assert "step response to 1 V from rest" in capsys.readouterr().out
    assert main(["model", "--params", "lab", "--input", "voltage", "--damp"]) == 2
    assert "leave --input out" in capsys.readouterr().err
    assert main(["model", "--plot", str(tmp_path / "n.png")]) == 2
    assert "--plot draws --bode, --step or --pzmap" in capsys.readouterr().err
    with pytest.raises(ParameterError, match="at least one of bode, step, pz"):
        model_figure()
