"""Move blocking (``MPC(..., blocks=...)``) against the unblocked MPC: closed-loop cost, step
time, and the exported C controller's size, side by side in one run.

Handout rig at 5 V, Ts = 0.01 s, Q = diag(10, 200, 0.5, 0.5), R = 0.05, as benchmarks/export.py:
S1 a closed loop on the exact discrete plant from rest with +-0.1 m target switches every
100 steps; S3 the same with du_max = 1 V/sample and a soft x_max = 0.102 m; and S3 slow, a
scenario where the horizon matters (on S1 and S3 N = 10 gives N = 50's cost): one step from
rest to 0.2 m, held, under du_max = 0.1 V/sample (50 samples from 0 to 5 V) and a soft
x_max = 0.21 m, which a 0.1 s prediction does not see coming. (With its target switching
every second instead, S3 slow's closed-loop cost is not what the controllers minimise: each
switch comes unannounced in the middle of a transient, and there the unblocked N = 50 came
out 30 % above the blocked ones.) Per scenario the
controllers are the unblocked MPC at N = 50, the MPC at N = 50 with the input held over 10
equal blocks of 5 samples, over 5 blocks of 10, and over 9 blocks growing along the
horizon (1, 1, 1, 2, 3, 5, 8, 13, 16 samples), and the unblocked MPC at N = 10 (10 decision
variables too, but a prediction of 0.1 s instead of 0.5 s).

Each runs its own closed loop; its cost is the MPC's stage cost summed over the run,
``sum_k (x_k - x_ref r_k)' Q (x_k - x_ref r_k) + R u_k²`` (x_ref = [1, 1, 0, 0]), beside the
IAE of the load cart (m·s) and, for S3, the largest position beyond x_max (m). Then, on that
loop's states: the Python step's median and p99 CPU time (µs, thread time, REPEATS fresh
controllers), the exported C step's (its ``lfjc_mpc_bench``, strict C99 -O2,
-ffp-contract=off, DAQP's dense path) and the largest |u_C - u_py| (V); code + data of the
objects (``size``, kB) and the RAM of one controller (sizeof its struct, kB), with the
Kalman filter (S1) or the one with an input-disturbance state (S3).

Run: ``python benchmarks/blocking.py`` (about two minutes; ``--quick``: one repetition, 200
steps; ``--out FILE``: write there instead). Writes ``benchmarks/results/blocking.txt``.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from export import BENCH, RESULTS, RIG, S3, STRICT, Ts, c_harness, header, us

from lfjc_opt.io.files import atomic_write_text
from mpc import MPC, KalmanFilter, export_c
from mpc.export.binding import build, compiler, object_sizes, struct_size

REPEATS = 3
#: (label, N, blocks) of each controller compared.
VARIANTS = (("N = 50", 50, None), ("N = 50, 10 blocks of 5", 50, 10), ("N = 50, 5 blocks of 10", 50, 5),
            ("N = 50, 9 growing blocks", 50, (1, 1, 1, 2, 3, 5, 8, 13, 16)), ("N = 10", 10, None))
#: (name, MPC options, Kalman filter with a disturbance state, target amplitude (m), steps
#: between the target's sign switches (None: held)).
SCENARIOS = (("S1", {}, False, 0.1, 100), ("S3", S3, True, 0.1, 100),
             ("S3 slow", dict(du_max=0.1, x_max=0.21), True, 0.2, None))


def controller(N: int, blocks, options: dict) -> MPC:
    return MPC(RIG, Ts=Ts, N=N, Q=BENCH[0], R=BENCH[1], deadline=math.inf, blocks=blocks, **options)


def closed_loop(m: MPC, steps: int, amplitude: float, switch: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """States (K, 4), targets (K,) and moves (K,) of `m` on the exact discrete plant, the target
    switching between +-`amplitude` (m) every `switch` steps (None: held at +`amplitude`)."""
    x, xs, rs, u = np.zeros(4), np.zeros((steps, 4)), np.zeros(steps), np.zeros(steps)
    for k in range(steps):
        xs[k], rs[k] = x, amplitude if switch is None or (k // switch) % 2 == 0 else -amplitude
        u[k] = m.step(x, rs[k])
        x = m.Ad @ x + m.Bd[:, 0] * u[k]
    return xs, rs, u


def loop_figures(m: MPC, xs: np.ndarray, rs: np.ndarray, u: np.ndarray, x_max: float | None) -> dict[str, float]:
    e = xs - np.outer(rs, [1.0, 1.0, 0.0, 0.0])
    cost = float(np.einsum("ki,ij,kj->", e, m.Q, e) + m.R * np.sum(u ** 2))
    beyond = 0.0 if x_max is None else float(max(np.abs(xs[:, :2]).max() - x_max, 0.0))
    return {"cost": cost, "iae": float(np.sum(np.abs(xs[:, 1] - rs)) * Ts), "beyond": beyond,
            "du": float(np.abs(np.diff(np.concatenate([[0.0], u]))).max())}


def python_times(N: int, blocks, options: dict, xs: np.ndarray, rs: np.ndarray, repeats: int) -> np.ndarray:
    """The Python step's CPU time (s) on the states, `repeats` fresh controllers."""
    cpu = []
    for _ in range(repeats):
        m = controller(N, blocks, options)
        for x, r in zip(xs, rs):
            c0 = time.thread_time()
            m.step(x, r)
            cpu.append(time.thread_time() - c0)
    return np.array(cpu)


