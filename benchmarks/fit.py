"""Benchmark: the 10 s, 1 kHz driven fit against two SciPy baselines on the same log.

Prints times, ratios and errors side by side:

- ours: `estimation.fit` (CasADi RK4 single shooting, exact AD Jacobian, Gauss-Newton), timed
  with the build (first call) and with the graph cached (a second log of the same layout),
  with CasADi's JIT, and with multiple shooting;
- (a) `scipy.optimize.least_squares` around `scipy.integrate.solve_ivp` (RK45 with the held
  input, default tolerances, finite-difference Jacobian): what most users write; capped at
  ``MAX_NFEV_IVP`` function evaluations so the benchmark ends;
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
MAX_NFEV_IVP = 8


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


def _residual_ivp(theta: np.ndarray, t: np.ndarray, u: np.ndarray, y: np.ndarray) -> np.ndarray:
    model = state_space(_rig(theta))
    A, B, Ts = model.A, model.B[:, 0], t[1] - t[0]

    def rhs(tt: float, x: np.ndarray) -> np.ndarray:
        return A @ x + B * u[min(int(tt / Ts), u.size - 1)]

    sol = solve_ivp(rhs, (t[0], t[-1]), np.zeros(4), t_eval=t)
    return (sol.y[:2].T - y).ravel()


def _scipy(residual, log, max_nfev: int | None) -> tuple[np.ndarray, float, int]:  # noqa: ANN001
    y = np.column_stack([log.xc, log.x2])
    x0 = np.array([getattr(START, n) for n in FREE])
    t0 = time.perf_counter()
    sol = least_squares(residual, x0, bounds=(0.0, np.inf), x_scale=x0, max_nfev=max_nfev,
                        args=(log.t, log.vm, y))
    return sol.x, time.perf_counter() - t0, sol.nfev


def _errors(values: np.ndarray) -> str:
    return "  ".join(f"{n} {100 * (v / getattr(TRUE, n) - 1):+8.4f} %" for n, v in zip(FREE, values))


def main() -> None:
    log = synthesize("chirp", TRUE, duration=10.0, amplitude=3.0, seed=0, signal_options=CHIRP)
    other = synthesize("chirp", TRUE, duration=10.0, amplitude=3.0, seed=1, signal_options=CHIRP)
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

    rows = []
    first = fit(log, START, FREE)
    rows.append(("ours: CasADi GN, first call (incl. build)", first.seconds, first.iterations,
                 np.array([first.estimates[n] for n in FREE])))
    cached = fit(other, START, FREE)
    again = fit(log, START, FREE)
    rows.append(("ours: CasADi GN, graph cached", again.seconds, again.iterations,
                 np.array([again.estimates[n] for n in FREE])))
    ms = fit(log, START, FREE, shooting="multiple", segment=0.5)
    rows.append(("ours: multiple shooting (0.5 s), first call", ms.seconds, ms.iterations,
                 np.array([ms.estimates[n] for n in FREE])))
    if shutil.which("gcc") or shutil.which("cc"):
        jit_first = fit(log, START, FREE, jit=True)
        jit = fit(other, START, FREE, jit=True)
        jit = fit(log, START, FREE, jit=True)
        rows.append(("ours: with JIT, first call (incl. C compile)", jit_first.seconds, jit_first.iterations,
                     np.array([jit_first.estimates[n] for n in FREE])))
        rows.append(("ours: with JIT, compiled graph cached", jit.seconds, jit.iterations,
                     np.array([jit.estimates[n] for n in FREE])))
    del cached
    theta_b, sec_b, nfev_b = _scipy(_residual_zoh, log, None)
    rows.append(("(b) least_squares + numpy exact-ZOH loop", sec_b, nfev_b, theta_b))
    theta_a, sec_a, nfev_a = _scipy(_residual_ivp, log, MAX_NFEV_IVP)
    rows.append((f"(a) least_squares + solve_ivp (max_nfev={MAX_NFEV_IVP})", sec_a, nfev_a, theta_a))

    print(f"{'method':<48} {'time (s)':>9} {'a / it':>8} {'b / it':>8} {'iter/nfev':>9}   errors vs truth")
    for name, sec, its, theta in rows:
        print(f"{name:<48} {sec:9.3f} {sec_a / sec:8.1f} {sec_b / sec:8.2f} {its:9d}   {_errors(theta)}")
    print(f"\nours also reports stderr: {', '.join(f'{n} ± {first.stderr[n]:.2g}' for n in FREE)}; "
          f"(a) ran {nfev_a} evaluations and stopped at its cap, its error is where it got to.")


if __name__ == "__main__":
    main()
