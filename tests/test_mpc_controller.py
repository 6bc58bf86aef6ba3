"""The MPC against its definition: LQR equivalence, the exact QP optimum, backends, fallbacks."""

import dataclasses
import functools
import math

import numpy as np
import pytest
import qpsolvers

import mpc
from lfjc_opt import Parameters, state_space
from mpc import LQRController, available_solvers, lqr

#: These tests compare answers, so they run without a deadline: the load of a shared test
#: machine must not decide which answer a step gives (tests/test_mpc_realtime.py checks it).
MPC = functools.partial(mpc.MPC, deadline=math.inf)
pytestmark = pytest.mark.filterwarnings("ignore::mpc.PlausibilityWarning")

P = Parameters.handout()
RNG_STATES = np.random.default_rng(1).uniform(-1, 1, (12, 4)) * np.array([0.2, 0.2, 1.5, 1.5])


def exact_first_move(m: mpc.MPC, x: np.ndarray, r: float) -> float:
    """quadprog on the same condensed QP (no slacks, all rows two-sided): the exact optimum."""
    qp = m.qp
    p = qp.parameters(x, r)
    G = np.vstack([qp.A, -qp.A])
    h = np.concatenate([qp.u0 + qp.Up @ p, -(qp.l0 + qp.Lp @ p)])
    z = qpsolvers.solve_qp(qp.P, qp.Qp @ p, G, h, solver="quadprog")
    return float(qp.out_z[0] @ z + qp.out_p[0] @ p)


@pytest.mark.parametrize("prestabilise", [False, True])
@pytest.mark.parametrize("shortcuts, tol", [(True, 1e-6), (False, 1e-4)])
def test_unconstrained_first_move_is_the_dare_lqr(prestabilise, shortcuts, tol):
    """Default: exact (the unconstrained minimiser is checked feasible); OSQP alone (eps 1e-7,
    relative to |q| ~ 1e3 here) is within 1e-4 V."""
    m = MPC(P, u_max=1e4, prestabilise=prestabilise, shortcuts=shortcuts)
    K = lqr(P, 0.01).K
    for x in RNG_STATES:
        u = m.step(x, 0.05)
        assert u == pytest.approx(float(-K[0] @ (x - [0.05, 0.05, 0, 0])), abs=tol)


@pytest.mark.parametrize("N", [1, 5, 50])
def test_lqr_equivalence_any_horizon(N):
    """Unconstrained, so the exact shortcut answers; the OSQP path is checked just below."""
    m = MPC(P, N=N, u_max=1e4)
    x = RNG_STATES[0]
    assert m.step(x, 0.0) == pytest.approx(float(-m.lqr.K[0] @ x), abs=1e-6)


def test_prestabilised_cost_is_identity_and_formulations_agree():
    a, b = MPC(P), MPC(P, prestabilise=True)
    h = np.diag(b.qp.P)
    assert np.allclose(b.qp.P, np.diag(h), atol=1e-9 * h.max()) and np.ptp(h) < 1e-9 * h.max()
    for x in RNG_STATES[:6]:
        assert a.step(x, 0.1) == pytest.approx(b.step(x, 0.1), abs=1e-3)


@pytest.mark.parametrize("prestabilise", [False, True])
@pytest.mark.parametrize("shortcuts", [False, True])
def test_first_move_matches_exact_optimum_with_active_limits(prestabilise, shortcuts):
    m = MPC(P, prestabilise=prestabilise, shortcuts=shortcuts)
    errors = [abs(m.step(x, 0.1) - exact_first_move(m, x, 0.1)) for x in RNG_STATES]
    assert max(errors) < 1e-8
    assert any(abs(m.step(x, 0.1)) >= m.u_max - 1e-9 for x in RNG_STATES)     # the limit is active


@pytest.mark.parametrize("solver", [s for s in available_solvers() if s != "osqp"])
def test_backends_agree_with_osqp(solver):
    osqp_mpc, other = MPC(P, N=30, shortcuts=False, solver="osqp"), MPC(P, N=30, solver=solver, shortcuts=False)
    for x in RNG_STATES[:6]:
        assert other.step(x, 0.1) == pytest.approx(osqp_mpc.step(x, 0.1), abs=1e-3)
    assert other.stats.fallbacks == 0


