"""Speed and size of the MPC exported as C, beside the Python step and DAQP's own Python API
on the same QPs.

Handout rig at 5 V, Ts = 0.01 s, N = 50, weights Q = diag(10, 200, 0.5, 0.5), R = 0.05 unless
a row says otherwise; scenarios as benchmarks/mpc_step.py: S1 a 500-step closed loop on the
exact discrete plant with +-0.1 m target switches every 100 steps; S2 300 random states
(x in U([-0.2, 0.2]^2 x [-1, 1]^2), r in U(-0.2, 0.2)) one after another; S3 S1 with du_max =
1 V/sample and a soft x_max = 0.102 m; and S2 with the package's default weights.

Per repetition: the C harness (the exported ``<name>_bench``: its own process, clock_gettime
around each ``step_state``, strict C99 with -ffp-contract=off, DAQP's dense path) over the
scenario's states, then the Python contenders interleaved state by state: this MPC's step,
and DAQP's Python API on the same QP in DAQP's form (set up once; f and the bounds updated,
solve), with DAQP's own solve_time from its info. Times in µs: median, p99, max of the wall
time (p99 of the thread's CPU time beside it: the wall p99 and max include preemptions by
other processes on a shared machine). Then code + data of the objects (``size``) and the RAM
of one controller (sizeof its struct) per configuration, the general rows (and DAQP's scaled
form of them) as constants and built at init (``rows="init"``), S3 also with 10 blocks of 5
samples (``MPC(blocks=10)``), and the targets it is held to. S3 also by state class: cold
(each random state from a reset), rate-limited (pairs of random states from a reset, the
second timed) and warm (its closed loop), the C step beside DAQP's own solve_time and the
Python step (and the C step with DAQP's files compiled as its own setup.py does,
``DAQP_CFLAGS`` = :data:`mpc.export.generate.WHEEL_FLAGS`), the moves compared with Python's and Python's with those of Python run with
another OpenBLAS kernel (the reference's own last-bit spread). It says whether
``arm-none-eabi-gcc`` is installed; it builds for the host only.

Run: ``python benchmarks/export.py`` (about two minutes; ``--quick``: one repetition, shorter
scenarios). Writes ``benchmarks/results/export.txt`` (atomically).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.metadata
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import daqp
import numpy as np

from lfjc_opt import Parameters
from lfjc_opt.io.files import atomic_write_text
from mpc import DEFAULT_Q, DEFAULT_R, MPC, KalmanFilter, export_c
from mpc.export.binding import ExportedLibrary, build, compiler, object_sizes
from mpc.export.generate import WHEEL_FLAGS
from mpc.qp.condensed import scalar_r
from mpc.solvers.daqp import DAQPForm

Ts, U_MAX, REPEATS = 0.01, 5.0, 3
BENCH = ((10.0, 200.0, 0.5, 0.5), 0.05)
S3 = dict(du_max=1.0, x_max=0.102)
RIG = dataclasses.replace(Parameters.handout(), v_max=U_MAX)
RESULTS = Path(__file__).resolve().parent / "results"
STRICT = "-std=c99 {} -Wall -Wextra -Werror -pedantic -ffp-contract=off"


def controller(weights=BENCH, **options) -> MPC:
    return MPC(RIG, Ts=Ts, N=50, Q=weights[0], R=weights[1], deadline=math.inf, **options)


def closed_loop(steps: int, **options) -> tuple[np.ndarray, np.ndarray]:
    """States (K, 4) and targets (K,) of a closed loop on the exact discrete plant."""
    m = controller(**options)
    x, xs, rs = np.zeros(4), [], []
    for k in range(steps):
        xs.append(x)
        rs.append(0.1 if (k // 100) % 2 == 0 else -0.1)
        x = m.Ad @ x + m.Bd[:, 0] * m.step(x, rs[-1])
    return np.array(xs), np.array(rs)


def random_states(steps: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    return rng.uniform(-1, 1, (steps, 4)) * [0.2, 0.2, 1.0, 1.0], rng.uniform(-0.2, 0.2, steps)


def raw_daqp(m: MPC):
    """DAQP's Python API on m's QP in DAQP's form: step(x, r, u_prev, cold) -> (solve_time,
    iterations); `cold`: from an empty active set (as after the controller's reset)."""
    qp, form = m.qp, DAQPForm(m.qp)
    model = daqp.Model()
    blower, bupper = form.bounds(qp.l0, qp.u0)
    model.setup(form.H, np.zeros(form.nc), form.A, bupper.copy(), blower.copy(), sense=form.sense.copy())
    if qp.n_slack:
        model.soft_weights(rho_l=form.rho, rho_u=form.rho, w_l=form.w, w_u=form.w)
    Qs, Ls, Us = scalar_r(qp.Qp)[:form.nc], scalar_r(qp.Lp), scalar_r(qp.Up)
    ps = np.zeros(7)

    def step(x, r, u_prev, cold=False):
        ps[:4], ps[4], ps[5] = x, min(max(r, -m.r_max), m.r_max), u_prev
        lo, hi = form.bounds(qp.l0 + Ls @ ps, qp.u0 + Us @ ps)
        if cold:
            model.update(f=Qs @ ps, bupper=hi, blower=lo, sense=form.sense.copy())
        else:
            model.update(f=Qs @ ps, bupper=hi, blower=lo)
        _, _, _, info = model.solve()
        return info["solve_time"], info["iterations"]
    return step


def export_build(m: MPC, directory: Path, target: str, opt: str = "-O2", features: str = "dense",
                 estimator: KalmanFilter | None = None, rows: str = "const", daqp_cflags: str = "") -> Path:
    export_c(m, directory, estimator=estimator, rows=rows)
    subprocess.run(["make", "-s", "clean"], cwd=directory, check=True)
    return build(directory, target, f"CFLAGS={STRICT.format(opt)}", f"DAQP_FEATURES={features}",
                 f"DAQP_CFLAGS={daqp_cflags}")


def c_harness(directory: Path, xs: np.ndarray, rs: np.ndarray, repeats: int, every: int = 0) -> np.ndarray:
    """(repeats, K, 5): u, wall s, CPU s, return value, iterations per step (see bench.c.in);
    `every` > 0: the controller reset before every every-th state."""
    with tempfile.TemporaryDirectory() as tmp:
        fin, fout = Path(tmp) / "in.bin", Path(tmp) / "out.bin"
        np.hstack([xs, rs[:, None]]).astype(float).tofile(fin)
        subprocess.run([str(directory / "lfjc_mpc_bench"), str(fin), str(fout), str(repeats), str(every)],
                       check=True, stdout=subprocess.DEVNULL)
        return np.fromfile(fout).reshape(repeats, len(xs), 5)


def us(t) -> tuple[float, float, float]:
    t = 1e6 * np.asarray(t)
    return float(np.median(t)), float(np.percentile(t, 99)), float(t.max())


def fmt(t) -> str:
    return "{:8.1f} {:8.1f} {:8.1f}".format(*us(t))


def run(name: str, xs, rs, weights, options, repeats: int, root: Path) -> tuple[list[str], dict]:
    tag = name.split()[0] + ("d" if weights != BENCH else "")
    m = controller(weights, **options)
    c_out = {opt: c_harness(export_build(m, root / f"{tag}{opt}", "bench", opt), xs, rs, repeats)
             for opt in ("-O2", "-O3")}
    py_wall, py_cpu, raw_wall, raw_solve, iters, u_py = [], [], [], [], [], []
    for _ in range(repeats):
        m = controller(weights, **options)
        raw, u_prev = raw_daqp(m), 0.0
        for x, r in zip(xs, rs):
            t0, c0 = time.perf_counter(), time.thread_time()
            u = m.step(x, r)
            py_cpu.append(time.thread_time() - c0)
            py_wall.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            solve_time, it = raw(x, r, u_prev)
            raw_wall.append(time.perf_counter() - t0)
            raw_solve.append(solve_time)
            iters.append(it)
            u_prev = u
            u_py.append(u)
    u_py = np.array(u_py).reshape(repeats, -1)
    lines = [f"\n{name} ({len(xs)} states x {repeats} repetitions; µs: median, p99, max)"]
    for opt, out in c_out.items():
        lines.append(f"  C step ({opt}, strict)            {fmt(out[:, :, 1])}   CPU p99 {us(out[:, :, 2])[1]:7.1f}"
                     f"   max|u_C - u_py| {np.max(np.abs(out[:, :, 0] - u_py)):.1e} V, iterations max "
                     f"{int(out[:, :, 4].max())}")
    lines += [f"  Python MPC.step                   {fmt(py_wall)}   CPU p99 {us(py_cpu)[1]:7.1f}",
              f"  DAQP Python API update+solve      {fmt(raw_wall)}   iterations median {np.median(iters):.0f}, "
              f"max {max(iters)}",
              f"  DAQP's own solve_time (its info)  {fmt(raw_solve)}"]
    c = c_out["-O2"]
    fig = {"c": us(c[:, :, 1]), "py": us(py_wall), "raw": us(raw_wall), "solve": us(raw_solve),
           "du": float(max(np.max(np.abs(o[:, :, 0] - u_py)) for o in c_out.values()))}
    lines.append(f"  ratios (-O2): Python step / C median {fig['py'][0] / fig['c'][0]:.2f}; C / DAQP API call "
                 f"median {fig['c'][0] / fig['raw'][0]:.2f}, p99 {fig['c'][1] / fig['raw'][1]:.2f}; C / DAQP "
                 f"solve_time median {fig['c'][0] / fig['solve'][0]:.2f}")
    return lines, fig


def state_classes(k1: int, k2: int) -> dict[str, tuple[np.ndarray, np.ndarray, int]]:
    """S3's state classes: name -> (states, targets, reset period). Cold: each random state
    from a reset (u_prev = 0, empty active set); rate-limited: pairs of random states from a
    reset, the second one timed (its rate rows start from the first one's move); warm: the
    S3 closed loop (every step from the previous one)."""
    xs, rs = random_states(2 * k2)
    return {"cold": (xs[:k2], rs[:k2], 1), "rate-limited": (xs, rs, 2), "warm": (*closed_loop(k1, **S3), 0)}


#: The OpenBLAS kernel of the reference's second run: without fused multiply-adds, as valid as
#: the default one (numpy's OpenBLAS picks its kernel at run time; OPENBLAS_CORETYPE names one).
OTHER_KERNEL = "Nehalem"


def python_moves(xs, rs, every: int) -> np.ndarray:
    """The Python step's moves on the states `xs`, targets `rs`, reset every `every`-th state."""
    m, out = controller(**S3), []
    for i, (x, r) in enumerate(zip(xs, rs)):
        if every > 0 and i % every == 0:
            m.reset()
        out.append(m.step(x, r))
    return np.array(out)


def other_kernel_moves(xs, rs, every: int) -> np.ndarray:
    """:func:`python_moves` in a process whose OpenBLAS runs its :data:`OTHER_KERNEL` kernel."""
    with tempfile.TemporaryDirectory() as tmp:
        fin, fout = Path(tmp) / "in.npy", Path(tmp) / "out.npy"
        np.save(fin, np.hstack([xs, rs[:, None]]))
        env = dict(os.environ, OPENBLAS_CORETYPE=OTHER_KERNEL)
        subprocess.run([sys.executable, __file__, "--moves", str(fin), str(fout), str(every)], env=env, check=True)
        return np.load(fout)


def run_class(name: str, xs, rs, every: int, repeats: int, root: Path) -> tuple[list[str], dict]:
    """One S3 state class: the C step (-O2, strict), DAQP's own solve and the Python step side by
    side, their moves compared."""
    m = controller(**S3)
    c = c_harness(export_build(m, root / f"class{every}", "bench"), xs, rs, repeats, every)
    wheel = c_harness(export_build(m, root / f"wheel{every}", "bench", daqp_cflags=WHEEL_FLAGS), xs, rs, repeats, every)
    timed = np.arange(len(xs)) % 2 == 1 if every == 2 else np.ones(len(xs), bool)
    py_wall, solve, u_py = [], [], []
    for _ in range(repeats):
        m = controller(**S3)
        raw, u_prev = raw_daqp(m), 0.0
        for i, (x, r) in enumerate(zip(xs, rs)):
            cold = every > 0 and i % every == 0
            if cold:
                m.reset()
                u_prev = 0.0
            t0 = time.perf_counter()
            u = m.step(x, r)
            py_wall.append(time.perf_counter() - t0)
            solve.append(raw(x, r, u_prev, cold or i == 0)[0])
            u_prev = u
            u_py.append(u)
    mask = np.tile(timed, repeats)
    u_py = np.array(u_py).reshape(repeats, -1)
    ct, st, pt = c[:, :, 1][:, timed], np.array(solve)[mask], np.array(py_wall)[mask]
    du = float(np.max(np.abs(c[:, :, 0] - u_py)))
    floor = float(np.max(np.abs(other_kernel_moves(xs, rs, every) - u_py[0])))
    fig = {"c": us(ct), "solve": us(st), "py": us(pt), "du": du, "floor": floor, "wheel": us(wheel[:, :, 1][:, timed]),
           "du_wheel": float(np.max(np.abs(wheel[:, :, 0] - u_py)))}
    line = (f"  S3 {name:13s} C {fig['c'][0]:7.1f} {fig['c'][1]:7.1f} | DAQP solve {fig['solve'][0]:7.1f} "
            f"{fig['solve'][1]:7.1f} | Python {fig['py'][0]:7.1f} {fig['py'][1]:7.1f} | C / DAQP solve "
            f"{fig['c'][0] / fig['solve'][0]:.2f} {fig['c'][1] / fig['solve'][1]:.2f} | max|u_C - u_py| {du:.1e} V, "
            f"Python with OpenBLAS's {OTHER_KERNEL} kernel {floor:.1e} V")
    wheel_line = (f"  {'':16s} C, DAQP with its wheel's flags {fig['wheel'][0]:7.1f} {fig['wheel'][1]:7.1f} | C / DAQP "
                  f"solve {fig['wheel'][0] / fig['solve'][0]:.2f} {fig['wheel'][1] / fig['solve'][1]:.2f} | "
                  f"max|u_C - u_py| {fig['du_wheel']:.1e} V")
    return [line, wheel_line], fig


def sizes(root: Path) -> tuple[list[str], dict]:
    lines = ["\nCode + data (`size` of the objects, kB; text holds the constants, data and bss are 0) and RAM "
             "(sizeof the controller struct), N = 50"]
    found = {}
    configs = (("S1/S2 (box), no estimator", {}, None, "const"),
               ("S1/S2 (box), Kalman filter", {}, KalmanFilter(RIG, Ts), "const"),
               ("S3 (rate + soft x), KF + d", S3, KalmanFilter(RIG, Ts, disturbance=True), "const"),
               ("S3, rows built at init", S3, KalmanFilter(RIG, Ts, disturbance=True), "init"),
               ("S3, 10 blocks of 5", {**S3, "blocks": 10}, KalmanFilter(RIG, Ts, disturbance=True), "const"))
    for label, options, kf, rows in configs:
        m = controller(**options)
        d = root / f"size{len(found)}"
        for opt, features in (("-O2", "dense"), ("-Os", "dense"), ("-O2", "all")):
            export_build(m, d, "all", opt, features, kf, rows)
            obj = object_sizes(d)
            own = obj.pop("lfjc_mpc.o")
            total = own + sum(obj.values())
            found[(label, opt, features)] = total
            lines.append(f"  {label:28s} {opt} DAQP {features:5s}: lfjc_mpc.o {own / 1024:6.1f}, DAQP "
                         f"{sum(obj.values()) / 1024:5.1f}, total {total / 1024:6.1f} kB")
        lib = ExportedLibrary(export_build(m, d, "shared", estimator=kf, rows=rows))
        dims = lib.dims
        nt, m_a = dims["NC"] + dims["NS"], dims["M"] - dims["MS"]
        daqp_m, daqp_l = 8 * m_a * dims["NC"], 8 * (nt + 1) * (nt + 2) // 2
        found[(label, "ram")] = lib.size
        where = "constant data" if dims["LDP_IN_FLASH"] else "in the struct"
        lines.append(f"  {label:28s} RAM {lib.size / 1024:.1f} kB, of which DAQP's LDL factor of up to {nt} rows "
                     f"{daqp_l / 1024:.1f} kB; its M ({m_a} x {dims['NC']}, {daqp_m / 1024:.1f} kB) {where}")
    cross = shutil.which("arm-none-eabi-gcc")
    lines.append("  Cortex-M4/M7 (arm-none-eabi-gcc): " + (cross if cross else
                 "not installed here (Debian's gcc-arm-none-eabi): no Thumb sizes in this run"))
    return lines, found


def targets(fig: dict, size: dict) -> list[str]:
    def mark(ok: bool) -> str:
        return "yes" if ok else "NO"
    s1 = fig["S1"]["c"]
    lines = ["\nTargets",
             f"  every move within 1e-9 V of Python's: max {max(f['du'] for f in fig.values()):.1e} V "
             f"({mark(all(f['du'] <= 1e-9 for f in fig.values()))})",
             f"  S1 C median <= 10 µs, p99 <= 40 µs: {s1[0]:.1f}, {s1[1]:.1f} ({mark(s1[0] <= 10 and s1[1] <= 40)})"]
    for name in ("S2", "S3", "S2 default weights"):
        f = fig[name]
        ratio, faster = f["c"][0] / f["raw"][0], f["py"][0] / f["c"][0]
        lines.append(f"  {name}: C / DAQP API {ratio:.2f} (<= 1.1: {mark(ratio <= 1.1)}); Python / C {faster:.2f} "
                     f"(>= 1.5: {mark(faster >= 1.5)})")
    for name in ("cold", "rate-limited", "warm"):
        f = fig[f"S3 {name}"]
        ratio = max(f["c"][0] / f["solve"][0], f["c"][1] / f["solve"][1])
        lines.append(f"  S3 {name}: max|u_C - u_py| {f['du']:.1e} V (<= 1e-9: {mark(f['du'] <= 1e-9)}); C / DAQP's "
                     f"own solve, the larger of median and p99, {ratio:.2f} (<= 1.1: {mark(ratio <= 1.1)})")
    for label in ("S3 (rate + soft x), KF + d", "S3, rows built at init", "S3, 10 blocks of 5"):
        ram, flash = size[(label, "ram")], size[(label, "-O2", "dense")]
        lines.append(f"  {label}: code + data <= 100 kB: {flash / 1024:.1f} kB ({mark(flash <= 102400)}); "
                     f"RAM <= 64 kB: {ram / 1024:.1f} kB ({mark(ram <= 65536)})")
    box = size[("S1/S2 (box), Kalman filter", "-O2", "dense")]
    lines.append(f"  code + data <= 100 kB at N = 50 (-O2, default build): S1/S2 {box / 1024:.1f} kB ({mark(box <= 102400)})")
    return lines


def header(title: str, read: str, levels: str, settings: str) -> list[str]:
    """The two first lines of a C benchmark's results: `title` with the machine, Python and DAQP
    versions and what to `read`; the C compiler with the strict flags at `levels`, then the
    shared settings and `settings`."""
    cc = subprocess.run([compiler(), "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    return [f"{title}, {platform.processor() or platform.machine()} ({os.cpu_count()} cores), python "
            f"{platform.python_version()}, daqp {importlib.metadata.version('daqp')}; a shared machine: {read}",
            f"C: {cc}, {STRICT.format(levels)}, DAQP's dense path; Ts = {Ts} s, u_max = {U_MAX} V{settings}"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--quick", action="store_true", help="one repetition, shorter scenarios")
    parser.add_argument("--moves", nargs=3, metavar=("IN", "OUT", "EVERY"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.moves:                  # the reference's moves in this process (see other_kernel_moves)
        states = np.load(args.moves[0])
        np.save(args.moves[1], python_moves(states[:, :4], states[:, 4], int(args.moves[2])))
        return
    if compiler() is None:
        raise SystemExit("benchmarks/export.py needs a C compiler (cc)")
    repeats = 1 if args.quick else REPEATS
    k1, k2 = (200, 100) if args.quick else (500, 300)
    lines = header("Exported C step vs Python", "read the CPU p99 and the ratios", "-O2 | -O3",
                   f", N = 50, Q = diag{BENCH[0]}, R = {BENCH[1]} unless named")
    print("\n".join(lines), flush=True)
    fig = {}
    with warnings.catch_warnings(), tempfile.TemporaryDirectory(prefix="lfjc_export_bench_") as tmp:
        warnings.simplefilter("ignore")
        root = Path(tmp)
        for name, (xs, rs), weights, options in (
                ("S1", closed_loop(k1), BENCH, {}), ("S2", random_states(k2), BENCH, {}),
                ("S3", closed_loop(k1, **S3), BENCH, S3),
                ("S2 default weights", random_states(k2), (DEFAULT_Q, DEFAULT_R), {})):
            block, fig[name] = run(name, xs, rs, weights, options, repeats, root)
            print("\n".join(block), flush=True)
            lines += block
        block = ["\nS3 by state class (µs: median, p99 of the wall time; C -O2 strict; "
                 f"{repeats} repetitions)"]
        for name, (xs, rs, every) in state_classes(k1, k2).items():
            more, fig[f"S3 {name}"] = run_class(name, xs, rs, every, repeats, root)
            block += more
        print("\n".join(block), flush=True)
        lines += block
        block, size = sizes(root)
    print("\n".join(block), flush=True)
    lines += block
    block = targets(fig, size)
    print("\n".join(block))
    lines += block
    atomic_write_text(RESULTS / "export.txt", "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
