"""Bad input: clear errors naming the argument, at construction and at step."""

import numpy as np
import pytest

from lfjc_opt import LfjcError, Parameters, StateSpace, state_space
from mpc import MPC, KalmanFilter, LQRController, ModelError, MPCError, SolverChoiceError, StepInputError, WeightError

P = Parameters.handout()


@pytest.mark.parametrize("kwargs, match", [
    ({"Q": [[1, 2, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}, "symmetric"),
    ({"Q": np.diag([1.0, -1.0, 0.0, 0.0])}, "positive semidefinite"),
    ({"Q": np.eye(3)}, r"\(4, 4\).*got shape \(3, 3\)"),
    ({"R": 0.0}, "R must be a positive"),
    ({"R": -1.0}, "R must be a positive"),
    ({"N": 0}, "N .* >= 1 and <= 1000, got 0"),
    ({"N": 5000}, "N .* >= 1 and <= 1000, got 5000"),
    ({"deadline": 0.0}, "deadline"),
    ({"deadline": float("nan")}, "deadline"),
    ({"deadline": "0.001"}, r"deadline \(s\) must be a number > 0 \(math.inf for none\), got '0.001'"),
    ({"deadline": True}, r"deadline \(s\) must be a number > 0 .*, got True"),
    ({"deadline": -1e-3}, r"deadline \(s\) must be a number > 0"),
    ({"realtime": "yes"}, "realtime must be True or False, got 'yes'"),
    ({"clock": 5.0}, "clock must be a callable returning seconds, got 5.0"),
    ({"Ts": 1e-12}, r"Ts = 1e-12 s is too short for this model: over one sample the input moves the state by"),
    ({"N": 2.5}, "N .* integer"),
    ({"Ts": 0.0}, "Ts"),
    ({"Ts": -0.01}, "Ts"),
    ({"u_max": 0.0}, "u_max"),
    ({"u_max": float("nan")}, "u_max"),
    ({"du_max": -1.0}, "du_max"),
    ({"solver": "nope"}, "unknown or unavailable solver .nope.; available: daqp, osqp"),
    ({"solver": "osqp", "solver_options": {"polishh": True}}, r"unknown OSQP setting\(s\) \['polishh'\]; valid: adaptive_rho, "),
    ({"solver": "osqp", "solver_options": {"max_iter": -1}}, "OSQP setting max_iter must be an integer >= 1, got -1"),
    ({"solver": "osqp", "solver_options": {"eps_abs": float("nan")}}, "OSQP setting eps_abs must be a finite number"),
    ({"solver_options": {"bogus": 1}}, r"unknown DAQP setting\(s\) \['bogus'\]; valid: abs_subopt, "),
    ({"solver_options": {"iter_limit": -1}}, "DAQP setting iter_limit must be an integer >= 1, got -1"),
    ({"solver_options": {"primal_tol": "small"}}, "DAQP setting primal_tol must be a finite number"),
    ({"solver": "quadprog", "solver_options": {"bogus": 1}}, "solver 'quadprog' rejected solver_options \\['bogus'\\]"),
])
def test_construction_errors(kwargs, match):
    with pytest.raises(MPCError, match=match):
        MPC(P, **kwargs)


def test_errors_are_value_errors_of_the_project():
    assert issubclass(MPCError, LfjcError) and issubclass(WeightError, ValueError)
    assert issubclass(SolverChoiceError, MPCError)


def test_not_stabilisable_model():
    ss = state_space(P)
    B = np.zeros((4, 1))                         # no input: the integrator cannot be moved
    bad = StateSpace(ss.A, B, ss.C, ss.D)
    with pytest.raises(ModelError, match="not stabilisable"):
        MPC(bad)
    with pytest.raises(ModelError, match="not stabilisable"):
        LQRController(bad)


def test_a_sample_time_too_short_names_the_sample_time_for_the_lqr_too():
    with pytest.raises(WeightError, match="Ts = 1e-10 s is too short for this model"):
        LQRController(P, Ts=1e-10)
    LQRController(P, Ts=1e-8)                    # short, but its discrete model is still controllable


def test_unknown_model_type():
    with pytest.raises(ModelError, match="Parameters, a RigModel, a StateSpace .* or an object with to_model"):
        MPC(42)
    with pytest.raises(ModelError, match="model 'rig' is neither a preset .* nor a readable rig file"):
        MPC("rig")
    with pytest.raises(WeightError, match="a force without a limit"):
        MPC(state_space(P, input="force"))


@pytest.mark.parametrize("x, match", [
    ([0.0, 0.0, 0.0], r"shape \(4,\).*got shape \(3,\)"),
    (np.zeros((2, 2)), r"got shape \(2, 2\)"),
    ([0.0, np.nan, 0.0, 0.0], "finite"),
    ([0.0, 0.0, np.inf, 0.0], "finite"),
    ("abcd", "numeric"),
])
def test_step_rejects_bad_state_and_does_not_reuse_the_last_command(x, match):
    m = MPC(P)
    m.step(np.zeros(4), 0.1)
    with pytest.raises(StepInputError, match=match):
        m.step(x, 0.1)
    assert m.stats.steps == 1


@pytest.mark.parametrize("r, match", [(np.nan, "r must be finite"), (np.zeros(60), "1 to N . 1 = 51 values, got 60"),
                                      ([0.0, np.inf], "r must be finite")])
def test_step_rejects_bad_reference(r, match):
    with pytest.raises(StepInputError, match=match):
        MPC(P).step(np.zeros(4), r)


def test_step_rejects_bad_disturbance_and_kalman_measurement():
    with pytest.raises(StepInputError, match="d must be finite"):
        MPC(P).step(np.zeros(4), 0.0, d=np.nan)
    kf = KalmanFilter(P)
    with pytest.raises(StepInputError, match=r"shape \(2,\)"):
        kf.correct([0.0, 0.0, 0.0])
    with pytest.raises(WeightError, match="measurement_std"):
        KalmanFilter(P, measurement_std=0.0)
