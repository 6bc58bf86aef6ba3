"""Real time: the deadline, every backend failure on the fallback ladder, BLAS threads, warm-up,
run-time input checks of the LQR and the Kalman filter, plausibility warnings, reprs."""

import math
import time
import warnings

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

import mpc.control.controller
from lfjc_opt import Parameters
from mpc import MPC, KalmanFilter, LQRController, PlausibilityWarning, StepInputError
from mpc.solvers.base import BACKEND_ERROR, TIME_LIMIT, Backend, SolveResult

P = Parameters.handout()
X = np.array([0.0, 0.0, 0.0, 0.0])               # from rest towards 0.1 m: the limit is active


class Wrapped(Backend):
    """The controller's backend, made to misbehave on demand."""

    def __init__(self, inner: Backend, mode: str, delay: float = 0.0) -> None:
        self.inner, self.mode, self.delay, self.calls = inner, mode, delay, 0

    def solve(self, q, l, u):
        self.calls += 1
        if self.mode == "raise":
            raise RuntimeError("solver crashed")
        res = self.inner.solve(q, l, u)
        if self.mode == "slow":
            time.sleep(self.delay)
        if self.mode == "short" and res.z is not None:
            return SolveResult(res.z[:-1], res.status, res.iterations, res.solve_time)
        if self.mode == "nan" and res.z is not None:
            return SolveResult(np.full_like(res.z, np.nan), res.status, res.iterations, res.solve_time)
        return res

    def hint(self, z, y=None):
        self.inner.hint(z, y)

    def forget(self):
        self.inner.forget()


def run_steps(m: MPC, n: int = 6) -> list[float]:
    x, us = X.copy(), []
    for _ in range(n):
        us.append(m.step(x, 0.1))
        x = m.Ad @ x + m.Bd[:, 0] * us[-1]
    return us


@pytest.mark.parametrize("mode", ["raise", "short", "nan"])
def test_every_backend_failure_lands_on_the_ladder_and_is_counted(mode):
    m = MPC(P, shortcuts=False, deadline=math.inf)
    m.step(X, 0.1)                                            # one good solve: a plan to fall back on
    m._backend = Wrapped(m._backend, mode)                    # noqa: SLF001
    us = run_steps(m, 6)
    s = m.stats
    assert s.backend_errors == 6 and s.fallbacks == 6 and s.fallback_shifted == 6
    assert set(s.status[-6:].tolist()) == {BACKEND_ERROR}
    assert all(np.isfinite(us)) and max(abs(u) for u in us) <= m.u_max


def test_a_late_solve_is_not_applied_but_counted_as_a_deadline_miss():
    """A deliberately slow backend (it answers right, 3x too late): the step applies the
    fallback instead, within ±u_max, and counts each miss."""
    m = MPC(P, shortcuts=False, deadline=2e-3)
    m._backend = Wrapped(m._backend, "slow", delay=6e-3)     # noqa: SLF001
    us = run_steps(m, 5)
    s = m.stats
    assert s.deadline_misses == 5 and s.fallbacks == 5 and s.solved == 0
    assert set(s.status.tolist()) == {TIME_LIMIT}
    assert all(np.isfinite(us)) and max(abs(u) for u in us) <= m.u_max
    lqr = LQRController(P)
    assert us[0] == pytest.approx(lqr.step(X, 0.1), abs=1e-12)        # no plan yet: the saturated LQR


def test_a_step_late_after_its_solve_is_counted_and_keeps_its_solved_command():
    class SlowHint(Wrapped):
        def hint(self, z, y=None):
            time.sleep(3e-3)

    m = MPC(P, deadline=1e-3)
    m._backend = SlowHint(m._backend, "pass")                # noqa: SLF001
    x = np.array([0.1, 0.1, 0.0, 0.0])                        # at the target: the unconstrained move
    u = m.step(x, 0.1)
    s = m.stats
    assert s.deadline_misses == 1 and s.fallbacks == 0 and s.solved == 1
    assert u == pytest.approx(LQRController(P).step(x, 0.1), abs=1e-9)


