"""Throughput of the Monte-Carlo robustness study on each executor, side by side in one run.

Rigs: N_RIGS drawn around the handout's rig with a fit-like covariance (Ks ± 2 N/m, Beq1 ±
0.1 N·s/m, Beq2 ± 0.02 N·s/m, Mc2 ± 0.01 kg); each runs the 0.1 m step for 3 s at Ts = 0.01 s
under the MPC (N = 50) and the clipped LQR, both built on the nominal model, with the default
sensor and Kalman filter. Executors: in this process (the baseline), the local process pool
and a Dask LocalCluster, each with 1 and 2 workers, the same rigs and seed.

Figures per executor: wall time with and without its start-up, closed-loop seconds simulated
per wall second, the ratio of its time to the in-process time divided by its workers (1.0 is
perfect scaling), and whether its summary table equals the in-process one. Then the per-task
overhead of each executor (a no-op task, round trip), the time to build the controllers of
a chunk, where a closed-loop run spends its time (cProfile of a few rigs), and what a
16-worker cluster would need per sample. The machine's load average is printed with every
timing: on a shared machine compare the ratios, not the seconds.

Run: ``python benchmarks/robustness.py`` (about 3 min on 2 idle cores; ``--n 200`` for a
quick look). Writes ``benchmarks/results/robustness.txt`` and ``.json`` (atomically).
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pickle
import platform
import pstats
import time
from pathlib import Path

import numpy as np

from lfjc_opt import Parameters
from lfjc_opt.io.files import atomic_write_text
from lfjc_opt.parallel.executors import DaskCluster, InProcess, ProcessPool
from lfjc_opt.rig.sampling import sample_parameters
from mpc.robustness.study import RobustnessSettings, Scenario, run_chunk, run_robustness
from mpc.robustness.summary import TIMING_METRICS

RESULTS = Path(__file__).resolve().parent / "results"
N_RIGS, SEED, CHUNK = 1000, 1, 20
NAMES = ("Ks", "Beq1", "Beq2", "Mc2")
STD = np.array([2.0, 0.1, 0.02, 0.01])
CORRELATION = np.array([[1.0, 0.2, 0.5, 0.3], [0.2, 1.0, 0.0, 0.0], [0.5, 0.0, 1.0, 0.1], [0.3, 0.0, 0.1, 1.0]])
TARGET_SECONDS, TARGET_RATIO = 60.0, 1.3


def _noop(x: int) -> int:
    return x


def rigs(n: int) -> tuple[Parameters, list[Parameters]]:
    """The nominal rig and `n` rigs drawn around it."""
    nominal = Parameters.handout()
    mean = np.array([getattr(nominal, k) for k in NAMES])
    return nominal, sample_parameters(nominal, NAMES, mean, np.outer(STD, STD) * CORRELATION, n, SEED)


def timed_study(label: str, make, nominal, rig_list, scenario) -> dict:
    """Run the study on a fresh executor from `make()`; wall times with and without start-up."""
    load = os.getloadavg()[0]
    t0, c0 = time.perf_counter(), time.process_time()
    with make() as executor:
        if isinstance(executor, DaskCluster):
            executor.client()
        elif isinstance(executor, ProcessPool):
            list(executor.map_unordered(_noop, list(range(executor.workers))))   # start the workers
        started = time.perf_counter()
        result = run_robustness(nominal, rig_list, scenario, RobustnessSettings(), executor=executor,
                                seed=SEED, chunk_size=CHUNK)
        end = time.perf_counter()
    return {"label": label, "workers": result.workers, "startup_s": started - t0, "run_s": end - started,
            "total_s": end - t0, "parent_cpu_s": time.process_time() - c0, "throughput": result.throughput,
            "load_before": load, "load_after": os.getloadavg()[0], "ok": len(result.ok),
            "summary": result.summary(timing=False), "result": result}


def differences(a, b) -> list[str]:
    """Where the per-rig results `b` differ from `a` (timing metrics aside): rig, status, metric."""
    out = []
    for s, t in zip(a.samples, b.samples):
        if s.status != t.status:
            out.append(f"rig {s.index}: {s.status} vs {t.status} ({t.message})")
            continue
        out += [f"rig {s.index} {c} {k}: {v} vs {t.metrics[c][k]}" for c in s.metrics
                for k, v in s.metrics[c].items() if k not in TIMING_METRICS and v != t.metrics[c][k]]
    return out


def task_overhead(make, tasks: int = 200) -> float:
    """Round trip of a no-op task (s per task) on a started executor from `make()`."""
    with make() as executor:
        list(executor.map_unordered(_noop, list(range(4))))
        t0 = time.perf_counter()
        list(executor.map_unordered(_noop, list(range(tasks))))
        return (time.perf_counter() - t0) / tasks


def profile_runs(nominal, rig_list, scenario, k: int = 20) -> dict[str, float]:
    """Share of a chunk's time (cumulative) in each part of the closed loop, over `k` rigs."""
    from mpc.robustness.study import _Chunk  # noqa: PLC0415  (the benchmark looks inside)

    chunk = _Chunk(nominal, scenario, RobustnessSettings(), tuple((i, r, i) for i, r in enumerate(rig_list[:k])))
    profiler = cProfile.Profile()
    profiler.runcall(run_chunk, chunk)
    stats = pstats.Stats(profiler)
    total = max(v[3] for v in stats.stats.values())
    parts = {"MPC.step": ("control/controller.py", "step"), "LQRController.step": ("control/baseline.py", "step"),
             "Plant.step (the rig's sample map)": ("simulation/plant.py", "step"),
             "Sensor (encoders)": ("simulation/plant.py", "quantise"),
             "KalmanFilter.correct + predict": ("estimators/kalman.py", ("correct", "predict")),
             "Plant.applied (saturate)": ("simulation/plant.py", "applied"),
             "metrics": ("robustness/study.py", "_metrics"), "building controllers": ("robustness/study.py", "controllers"),
             "simulate_closed_loop's own lines": ("simulation/closed_loop.py", "simulate_closed_loop")}
    out = {}
    for label, (file, func) in parts.items():
        funcs = func if isinstance(func, tuple) else (func,)
        column = 2 if label.endswith("own lines") else 3            # self time, else cumulative
        out[label] = sum(v[column] for (f, _, name), v in stats.stats.items()
                         if f.endswith(file) and name in funcs) / total
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--n", type=int, default=N_RIGS, help="rigs per study")
    args = parser.parse_args()
    nominal, rig_list = rigs(args.n)
    scenario = Scenario.named("step")
    # Interleaved, the in-process baseline first and last: on a shared machine the load drifts.
    plan = [("in-process", InProcess), ("process pool, 2 workers", lambda: ProcessPool(2)),
            ("Dask LocalCluster, 2 workers", lambda: DaskCluster(workers=2)),
            ("process pool, 1 worker", lambda: ProcessPool(1)),
            ("Dask LocalCluster, 1 worker", lambda: DaskCluster(workers=1)), ("in-process (again)", InProcess)]
    runs = [timed_study(label, make, nominal, rig_list, scenario) for label, make in plan]
    base = 0.5 * (runs[0]["run_s"] + runs[-1]["run_s"])
    base_cpu = 0.5 * (runs[0]["result"].cpu_seconds + runs[-1]["result"].cpu_seconds)
    overhead = {"in-process": task_overhead(InProcess), "process pool (2)": task_overhead(lambda: ProcessPool(2)),
                "Dask LocalCluster (2)": task_overhead(lambda: DaskCluster(workers=2))}
    t0 = time.perf_counter()
    RobustnessSettings().controllers(nominal)
    build = time.perf_counter() - t0
    shares = profile_runs(nominal, rig_list, scenario)
    reference = runs[0]["result"]
    per_rig = base_cpu / args.n
    sample_bytes = len(pickle.dumps(reference.samples[0]))
    chunk_in = len(pickle.dumps((nominal, scenario, RobustnessSettings(), rig_list[:CHUNK])))

    lines = [f"Robustness study throughput: {args.n} rigs x (MPC + clipped LQR) x {scenario.duration:g} s, "
             f"Ts = 0.01 s, N = 50, chunks of {CHUNK}; {platform.processor() or platform.machine()}, "
             f"{os.cpu_count()} cores, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}", "",
             f"{'executor':<30}{'start-up s':>11}{'run s':>9}{'closed-loop s/s':>17}{'vs in-process/workers':>23}"
             f"{'rig CPU s':>11}{'CPU/worker':>12}{'same summary':>14}{'load 1-min':>13}"]
    for run in runs:
        ratio = run["run_s"] / (base / run["workers"])
        cpu = run["result"].cpu_seconds
        run.update(ratio=ratio, rig_cpu_s=cpu, cpu_per_worker=cpu / (run["run_s"] * run["workers"]),
                   same_summary=run["summary"] == reference.summary(timing=False),
                   differences=differences(reference, run["result"]))
        lines.append(f"{run['label']:<30}{run['startup_s']:>11.2f}{run['run_s']:>9.2f}{run['throughput']:>17.0f}"
                     f"{ratio:>23.2f}{cpu:>11.1f}{100 * run['cpu_per_worker']:>11.0f}%{str(run['same_summary']):>14}"
                     f"{run['load_before']:>6.1f}->{run['load_after']:<5.1f}")
    lines += ["", "run s: wall time with the executor started; vs in-process/workers: run s over the mean of the two "
              "in-process runs divided by the workers (1.0 = perfect scaling); rig CPU s: the workers' CPU time on "
              "the rigs; CPU/worker: that over run s x workers, the share of a core each worker got (below 100 % "
              "the machine's other load, not the executor, set the wall time)"]
    for run in runs:
        if run["differences"]:
            lines.append(f"  {run['label']}: differs from in-process in {run['differences'][:5]}")
    pool2 = runs[1]
    overhead_cpu = pool2["rig_cpu_s"] / base_cpu
    lines += ["", f"target, process pool with 2 workers: {pool2['total_s']:.1f} s including start-up "
              f"(< {TARGET_SECONDS:g} s: {pool2['total_s'] < TARGET_SECONDS}); {pool2['ratio']:.2f} x in-process/2 "
              f"(<= {TARGET_RATIO}: {pool2['ratio'] <= TARGET_RATIO}); its workers' CPU on the rigs "
              f"{overhead_cpu:.2f} x the in-process CPU", "",
              "per-task overhead (no-op task round trip): " + ", ".join(f"{k} {1e3 * v:.3f} ms" for k, v in overhead.items()),
              f"controllers built per chunk: {1e3 * build:.1f} ms (MPC + LQR), once per {CHUNK} rigs", "",
              f"where a chunk's time goes ({min(20, args.n)} rigs, cProfile, shares of its time): "
              + ", ".join(f"{k} {100 * v:.0f} %" for k, v in shares.items()), "",
              f"per rig: {1e3 * per_rig:.1f} ms of one core; result {sample_bytes / 1e3:.1f} kB pickled "
              f"(trajectories included); a chunk's task {chunk_in / 1e3:.1f} kB in",
              f"a 16-worker cluster: {16 / per_rig:.0f} rigs/s, {16 / per_rig / CHUNK:.1f} tasks/s to the scheduler "
              f"(chunks of {CHUNK}), {16 / per_rig * sample_bytes / 1e6:.1f} MB/s of results back; "
              f"{args.n} rigs in {args.n * per_rig / 16:.1f} s + start-up"]
    text = "\n".join(lines)
    print(text)
    RESULTS.mkdir(exist_ok=True)
    data = {"n": args.n, "runs": [{k: v for k, v in r.items() if k not in ("result", "summary")} for r in runs],
            "task_overhead_s": overhead, "controller_build_s": build, "profile_shares": shares,
            "per_rig_cpu_s": per_rig, "in_process_s": base, "in_process_cpu_s": base_cpu, "sample_bytes": sample_bytes, "chunk_bytes": chunk_in,
            "summary_in_process": reference.summary(timing=False)}
    atomic_write_text(RESULTS / "robustness.txt", text + "\n")
    atomic_write_text(RESULTS / "robustness.json", json.dumps(data, indent=1, default=float) + "\n")


if __name__ == "__main__":
    main()
