"""Benchmark: the 10 s, 1 kHz driven fit against two SciPy baselines on the same log.

Prints times, ratios and errors side by side:

- ours: `estimation.fit` (CasADi RK4 single shooting, exact Jacobian from forward
  sensitivities, Gauss-Newton), timed with the build (first call: what a CLI user waits for)
  and with the graph cached (the same layout again), with CasADi's JIT, and with multiple
  shooting; then with each speed lever taken out in turn (what each buys), down to all of
  them out (the graph as first written: AD through the ``mapaccum``, plain DM calls);
- (a) `scipy.optimize.least_squares` around `scipy.integrate.solve_ivp` (RK45 with the held
  input, finite-difference Jacobian): what most users write, with the default tolerances (run
  to its end) and with tight ones (capped at ``MAX_NFEV_TIGHT`` evaluations so the benchmark
  ends);
- (b) `least_squares` around an exact zero-order-hold simulation loop in numpy (the matrix
  exponential of the linear model each evaluation): what a careful user writes.

The baselines know the initial state (at rest); ours estimates it too. Run:
``.venv/bin/python benchmarks/fit.py``.
"""

from __future__ import annotations

import dataclasses
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from estimation import FitResult, fit, problem, result, solver  # noqa: E402
from lfjc_opt import Parameters, c2d_zoh, integrate, simulate, state_space, synthesize  # noqa: E402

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


def _residual_ivp(theta: np.ndarray, t: np.ndarray, u: np.ndarray, y: np.ndarray, rtol: float = 1e-3) -> np.ndarray:
    model = state_space(_rig(theta))
    A, B, Ts = model.A, model.B[:, 0], t[1] - t[0]

    def rhs(tt: float, x: np.ndarray) -> np.ndarray:
        return A @ x + B * u[min(int(tt / Ts), u.size - 1)]

    sol = solve_ivp(rhs, (t[0], t[-1]), np.zeros(4), t_eval=t, rtol=rtol, atol=1e-3 * rtol)
    return (sol.y[:2].T - y).ravel()


def _scipy(residual, log, max_nfev: int | None, *extra: float) -> tuple[np.ndarray, float, int]:  # noqa: ANN001
    y = np.column_stack([log.xc, log.x2])
    x0 = np.array([getattr(START, n) for n in FREE])
    t0 = time.perf_counter()
    sol = least_squares(residual, x0, bounds=(0.0, np.inf), x_scale=x0, max_nfev=max_nfev,
                        args=(log.t, log.vm, y, *extra))
    return sol.x, time.perf_counter() - t0, sol.nfev


#: Each lever taken out in turn, then all (the previous graph): (row name, levers to take out).
LEVERS = (("  without: sums of squares off BLAS (r @ r)", ("blas",)),
          ("  without: Coulomb-free graph (tanh terms kept)", ("coulomb",)),
          ("  without: mapaccum pieces < 10 000 steps", ("pieces",)),
          ("  without: preallocated buffers (DM calls)", ("buffers",)),
          ("  without: forward sensitivities (AD thru map)", ("sensitivities",)),
          ("  without all five (about the code as first written)", ("blas", "coulomb", "pieces", "buffers", "sensitivities")))


def _clear() -> None:
    for cached in (problem.compiled, integrate.rk4_sample, integrate.dynamics, problem._sample_step,
                   integrate.accumulated):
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


fitting = sys.modules["estimation.fit"]  # the package's `fit` is the function
_compiled, _rk4_sample, _max_piece = problem.compiled, problem.rk4_sample, integrate.MAX_PIECE
_sum_squares = solver.sum_squares


def _blas_sum_squares(v: np.ndarray) -> float:
    v = np.ravel(v)
    return float(v @ v)


@contextmanager
def _without(levers: tuple[str, ...]) -> Iterator[None]:
    """Take the named speed levers out of `estimation` for the duration (caches cleared)."""
    if "blas" in levers:
        for module in (solver, result, fitting):
            module.sum_squares = _blas_sum_squares
    if "coulomb" in levers:
        problem.rk4_sample = lambda *args, **options: _rk4_sample(*args, **{**options, "coulomb": True})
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
        problem.rk4_sample, integrate.MAX_PIECE = _rk4_sample, _max_piece
        fitting.Bound, fitting.compiled = problem.Bound, _compiled
        for module in (solver, result, fitting):
            module.sum_squares = _sum_squares
        _clear()


def _first_and_cached(run: Callable[[], FitResult]) -> tuple[float, float, int, np.ndarray]:
    first, cached = run(), run()
    return first.seconds, cached.seconds, cached.iterations, np.array([cached.estimates[n] for n in FREE])


def _errors(values: np.ndarray) -> str:
    return "  ".join(f"{n} {100 * (v / getattr(TRUE, n) - 1):+8.4f} %" for n, v in zip(FREE, values))