def test_model_kinds_give_the_same_controller():
    class FitLike:
        def to_parameters(self):
            return P

    x = RNG_STATES[2]
    ref = MPC(P).step(x, 0.1)
    assert MPC(state_space(P)).step(x, 0.1) == pytest.approx(ref, abs=1e-9)
    assert MPC(FitLike()).step(x, 0.1) == pytest.approx(ref, abs=1e-9)


def test_forced_osqp_failure_uses_shifted_plan_then_lqr():
    """OSQP stopped after one iteration, its active set not certified: every solve fails."""
    from mpc.solvers.osqp import OSQPBackend

    failing = {"max_iter": 1, "check_termination": 1, "eps_abs": 1e-12, "eps_rel": 1e-12}
    m = MPC(P, N=5, shortcuts=False, solver="osqp")
    m._backend = OSQPBackend(m.qp, failing, certify=False)              # noqa: SLF001
    x = np.array([0.0, 0.0, 0.0, 0.0])
    us = [m.step(x, 0.1) for _ in range(8)]
    s = m.stats
    assert s.solved == 0 and s.fallback_lqr == 8 and s.fallback_shifted == 0
    assert all(np.isfinite(us)) and all(abs(u) <= m.u_max for u in us)
    assert set(s.status.tolist()) == {7}                                  # max iterations

    good = MPC(P, N=5, shortcuts=False, solver="osqp")
    good.step(x, 0.1)
    plan = good.plan
    good._backend = OSQPBackend(good.qp, failing, certify=False)        # noqa: SLF001
    after = [good.step(x + 1e-3, 0.1) for _ in range(5)]
    assert good.stats.fallback_shifted == 4 and good.stats.fallback_lqr == 1
    assert after[:4] == pytest.approx(np.clip(plan[1:], -good.u_max, good.u_max).tolist())


def test_lqr_fallback_matches_clipped_lqr():
    m = MPC(P, shortcuts=False, solver="osqp", solver_options={"max_iter": 1, "check_termination": 1, "eps_abs": 1e-12, "eps_rel": 1e-12})
    c = LQRController(P)
    for x in RNG_STATES[:4]:
        assert m.step(x, 0.1) == pytest.approx(c.step(x, 0.1), abs=1e-12)


def test_rate_limit_holds():
    m = MPC(P, du_max=0.5)
    x, prev = np.zeros(4), 0.0
    for _ in range(40):
        u = m.step(x, 0.1)
        assert abs(u - prev) <= 0.5 + 1e-9
        prev = u
        x = m.Ad @ x + m.Bd[:, 0] * u
    assert m.stats.fallbacks == 0


def test_reference_trajectory_constant_equals_scalar_and_preview_acts_early():
    m = MPC(P)
    x = np.zeros(4)
    assert m.step(x, np.full(51, 0.1)) == pytest.approx(MPC(P).step(x, 0.1), abs=1e-6)
    preview = MPC(P, u_max=1e4).step(x, np.r_[np.zeros(10), np.full(41, 0.1)])
    assert 0.0 < preview < MPC(P, u_max=1e4).step(x, 0.1)
    assert MPC(P).step(x, [0.1]) == pytest.approx(MPC(P).step(x, 0.1), abs=1e-6)


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_soft_limits_are_exact_when_satisfiable(solver):
    """A deflection limit the hard problem can meet: the soft QP's optimum meets it exactly."""
    soft = MPC(P, N=30, deflection_max=0.03, solver=solver)
    x = np.zeros(4)
    peak = 0.0
    for _ in range(60):
        x = soft.Ad @ x + soft.Bd[:, 0] * soft.step(x, 0.1)
        peak = max(peak, abs(x[0] - x[1]))
    free = MPC(P, N=30, solver="daqp")
    x, free_peak = np.zeros(4), 0.0
    for _ in range(60):
        x = free.Ad @ x + free.Bd[:, 0] * free.step(x, 0.1)
        free_peak = max(free_peak, abs(x[0] - x[1]))
    assert free_peak > 0.035 and peak <= 0.03 + 1e-5
    assert soft.stats.fallbacks == 0


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_soft_limits_keep_qp_feasible_when_violated(solver):
    m = MPC(P, N=20, x_max=0.3, solver=solver)
    u = m.step([0.5, 0.5, 0.0, 0.0], 0.0)          # already outside: the slacks absorb it
    assert np.isfinite(u) and m.stats.fallbacks == 0


