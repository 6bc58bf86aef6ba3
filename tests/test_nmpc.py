"""The nonlinear MPC against its definition: the linear MPC on a frictionless model, IPOPT on
the full nonlinear program, one iteration per sample against the converged plan, its limits,
its fallback ladder and its errors."""

import dataclasses
import math

import numpy as np
import pytest

from lfjc_opt import Parameters
from lfjc_opt.model.codegen import Evaluator, c_compiler, compiled
from lfjc_opt.model.eom import MODEL_PARAMETERS
from lfjc_opt.simulation.plant import Plant
from mpc import MPC, NMPC, ReferenceNLP, SampleModel, StepInputError, simulate_closed_loop
from mpc.errors import ModelError, WeightError
from mpc.solvers.base import TIME_LIMIT

pytestmark = pytest.mark.filterwarnings("ignore::mpc.PlausibilityWarning")

#: The handout's rig with Coulomb friction of 0.8 N / 1.0 N at v_coulomb 1 mm/s: the carts stick.
RIG = dataclasses.replace(Parameters.handout(), Fcoul1=0.8, Fcoul2=1.0, v_coulomb=1e-3)
LIMITS = {"du_max": 1.0, "x_max": 0.3, "deflection_max": 0.02}


class Clock:
    """A simulated clock (s): each reading advances it by `tick`, which a test may change."""

    def __init__(self, tick: float = 1e-6) -> None:
        self.now, self.tick = 0.0, tick

    def __call__(self) -> float:
        self.now += self.tick
        return self.now


def test_on_the_linear_model_the_nmpc_is_the_linear_mpc():
    """The exact ZOH map with the linear MPC's weights, limits and terminal cost: the same QP,
    so the same moves along a closed loop with target switches, rate and soft limits active."""
    rig = Parameters.handout()
    linear = NMPC(rig, N=20, sample_model=SampleModel.linear(rig, 0.01), **LIMITS)
    mpc = MPC(rig, N=20, **LIMITS)
    plant, x, gap = Plant(rig, 0.01), np.zeros(4), []
    for k in range(150):
        r = 0.1 if k < 60 else -0.05
        u = mpc.step(x, r)
        gap.append(abs(linear.step(x, r) - u))
        x = plant.step(x, u)
    assert max(gap) < 1e-8
    assert linear.stats.solved == 150 and np.max(np.abs(np.diff(mpc.plan))) <= 1.0 + 1e-9


@pytest.fixture(scope="module")
def reference():
    controller = NMPC(RIG, N=20, **LIMITS)
    return controller, ReferenceNLP(controller)


@pytest.mark.parametrize("x0, r", [
    (np.zeros(4), 0.05),                                    # from rest: rate limit active
    (np.array([0.048, 0.045, 0.0, 0.0]), 0.05),             # the load cart stuck 5 mm short
    (np.array([0.25, 0.24, 0.3, 0.2]), 0.29),               # fast, near the soft position limit
])
def test_rti_iterated_to_convergence_is_the_nonlinear_optimum(reference, x0, r):
    controller, nlp = reference
    controller.reset()
    U, X, iterations = controller.converge(x0, r)
    U_ref = nlp.solve(x0, r)
    assert np.max(np.abs(U - U_ref)) < 1e-6
    assert np.max(np.abs(X.reshape(-1) - nlp.solution[20:100].reshape(20, 4).reshape(-1))) < 1e-6
    assert np.all(np.abs(np.diff(np.r_[0.0, U])) <= 1.0 + 1e-9) and iterations > 1


def test_one_iteration_per_sample_stays_near_the_converged_plan():
    """Closed loop with one RTI iteration per sample; every 5th sample the nonlinear program
    from the same state and previous command, iterated to convergence: the first moves differ
    by at most 1e-3 V in the transient (measured 4e-5) and 1e-6 V once the carts have settled
    (after 1 s; measured 1.2e-7)."""
    rti, converged = NMPC(RIG, **LIMITS), NMPC(RIG, **LIMITS)
    plant, x, u_prev, gaps = Plant(RIG, 0.01), np.zeros(4), 0.0, []
    for k in range(200):
        if k % 5 == 0:
            U, _, _ = converged.converge(x, 0.05, u_prev=u_prev)
        u = rti.step(x, 0.05)
        if k % 5 == 0:
            gaps.append((k, abs(u - U[0])))
        x, u_prev = plant.step(x, u), u
    gaps = np.array(gaps)
    assert np.max(gaps[:, 1]) < 1e-3 and np.max(gaps[gaps[:, 0] >= 100, 1]) < 1e-6
    assert abs(x[1] - 0.05) < 2e-4                           # and it arrives


