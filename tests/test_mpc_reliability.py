"""Failures injected into the controllers and estimators, and what they leave: a backend that
raises is counted with its cause and warned of once; a failed later RTI iteration keeps the
last valid one; a failed MHE pass keeps its prior that of the window's first sample. One
timer for step times and late steps; an estimator of another sample time refused; bad
arguments refused with our errors."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lfjc_opt import Parameters
from lfjc_opt.cli.main import main
from lfjc_opt.simulation.plant import Plant
from mpc import (
    MHE,
    MPC,
    NMPC,
    KalmanFilter,
    MPCError,
    SampleModel,
    SolverFailureWarning,
    StepInputError,
    simulate_closed_loop,
)
from mpc.closedloop.loop import closed_loop_samples
from mpc.errors import WeightError
from mpc.robustness import study
from mpc.robustness.study import RobustnessSettings, Scenario, run_robustness

pytestmark = pytest.mark.filterwarnings("ignore::mpc.PlausibilityWarning")

RIG = Parameters.handout()
FRICTION = dataclasses.replace(RIG, Fcoul1=0.8, Fcoul2=1.0, v_coulomb=1e-3)


class FailOn:
    """A solve function that calls `solve` but raises on the calls numbered in `failing` (1-based)."""

    def __init__(self, solve, failing):
        self.solve, self.failing, self.calls = solve, set(failing), 0

    def __call__(self, *args):
        self.calls += 1
        if self.calls in self.failing:
            raise RuntimeError(f"injected failure {self.calls}")
        return self.solve(*args)


def test_a_backend_that_raises_is_counted_with_its_cause_and_warned_of_once():
    mpc = MPC(RIG, N=20, shortcuts=False)
    mpc.backend.solve = FailOn(mpc.backend.solve, {2, 3})
    with pytest.warns(SolverFailureWarning, match="RuntimeError: injected failure 2") as caught:
        us = [mpc.step(np.zeros(4), 0.1) for _ in range(4)]
    assert len([w for w in caught if w.category is SolverFailureWarning]) == 1
    stats = mpc.stats
    assert stats.backend_errors == 2 and stats.last_backend_error == "RuntimeError: injected failure 3"
    assert stats.fallback_shifted == 2 and stats.solved == 2 and "injected failure 3" in repr(stats)
    assert max(abs(u) for u in us) <= mpc.u_max


def test_a_failed_later_rti_iteration_keeps_the_last_valid_iteration():
    """Three iterations whose second QP raises: the step applies the first iteration's plan (the
    same as a one-iteration NMPC's, from the same cold start), counted, not a fallback."""
    one, three = NMPC(FRICTION, N=10), NMPC(FRICTION, N=10, iterations=3)
    three.qp.solve = FailOn(three.qp.solve, {2})
    x = np.array([0.0, 0.0, 0.05, 0.0])
    with pytest.warns(SolverFailureWarning, match="injected failure 2"):
        u = three.step(x, 0.1)
    assert u == one.step(x, 0.1) and np.array_equal(three.plan, one.plan)
    stats = three.stats
    assert stats.backend_errors == 1 and stats.fallbacks == 0 and stats.solved == 1
    assert three.step(x, 0.1) == pytest.approx(one.step(x, 0.1), abs=0.5)     # and it goes on solving
    assert three.stats.solved == 2


def test_a_failed_mhe_pass_leaves_the_prior_of_the_next_window():
    """On the linear model without free parameters the window's answer follows from its data and
    prior alone: after a failed pass the MHE is back on the unfailed one's estimates at the
    next sample, exactly, only if its prior moved on one sample."""

    class NanOn:
        def __init__(self, ev, at):
            self.ev, self.at, self.calls = ev, at, 0
            self.inputs, self.outputs = ev.inputs, ev.outputs

        def __call__(self):
            self.ev()
            self.calls += 1
            if self.calls == self.at:
                self.outputs[0][:] = np.nan

    Ts, M = 0.01, 5
    sm = SampleModel.linear(RIG, Ts)
    ok, failed = (MHE(RIG, Ts, M, estimate=(), sample_model=sm) for _ in range(2))
    failed._window = NanOn(failed._window, 3)
    plant, x, gaps = Plant(RIG, Ts), np.zeros(4), []
    rng = np.random.default_rng(1)
    for est in (ok, failed):
        est.reset(np.zeros(4))
    for k in range(20):
        y = x[:2] + rng.normal(0.0, 3e-5, 2)
        gaps.append(np.max(np.abs(ok.correct(y)[0] - failed.correct(y)[0])))
        u = 2.0 * math.sin(0.3 * k)
        ok.predict(u)
        failed.predict(u)
        x = plant.step(x, u)
    k_fail = M + 2                                     # the third window pass
    assert failed.failures == 1 and ok.failures == 0
    assert max(gaps[:k_fail]) == 0.0 and gaps[k_fail] > 0.0
    assert max(gaps[k_fail + 1:]) < 1e-12


