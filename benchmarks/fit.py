"""Benchmark: the 10 s, 1 kHz driven fit against SciPy baselines on the same log.

Prints times, ratios and errors side by side, and writes them to ``benchmarks/results/fit.txt``
and ``fit.json`` (atomically). Times are CPU seconds of this process (``time.process_time``,
steadier than wall time on a shared machine), the wall time beside them; the rows marked "x3"
are repeated and give the range over the repetitions, interleaved so that a load change hits
every contender alike.

- ours: `estimation.fit` on this Coulomb-free problem: the exact linear rollout
  (:mod:`estimation.fitting.linear_rollout`: one block matrix exponential for Ad, Bd and their
  derivatives, then modal recursions), Gauss-Newton; timed with its setup (first call: what a
  CLI user waits for) and with the setup cached (the same layout again); then the CasADi RK4
  graph with forward sensitivities and its per-sample step compiled to C (what any Coulomb or
  windowed fit uses), with its speed levers taken out in turn, and with multiple shooting;
- the solver alone: our Gauss-Newton (`estimation.fitting.solver`) against
  `scipy.optimize.least_squares` (trf) given the same exact residuals and Jacobian;
- (c) `least_squares` around a modal `scipy.signal.lfilter` simulation (exact ZOH, carts from
  rest, finite-difference Jacobian): the fastest SciPy a careful user writes;
- (b) `least_squares` around an exact zero-order-hold loop in numpy;
- (a) `least_squares` around `scipy.integrate.solve_ivp` (RK45, held input, finite
  differences), with the default tolerances and with tight ones (capped).

The baselines know the initial state (at rest); ours estimates it too. Run:
``.venv/bin/python benchmarks/fit.py``.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares
from scipy.signal import lfilter

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from estimation import FitResult, fit
from estimation.fitting import assembly, linear_rollout, outcome, problem, solver
from estimation.fitting import least_squares as fitting
from estimation.results import fit_result as result  # noqa: E402
from lfjc_opt import Parameters, c2d_zoh, state_space, synthesize
from lfjc_opt.io.files import atomic_write_text  # noqa: E402
from lfjc_opt.model import integrate  # noqa: E402
from lfjc_opt.simulation.plant import simulate_states

RESULTS = Path(__file__).resolve().parent / "results"
#: Repetitions of the rows marked "x3" (interleaved).
REPEATS = 3

FREE = ("Ks", "Beq1", "Beq2")
START = Parameters.handout()
TRUE = dataclasses.replace(START, Ks=130.0, Beq1=4.2, Beq2=1.6)
CHIRP = {"f0": 1.0, "f1": 10.0}
#: (a) with solve_ivp's default tolerances ends by itself (stuck at its start); with tight ones
#: (rtol 1e-6, needed for finite differences to mean anything) one simulation takes seconds.
TIGHT_RTOL, MAX_NFEV_TIGHT = 1e-6, 1


def _rig(theta: np.ndarray) -> Parameters:
    return dataclasses.replace(START, **dict(zip(FREE, (float(v) for v in theta))))


def _residual_zoh(theta: np.ndarray, t: np.ndarray, u: np.ndarray, y: np.ndarray) -> np.ndarray:
    model = state_space(_rig(theta))
    Ad, Bd = c2d_zoh(model.A, model.B, t[1] - t[0])
    x = np.zeros(4)
    out = np.empty((t.size, 2))
    for k in range(t.size):
        out[k] = x[:2]
        x = Ad @ x + Bd[:, 0] * u[k]
    return (out - y).ravel()


def _residual_lfilter(theta: np.ndarray, t: np.ndarray, u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(c): the exact ZOH model in modal form, one `lfilter` per mode, carts from rest."""
    model = state_space(_rig(theta))
    Ad, Bd = c2d_zoh(model.A, model.B, t[1] - t[0])
    lam, V = np.linalg.eig(Ad)
    b = np.linalg.solve(V, Bd[:, 0])
    z = np.array([lfilter([0.0, b[i]], [1.0, -lam[i]], u) for i in range(lam.size)])
    return (np.real(V[:2] @ z).T - y).ravel()


