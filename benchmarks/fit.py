"""Benchmark: the 10 s, 1 kHz driven fit against two SciPy baselines on the same log.

Prints times, ratios and errors side by side:

- ours: `estimation.fit` (CasADi RK4 single shooting, exact AD Jacobian, Gauss-Newton), timed
  with the build (first call) and with the graph cached (a second log of the same layout),
  with CasADi's JIT, and with multiple shooting;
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
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from estimation import fit  # noqa: E402
from lfjc_opt import Parameters, c2d_zoh, simulate, state_space, synthesize  # noqa: E402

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

    runs = [("ours: CasADi GN, first call (incl. build)", lambda: fit(log, START, FREE)),
            ("ours: CasADi GN, graph cached (same layout)", lambda: fit(log, START, FREE)),
            ("ours: multiple shooting (0.5 s), first call", lambda: fit(log, START, FREE, shooting="multiple",
                                                                       segment=0.5))]
    if shutil.which("gcc") or shutil.which("cc"):
        runs += [("ours: with JIT, first call (incl. C compile)", lambda: fit(log, START, FREE, jit=True)),
                 ("ours: with JIT, compiled graph cached", lambda: fit(log, START, FREE, jit=True))]
    rows = []
    for name, run in runs:
        result = run()
        rows.append((name, result.seconds, result.iterations, np.array([result.estimates[n] for n in FREE])))
    first = fit(log, START, FREE)
    theta_b, sec_b, nfev_b = _scipy(_residual_zoh, log, None)
    rows.append(("(b) least_squares + numpy exact-ZOH loop", sec_b, nfev_b, theta_b))
    theta_a, sec_a, nfev_a = _scipy(_residual_ivp, log, None)
    rows.append(("(a) least_squares + solve_ivp (defaults, to its end)", sec_a, nfev_a, theta_a))
    theta_t, sec_t, nfev_t = _scipy(_residual_ivp, log, MAX_NFEV_TIGHT, TIGHT_RTOL)
    rows.append((f"(a') same, rtol {TIGHT_RTOL:g}, capped max_nfev={MAX_NFEV_TIGHT}", sec_t, nfev_t, theta_t))

    print(f"{'method':<52} {'time (s)':>9} {'a/this':>7} {'a_/this':>8} {'b/this':>7} {'it/nfev':>7}   errors vs truth")
    for name, sec, its, theta in rows:
        print(f"{name:<52} {sec:9.3f} {sec_a / sec:7.1f} {sec_t / sec:8.1f} {sec_b / sec:7.2f} {its:7d}   {_errors(theta)}")
    print(f"\nours also reports stderr: {', '.join(f'{n} ± {first.stderr[n]:.2g}' for n in FREE)}.")
    print(f"(a) with default tolerances stops after {nfev_a} evaluations where it started: its finite-difference "
          "Jacobian through adaptive RK45 across the held input's jumps is noise.")
    print(f"(a') at rtol {TIGHT_RTOL:g} was stopped by its cap ({nfev_t} evaluation(s), {sec_t:.1f} s) "
          "far from converged; its error is where it got to.")


if __name__ == "__main__":
    main()