def test_more_iterations_per_sample_get_closer():
    """K = 3 iterations per sample against one: the first plan (from rest, a 0.1 m step) is
    nearer the converged one."""
    x, r = np.zeros(4), 0.1
    U, _, _ = NMPC(RIG, N=20, **LIMITS).converge(x, r)
    one, three = NMPC(RIG, N=20, **LIMITS), NMPC(RIG, N=20, iterations=3, **LIMITS)
    one.step(x, r), three.step(x, r)
    assert np.max(np.abs(three.plan - U)) < 0.1 * np.max(np.abs(one.plan - U))
    assert three.stats.iterations[-1] >= one.stats.iterations[-1]


def test_commands_keep_their_limits_and_late_steps_are_counted_or_fall_back():
    """Random states, targets and offsets: every command within its limits. A clock that reads
    a second later each time makes every step late: offline the moves are the same bit for
    bit and only counted late; in real-time mode every step applies the fallback."""
    rng = np.random.default_rng(4)
    states = rng.uniform(-1, 1, (30, 4)) * np.array([0.3, 0.3, 1.0, 1.0])
    targets, offsets = rng.uniform(-0.4, 0.4, 30), rng.uniform(-3, 3, 30)
    moves = {}
    for name, controller in (("plain", NMPC(RIG, N=20, u_max=5.0, **LIMITS)),
                             ("slow clock", NMPC(RIG, N=20, u_max=5.0, clock=Clock(1.0), **LIMITS)),
                             ("real time", NMPC(RIG, N=20, u_max=5.0, realtime=True, clock=Clock(1.0), **LIMITS))):
        prev, us = 0.0, []
        for x, r, d in zip(states, targets, offsets):
            us.append(controller.step(x, float(r), float(d)))
            assert math.isfinite(us[-1]) and abs(us[-1]) <= 5.0 and abs(us[-1] - prev) <= 1.0 + 1e-12
            prev = us[-1]
        moves[name] = (np.array(us), controller.stats)
    plain, slow, realtime = (moves[name][1] for name in ("plain", "slow clock", "real time"))
    assert np.array_equal(moves["slow clock"][0], moves["plain"][0])
    assert slow.summary(timing=False) == plain.summary(timing=False) and slow.fallbacks == 0
    assert np.array_equal(slow.status, plain.status) and slow.late_steps == 30
    assert realtime.late_steps == 30 and realtime.solved == 0
    assert realtime.fallback_shifted == 0 and realtime.fallback_lqr == 30     # never a plan to shift
    assert set(realtime.status.tolist()) == {TIME_LIMIT}


def test_realtime_mode_shifts_the_plan_of_a_step_solved_in_time():
    """Real time, one step on time, then every step late: the plan shifted by one step each
    sample (rate-limited), exactly; offline the same clock changes nothing."""
    trajectory = [np.array([0.01, 0.0, 0.0, 0.0]) * k for k in range(5)]
    clock = Clock()
    on_time = NMPC(RIG, N=20, realtime=True, deadline=1e-3, clock=clock, **LIMITS)
    u = on_time.step(trajectory[0], 0.05)
    plan = on_time.plan
    assert on_time.stats.solved == 1 and on_time.stats.late_steps == 0 and u == min(max(plan[0], -1.0), 1.0)
    clock.tick = 1.0                                         # then every step is late: the plan is shifted
    for k, x in enumerate(trajectory[1:], start=1):
        wanted = min(max(plan[k], u - 1.0), u + 1.0)
        u = on_time.step(x, 0.05)
        assert u == wanted, k
    s = on_time.stats
    assert (s.solved, s.fallback_shifted, s.fallback_lqr, s.late_steps) == (1, 4, 0, 4)


def test_the_rti_qp_gets_a_time_limit_in_realtime_mode_only():
    offline, online = NMPC(RIG, N=20, **LIMITS), NMPC(RIG, N=20, realtime=True, deadline=2e-3, **LIMITS)
    assert offline.qp._model.settings["time_limit"] == 0.0      # noqa: SLF001  (0: none)
    assert online.qp._model.settings["time_limit"] == 2e-3      # noqa: SLF001
    assert "late steps counted" in repr(offline) and "enforced, real time" in repr(online)


def test_trajectory_targets_and_the_target_limit():
    controller = NMPC(RIG, N=20, x_max=0.3, deflection_max=0.02)
    assert controller.r_max == pytest.approx(0.299)
    held = controller.step(np.zeros(4), 0.002)
    controller.reset()
    assert controller.step(np.zeros(4), [0.002]) == pytest.approx(held, abs=1e-12)
    controller.reset()
    ramp = controller.step(np.zeros(4), np.linspace(0.0, 0.002, 21))
    assert 0.0 < ramp < held < controller.u_max