@pytest.mark.parametrize("solver, options, deadline", [
    ("osqp", {"eps_abs": 1e-15, "eps_rel": 1e-15, "max_iter": 10**9, "check_termination": 0}, 2e-3),
    ("daqp", {"primal_tol": 1e-15, "iter_limit": 10**9}, 2e-4),
])
def test_the_solver_is_bounded_by_the_deadline(solver, options, deadline):
    """A solver set not to stop on its own (OSQP) or given too little time (DAQP), on hard
    QPs (soft limits, cold states): its time limit stops it, and the command stays within
    its limits."""
    m = MPC(P, N=100, x_max=0.3, deflection_max=0.01, du_max=0.5, solver=solver, solver_options=options,
            deadline=deadline, shortcuts=False)
    rng = np.random.default_rng(0)
    cpu = []
    for _ in range(5):
        x = rng.uniform(-1, 1, 4) * [0.3, 0.3, 1.0, 1.0]
        start = time.thread_time()
        u = m.step(x, 0.25)
        cpu.append(time.thread_time() - start)
        assert np.isfinite(u) and abs(u) <= m.u_max
    s = m.stats
    assert s.solved + s.deadline_misses == 5 and s.deadline_misses >= 1 and s.backend_errors == 0
    assert TIME_LIMIT in s.status
    # The solver's own time limit stops it: CPU time per step stays near the deadline (a
    # generous margin for the step's own work on a loaded test machine).
    assert max(cpu) < deadline + 0.05


def test_construction_warms_the_solver_up(monkeypatch):
    made = []
    original = mpc.control.controller.make_backend

    def counting(*args, **kwargs):
        backend = Wrapped(original(*args, **kwargs), "pass")
        made.append(backend)
        return backend

    monkeypatch.setattr(mpc.control.controller, "make_backend", counting)
    m = MPC(P)
    assert made[0].calls >= 2                                  # constrained problems solved at construction
    assert m.stats.steps == 0 and m.plan is None and m._u_prev == 0.0    # noqa: SLF001  then reset


def test_the_step_runs_on_one_blas_thread_and_restores_the_caller_s():
    seen = []

    class Spy(Wrapped):
        def solve(self, q, l, u):
            seen.append([lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"])
            return self.inner.solve(q, l, u)

    def blas_threads():
        return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]

    with threadpool_limits(limits=2, user_api="blas"):
        m = MPC(P, shortcuts=False)
        m._backend = Spy(m._backend, "pass")                  # noqa: SLF001
        before = blas_threads()
        m.step(X, 0.1)
        after = blas_threads()
    assert 2 in before                                         # the caller's setting: two threads
    assert seen and all(n == 1 for n in seen[0])               # inside the step: one
    assert after == before                                     # restored


@pytest.mark.parametrize("call, match", [
    (lambda: LQRController(P).step(X, np.nan), "r must be finite"),
    (lambda: LQRController(P).step(X, 0.1, d=np.inf), "d must be finite"),
    (lambda: LQRController(P).step([0.0, np.nan, 0.0, 0.0], 0.1), "x must be finite"),
    (lambda: KalmanFilter(P).predict(np.nan), "u must be finite"),
    (lambda: KalmanFilter(P).predict("x"), "u must be a number"),
])
def test_lqr_and_kalman_check_their_run_time_inputs(call, match):
    with pytest.raises(StepInputError, match=match):
        call()


def test_kalman_state_survives_a_rejected_input():
    kf = KalmanFilter(P)
    kf.correct([0.01, 0.01])
    with pytest.raises(StepInputError):
        kf.predict(np.nan)
    x_hat, _ = kf.correct([0.01, 0.01])
    assert np.all(np.isfinite(x_hat))


@pytest.mark.parametrize("kwargs, match", [
    ({"u_max": 20.0}, r"u_max = 20 V is above the rig's v_max = 10 V"),
    ({"Ts": 0.5}, r"Ts = 0.5 s is too slow for the model's fastest mode \(20.4 rad/s"),
])
@pytest.mark.parametrize("cls", [MPC, LQRController])
def test_implausible_settings_warn(cls, kwargs, match):
    with pytest.warns(PlausibilityWarning, match=match):
        cls(P, **kwargs)


def test_plausible_settings_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        MPC(P, Ts=0.02, u_max=10.0)
        LQRController(P, Ts=0.01)


def test_reprs_show_weights_limits_and_a_summary():
    m = MPC(P, N=20, du_max=0.5, x_max=0.3)
    text = repr(m)
    for part in ("N=20", "Ts=0.01 s", "Q=[", "R=0.0005", "u_max=10 V", "du_max=0.5 V/sample", "x_max=0.3 m",
                 "solver='daqp'", "deadline=5 ms"):
        assert part in text
    assert "<table>" in m._repr_html_() and "du_max" in m._repr_html_()
    for _ in range(300):
        m.step(X, 0.1)
    stats = repr(m.stats)
    assert stats.startswith("MPCStats(steps=300, solved=") and "median" in stats and len(stats) < 300
    assert "<table>" in m.stats._repr_html_()
    assert m.stats.summary()["steps"] == 300