def test_stats_ring_buffer():
    m = MPC(P, N=10, stats_capacity=5)
    for k in range(8):
        m.step(RNG_STATES[k], 0.0)
    s = m.stats
    assert s.steps == 8 and s.solved == 8 and s.solve_time.shape == (5,)
    assert np.all(s.step_time > 0) and np.all(s.iterations >= 0) and np.all(s.status == 1)


def test_changed_parameters_change_the_controller():
    x = RNG_STATES[3]
    soft_spring = MPC(dataclasses.replace(P, Ks=80.0), u_max=1e4).step(x, 0.0)
    assert soft_spring != pytest.approx(MPC(P, u_max=1e4).step(x, 0.0), abs=1e-3)


def exact_qp(m: mpc.MPC, p: np.ndarray) -> np.ndarray:
    """quadprog on the whole QP of `m` (slacks included) at the parameters `p`: the exact z."""
    qp = m.qp
    lo, hi = qp.l0 + qp.Lp @ p, qp.u0 + qp.Up @ p
    up, low = np.isfinite(hi), np.isfinite(lo)
    G = np.vstack([qp.A[up], -qp.A[low]])
    return qpsolvers.solve_qp(qp.P, qp.Qp @ p + qp.q0, G, np.concatenate([hi[up], -lo[low]]), solver="quadprog")


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_closed_loop_transient_is_exact(solver):
    m = MPC(P, solver=solver)
    x, errors = np.zeros(4), []
    for _ in range(40):
        u = m.step(x, 0.1)
        errors.append(abs(u - exact_first_move(m, x, 0.1)))
        x = m.Ad @ x + m.Bd[:, 0] * u
    s = m.stats
    assert max(errors) < 1e-8 and s.fallbacks == 0
    assert np.sum(s.iterations == 0) > 0 and np.sum(s.iterations > 0) > 0   # shortcut and solver both used


def test_inactive_soft_limits_change_nothing():
    plain, soft = MPC(P), MPC(P, x_max=0.3, deflection_max=0.2)
    x = np.zeros(4)
    for _ in range(40):
        u = soft.step(x, 0.1)
        assert u == pytest.approx(plain.step(x, 0.1), abs=1e-9)
        x = soft.Ad @ x + soft.Bd[:, 0] * u
    assert soft.stats.solved == 40 and soft.stats.fallbacks == 0


def test_shortcuts_off_gives_the_same_moves():
    fast, slow = MPC(P, N=20), MPC(P, N=20, shortcuts=False)
    x = np.zeros(4)
    for _ in range(30):
        u = fast.step(x, 0.1)
        assert u == pytest.approx(slow.step(x, 0.1), abs=1e-3)
        x = fast.Ad @ x + fast.Bd[:, 0] * u
    assert np.all(slow.stats.iterations > 0)


def test_osqp_public_api_path_gives_the_same_moves():
    """Without OSQP's private compiled solver (another OSQP version), the public API is used."""
    from mpc.solvers.osqp import OSQPBackend

    fast = MPC(P, N=20, shortcuts=False, deflection_max=0.03, solver="osqp")
    public = MPC(P, N=20, shortcuts=False, deflection_max=0.03, solver="osqp")
    public._backend = OSQPBackend(public.qp, private=False)          # noqa: SLF001
    assert public._backend._solver is None                           # noqa: SLF001
    x = np.zeros(4)
    for _ in range(15):
        u = fast.step(x, 0.1)
        assert public.step(x, 0.1) == pytest.approx(u, abs=1e-4)
        x = fast.Ad @ x + fast.Bd[:, 0] * u
    assert public.stats.fallbacks == 0 and np.all(public.stats.iterations > 0)