class Clock:
    """A simulated clock (s): each reading advances it by `tick`."""

    def __init__(self, tick: float) -> None:
        self.now, self.tick = 0.0, tick

    def __call__(self) -> float:
        self.now += self.tick
        return self.now


@pytest.mark.parametrize("kind", [MPC, NMPC])
def test_the_loop_reports_the_step_times_the_late_steps_are_counted_from(kind):
    """A clock of 3 ms a reading: the loop's step times are the controller's, so the largest is
    above the deadline exactly when steps were late, and as many as were counted."""
    controller = kind(FRICTION if kind is NMPC else RIG, N=10, clock=Clock(3e-3))
    run = simulate_closed_loop(controller, RIG, np.zeros(4), 0.1, 0.3)
    stats = controller.stats
    assert np.array_equal(run.step_time, stats.step_time[-run.t.size:])
    late = int(np.count_nonzero(run.step_time > controller.deadline))
    assert late == stats.late_steps > 0 and run.metrics.step_time_max > controller.deadline


@pytest.mark.parametrize("estimator", [lambda: KalmanFilter(RIG, 0.02), lambda: MHE(FRICTION, 0.02, M=5)])
def test_an_estimator_of_another_sample_time_is_refused(estimator):
    mpc = MPC(RIG, Ts=0.01, N=10)
    with pytest.raises(MPCError, match=r"Ts = 0.02 s.*Ts = 0.01 s"):
        simulate_closed_loop(mpc, RIG, np.zeros(4), 0.1, 0.2, estimator=estimator())


def test_bad_arguments_get_our_errors(capsys):
    nmpc = NMPC(FRICTION, N=10)
    for tol in (math.nan, math.inf, 0.0, -1.0):
        with pytest.raises(WeightError, match="tol"):
            nmpc.converge(np.zeros(4), 0.1, tol=tol)
    for est in (KalmanFilter(RIG), MHE(FRICTION, M=5)):
        est.reset()
        for y in ("ab", [1.0], None, [[1.0, 2.0]]):
            with pytest.raises(StepInputError, match=r"y must be .*shape \(2,\)"):
                est.correct(y)
        with pytest.raises(StepInputError, match="x0"):
            est.reset("ab")
    with pytest.raises(MPCError, match="Ts"):
        RobustnessSettings(Ts=0.0)
    with pytest.raises(MPCError, match="Ts"):
        closed_loop_samples(1.0, 0.0)
    argv = ["robustness", "--spread", "Ks=5%", "--duration", "0.3", "--executor", "inprocess"]
    for option, message in ((["--Ts", "0", "--n", "1"], "--Ts: '0' is not positive"),
                            (["--n", "10000000"], "--n: 10000000 is outside [1, 100000]")):
        with pytest.raises(SystemExit, match="2"):
            main([*argv, *option])
        assert message in capsys.readouterr().err
    assert main(["mpc", "--nonlinear", "--solver", "osqp", "--N", "5", "--duration", "0.1"]) == 2
    assert "--solver osqp: the nonlinear MPC solves its QPs with DAQP only" in capsys.readouterr().err


def test_a_study_of_too_many_rigs_is_refused_before_any_runs(monkeypatch):
    monkeypatch.setattr(study, "MAX_RIGS", 3)
    with pytest.raises(MPCError, match="4 rigs: a study runs at most 3"):
        run_robustness(RIG, [{}] * 4, Scenario.named("step", duration=0.2), RobustnessSettings(N=5),
                       executor="never used")
