"""Real time: the deadline (counted by default, enforced in real-time mode) tested with an
injected clock, the fallback ladder's exact values, every backend failure on the ladder, the
solvers' time limits, warm-up, run-time input checks of the LQR and the Kalman filter,
plausibility warnings, reprs. Nothing here depends on how fast the machine is."""

import math
import time
import warnings

import numpy as np
import pytest

import mpc.control.controller
import mpc.solvers.generic
from lfjc_opt import Parameters
from mpc import MPC, KalmanFilter, LQRController, PlausibilityWarning, StepInputError, simulate_closed_loop
from mpc.solvers.base import BACKEND_ERROR, TIME_LIMIT, Backend, SolveResult

P = Parameters.handout()
X = np.array([0.0, 0.0, 0.0, 0.0])               # from rest towards 0.1 m: the limit is active


class Clock:
    """A simulated clock (s): each reading advances it by `tick`, which a test may change."""

    def __init__(self, tick: float = 1e-6) -> None:
        self.now, self.tick = 0.0, tick

    def __call__(self) -> float:
        self.now += self.tick
        return self.now


class Wrapped(Backend):
    """The controller's backend, made to misbehave on demand."""

    def __init__(self, inner: Backend, mode: str, delay: float = 0.0) -> None:
        self.inner, self.mode, self.delay, self.calls = inner, mode, delay, 0

    def solve(self, q, l, u):
        self.calls += 1
        if self.mode == "raise":
            raise RuntimeError("solver crashed")
        if self.mode == "typeerror":
            raise TypeError("solve() got an unexpected keyword argument")
        if self.mode == "none":
            return None
        res = self.inner.solve(q, l, u)
        if self.mode == "list":
            return [res.z, res.status]
        if self.mode == "text" and res.z is not None:
            return SolveResult("z", res.status, res.iterations, res.solve_time)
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

    def reset(self):
        self.inner.reset()


def run_steps(m: MPC, n: int = 6) -> list[float]:
    x, us = X.copy(), []
    for _ in range(n):
        us.append(m.step(x, 0.1))
        x = m.Ad @ x + m.Bd[:, 0] * us[-1]
    return us


@pytest.mark.parametrize("mode", ["raise", "typeerror", "none", "list", "short", "nan", "text"])
def test_every_backend_failure_lands_on_the_ladder_and_is_counted(mode):
    m = MPC(P, shortcuts=False, deadline=math.inf)
    m.step(X, 0.1)                                            # one good solve: a plan to fall back on
    m._backend = Wrapped(m._backend, mode)                    # noqa: SLF001
    us = run_steps(m, 6)
    s = m.stats
    assert s.backend_errors == 6 and s.fallbacks == 6 and s.fallback_shifted == 6
    assert set(s.status[-6:].tolist()) == {BACKEND_ERROR}
    assert all(np.isfinite(us)) and max(abs(u) for u in us) <= m.u_max


def test_a_slow_clock_or_a_slow_solver_changes_no_move_by_default():
    """Offline, time is only counted: a clock that runs a second per reading, or a solver that
    answers three times past the deadline, gives the same closed loop bit for bit."""
    def controller(**kwargs):
        return MPC(P, N=20, du_max=0.5, x_max=0.3, deadline=2e-3, **kwargs)

    runs = {}
    for name, m in (("plain", controller()), ("slow clock", controller(clock=Clock(1.0))),
                    ("slow solver", controller())):
        if name == "slow solver":
            m._backend = Wrapped(m._backend, "slow", delay=6e-3)  # noqa: SLF001
        runs[name] = (simulate_closed_loop(m, P, X, 0.1, 0.3), m.stats)
    plain, stats = runs["plain"]
    for name in ("slow clock", "slow solver"):
        run, s = runs[name]
        assert np.array_equal(run.u, plain.u) and np.array_equal(run.x, plain.x), name
        assert s.summary(timing=False) == stats.summary(timing=False) and s.fallbacks == 0, name
        assert np.array_equal(s.iterations, stats.iterations) and np.array_equal(s.status, stats.status), name
    assert runs["slow clock"][1].late_steps == runs["slow clock"][1].steps      # every step counted late
    assert runs["slow solver"][1].late_steps >= 3                               # the sleeping solves