def closed_loop_against_exact(m: mpc.MPC, r: float, steps: int, check_every: int, r_qp: float | None = None) -> list[float]:
    """Run `m` on its own linear model from rest towards `r`; the first-move error against
    quadprog on the same QP (for the target `r_qp`, `r` when None) at every `check_every`-th step."""
    x, errors = np.zeros(4), []
    r_qp = r if r_qp is None else r_qp
    for k in range(steps):
        u_prev = m._u_prev                                               # noqa: SLF001
        u = m.step(x, r)
        assert abs(u) <= m.u_max and abs(u - u_prev) <= (m.limits.du_max or np.inf) + 1e-9
        if k % check_every == 0:
            p = m.qp.parameters(x, r_qp, u_prev)
            z = exact_qp(m, p)
            exact = float(np.clip(m.qp.out_z[0] @ z + m.qp.out_p[0] @ p, -m.u_max, m.u_max))
            errors.append(abs(u - exact))
        x = m.Ad @ x + m.Bd[:, 0] * u
    return errors


@pytest.mark.parametrize("solver, tol", [("daqp", 1e-8), ("osqp", 1e-6)])
def test_binding_rate_limit_is_exact(solver, tol):
    m = MPC(P, du_max=0.5, solver=solver)
    errors = closed_loop_against_exact(m, 0.1, 120, 6)
    assert max(errors) < tol and m.stats.fallbacks == 0


@pytest.mark.parametrize("solver, target, tol", [("daqp", 0.35, 1e-8), ("daqp", 0.3, 1e-8), ("osqp", 0.35, 1e-6)])
def test_binding_soft_position_limit_is_exact(solver, target, tol):
    """A target on or beyond the ±0.3 m soft limit at 5 V: the MPC solves the QP for the target
    held REFERENCE_MARGIN inside the limit, exactly, and both carts stop there."""
    from mpc.control.weights import REFERENCE_MARGIN
    rig = dataclasses.replace(P, v_max=5.0)
    m = MPC(rig, N=30, x_max=0.3, solver=solver)
    assert m.r_max == 0.3 - REFERENCE_MARGIN and MPC(rig).r_max == np.inf
    errors = closed_loop_against_exact(m, target, 150, 10, r_qp=m.r_max)
    s = m.stats
    assert max(errors) < tol and s.fallbacks == 0
    assert m.plan is not None


def test_daqp_takes_soft_limits_as_its_own_soft_rows():
    """Each slack and its two rows become one soft row of DAQP: N variables, not N + 2N."""
    from mpc.solvers.daqp import DAQPForm

    m = MPC(P, N=20, du_max=1.0, x_max=0.3)
    form = DAQPForm(m.qp)
    assert m.qp.n == 60 and form.H.shape == (20, 20)
    assert form.n_bounds == 20 and form.A.shape == (20 + 40, 20)         # rate rows, then soft rows
    assert (form.sense[-40:] == 8).all() and np.allclose(form.w[-40:], m.soft_weight)


def test_soft_row_pairs_that_differ_in_the_last_bits_are_pairs():
    """The two rows of a soft limit come out of one matrix product 1e-20 apart at some
    horizons (here N = 37, prestabilised): DAQP takes them as one soft row, and the move is
    the optimum; rows that really differ are refused."""
    from mpc_reference import reference_move

    from mpc.errors import SolverChoiceError
    from mpc.solvers.daqp import DAQPForm

    m = MPC(P, N=37, x_max=0.3, deflection_max=0.03, du_max=1.0, prestabilise=True)
    x = np.array([0.2, 0.25, 0.5, -0.3])
    assert m.step(x, 0.1) == pytest.approx(reference_move(m, x, 0.1), abs=1e-7)
    qp = m.qp
    A = qp.A.copy()
    soft = np.flatnonzero(np.any(A[:, qp.n - qp.n_slack:] < 0, axis=1))[0]       # an upper row a'c - s <= u
    A[soft, 0] *= 1.0 + 1e-6
    with pytest.raises(SolverChoiceError, match="soft rows do not come in pairs"):
        DAQPForm(dataclasses.replace(qp, A=A))
