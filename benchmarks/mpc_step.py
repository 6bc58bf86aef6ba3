"""Speed and exactness of one MPC step, worst case first, against the usual alternatives.

Handout rig at 5 V, Ts = 0.01 s, N = 50, the benchmark weights Q = diag(10, 200, 0.5, 0.5),
R = 0.05 unless a row says otherwise. Scenarios (states computed once, then replayed through
every contender, interleaved: at each state every contender steps once, in rotating order):

- S1: a 500-step closed loop on the exact discrete plant, ±0.1 m target switches every 100
  steps;
- S2: 300 random, uncorrelated states x ∈ U([-0.2, 0.2]² × [-1, 1]²), r ∈ U(-0.2, 0.2), one
  after another on the same controller (as after a disturbance or a restart);
- S3: S1 with ``du_max = 1`` V/sample and a soft ``x_max = 0.102`` m;
- S1, S2 and S3 with the package's default weights (DEFAULT_Q, DEFAULT_R), and S1 at N = 20, 100.

Contenders: this MPC with each native solver (DAQP, the default, and OSQP), with and without
the unconstrained shortcut, and OSQP's path with its measures taken out in turn (its active set
certified only once OSQP has converged, as before staged certification; staged certification
without the active-set corrections); DAQP's own
Python API on the same QP (set up once, only f and the bounds updated, DAQP's own warm
start; the soft limits as slack variables, as `mpc.qp` writes them); quadprog with prebuilt matrices (``factorized=True``);
raw OSQP on the condensed QP (set up once, polishing, eps 1e-7); and, on every SUBSAMPLE-th
state only, in a pass of their own after the others (each takes ms to tens of ms, and their
solvers' threads would disturb the timing of the fast contenders): ``qpsolvers.solve_qp(...,
"osqp")`` rebuilt each step, and CVXPY with parameters (DPP) and do-mpc (IPOPT), from the
``bench`` extra, on S1 and S2.

Each figure is given as the range over REPEATS repetitions: median, p99 and max of the wall
time and of the thread's CPU time (the wall figures include preemptions by other processes on
a shared machine; the CPU ones do not), the first step's wall time, the ratio of the median to
this MPC's default, and the largest first-move error against the exact optimum (quadprog on
the whole QP, slacks included). Every controller runs offline (the default): it solves each
step exactly and only counts the steps over its 5 ms deadline.

Then the timing claims that no test makes (tests only use a simulated clock): the real-time
mode (``realtime=True``, deadline Ts/2 = 5 ms) on S1–S3, on a 10 000-step closed loop with
encoder noise and the Kalman filter (the default weights), and with solvers set never to stop
on their own (OSQP at eps 1e-15 without termination checks, DAQP at a primal tolerance of
1e-15, on a hard QP: N = 100, soft limits, a rate limit), which their time limits must stop;
each with its late steps, fallbacks and the p99 and max of its CPU and wall time, as ratios of
the deadline. Then the default controller in a fresh process with and without
``OPENBLAS_NUM_THREADS=1``.

Run: ``python benchmarks/mpc_step.py`` (about 2 min; ``--quick``: one repetition, shorter
scenarios). Writes ``benchmarks/results/mpc_step.txt`` and ``.json`` (atomically).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import platform
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Callable

import daqp
import numpy as np
import osqp
import qpsolvers
import quadprog
from scipy import sparse

from lfjc_opt import Parameters, Plant, Sensor
from lfjc_opt.io.files import atomic_write_text
from mpc import DEFAULT_Q, DEFAULT_R, MPC, KalmanFilter, LQRController
from mpc.qp.condensed import scalar_r
from mpc.solvers.osqp import OSQPBackend

Ts, U_MAX, REPEATS, SUBSAMPLE = 0.01, 5.0, 3, 10
BENCH_Q, BENCH_R = (10.0, 200.0, 0.5, 0.5), 0.05
RIG = dataclasses.replace(Parameters.handout(), v_max=U_MAX)
RESULTS = Path(__file__).resolve().parent / "results"


@dataclasses.dataclass
class Scenario:
    """States (K, 4), targets (K,), the exact previous command (K,) and first move (K,)."""

    name: str
    N: int
    weights: tuple
    options: dict
    xs: np.ndarray
    rs: np.ndarray
    u_prev: np.ndarray
    u_exact: np.ndarray | None = None


def controller(scn: Scenario, **kwargs) -> MPC:
    return MPC(RIG, Ts=Ts, N=scn.N, Q=scn.weights[0], R=scn.weights[1], **scn.options, **kwargs)


def switching(k: int) -> float:
    return 0.1 if (k // 100) % 2 == 0 else -0.1


def closed_loop(name, steps, N=50, weights=(BENCH_Q, BENCH_R), **options) -> Scenario:
    m = MPC(RIG, Ts=Ts, N=N, Q=weights[0], R=weights[1], deadline=np.inf, **options)
    x, xs, rs, up = np.zeros(4), [], [], []
    for k in range(steps):
        xs.append(x), rs.append(switching(k)), up.append(m._u_prev)               # noqa: SLF001
        x = m.Ad @ x + m.Bd[:, 0] * m.step(x, rs[-1])
    return Scenario(name, N, weights, options, np.array(xs), np.array(rs), np.array(up))


def random_states(name, steps, weights=(BENCH_Q, BENCH_R)) -> Scenario:
    rng = np.random.default_rng(0)
    xs = rng.uniform(-1, 1, (steps, 4)) * [0.2, 0.2, 1.0, 1.0]
    return Scenario(name, 50, weights, {}, xs, rng.uniform(-0.2, 0.2, steps), np.zeros(steps))


class QPData:
    """m's QP for a scalar target, its p-maps summed once (as this MPC does at construction),
    so that the baselines do per step only what they must: p, then q, l, u."""

    def __init__(self, m: MPC) -> None:
        qp = m.qp
        self.r_max, self.q0, self.l0, self.u0 = m.r_max, qp.q0, qp.l0, qp.u0
        self.Qs, self.Ls, self.Us = scalar_r(qp.Qp), scalar_r(qp.Lp), scalar_r(qp.Up)
        self.out0 = scalar_r(qp.out_p)[0]
        self.ps = np.zeros(7)

    def __call__(self, x, r, u_prev):
        """p_s (7,), q (n,), l, u (m,) at state `x`, target `r` (held inside r_max), `u_prev`."""
        ps = self.ps
        ps[:4], ps[4], ps[5] = x, min(max(r, -self.r_max), self.r_max), u_prev
        return ps, self.Qs @ ps + self.q0, self.l0 + self.Ls @ ps, self.u0 + self.Us @ ps


def exact_moves(scn: Scenario, u_prev: np.ndarray | None = None) -> np.ndarray:
    """The exact first moves (K,) for the scenario's states, with its previous commands or
    `u_prev` (K,) (a contender's own, which the rate limit makes matter)."""
    m, out = controller(scn, deadline=np.inf), []
    qp_data = QPData(m)
    u_prev = scn.u_prev if u_prev is None else u_prev
    finite_up, finite_lo = np.isfinite(m.qp.u0), np.isfinite(m.qp.l0)
    G0 = np.vstack([m.qp.A[finite_up], -m.qp.A[finite_lo]])
    for x, r, up in zip(scn.xs, scn.rs, u_prev):
        ps, q, lo, hi = qp_data(x, r, up)
        z = qpsolvers.solve_qp(m.qp.P, q, G0, np.concatenate([hi[finite_up], -lo[finite_lo]]), solver="quadprog")
        out.append(np.clip(m.qp.out_z[0] @ z + qp_data.out0 @ ps, -U_MAX, U_MAX))
    return np.array(out)


# ------------------------------------------------------------------ contenders: step(k) -> u
def ours(scn, **kwargs):
    m = controller(scn, **kwargs)
    return (lambda k: m.step(scn.xs[k], scn.rs[k])), m


def osqp_variant(scn, **backend):
    """This MPC with OSQP, its backend built with `backend`'s options (see OSQPBackend)."""
    step, m = ours(scn, solver="osqp")
    m._backend = OSQPBackend(m.qp, **backend)                                      # noqa: SLF001
    m.reset()
    return step, m


def raw_daqp(scn):
    m = controller(scn, deadline=np.inf)
    qp, model = m.qp, daqp.Model()
    n_bounds = qp.n if qp.A.shape[0] >= qp.n and np.array_equal(qp.A[:qp.n], np.eye(qp.n)) else 0
    model.setup(qp.P, qp.q0.copy(), np.ascontiguousarray(qp.A[n_bounds:]), qp.u0.copy(), qp.l0.copy())
    qp_data = QPData(m)
    out0 = qp_data.out0

    def step(k):
        ps, q, lo, hi = qp_data(scn.xs[k], scn.rs[k], scn.u_prev[k])
        model.update(f=q, bupper=hi, blower=lo)
        z, _, flag, _ = model.solve()
        return float(np.clip(qp.out_z[0] @ z + out0 @ ps, -U_MAX, U_MAX)) if flag > 0 else 0.0
    return step, None


def quadprog_prebuilt(scn):
    m = controller(scn, deadline=np.inf)
    qp = m.qp
    up, lo_f = np.isfinite(qp.u0), np.isfinite(qp.l0)
    C = np.vstack([-qp.A[up], qp.A[lo_f]]).T.copy()
    Rinv = np.linalg.inv(np.linalg.cholesky(qp.P).T)
    qp_data = QPData(m)
    out0 = qp_data.out0

    def step(k):
        ps, q, lo, hi = qp_data(scn.xs[k], scn.rs[k], scn.u_prev[k])
        z = quadprog.solve_qp(Rinv, -q, C, np.concatenate([-hi[up], lo[lo_f]]), 0, True)[0]
        return float(np.clip(qp.out_z[0] @ z + out0 @ ps, -U_MAX, U_MAX))
    return step, None


def raw_osqp(scn):
    m = controller(scn, deadline=np.inf)
    qp, solver = m.qp, osqp.OSQP()
    solver.setup(sparse.triu(sparse.csc_matrix(qp.P), format="csc"), qp.q0.copy(), sparse.csc_matrix(qp.A),
                 np.maximum(qp.l0, -1e30), np.minimum(qp.u0, 1e30), verbose=False, eps_abs=1e-7,
                 eps_rel=1e-7, polishing=True, warm_starting=True, max_iter=4000)
    qp_data = QPData(m)
    out0 = qp_data.out0

    def step(k):
        ps, q, lo, hi = qp_data(scn.xs[k], scn.rs[k], scn.u_prev[k])
        solver.update(q=q, l=np.maximum(lo, -1e30), u=np.minimum(hi, 1e30))
        res = solver.solve(raise_error=False)
        ok = res.info.status_val in (1, 2)
        return float(np.clip(qp.out_z[0] @ res.x + out0 @ ps, -U_MAX, U_MAX)) if ok else 0.0
    return step, None


def rebuilt_qpsolvers(scn):
    m = controller(scn, deadline=np.inf)
    qp = m.qp
    up, lo_f = np.isfinite(qp.u0), np.isfinite(qp.l0)
    G = np.vstack([qp.A[up], -qp.A[lo_f]])
    qp_data = QPData(m)
    out0 = qp_data.out0

    def step(k):
        ps, q, lo, hi = qp_data(scn.xs[k], scn.rs[k], scn.u_prev[k])
        z = qpsolvers.solve_qp(qp.P, q, G, np.concatenate([hi[up], -lo[lo_f]]), solver="osqp",
                               eps_abs=1e-7, eps_rel=1e-7)
        return float(np.clip(qp.out_z[0] @ z + out0 @ ps, -U_MAX, U_MAX)) if z is not None else 0.0
    return step, None


def cvxpy_params(scn):
    """The sparse problem with Parameters for x0 and r, compiled once (DPP), OSQP at eps 1e-7."""
    import cvxpy as cp  # noqa: PLC0415  (bench extra)

    m = controller(scn, deadline=np.inf)
    N, unit = m.N, np.array([1.0, 1.0, 0.0, 0.0])
    x, u = cp.Variable((4, N + 1)), cp.Variable(N)
    x0, r = cp.Parameter(4), cp.Parameter()
    Qh, Ph = np.linalg.cholesky(m.Q + 1e-12 * np.eye(4)), np.linalg.cholesky(m.lqr.P)
    ref = cp.reshape(unit, (4, 1), order="C") @ cp.reshape(r, (1, 1), order="C")
    cost = (cp.sum_squares(Qh.T @ (x[:, :N] - ref @ np.ones((1, N)))) + m.R * cp.sum_squares(u)
            + cp.sum_squares(Ph.T @ (x[:, N] - unit * r)))
    cons = [x[:, 0] == x0, x[:, 1:] == m.Ad @ x[:, :-1] + m.Bd @ cp.reshape(u, (1, N), order="C"),
            cp.abs(u) <= U_MAX]
    problem = cp.Problem(cp.Minimize(cost), cons)

    def step(k):
        x0.value, r.value = scn.xs[k], scn.rs[k]
        try:
            problem.solve(solver=cp.OSQP, warm_start=True, eps_abs=1e-7, eps_rel=1e-7, max_iter=4000)
        except cp.error.SolverError:
            return 0.0
        return float(np.clip(u.value[0], -U_MAX, U_MAX)) if problem.status.startswith("optimal") else 0.0
    return step, None


def do_mpc_ipopt(scn):
    """do-mpc's MPC on the discrete model, the same cost, IPOPT (tol 1e-10, silent)."""
    import do_mpc  # noqa: PLC0415  (bench extra)

    m = controller(scn, deadline=np.inf)
    model = do_mpc.model.Model("discrete")
    xv, uv = model.set_variable("_x", "x", (4, 1)), model.set_variable("_u", "u")
    rv = model.set_variable("_tvp", "r")
    model.set_rhs("x", m.Ad @ xv + m.Bd @ uv)
    model.setup()
    ctrl = do_mpc.controller.MPC(model)
    ctrl.settings.n_horizon, ctrl.settings.t_step, ctrl.settings.store_full_solution = m.N, Ts, False
    ctrl.settings.nlpsol_opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-10}
    e = xv - rv * np.array([[1.0], [1.0], [0.0], [0.0]])
    ctrl.set_objective(lterm=e.T @ m.Q @ e + m.R * uv ** 2, mterm=e.T @ m.lqr.P @ e)
    ctrl.set_rterm(u=0.0)
    ctrl.bounds["lower", "_u", "u"], ctrl.bounds["upper", "_u", "u"] = -U_MAX, U_MAX
    template, current = ctrl.get_tvp_template(), {"r": 0.0}

    def tvp(_t):
        template["_tvp", :, "r"] = current["r"]
        return template
    ctrl.set_tvp_fun(tvp)
    with contextlib.redirect_stdout(None):
        ctrl.setup()

    def step(k):
        current["r"] = scn.rs[k]
        ctrl.x0 = scn.xs[k]
        return float(np.clip(ctrl.make_step(scn.xs[k].reshape(4, 1))[0, 0], -U_MAX, U_MAX))
    return step, None


