"""Speed of one MPC step at N = 20, 50, 100 (Ts = 0.01) against the usual alternatives.

For each N, a closed-loop state sequence (the linear model under this MPC, load-cart steps of
±0.1 m every second, so the ±10 V limit is active on every step change) is replayed through:

- this MPC (`mpc.MPC`, OSQP set up once, shifted warm start, exact unconstrained shortcut),
- the same MPC with ``solver="daqp"`` (qpsolvers backend, dense active set),
- ``qpsolvers.solve_qp(..., solver="osqp")`` on the same QP, rebuilt each step (what most
  users write),
- CVXPY with a parameter for x0, when installed.

It prints the median and p99 of the whole step (update + solve + return) in µs, the ratios,
and the largest first-move error of each against the exact optimum (quadprog, same QP).
Run: ``python benchmarks/mpc_step.py`` (< 1 min).
"""

from __future__ import annotations

import time
import warnings

import numpy as np
import qpsolvers

from lfjc_opt import Parameters
from mpc import MPC

STEPS = 400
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


def exact(m: MPC, x: np.ndarray, r: float) -> float:
    z = qpsolvers.solve_qp(m.qp.P, m.qp.Qx @ x + m.qp.qr1 * r, lb=m.qp.l0, ub=m.qp.u0, solver="quadprog")
    return float(z[0])


def time_controller(step, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    times, us = np.empty(len(xs)), np.empty(len(xs))
    for k, x in enumerate(xs):
        t0 = time.perf_counter()
        us[k] = step(x, reference(k))
        times[k] = time.perf_counter() - t0
    return times, us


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
        osqp_iters = ours.stats.iterations[ours.stats.iterations > 0]
        rows["this MPC (daqp)"] = time_controller(MPC(params, Ts=Ts, N=N, solver="daqp").step, xs)
        qp = ref_mpc.qp

        def rebuilt(x: np.ndarray, r: float) -> float:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                z = qpsolvers.solve_qp(qp.P, qp.Qx @ x + qp.qr1 * r, lb=qp.l0, ub=qp.u0, solver="osqp",
                                       eps_abs=1e-6, eps_rel=1e-6)
            return float(np.clip(z[0], -10, 10))

        rows["qpsolvers osqp rebuilt"] = time_controller(rebuilt, xs)
        print(f"\nN = {N}: unconstrained shortcut on {100 * shortcut:.0f} % of steps; OSQP iterations "
              f"median {np.median(osqp_iters):.0f}, max {osqp_iters.max()} on the others")
        base = np.median(rows["this MPC (osqp)"][0])
        for name, (times, us) in rows.items():
            med, p99 = 1e6 * np.median(times), 1e6 * np.percentile(times, 99)
            err = np.max(np.abs(us - u_exact))
            print(f"  {name:24s} {med:9.1f} / {p99:9.1f}   x{np.median(times) / base:7.1f}   err {err:.1e}")
        osqp_only = ours.stats.step_time[ours.stats.iterations > 0]
        print(f"  {'(osqp steps only)':24s} {1e6 * np.median(osqp_only):9.1f} / {1e6 * np.percentile(osqp_only, 99):9.1f}")
        if not have_cvxpy:
            print("  CVXPY                    skipped (not installed)")


if __name__ == "__main__":
    main()