def main() -> None:
    log = synthesize("chirp", TRUE, duration=10.0, amplitude=3.0, seed=0, signal_options=CHIRP)
    print(f"log: 10 s chirp 1-10 Hz, ±3 V, 1 kHz ({log.n} samples), noise 2e-5 m + 22.75 µm quantisation")
    print(f"truth: {', '.join(f'{n} = {getattr(TRUE, n)}' for n in FREE)}; start: the handout's values")

    # RK4 (one step per sample) against the exact ZOH discretisation at 1 kHz, same input
    x_rk4 = simulate(TRUE, log.t, log.vm, substeps=1)
    model = state_space(TRUE)
    Ad, Bd = c2d_zoh(model.A, model.B, log.Ts)
    x, worst = np.zeros(4), 0.0
    for k in range(log.n):
        worst = max(worst, float(np.max(np.abs(x[:2] - x_rk4[k, :2]))))
        x = Ad @ x + Bd[:, 0] * log.vm[k]
    print(f"RK4 (1 step / sample) vs exact ZOH over 10 s: max position difference {worst:.2e} m "
          f"(noise 2e-5 m): RK4 is accurate enough at 1 kHz\n")

    # What the exact Jacobian buys: finite differences through adaptive RK45 against finite
    # differences through the exact ZOH recursion, at the start, with least_squares' own step.
    y = np.column_stack([log.xc, log.x2])
    x0 = np.array([getattr(START, n) for n in FREE])
    steps = np.sqrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(x0))
    jac = {name: np.column_stack([(res(x0 + np.eye(3)[i] * steps[i], log.t, log.vm, y)
                                   - res(x0, log.t, log.vm, y)) / steps[i] for i in range(3)])
           for name, res in (("ivp", _residual_ivp), ("zoh", _residual_zoh))}
    err = np.linalg.norm(jac["ivp"] - jac["zoh"], axis=0) / np.linalg.norm(jac["zoh"], axis=0)
    print("least_squares' finite-difference Jacobian through solve_ivp (defaults) vs through the exact ZOH loop, "
          "column error: "
          + ", ".join(f"d/d{n} {100 * e:.0f} %" for n, e in zip(FREE, err)) + "\n")

    rows = [("ours (all levers)", *_first_and_cached(lambda: fit(log, START, FREE)))]
    rows.append(("ours: multiple shooting (0.5 s segments)",
                 *_first_and_cached(lambda: fit(log, START, FREE, shooting="multiple", segment=0.5))))
    if shutil.which("gcc") or shutil.which("cc"):
        rows.append(("ours with JIT (first call incl. C compile)",
                     *_first_and_cached(lambda: fit(log, START, FREE, jit=True))))
    for name, levers in LEVERS:
        with _without(levers):
            rows.append((name, *_first_and_cached(lambda: fit(log, START, FREE))))
    theta_b, sec_b, nfev_b = _scipy(_residual_zoh, log, None)
    rows.append(("(b) least_squares + numpy exact-ZOH loop", sec_b, None, nfev_b, theta_b))
    theta_a, sec_a, nfev_a = _scipy(_residual_ivp, log, None)
    rows.append(("(a) least_squares + solve_ivp (defaults, to its end)", sec_a, None, nfev_a, theta_a))
    theta_t, sec_t, nfev_t = _scipy(_residual_ivp, log, MAX_NFEV_TIGHT, TIGHT_RTOL)
    rows.append((f"(a') same, rtol {TIGHT_RTOL:g}, capped max_nfev={MAX_NFEV_TIGHT}", sec_t, None, nfev_t, theta_t))

    print("times in s; ratios: baseline time / ours (first call, then cached)")
    print(f"{'method':<52} {'first':>6} {'cached':>6} {'a/1st':>6} {'a/cch':>6} {'b/1st':>6} {'b/cch':>6} "
          f"{'it/nfev':>7}   errors vs truth")
    for name, sec, cached, its, theta in rows:
        ratios = " ".join(f"{base / t:6.1f}" if t else " " * 6 for base in (sec_a, sec_b) for t in (sec, cached))
        cached_s = f"{cached:6.3f}" if cached else " " * 6
        print(f"{name:<52} {sec:6.3f} {cached_s} {ratios} {its:7d}   {_errors(theta)}")
    first = fit(log, START, FREE)
    print(f"\nours also reports stderr: {', '.join(f'{n} ± {first.stderr[n]:.2g}' for n in FREE)}.")
    print(f"(a) with default tolerances stops after {nfev_a} evaluations where it started: its finite-difference "
          "Jacobian through adaptive RK45 across the held input's jumps is noise.")
    print("Not toggled above: the solver tests a full step with the Jacobian evaluation it needs next anyway "
          "(one residual evaluation fewer per iteration, about 10 % of the cached time); the multiple-shooting KKT "
          "solves go through OpenBLAS's threads, which on a loaded 2-core machine cost 2-3x there "
          "(OPENBLAS_NUM_THREADS=1 avoids it).")
    print(f"(a') at rtol {TIGHT_RTOL:g} was stopped by its cap ({nfev_t} evaluation(s), {sec_t:.1f} s) "
          "far from converged; its error is where it got to.")


if __name__ == "__main__":
    main()