def _residual_ivp(theta: np.ndarray, t: np.ndarray, u: np.ndarray, y: np.ndarray, rtol: float = 1e-3) -> np.ndarray:
    model = state_space(_rig(theta))
    A, B, Ts = model.A, model.B[:, 0], t[1] - t[0]

    def rhs(tt: float, x: np.ndarray) -> np.ndarray:
        return A @ x + B * u[min(int(tt / Ts), u.size - 1)]

    sol = solve_ivp(rhs, (t[0], t[-1]), np.zeros(4), t_eval=t, rtol=rtol, atol=1e-3 * rtol)
    return (sol.y[:2].T - y).ravel()


def _scipy(residual, log, max_nfev: int | None, *extra: float) -> tuple[np.ndarray, float, float, int]:  # noqa: ANN001
    """(theta, CPU s, wall s, evaluations) of least_squares around `residual`."""
    y = np.column_stack([log.xc, log.x2])
    x0 = np.array([getattr(START, n) for n in FREE])
    c0, t0 = time.process_time(), time.perf_counter()
    sol = least_squares(residual, x0, bounds=(0.0, np.inf), x_scale=x0, max_nfev=max_nfev,
                        args=(log.t, log.vm, y, *extra))
    return sol.x, time.process_time() - c0, time.perf_counter() - t0, sol.nfev


#: Each lever taken out in turn, then all (the previous graph): (row name, levers to take out).
LEVERS = (("  without: per-sample step compiled to C (interpreted)", ("compiled",)),
          ("  without: sums of squares off BLAS (r @ r)", ("blas",)),
          ("  without: Coulomb-free graph (tanh terms kept)", ("coulomb",)),
          ("  without: mapaccum pieces < 10 000 steps", ("pieces",)),
          ("  without: preallocated buffers (DM calls)", ("buffers",)),
          ("  without: forward sensitivities (AD thru map)", ("compiled", "sensitivities")),
          ("  without all six (about the code as first written)",
           ("compiled", "blas", "coulomb", "pieces", "buffers", "sensitivities")))


def _clear() -> None:
    for cached in (problem.compiled, integrate.rk4_sample, integrate.stick_slip_sample, integrate.dynamics,
                   problem.residual_step, problem.compiled_step, integrate.accumulated, linear_rollout.linear_compiled,
                   linear_rollout._matrices):
        cached.cache_clear()


class _PlainCalls:
    """A Function of (w, *fixed) called the ordinary way (every array converted to DM and back)."""

    def __init__(self, function: ca.Function, fixed: list[np.ndarray]) -> None:
        self.function, self.fixed = function, fixed

    def __call__(self, w: np.ndarray) -> tuple[np.ndarray, ...]:
        out = self.function(w, *self.fixed)
        out = out if isinstance(out, (list, tuple)) else (out,)
        return tuple(v.full().ravel() if v.size2() == 1 else v.full() for v in out)


def _ad_through_map(structure: problem.Structure) -> problem.Compiled:
    """The residual graph with its Jacobian by CasADi's AD through the mapaccum (the first version)."""
    funcs = _compiled(structure)
    inputs = funcs.residuals.mx_in()
    r, g = funcs.residuals(*inputs)
    J, G = ca.jacobian(r, inputs[0]), ca.jacobian(g, inputs[0])
    outputs = [ca.densify(v) for v in (r, J.T @ J, J.T @ r, g, G)]
    return problem.Compiled(funcs.residuals, ca.Function("jacobians", inputs, outputs), funcs.trajectories)


_compiled, _sample_step, _max_piece, _native = problem.compiled, problem.sample_step, integrate.MAX_PIECE, problem.native
_linear_eligible = fitting.linear_eligible
_sum_squares = solver.sum_squares


def _blas_sum_squares(v: np.ndarray) -> float:
    v = np.ravel(v)
    return float(v @ v)


