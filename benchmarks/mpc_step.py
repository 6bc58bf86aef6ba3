"""Speed of one MPC step at N = 20, 50, 100 (Ts = 0.01) against the usual alternatives.

For each N, a closed-loop state sequence (the linear model under this MPC, load-cart steps of
±0.1 m every second, so the ±10 V limit is active on every step change) is replayed through:

- this MPC (`mpc.MPC`, OSQP set up once, shifted warm start), as shipped: steps whose
  optimum is cheap to certify exactly (`mpc.activeset`: unconstrained minimiser feasible, or a
  guessed active set that meets the KKT conditions) skip the solver,
- the same with ``shortcuts=False``: every step solved by OSQP,
- the same MPC with ``solver="daqp"`` (qpsolvers backend, dense active set),
- ``qpsolvers.solve_qp(..., solver="osqp")`` on the same QP, rebuilt each step (what most
  users write),
- raw OSQP on the sparse QP (states kept as variables, dynamics as equality rows), set up
  once and warm-started, with this MPC's tolerances: the formulation `mpc` did not choose,
- CVXPY with a parameter for x0, when installed.

Then, at N = 50, the options that make the QP harder, each on its own closed loop (the linear
model, from rest; SOFT_STEPS steps): a binding rate limit (0.5 V per sample, ±0.1 m steps), an
active 30 mm deflection limit (±0.1 m steps) and a binding ±0.3 m position limit (5 V, target
0.35 m beyond it), for this MPC, OSQP only, and qpsolvers' OSQP rebuilt each step, against
quadprog on the same QP (slacks included).

It prints the median and p99 of the whole step (update + solve + return) in µs of wall time,
the p99 of the thread's CPU time (the wall p99 includes the scheduler's preemptions when the
machine is busy), the ratio of
each median to this MPC's (``x``), and the largest first-move error of each against the exact
optimum (quadprog, same QP).
Run: ``python benchmarks/mpc_step.py`` (< 1 min).
"""

from __future__ import annotations

import dataclasses
import time
import warnings

import numpy as np
import osqp
import qpsolvers
from scipy import sparse

from lfjc_opt import Parameters
from mpc import MPC

STEPS = 400
SOFT_STEPS = 60
Ts = 0.01