def test_parameters_are_checked_and_their_friction_clipped():
    controller = NMPC(RIG, N=20, **LIMITS)
    names = controller.sample_model.names
    p = controller.parameters
    p[names.index("Fcoul2")] = 50.0
    controller.set_parameters(p)
    assert controller.parameters[names.index("Fcoul2")] == pytest.approx(1.6)     # COULOMB_MARGIN x 1.0 N
    with pytest.raises(StepInputError, match=f"{len(MODEL_PARAMETERS)} finite numbers"):
        controller.set_parameters(p[:-1])
    with pytest.raises(StepInputError, match="finite"):
        controller.set_parameters(np.full(9, np.nan))


@pytest.mark.parametrize("kwargs, error, match", [
    ({"N": 0}, WeightError, "N"), ({"N": 201}, WeightError, "N"), ({"iterations": 0}, WeightError, "iterations"),
    ({"du_max": -1.0}, WeightError, "du_max"), ({"deadline": 0.0}, WeightError, "deadline"),
    ({"deadline": "0.001"}, WeightError, "deadline"), ({"realtime": "yes"}, WeightError, "realtime must be True"),
    ({"clock": 1.0}, WeightError, "clock must be a callable"), ({"iter_limit": 0}, WeightError, "iter_limit"),
    ({"iter_limit": 2.5}, WeightError, "iter_limit"),
    ({"Ts": 0.02}, WeightError, "sample_model.Ts"),
])
def test_bad_settings_are_named(kwargs, error, match):
    kwargs = dict(kwargs)
    if "Ts" in kwargs:
        kwargs["sample_model"] = SampleModel.of_rig(RIG, 0.01)
    with pytest.raises(error, match=match):
        NMPC(RIG, **kwargs)


def test_a_model_without_a_rig_is_refused():
    from lfjc_opt import state_space
    with pytest.raises(ModelError, match="Parameters"):
        NMPC(state_space(RIG))
    with pytest.raises(ModelError, match="p and names"):
        SampleModel.of_rig(RIG, 0.01, p=[1.0])


def test_step_rejects_bad_input():
    controller = NMPC(RIG, N=20, **LIMITS)
    for x, r, d in [(np.full(4, np.nan), 0.0, 0.0), (np.zeros(3), 0.0, 0.0), (np.zeros(4), np.inf, 0.0),
                    (np.zeros(4), 0.0, np.nan), (np.zeros(4), np.zeros(22), 0.0)]:
        with pytest.raises(StepInputError):
            controller.step(x, r, d)
    assert controller.stats.steps == 0


def test_it_runs_in_the_unchanged_closed_loop():
    """simulate_closed_loop takes it as it takes the MPC (its default Kalman filter included)."""
    run = simulate_closed_loop(NMPC(RIG, N=20, **LIMITS), RIG, np.zeros(4), 0.05, 1.5)
    assert np.all(np.abs(run.u) <= RIG.v_max) and abs(run.x[-1, 1] - 0.05) < 3e-3


@pytest.mark.skipif(c_compiler() is None, reason="no C compiler on this machine")
def test_the_compiled_preparation_equals_the_interpreted_one(tmp_path, monkeypatch):
    monkeypatch.setenv("LFJC_OPT_CACHE", str(tmp_path))
    sm = SampleModel.of_rig(RIG, 0.01)
    fun = sm.step.map(3)
    fast = compiled(fun, True)
    assert list(tmp_path.glob("casadi/*.so")) and not list(tmp_path.glob("casadi/.build-*"))
    rng = np.random.default_rng(0)
    X, U = rng.normal(size=(4, 3)) * 0.01, rng.normal(size=(1, 3))
    P = np.repeat(sm.pe[:, None], 3, axis=1)
    assert np.array_equal(np.array(fast(X, U, P)), np.array(fun(X, U, P)))
    a, b = NMPC(RIG, N=20, compile=False, **LIMITS), NMPC(RIG, N=20, **LIMITS)
    assert not a.compiled and b.compiled
    for x in (np.zeros(4), np.array([0.01, 0.0, 0.1, 0.0])):
        assert a.step(x, 0.05) == pytest.approx(b.step(x, 0.05), abs=1e-12)


def test_without_a_compiler_it_runs_interpreted(monkeypatch):
    import mpc
    monkeypatch.setenv("CC", "no-such-compiler-here")
    sm = SampleModel.of_rig(RIG, 0.01)
    with pytest.warns(mpc.CompilationWarning, match="no C compiler"):
        fun = compiled(sm.F)
    assert fun is sm.F
    ev = Evaluator(fun)
    ev.inputs[0][:, 0] = [0.0, 0.0, 0.01, 0.0]
    ev.inputs[2][:, 0] = sm.pe
    ev()
    assert ev.outputs[0][0, 0] > 0.0