@contextmanager
def _without(levers: tuple[str, ...]) -> Iterator[None]:
    """Take the named speed levers out of `estimation` for the duration (caches cleared)."""
    if "linear" in levers:
        fitting.linear_eligible = lambda structure: False
    if "compiled" in levers:  # (the AD through the map needs the interpreted step's derivatives)
        problem.native = lambda fun, compile=None: fun
    if "blas" in levers:
        for module in (solver, result, outcome):
            module.sum_squares = _blas_sum_squares
    if "coulomb" in levers:
        problem.sample_step = lambda dt, substeps, input, terms, **options: _sample_step(
            dt, substeps, input, dataclasses.replace(terms, coulomb=True), **options)
    if "pieces" in levers:
        integrate.MAX_PIECE = 10 ** 9
    if "buffers" in levers:
        fitting.Bound = _PlainCalls
    if "sensitivities" in levers:
        fitting.compiled = _ad_through_map
    _clear()
    try:
        yield
    finally:
        problem.sample_step, integrate.MAX_PIECE, problem.native = _sample_step, _max_piece, _native
        fitting.Bound, fitting.compiled, fitting.linear_eligible = problem.Bound, _compiled, _linear_eligible
        for module in (solver, result, outcome):
            module.sum_squares = _sum_squares
        _clear()


def _timed(run: Callable[[], FitResult]) -> tuple[float, float, FitResult]:
    c0, t0 = time.process_time(), time.perf_counter()
    out = run()
    return time.process_time() - c0, time.perf_counter() - t0, out


def _first_and_cached(run: Callable[[], FitResult]) -> dict:
    """CPU and wall seconds of a first call (caches cleared) and a cached one, its iterations and estimates."""
    _clear()
    first_cpu, first_wall, _ = _timed(run)
    cpu, wall, cached = _timed(run)
    return {"first": first_cpu, "first_wall": first_wall, "cached": cpu, "cached_wall": wall,
            "iterations": cached.iterations, "theta": [cached.estimates[n] for n in FREE], "status": cached.status}


def _errors(values) -> str:  # noqa: ANN001
    return "  ".join(f"{n} {100 * (v / getattr(TRUE, n) - 1):+8.4f} %" for n, v in zip(FREE, values))


def _solvers(log) -> dict:  # noqa: ANN001
    """Our Gauss-Newton against least_squares (trf) on the same exact linear residuals and
    Jacobian, from the same start and bounds: CPU s, evaluations, estimates."""
    logs, chosen = (log,), [("xc", "x2")]
    structure = assembly.build_structure(logs, chosen, FREE, False, START, "single", 0.1, True, "voltage", None,
                                         False, None, (False,))
    w0, lower, upper, fixed, scale, _, _ = assembly.problem_data(logs, chosen, structure, FREE, START, START, None,
                                                                 None, [None])
    funcs = linear_rollout.linear_compiled(structure)
    jac, res = problem.Bound(funcs.jacobians, fixed), problem.Bound(funcs.residuals, fixed)
    both = problem.Bound(linear_rollout.LinearFunction(structure, "jacobian"), fixed)
    out = {}
    c0 = time.process_time()
    sol = solver.gauss_newton(jac, res, w0, lower, upper)
    out["gauss_newton"] = {"cpu": time.process_time() - c0, "iterations": sol.iterations, "status": sol.status,
                           "theta": list(sol.w[:3] * scale), "cost": sol.cost}
    c0 = time.process_time()
    ls = least_squares(lambda w: res(w)[0], w0, jac=lambda w: both(w)[1], bounds=(lower, upper), method="trf",
                       x_scale="jac")
    out["least_squares"] = {"cpu": time.process_time() - c0, "iterations": int(ls.nfev), "evaluations": int(ls.nfev + ls.njev),
                            "status": str(ls.status), "theta": list(ls.x[:3] * scale), "cost": float(ls.cost)}
    return out