def reference(k: int) -> float:
    """±0.1 m, switching every second."""
    return 0.1 if (k // 100) % 2 == 0 else -0.1


def trajectory(m: MPC, rng: np.random.Generator) -> np.ndarray:
    """States (STEPS, 4) of a closed loop on the linear model, with small process noise."""
    x, xs = np.zeros(4), np.empty((STEPS, 4))
    for k in range(STEPS):
        xs[k] = x
        u = m.step(x, reference(k))
        x = m.Ad @ x + m.Bd[:, 0] * u + rng.normal(0, 1e-4, 4) * [0.01, 0.01, 1, 1]
    return xs


def box_qp(m: MPC, x: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """P, q, lb, ub of the default problem (inputs as variables, box rows only) at (x, r)."""
    qp = m.qp
    p = qp.parameters(x, r)
    return qp.P, qp.Qp @ p, qp.l0 + qp.Lp @ p, qp.u0 + qp.Up @ p


def exact(m: MPC, x: np.ndarray, r: float) -> float:
    """The exact first move: quadprog (active set, dual) on the same QP."""
    P, q, lb, ub = box_qp(m, x, r)
    return float(qpsolvers.solve_qp(P, q, lb=lb, ub=ub, solver="quadprog")[0])


def sparse_osqp(m: MPC):
    """Step function of raw OSQP on the sparse QP of the same problem, set up once.

    Variables ``[x_0 … x_N, u_0 … u_{N-1}]``; rows: ``x_0 = x``, ``x_{k+1} - Ad x_k - Bd u_k = 0``,
    ``|u_k| <= u_max``. Per step: update ``l = u`` of the x_0 rows and the reference's q.
    """
    N, nx = m.N, 4
    nX = nx * (N + 1)
    Qbar = sparse.block_diag([sparse.kron(sparse.eye(N), m.Q), m.lqr.P, m.R * sparse.eye(N)])
    Ax = sparse.kron(sparse.eye(N + 1), -sparse.eye(nx)) + sparse.kron(sparse.eye(N + 1, k=-1), m.Ad)
    Bu = sparse.kron(sparse.vstack([sparse.csc_matrix((1, N)), sparse.eye(N)]), m.Bd)
    A = sparse.vstack([sparse.hstack([Ax, Bu]), sparse.hstack([sparse.csc_matrix((N, nX)), sparse.eye(N)])], format="csc")
    l = np.concatenate([np.zeros(nX), np.full(N, -m.u_max)])     # x_0 rows: -x_0 = -x
    u = np.concatenate([np.zeros(nX), np.full(N, m.u_max)])
    xref_unit = np.concatenate([np.tile([1.0, 1.0, 0.0, 0.0], N + 1), np.zeros(N)])
    q_unit = -2.0 * (Qbar @ xref_unit)
    solver = osqp.OSQP()
    solver.setup(sparse.triu(2.0 * Qbar, format="csc"), np.zeros(nX + N), A, l, u, verbose=False,
                 eps_abs=1e-7, eps_rel=1e-7, polishing=False, warm_starting=True, check_termination=5,
                 max_iter=4000)

    def step(x: np.ndarray, r: float) -> float:
        l[:nx] = u[:nx] = -x
        solver.update(q=q_unit * r, l=l, u=u)
        res = solver.solve(raise_error=False)
        u0 = res.x[nX] if res.info.status_val == 1 else 0.0
        return float(np.clip(u0, -m.u_max, m.u_max))

    return step


def time_controller(step, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wall time (s), thread CPU time (s) and the command (V) of each step."""
    times, cpu, us = np.empty(len(xs)), np.empty(len(xs)), np.empty(len(xs))
    for k, x in enumerate(xs):
        t0, c0 = time.perf_counter(), time.thread_time()
        us[k] = step(x, reference(k))
        cpu[k] = time.thread_time() - c0
        times[k] = time.perf_counter() - t0
    return times, cpu, us


def full_qp(m: MPC, x: np.ndarray, r: float, u_prev: float):
    """P, q, G, h of the whole QP of `m` (slacks included) at (x, r, u_prev): ``G z <= h``."""
    qp = m.qp
    p = qp.parameters(x, r, u_prev)
    lo, hi = qp.l0 + qp.Lp @ p, qp.u0 + qp.Up @ p
    up, low = np.isfinite(hi), np.isfinite(lo)
    return p, qp.P, qp.Qp @ p + qp.q0, np.vstack([qp.A[up], -qp.A[low]]), np.concatenate([hi[up], -lo[low]])


def limits_cases(params: Parameters) -> None:
    """The rate, deflection and position-limit rows at N = 50 (see the module docstring)."""
    step_ref = lambda k: reference(k * 4)                      # noqa: E731  ±0.1 m every 0.25 s
    rig5 = dataclasses.replace(params, v_max=5.0)
    cases = [("rate limit 0.5 V/sample", params, {"du_max": 0.5}, step_ref),
             ("deflection limit 30 mm", params, {"deflection_max": 0.03}, step_ref),
             ("position limit 0.3 m, 5 V", rig5, {"x_max": 0.3}, lambda k: 0.35)]
    print(f"\nN = 50, limits ({SOFT_STEPS} steps each; times in µs, median / p99)")
    for title, rig, options, ref in cases:
        m = MPC(rig, Ts=Ts, **options)
        x, xs, u_prev = np.zeros(4), [], []
        for k in range(SOFT_STEPS):
            xs.append(x)
            u_prev.append(m._u_prev)                                          # noqa: SLF001
            x = m.Ad @ x + m.Bd[:, 0] * m.step(x, ref(k))
        exact = []
        held = lambda k: float(np.clip(ref(k), -m.r_max, m.r_max))    # noqa: E731  the target m tracks
        for k, x in enumerate(xs):
            p, P, q, G, h = full_qp(m, x, held(k), u_prev[k])
            z = qpsolvers.solve_qp(P, q, G, h, solver="quadprog")
            exact.append(float(np.clip(m.qp.out_z[0] @ z + m.qp.out_p[0] @ p, -m.u_max, m.u_max)))

        def rebuilt(k: int, x: np.ndarray) -> float:
            p, P, q, G, h = full_qp(m, x, held(k), u_prev[k])
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                z = qpsolvers.solve_qp(P, q, G, h, solver="osqp", eps_abs=1e-7, eps_rel=1e-7)
            u = m.qp.out_z[0] @ z + m.qp.out_p[0] @ p if z is not None else 0.0
            return float(np.clip(u, -m.u_max, m.u_max))

        print(f"  {title}")
        for name, shortcuts in (("this MPC (osqp)", True), ("this MPC, OSQP only", False), ("rebuilt", None)):
            if shortcuts is None:
                name, step = "qpsolvers osqp rebuilt", rebuilt
            else:
                ctrl = MPC(rig, Ts=Ts, shortcuts=shortcuts, **options)
                step = lambda k, x, c=ctrl: c.step(x, ref(k))                   # noqa: E731
            times, cpu, us = np.empty(len(xs)), np.empty(len(xs)), np.empty(len(xs))
            for k, x in enumerate(xs):
                t0, c0 = time.perf_counter(), time.thread_time()
                us[k] = step(k, x)
                cpu[k] = time.thread_time() - c0
                times[k] = time.perf_counter() - t0
            extra = "" if shortcuts is None else f"  fallbacks {ctrl.stats.fallbacks}"
            print(f"    {name:24s} {1e6 * np.median(times):9.1f} / {1e6 * np.percentile(times, 99):9.1f}"
                  f"  (cpu {1e6 * np.median(cpu):8.1f} / {1e6 * np.percentile(cpu, 99):8.1f})"
                  f"   err {np.max(np.abs(us - exact)):.1e}{extra}")


def cvxpy_step(m: MPC):
    """Step function of CVXPY (what a careful CVXPY user writes): the sparse problem with
    Parameters for x0 and r, compiled once (DPP), solved by OSQP at the same tolerances."""
    import cvxpy as cp  # noqa: PLC0415  (optional)

    N = m.N
    x = cp.Variable((4, N + 1))
    u = cp.Variable(N)
    x0, r = cp.Parameter(4), cp.Parameter()
    unit = np.array([1.0, 1.0, 0.0, 0.0])
    Qh, Ph = np.linalg.cholesky(m.Q + 1e-12 * np.eye(4)), np.linalg.cholesky(m.lqr.P)
    offset = cp.reshape(unit, (4, 1), order="C") @ cp.reshape(r, (1, 1), order="C")
    cost = cp.sum_squares(Qh.T @ (x[:, :N] - offset @ np.ones((1, N)))) \
        + m.R * cp.sum_squares(u) + cp.sum_squares(Ph.T @ (x[:, N] - unit * r))
    cons = [x[:, 0] == x0, x[:, 1:] == m.Ad @ x[:, :-1] + m.Bd @ cp.reshape(u, (1, N), order="C"), cp.abs(u) <= m.u_max]
    problem = cp.Problem(cp.Minimize(cost), cons)
    if not problem.is_dpp():
        raise RuntimeError("the CVXPY baseline must be DPP (compiled once)")

    def step(xv: np.ndarray, rv: float) -> float:
        x0.value, r.value = xv, rv
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                problem.solve(solver=cp.OSQP, warm_start=True, eps_abs=1e-7, eps_rel=1e-7, max_iter=4000)
        except cp.error.SolverError:
            return 0.0
        solved = problem.status in ("optimal", "optimal_inaccurate")  # what a CVXPY user would accept
        return float(np.clip(u.value[0], -m.u_max, m.u_max)) if solved else 0.0

    return step


def main() -> None:
    params = Parameters.handout()
    rng = np.random.default_rng(0)
    try:
        import cvxpy  # noqa: F401
        have_cvxpy = True
    except ImportError:
        have_cvxpy = False
    print(f"Ts = {Ts} s, {STEPS} steps per case; times in µs (median / p99); "
          "err = max |u_0 - exact| (V)")
    for N in (20, 50, 100):
        xs = trajectory(MPC(params, Ts=Ts, N=N), rng)
        ref_mpc = MPC(params, Ts=Ts, N=N)
        u_exact = np.array([exact(ref_mpc, x, reference(k)) for k, x in enumerate(xs)])
        rows = {}
        ours = MPC(params, Ts=Ts, N=N)
        rows["this MPC (osqp)"] = time_controller(ours.step, xs)
        shortcut = float(np.mean(ours.stats.iterations == 0))
        pure = MPC(params, Ts=Ts, N=N, shortcuts=False)
        rows["this MPC, OSQP only"] = time_controller(pure.step, xs)
        osqp_iters = pure.stats.iterations
        rows["this MPC (daqp)"] = time_controller(MPC(params, Ts=Ts, N=N, solver="daqp").step, xs)
        def rebuilt(x: np.ndarray, r: float) -> float:
            P, q, lb, ub = box_qp(ref_mpc, x, r)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                z = qpsolvers.solve_qp(P, q, lb=lb, ub=ub, solver="osqp", eps_abs=1e-7, eps_rel=1e-7)
            return float(np.clip(z[0], -10, 10))

        rows["qpsolvers osqp rebuilt"] = time_controller(rebuilt, xs)
        rows["raw OSQP sparse, once"] = time_controller(sparse_osqp(ref_mpc), xs)
        if have_cvxpy:
            rows["CVXPY + OSQP, params"] = time_controller(cvxpy_step(ref_mpc), xs)
        print(f"\nN = {N}: {100 * shortcut:.0f} % of steps certified exact without the solver; OSQP only: "
              f"iterations median {np.median(osqp_iters):.0f}, max {osqp_iters.max()}")
        base = np.median(rows["this MPC (osqp)"][0])
        for name, (times, cpu, us) in rows.items():
            med, p99, cpu99 = 1e6 * np.median(times), 1e6 * np.percentile(times, 99), 1e6 * np.percentile(cpu, 99)
            err = np.max(np.abs(us - u_exact))
            print(f"  {name:24s} {med:9.1f} / {p99:9.1f}  (cpu p99 {cpu99:8.1f})   x{np.median(times) / base:7.1f}"
                  f"   err {err:.1e}")
        if N == 50:
            rebuilt_ratio = np.median(rows["qpsolvers osqp rebuilt"][0]) / base
            print(f"  targets at N = 50: median {1e6 * base:.1f} µs < 80 µs: {'yes' if base < 80e-6 else 'NO'}; "
                  f"{rebuilt_ratio:.0f}x faster than rebuilt qpsolvers (>= 10x: {'yes' if rebuilt_ratio >= 10 else 'NO'})")
            if have_cvxpy:
                cvx_ratio = np.median(rows["CVXPY + OSQP, params"][0]) / base
                print(f"  {cvx_ratio:.0f}x faster than CVXPY (>= 50x: {'yes' if cvx_ratio >= 50 else 'NO'})")
        if not have_cvxpy:
            print("  CVXPY                    skipped (not installed)")
    limits_cases(params)


if __name__ == "__main__":
    main()