@contextlib.contextmanager
def c_stdout_silenced():
    """OSQP's C code prints "Polishing not needed" to file descriptor 1: send it to /dev/null."""
    sys.stdout.flush()
    saved, null = os.dup(1), os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved), os.close(null)


def run(scn: Scenario, contenders: dict[str, Callable], subsampled: set[str]) -> dict[str, dict]:
    """One repetition: every contender built fresh, then the states replayed interleaved."""
    built = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, make in contenders.items():
            try:
                built[name] = make(scn)
            except ImportError as exc:
                built[name] = exc
    live = [n for n, b in built.items() if not isinstance(b, Exception)]
    K = len(scn.xs)
    wall = {n: np.full(K, np.nan) for n in live}
    cpu, u = {n: np.full(K, np.nan) for n in live}, {n: np.full(K, np.nan) for n in live}
    # Two passes, each interleaved: the fast contenders over every state, then the slow ones
    # (tens of ms, with solver threads that linger) over every SUBSAMPLE-th state.
    for group, stride in (([n for n in live if n not in subsampled], 1), ([n for n in live if n in subsampled], SUBSAMPLE)):
        if not group:
            continue
        with c_stdout_silenced(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for k in range(0, K, stride):
                for name in group[k % len(group):] + group[:k % len(group)]:
                    step = built[name][0]
                    t0, c0 = time.perf_counter(), time.thread_time()
                    u[name][k] = step(k)
                    cpu[name][k] = time.thread_time() - c0
                    wall[name][k] = time.perf_counter() - t0
    out = {}
    for name in contenders:
        if name not in live:
            out[name] = {"skipped": f"not installed: {built[name].name or built[name]}; "
                                    "pip install -e '.[bench]'"}
            continue
        ok = ~np.isnan(wall[name])
        w, c = wall[name][ok], cpu[name][ok]
        ctrl = built[name][1]
        out[name] = {"median": float(np.median(w)), "p99": float(np.percentile(w, 99)),
                     "p99_cpu": float(np.percentile(c, 99)), "max": float(w.max()), "max_cpu": float(c.max()),
                     "first": float(w[0]), "err": float(np.max(np.abs(u[name][ok] - scn.u_exact[ok]))),
                     "steps": int(ok.sum())}
        if ctrl is not None:
            s = ctrl.stats
            free = s.iterations[-w.size:] == 0
            solved = s.status[-w.size:] == 1
            exact = scn.u_exact
            own = np.concatenate([[0.0], u[name][:-1]])
            differ = np.abs(own - scn.u_prev) > 1e-12
            if "du_max" in scn.options and differ.any():   # the QP depends on the contender's own last command
                exact = exact.copy()
                sub = dataclasses.replace(scn, xs=scn.xs[differ], rs=scn.rs[differ], u_prev=own[differ])
                exact[differ] = exact_moves(sub)
            out[name]["err"] = float(np.max(np.abs(u[name][ok] - exact[ok])[solved], initial=0.0))
            out[name] |= {"late_steps": s.late_steps, "fallbacks": s.fallbacks,
                          "max_iterations": int(s.iterations[-w.size:].max()),
                          "shortcut": float(np.mean(free)),
                          "median_unconstrained": float(np.median(w[free])) if free.any() else None}
    return out


def lqr_contender(scn):
    c = LQRController(RIG, Ts=Ts, Q=scn.weights[0], R=scn.weights[1])
    return (lambda k: c.step(scn.xs[k], scn.rs[k])), None


CONTENDERS = {
    "this MPC, daqp (default)": lambda s: ours(s),
    "this MPC, daqp, shortcuts=False": lambda s: ours(s, shortcuts=False),
    "this MPC, osqp": lambda s: ours(s, solver="osqp"),
    "this MPC, osqp, shortcuts=False": lambda s: ours(s, solver="osqp", shortcuts=False),
    "  osqp, certified once converged": lambda s: osqp_variant(s, stages=(), corrections=0),
    "  osqp, stages, no corrections": lambda s: osqp_variant(s, corrections=0),
    "daqp API raw (set up once)": raw_daqp,
    "quadprog prebuilt, factorized": quadprog_prebuilt,
    "raw OSQP condensed, polish": raw_osqp,
    "qpsolvers osqp, rebuilt": rebuilt_qpsolvers,
    "LQRController.step (clipped)": lqr_contender,
    "CVXPY + OSQP, parameters": cvxpy_params,
    "do-mpc + IPOPT": do_mpc_ipopt,
}
SLOW = {"CVXPY + OSQP, parameters", "do-mpc + IPOPT", "qpsolvers osqp, rebuilt"}
BASE = "this MPC, daqp (default)"
OSQP = "this MPC, osqp"


def scenarios(quick: bool) -> list[tuple[Scenario, list[str]]]:
    k1, k2 = (250, 100) if quick else (500, 300)
    box = [c for c in CONTENDERS]
    soft = [c for c in CONTENDERS if c not in SLOW]
    small = [BASE, "this MPC, osqp", "daqp API raw (set up once)", "quadprog prebuilt, factorized"]
    defaults = (DEFAULT_Q, DEFAULT_R)
    return [(closed_loop("S1", k1), box), (random_states("S2", k2), box),
            (closed_loop("S3", k1, du_max=1.0, x_max=0.102), soft),
            (closed_loop("S1, default weights", k1, weights=defaults), small),
            (random_states("S2, default weights", k2, weights=defaults), small),
            (closed_loop("S3, default weights", k1, weights=defaults, du_max=1.0, x_max=0.102), small),
            (closed_loop("S1, N = 20", k1, N=20), small), (closed_loop("S1, N = 100", k1, N=100), small)]


def span(values: list[float], scale: float = 1e6, fmt: str = "{:.0f}") -> str:
    lo, hi = min(values), max(values)
    return fmt.format(lo * scale) if fmt.format(lo * scale) == fmt.format(hi * scale) else \
        f"{fmt.format(lo * scale)}–{fmt.format(hi * scale)}"


def table(name: str, reps: list[dict]) -> list[str]:
    lines = [f"\n{name}", f"  {'contender':34s} {'median':>11s} {'p99 wall':>13s} {'p99 CPU':>13s} {'max wall':>13s} "
             f"{'max CPU':>13s} {'first':>11s} {'x default':>11s} {'err (V)':>8s}  notes"]
    for contender in reps[0]:
        rows = [r[contender] for r in reps]
        if "skipped" in rows[0]:
            lines.append(f"  {contender:34s} skipped ({rows[0]['skipped']})")
            continue
        ratio = [r["median"] / rep[BASE]["median"] for r, rep in zip(rows, reps)]
        notes = f"{rows[0]['steps']} states" if contender in SLOW else ""
        if "late_steps" in rows[0]:
            notes += (f"late {span([r['late_steps'] for r in rows], 1, '{:.0f}')}, "
                      f"fallbacks {span([r['fallbacks'] for r in rows], 1, '{:.0f}')}, "
                      f"iterations max {span([r['max_iterations'] for r in rows], 1, '{:.0f}')}, "
                      f"no solver iterations {100 * rows[0]['shortcut']:.0f} %")
        lines.append(f"  {contender:34s} {span([r['median'] for r in rows]):>11s} {span([r['p99'] for r in rows]):>13s} "
                     f"{span([r['p99_cpu'] for r in rows]):>13s} {span([r['max'] for r in rows]):>13s} "
                     f"{span([r['max_cpu'] for r in rows]):>13s} "
                     f"{span([r['first'] for r in rows]):>11s} {span(ratio, 1, '{:.2f}'):>11s} "
                     f"{max(r['err'] for r in rows):8.0e}  {notes}")
    return lines


def timed(step: Callable[[int], float], steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Wall and thread CPU time (s) of `step(k)` for k < `steps`, each (steps,)."""
    wall, cpu = np.empty(steps), np.empty(steps)
    for k in range(steps):
        t0, c0 = time.perf_counter(), time.thread_time()
        step(k)
        cpu[k], wall[k] = time.thread_time() - c0, time.perf_counter() - t0
    return wall, cpu


def noisy_loop(steps: int) -> tuple[Callable[[int], float], MPC]:
    """The default controller (handout rig, default weights, 10 V) in real-time mode on the
    RK4 plant with encoder noise and the Kalman filter, ±0.1 m switches every 3 s."""
    rig = Parameters.handout()
    m, plant, kf = MPC(rig, realtime=True), Plant(rig, Ts, substeps=10), KalmanFilter(rig)
    sensor, rng, state = Sensor(), np.random.default_rng(0), {"x": np.zeros(4)}
    kf.reset(state["x"])

    def step(k):
        x_hat, d = kf.correct(sensor.measure(state["x"][:2].reshape(1, 2), rig, rng)[0])
        u = m.step(x_hat, 0.1 if (k // 300) % 2 == 0 else -0.1, d)
        kf.predict(u)
        state["x"] = plant.step(state["x"], u)
        return u
    return step, m


def never_stopping(solver: str, steps: int) -> tuple[Callable[[int], float], MPC]:
    """A hard QP (N = 100, soft position and deflection limits, a rate limit) from random cold
    states, the solver set never to stop on its own, in real-time mode: OSQP at eps 1e-15
    without termination checks or certification (deadline 2 ms), DAQP at a primal tolerance
    of 1e-15 (deadline 0.2 ms)."""
    hard = dict(N=100, x_max=0.3, deflection_max=0.01, du_max=0.5, shortcuts=False, realtime=True)
    if solver == "osqp":
        m = MPC(RIG, Ts=Ts, solver="osqp", deadline=2e-3, **hard)
        m._backend = OSQPBackend(m.qp, {"eps_abs": 1e-15, "eps_rel": 1e-15, "max_iter": 10**9,    # noqa: SLF001
                                        "check_termination": 0}, time_limit=m.deadline, certify=False)
    else:
        m = MPC(RIG, Ts=Ts, deadline=2e-4, solver_options={"primal_tol": 1e-15, "iter_limit": 10**9}, **hard)
    xs = np.random.default_rng(0).uniform(-1, 1, (steps, 4)) * [0.3, 0.3, 1.0, 1.0]
    return (lambda k: m.step(xs[k], 0.25)), m


def realtime_section(quick: bool) -> tuple[list[str], dict]:
    """The real-time mode's figures: late steps, fallbacks, p99 and max CPU and wall time."""
    k1, k2 = (250, 100) if quick else (500, 300)
    lines = ["\nReal-time mode (realtime=True): late steps and fallbacks, then p99 and max (µs) of the "
             "step's CPU and wall time, each as a ratio to the deadline"]
    cases = []
    for scn in (closed_loop("S1", k1), random_states("S2", k2), closed_loop("S3", k1, du_max=1.0, x_max=0.102)):
        for solver in ("daqp", "osqp"):
            m = controller(scn, solver=solver, realtime=True)
            cases.append((f"{scn.name}, {solver}, deadline 5 ms", (lambda k, m=m, scn=scn: m.step(scn.xs[k], scn.rs[k])),
                          m, len(scn.xs)))
    steps = 2000 if quick else 10_000
    cases.append((f"{steps} steps, noise + Kalman filter, daqp", *noisy_loop(steps), steps))
    for solver in ("osqp", "daqp"):
        cases.append((f"never stopping on its own: {solver}", *never_stopping(solver, 20), 20))
    data = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for label, step, m, n in cases:
            before = m.stats
            wall, cpu = timed(step, n)
            s = m.stats
            f = {"late": s.late_steps - before.late_steps, "fallbacks": s.fallbacks - before.fallbacks, "steps": n,
                 "deadline": m.deadline, "p99_cpu": float(np.percentile(cpu, 99)), "max_cpu": float(cpu.max()),
                 "p99": float(np.percentile(wall, 99)), "max": float(wall.max())}
            data[label] = f
            figures = ", ".join(f"{name} {1e6 * f[key]:.0f} ({f[key] / m.deadline:.2f})" for name, key in
                                (("p99 CPU", "p99_cpu"), ("max CPU", "max_cpu"), ("p99 wall", "p99"), ("max wall", "max")))
            lines.append(f"  {label:44s} late {f['late']}/{n}, fallbacks {f['fallbacks']}; {figures}")
    return lines, data


def threads_child() -> None:
    """In a fresh process: the default controller on S1 and S2, as the environment leaves BLAS."""
    out = {}
    for scn in (closed_loop("S1", 500), random_states("S2", 300)):
        t_build = time.perf_counter()
        m = controller(scn)
        build = time.perf_counter() - t_build
        wall, cpu = [], []
        for x, r in zip(scn.xs, scn.rs):
            t0, c0 = time.perf_counter(), time.thread_time()
            m.step(x, r)
            cpu.append(time.thread_time() - c0), wall.append(time.perf_counter() - t0)
        w = np.array(wall)
        constrained = m.stats.iterations > 0
        out[scn.name] = {"construction": build, "first": w[0], "median": float(np.median(w)),
                         "first_constrained": bool(constrained[0]),
                         "median_constrained": float(np.median(w[constrained])),
                         "p99_cpu": float(np.percentile(cpu, 99)), "max": float(w.max()),
                         "late_steps": m.stats.late_steps}
    print(json.dumps(out))


def threads_section() -> tuple[list[str], dict]:
    lines, data = ["\nDefault controller in a fresh process (µs; construction in ms), BLAS threads as the environment sets them"], {}
    for label, value in (("OPENBLAS_NUM_THREADS=1", "1"), ("OPENBLAS_NUM_THREADS unset", None)):
        env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
        if value is not None:
            env["OPENBLAS_NUM_THREADS"] = value
        res = subprocess.run([sys.executable, __file__, "--threads-child"], env=env, capture_output=True, text=True,
                             check=True)
        data[label] = json.loads(res.stdout.strip().splitlines()[-1])
        for scn, f in data[label].items():
            kind = "constrained" if f["first_constrained"] else "unconstrained"
            lines.append(f"  {label:28s} {scn}: construction {1e3 * f['construction']:.0f} ms, first step "
                         f"{1e6 * f['first']:.0f} ({kind}; median of constrained steps "
                         f"{1e6 * f['median_constrained']:.0f}), median {1e6 * f['median']:.0f}, p99 CPU {1e6 * f['p99_cpu']:.0f}, "
                         f"max {1e6 * f['max']:.0f}, late steps {f['late_steps']}")
    return lines, data


def targets(results: dict[str, list[dict]]) -> list[str]:
    """The targets of the design, checked on the figures above (worst repetition)."""
    lines = ["\nTargets (worst repetition)"]

    def worst(scn, name, key):
        return max(rep[name][key] for rep in results[scn])

    for scn in ("S1", "S2", "S3"):
        ratio = max(rep[BASE]["median"] / rep["daqp API raw (set up once)"]["median"] for rep in results[scn])
        lines.append(f"  {scn}: daqp median / raw daqp API {ratio:.2f} (<= 1.3: {'yes' if ratio <= 1.3 else 'NO'}); "
                     f"p99 CPU {1e6 * worst(scn, BASE, 'p99_cpu'):.0f} µs (<= 1000: "
                     f"{'yes' if worst(scn, BASE, 'p99_cpu') <= 1e-3 else 'NO'}); "
                     f"err {worst(scn, BASE, 'err'):.0e} V (<= 1e-8: {'yes' if worst(scn, BASE, 'err') <= 1e-8 else 'NO'}); "
                     f"late steps {worst(scn, BASE, 'late_steps')}")
    for scn in ("S1, default weights", "S2, default weights"):
        lines.append(f"  {scn}: p99 CPU {1e6 * worst(scn, BASE, 'p99_cpu'):.0f} µs, err {worst(scn, BASE, 'err'):.0e} V, "
                     f"late steps {worst(scn, BASE, 'late_steps')}")
    for scn in ("S1", "S2", "S3"):
        p99_cpu, p99 = worst(scn, OSQP, "p99_cpu"), worst(scn, OSQP, "p99")
        lines.append(f"  {scn}, osqp: p99 CPU {1e6 * p99_cpu:.0f} µs, wall {1e6 * p99:.0f} µs (<= 2000: "
                     f"{'yes' if max(p99_cpu, p99) <= 2e-3 else 'NO'}); max CPU {1e6 * worst(scn, OSQP, 'max_cpu'):.0f} µs, "
                     f"wall {1e6 * worst(scn, OSQP, 'max'):.0f} µs; err {worst(scn, OSQP, 'err'):.0e} V; "
                     f"fallbacks {worst(scn, OSQP, 'fallbacks')}")
    free = [rep[BASE]["median_unconstrained"] / rep["LQRController.step (clipped)"]["median"] for rep in results["S1"]
            if rep[BASE]["median_unconstrained"] is not None]
    if free:
        lines.append(f"  S1 unconstrained steps: median {span(free, 1, '{:.1f}')} x LQRController.step "
                     f"(<= 3: {'yes' if max(free) <= 3 else 'NO'})")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--quick", action="store_true", help="one repetition, shorter scenarios")
    parser.add_argument("--threads-child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.threads_child:
        threads_child()
        return
    repeats = 1 if args.quick else REPEATS
    header = [f"MPC step, {platform.processor() or platform.machine()} ({os.cpu_count()} cores), "
              f"python {platform.python_version()}, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}",
              f"Ts = {Ts} s, u_max = {U_MAX} V, N = 50, Q = diag{BENCH_Q}, R = {BENCH_R} unless named; "
              f"{repeats} repetition(s), ranges over them; times in µs; err = max |u0 - exact| (quadprog), over the steps solved (fallback steps are counted as misses)"]
    print("\n".join(header), flush=True)
    lines, data = list(header), {"repeats": repeats, "scenarios": {}}
    for scn, names in scenarios(args.quick):
        scn.u_exact = exact_moves(scn)
        chosen = {n: CONTENDERS[n] for n in names}
        reps = [run(scn, chosen, SLOW) for _ in range(repeats)]
        block = table(f"{scn.name} ({len(scn.xs)} states)", reps)
        print("\n".join(block), flush=True)
        lines += block
        data["scenarios"][scn.name] = reps
    block = targets(data["scenarios"])
    print("\n".join(block), flush=True)
    lines += block
    block, data["realtime"] = realtime_section(args.quick)
    print("\n".join(block), flush=True)
    lines += block
    block, data["threads"] = threads_section()
    print("\n".join(block))
    lines += block
    RESULTS.mkdir(exist_ok=True)
    atomic_write_text(RESULTS / "mpc_step.txt", "\n".join(lines) + "\n")
    atomic_write_text(RESULTS / "mpc_step.json", json.dumps(data, indent=1))
    print(f"\nwrote {RESULTS / 'mpc_step.txt'} and .json")


if __name__ == "__main__":
    main()