def main() -> None:
    lines: list[str] = []

    def say(text: str = "") -> None:
        print(text)
        lines.append(text)

    log = synthesize("chirp", TRUE, duration=10.0, amplitude=3.0, seed=0, signal_options=CHIRP)
    say(f"log: 10 s chirp 1-10 Hz, ±3 V, 1 kHz ({log.n} samples), noise 2e-5 m + 22.75 µm quantisation")
    say(f"truth: {', '.join(f'{n} = {getattr(TRUE, n)}' for n in FREE)}; start: the handout's values")

    # RK4 (one step per sample) against the exact ZOH discretisation at 1 kHz, same input
    x_rk4 = simulate_states(TRUE, log.t, log.vm, substeps=1)
    theta_true, no_data = np.array([getattr(TRUE, n) for n in FREE]), np.zeros((log.n, 2))
    exact = _residual_zoh(theta_true, log.t, log.vm, no_data)  # the ZOH loop's positions (residuals to 0)
    worst = float(np.max(np.abs(exact - x_rk4[:, :2].ravel())))
    y_true = np.column_stack([log.xc, log.x2])
    lfilter_gap = float(np.max(np.abs(_residual_lfilter(theta_true, log.t, log.vm, no_data) - exact)))
    say(f"RK4 (1 step / sample) vs exact ZOH over 10 s: max position difference {worst:.2e} m (noise 2e-5 m); "
        f"modal lfilter vs the ZOH loop: {lfilter_gap:.1e} m")

    # What the exact Jacobian buys: finite differences through adaptive RK45 against finite
    # differences through the exact ZOH recursion, at the start, with least_squares' own step.
    x0 = np.array([getattr(START, n) for n in FREE])
    steps = np.sqrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(x0))
    jac = {name: np.column_stack([(res(x0 + np.eye(3)[i] * steps[i], log.t, log.vm, y_true)
                                   - res(x0, log.t, log.vm, y_true)) / steps[i] for i in range(3)])
           for name, res in (("ivp", _residual_ivp), ("zoh", _residual_zoh))}
    err = np.linalg.norm(jac["ivp"] - jac["zoh"], axis=0) / np.linalg.norm(jac["zoh"], axis=0)
    say("least_squares' finite-difference Jacobian through solve_ivp (defaults) vs through the exact ZOH loop, "
        "column error: " + ", ".join(f"d/d{n} {100 * e:.0f} %" for n, e in zip(FREE, err)))
    say()

    # the repeated, interleaved rows
    repeated: dict[str, list[dict]] = {k: [] for k in (OURS, CASADI, LFILTER, ZOH)}
    solvers: list[dict] = []
    for _ in range(REPEATS):
        repeated[OURS].append(_first_and_cached(lambda: fit(log, START, FREE)))
        with _without(("linear",)):
            repeated[CASADI].append(_first_and_cached(lambda: fit(log, START, FREE)))
        for key, residual in ((LFILTER, _residual_lfilter), (ZOH, _residual_zoh)):
            theta, cpu, wall, nfev = _scipy(residual, log, None)
            repeated[key].append({"first": cpu, "first_wall": wall, "iterations": nfev, "theta": list(theta)})
        solvers.append(_solvers(log))

    once: dict[str, dict] = {}
    with _without(("linear",)):
        once["ours, CasADi RK4: multiple shooting (0.5 s segments)"] = _first_and_cached(
            lambda: fit(log, START, FREE, shooting="multiple", segment=0.5))
    for name, levers in LEVERS:
        with _without(("linear",) + levers):
            once[name] = _first_and_cached(lambda: fit(log, START, FREE))
    for key, residual, cap, extra in ((IVP, _residual_ivp, None, ()), (IVP_TIGHT, _residual_ivp, MAX_NFEV_TIGHT,
                                                                        (TIGHT_RTOL,))):
        theta, cpu, wall, nfev = _scipy(residual, log, cap, *extra)
        once[key] = {"first": cpu, "first_wall": wall, "iterations": nfev, "theta": list(theta)}

    base = min(r["first"] for r in repeated[LFILTER])
    say(f"CPU seconds (wall in brackets); x3 rows: min-max over {REPEATS} interleaved repetitions; "
        f"ratio = (c) lfilter baseline's best CPU time / this row's")
    say(f"{'method':<60} {'first call':>22} {'cached':>22} {'(c)/first':>9} {'(c)/cached':>10} "
        f"{'it/nfev':>7}   errors vs truth")

    def span(values: list[float]) -> str:
        return f"{min(values):.3f}-{max(values):.3f}" if len(values) > 1 else f"{values[0]:.3f}"

    for name, reps in repeated.items():
        first = span([r["first"] for r in reps]) + f" [{span([r['first_wall'] for r in reps])}]"
        cached = (span([r["cached"] for r in reps]) + f" [{span([r['cached_wall'] for r in reps])}]") \
            if "cached" in reps[0] else ""
        ratio_c = f"{base / max(r['cached'] for r in reps):10.2f}" if "cached" in reps[0] else " " * 10
        say(f"{name + ' (x3)':<60} {first:>22} {cached:>22} {base / max(r['first'] for r in reps):9.2f} {ratio_c} "
            f"{reps[-1]['iterations']:7d}   {_errors(reps[-1]['theta'])}")
    for name, r in once.items():
        cached = f"{r['cached']:.3f} [{r['cached_wall']:.3f}]" if "cached" in r else ""
        ratio_c = f"{base / r['cached']:10.2f}" if "cached" in r else " " * 10
        first = f"{r['first']:.3f} [{r['first_wall']:.3f}]"
        say(f"{name:<60} {first:>22} {cached:>22} {base / r['first']:9.2f} {ratio_c} {r['iterations']:7d}   "
            f"{_errors(r['theta'])}")
    say()
    say("the solver alone, same exact linear residuals and Jacobian, same start and bounds (CPU s, x3 range):")
    for key in ("gauss_newton", "least_squares"):
        runs = [s[key] for s in solvers]
        count = f"{runs[-1]['iterations']} iterations" if key == "gauss_newton" else \
            f"{runs[-1]['evaluations']} evaluations (residuals + Jacobians)"
        say(f"  {key:<14} {span([r['cpu'] for r in runs])} s, {count}, "
            f"cost {runs[-1]['cost']:.6g}, status {runs[-1]['status']}   {_errors(runs[-1]['theta'])}")
    gn, ls = (min(s[k]["cpu"] for s in solvers) for k in ("gauss_newton", "least_squares"))
    say(f"  least_squares / Gauss-Newton: {ls / gn:.2f}x")
    say()
    ours = repeated[OURS]
    say(f"targets: cached <= (c): {max(r['cached'] for r in ours):.3f} s vs {base:.3f} s; first call <= 0.3 s: "
        f"{max(r['first'] for r in ours):.3f} s; same estimates as the RK4 graph: max relative difference "
        f"{max(abs(a / b - 1) for r, q in zip(ours, repeated[CASADI]) for a, b in zip(r['theta'], q['theta'])):.1e}")
    say(f"(a) with default tolerances stops after {once[IVP]['iterations']} evaluations where it started: its "
        "finite-difference Jacobian through adaptive RK45 across the held input's jumps is noise; (a') was stopped "
        f"by its cap ({MAX_NFEV_TIGHT} evaluation(s)) far from converged.")
    RESULTS.mkdir(exist_ok=True)
    atomic_write_text(RESULTS / "fit.txt", "\n".join(lines) + "\n")
    atomic_write_text(RESULTS / "fit.json", json.dumps({"repeated": repeated, "once": once, "solvers": solvers,
                                                         "repeats": REPEATS}, indent=1))


OURS = "ours: exact linear rollout, Gauss-Newton"
CASADI = "ours, CasADi RK4 graph (forward sensitivities, step in C)"
LFILTER = "(c) least_squares + modal scipy.signal.lfilter"
ZOH = "(b) least_squares + numpy exact-ZOH loop"
IVP = "(a) least_squares + solve_ivp (defaults, to its end)"
IVP_TIGHT = f"(a') same, rtol {TIGHT_RTOL:g}, capped max_nfev={MAX_NFEV_TIGHT}"


if __name__ == "__main__":
    main()