def exported(m: MPC, kf: KalmanFilter, directory: Path) -> tuple[Path, int, int]:
    """The export of `m` built with its bench: the folder, code + data and RAM (bytes)."""
    export_c(m, directory, estimator=kf)
    build(directory, "bench", f"CFLAGS={STRICT.format('-O2')}", "DAQP_FEATURES=dense")
    return directory, sum(object_sizes(directory).values()), struct_size(directory)


def scenario(name: str, options: dict, disturbance: bool, amplitude: float, switch: int | None, steps: int,
             repeats: int, root: Path) -> list[str]:
    lines = [f"\n{name} ({steps} steps; cost: sum of the stage cost; µs: Python and C step median, p99 of the CPU "
             f"time, {repeats} repetitions; kB: code + data -O2, RAM)",
             f"  {'controller':26s} {'n_z':>4s} {'cost':>8s} {'IAE m·s':>8s} {'beyond m':>9s} {'max|du| V':>9s} "
             f"{'Python µs':>15s} {'C µs':>13s} {'|u_C-u_py| V':>12s} {'code+data':>9s} {'RAM':>7s}"]
    base = None
    for label, N, blocks in VARIANTS:
        m = controller(N, blocks, options)
        xs, rs, u = closed_loop(m, steps, amplitude, switch)
        fig = loop_figures(m, xs, rs, u, options.get("x_max"))
        py = us(python_times(N, blocks, options, xs, rs, repeats))
        directory, flash, ram = exported(m, KalmanFilter(RIG, Ts, disturbance=disturbance),
                                         root / f"{name}{len(lines)}")
        out = c_harness(directory, xs, rs, repeats)
        c_med, c_p99 = us(out[:, :, 2])[:2]
        gap = float(np.max(np.abs(out[:, :, 0] - u)))
        base = base or fig["cost"]                      # the first variant's: N = 50 unblocked
        lines.append(f"  {label:26s} {m.qp.n - m.qp.n_slack:4d} {fig['cost']:8.2f} {fig['iae']:8.4f} "
                     f"{fig['beyond']:9.1e} {fig['du']:9.3f} {py[0]:7.1f} {py[1]:7.1f} {c_med:6.1f} {c_p99:6.1f} "
                     f"{gap:12.1e} {flash / 1024:7.1f} {ram / 1024:7.1f}")
        lines[-1] += f"   cost / N = 50's {fig['cost'] / base:.3f}"
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--quick", action="store_true", help="one repetition, 200 steps")
    parser.add_argument("--out", type=Path, default=RESULTS / "blocking.txt", help="the results file")
    args = parser.parse_args()
    if compiler() is None:
        raise SystemExit("benchmarks/blocking.py needs a C compiler (cc)")
    repeats, steps = (1, 200) if args.quick else (REPEATS, 500)
    lines = header("Move blocking vs the unblocked MPC", "read the CPU times side by side", "-O2",
                   f", Q = diag{BENCH[0]}, R = {BENCH[1]}")
    print("\n".join(lines), flush=True)
    with warnings.catch_warnings(), tempfile.TemporaryDirectory(prefix="lfjc_blocking_bench_") as tmp:
        warnings.simplefilter("ignore")
        for name, options, disturbance, amplitude, switch in SCENARIOS:
            block = scenario(name, options, disturbance, amplitude, switch, steps, repeats, Path(tmp))
            print("\n".join(block), flush=True)
            lines += block
    atomic_write_text(args.out, "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