def test_realtime_mode_falls_back_along_the_ladder_when_solves_are_late():
    """Real-time mode, a solve on time, then every step late: the previous plan shifted by one
    step per sample while it lasts (N - 1 steps), then the saturated LQR, each clipped to the
    rate limit, exactly."""
    N, du = 10, 0.5
    clock = Clock()
    m = MPC(P, N=N, du_max=du, realtime=True, deadline=1e-3, clock=clock, shortcuts=False)
    x = X.copy()
    u = m.step(x, 0.1)
    plan = m.plan
    assert m.stats.solved == 1 and m.stats.late_steps == 0 and u == plan[0]
    clock.tick = 1.0                                          # from now on every reading is a second later
    K = m.lqr.K.reshape(4)
    for k in range(1, N + 3):
        x = m.Ad @ x + m.Bd[:, 0] * u
        wanted = plan[k] if k < N else -float(K @ (x - np.array([0.1, 0.1, 0.0, 0.0])))
        wanted = min(max(wanted, max(-m.u_max, u - du)), min(m.u_max, u + du))
        u = m.step(x, 0.1)
        assert u == wanted, k
    s = m.stats
    assert (s.solved, s.fallback_shifted, s.fallback_lqr, s.late_steps) == (1, N - 1, 3, N + 2)
    assert set(s.status[1:].tolist()) == {TIME_LIMIT} and s.backend_errors == 0


def test_realtime_mode_keeps_a_command_solved_in_time_when_the_step_ends_late():
    """The unconstrained shortcut answers without a solver: a step late by the clock still
    applies its exact command, and counts as late."""
    m = MPC(P, realtime=True, clock=Clock(1.0))
    x = np.array([0.1, 0.1, 0.0, 0.0])                        # at the target: the unconstrained move
    u = m.step(x, 0.1)
    s = m.stats
    assert s.late_steps == 1 and s.fallbacks == 0 and s.solved == 1
    assert u == pytest.approx(LQRController(P).step(x, 0.1), abs=1e-9)


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_the_solvers_get_a_time_limit_in_realtime_mode_only(solver):
    """Offline the solvers run to their own stopping rule (no time limit, so no answer depends
    on the load); in real-time mode the deadline is their time limit."""
    def limit(m):
        backend = m._backend                                   # noqa: SLF001
        if solver == "daqp":
            return backend._model.settings["time_limit"]       # noqa: SLF001  (0: none)
        return backend._time_limit, backend._settings.time_limit   # noqa: SLF001

    offline, online = MPC(P, solver=solver), MPC(P, solver=solver, realtime=True, deadline=2e-3)
    if solver == "daqp":
        assert limit(offline) == 0.0 and limit(online) == 2e-3
    else:
        assert limit(offline)[0] == 0.0 and limit(offline)[1] >= 1e9 and limit(online) == (2e-3, 2e-3)


def test_realtime_mode_warns_about_a_deadline_no_step_can_meet():
    with pytest.warns(PlausibilityWarning, match=r"deadline = 5e-06 s \(Ts / 2\) is below 0.0001 s"):
        MPC(P, Ts=1e-5, N=5, realtime=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        MPC(P, Ts=1e-5, N=5)                                   # offline: late steps are only counted
        MPC(P, realtime=True)


def test_the_qpsolvers_backend_counts_solver_exceptions_and_leaves_the_warning_filters_alone(monkeypatch):
    """A solver that raises (a TypeError too) is a backend error, not "unsolved"; no step adds
    a warning filter (they are global to the process)."""
    m = MPC(P, solver="quadprog", shortcuts=False, deadline=math.inf)
    m.step(X, 0.1)
    filters = list(warnings.filters)
    seen = []

    def broken(*args, **kwargs):
        seen.append(list(warnings.filters))
        raise TypeError("solve_qp() got an unexpected keyword argument")

    monkeypatch.setattr(mpc.solvers.generic.qpsolvers, "solve_qp", broken)
    u = m.step(X, 0.1)
    s = m.stats
    assert s.backend_errors == 1 and s.fallback_shifted == 1 and abs(u) <= m.u_max
    assert seen == [filters] and list(warnings.filters) == filters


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
                 "solver='daqp'", "deadline=5 ms (late steps counted)"):
        assert part in text
    assert "<table>" in m._repr_html_() and "du_max" in m._repr_html_()
    for _ in range(300):
        m.step(X, 0.1)
    stats = repr(m.stats)
    assert stats.startswith("MPCStats(steps=300, solved=") and "timing: late_steps=" in stats and len(stats) < 300
    assert "deadline=2 ms (enforced, real time)" in repr(MPC(P, realtime=True, deadline=2e-3))
    assert "<table>" in m.stats._repr_html_()
    assert m.stats.summary()["steps"] == 300 and "late_steps" not in m.stats.summary(timing=False)
