"""The real two-cart rig: every ``--cv`` candidate's scores and fit time, the picked recipe
against the lab group's model and the previous recipe, and the time of the README's command.

Runs 2-2, 2-3, 2-4 of the shared recordings (``../shared/data/real/mte360-two-cart``, beside the
checkout) are held out in turn; run 2-1 is scored by each candidate fitted on all three and
never used to choose. The README's command runs three ways, side by side:

- as the README has it (the fits on a process pool, one worker per core): its wall time;
- with ``--workers 1 --json`` (everything in one process): wall and CPU time, and the scores;
- the baseline: the same cross-validation in one process with the model's per-sample step
  interpreted by CasADi's virtual machine (``jit=False``), as before it was compiled to C.

The baseline must give the same scores to the last digit. Per candidate: the leave-one-run-out
mean, per cart and per run-cart, the 2-1 score per cart and the CPU seconds of its fits. The
machine's load average is printed with every timing: on a shared machine compare the ratios.

Run: ``python benchmarks/realrig.py`` (several minutes on 2 cores). Writes
``benchmarks/results/realrig.txt`` and ``.json`` (atomically); without the recordings it says so
and writes nothing.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

from estimation.selection.candidates import peak_input, recipe_candidates
from estimation.selection.crossval import cross_validate
from lfjc_opt.io.files import atomic_write_text
from lfjc_opt.io.matlog import load_mat
from lfjc_opt.parallel.executors import InProcess
from lfjc_opt.rig.parameters import Parameters

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
DATA = "../shared/data/real/mte360-two-cart"
RUNS = ("2-2/2_2_0-265.mat", "2-3/2_3_0-270.mat", "2-4/2_4_0-270.mat")
TEST = "2-1/2_1.mat"
COLUMNS, UNITS = {"t": "t_exp", "vm": "u", "xc": "x1", "x2": "x2"}, {"xc": "mm", "x2": "mm"}
FREE = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2")
#: The README's command (run from the checkout).
COMMAND = (["lfjc-opt", "fit", *(f"{DATA}/{r}" for r in RUNS), "--columns", "t=t_exp,vm=u,xc=x1,x2=x2",
            "--units", "xc=mm,x2=mm", "--input", "force", "--free", ",".join(FREE), "--cv",
            "--test", f"{DATA}/{TEST}", "--reference", "lab"])
#: The recipe ``--cv`` picked before the static-friction law and the offsets: the tanh Coulomb
#: sign over 5 mm/s, the command saturating at 50 % of the largest logged one.
PREVIOUS = "limit-50"
TARGET_WALL = 60.0


def _load() -> float:
    return os.getloadavg()[0]


def _command(extra: list[str]) -> dict:
    """Run the README's command with `extra` options: wall and CPU seconds (this process's
    children: exact for one process; a pool's workers are the fork server's children, not
    counted), its output, the load average before and after."""
    bin_folder = Path(sys.executable).parent
    env = dict(os.environ, PATH=f"{bin_folder}{os.pathsep}{os.environ['PATH']}")
    before, load = resource.getrusage(resource.RUSAGE_CHILDREN), _load()
    t0 = time.perf_counter()
    proc = subprocess.run(COMMAND + extra, cwd=ROOT, env=env, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "stdout": proc.stdout, "load_before": load, "load_after": _load()}


def _interpreted() -> dict:
    """The same cross-validation in this process with the per-sample step interpreted."""
    logs = [load_mat(ROOT / DATA / r, columns=COLUMNS, units=UNITS) for r in RUNS]
    test = [load_mat(ROOT / DATA / TEST, columns=COLUMNS, units=UNITS)]
    common = {"params": Parameters.handout(), "free": FREE, "input": "force", "jit": False}
    load = _load()
    t0, c0 = time.perf_counter(), time.process_time()
    cv = cross_validate(logs, recipe_candidates(peak_input(logs)), test=test, common=common, executor=InProcess())
    return {"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0, "load_before": load,
            "load_after": _load(), "cv": cv.to_dict()}


def _mean(values: list[float]) -> float:
    return sum(values) / len(values)


def _report(pool: dict, serial: dict, baseline: dict) -> list[str]:
    data = json.loads(serial["stdout"])
    runs, test_run = data["runs"], data["test_runs"][0]
    cands, lab = data["candidates"], data["references"]["lab"]
    same = all(cands[n]["scores"] == baseline["cv"]["candidates"][n]["scores"]
               and cands[n]["test_scores"] == baseline["cv"]["candidates"][n]["test_scores"] for n in cands)
    lines = [f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
             "OPENBLAS_NUM_THREADS=" + os.environ.get("OPENBLAS_NUM_THREADS", "unset"),
             f"runs held out in turn: {', '.join(runs)}; test run (never used to choose): {test_run}; "
             "0.2 s-ahead prediction fit (%), windows every 0.05 s", "",
             f"the README's --cv command ({len(cands)} candidates x ({len(runs)} folds + the fit on all runs) = "
             f"{len(cands) * (len(runs) + 1)} fits; load average before -> after):"]
    rows = (("fits on a process pool (the README's command)", pool, False),
            ("--workers 1 (one process)", serial, True),
            ("baseline: one process, per-sample step interpreted (jit=False)", baseline, True))
    for label, run, cpu in rows:
        lines.append(f"  {label:<66s} wall {run['wall_s']:6.1f} s" + (f", CPU {run['cpu_s']:6.1f} s" if cpu else
                     " (CPU in the workers not counted)") + f"   load {run['load_before']:.1f} -> {run['load_after']:.1f}")
    lines += [f"  CPU: baseline / one process = x{baseline['cpu_s'] / serial['cpu_s']:.1f}; wall: one process / pool = "
              f"x{serial['wall_s'] / pool['wall_s']:.2f}; baseline wall / README command wall = "
              f"x{baseline['wall_s'] / pool['wall_s']:.1f}",
              f"  the baseline's scores equal the compiled fits' to the last digit: {'yes' if same else 'NO'}",
              f"  target: the README command within {TARGET_WALL:.0f} s wall: {pool['wall_s']:.1f} s "
              f"({'met' if pool['wall_s'] <= TARGET_WALL else 'NOT met'} at load {pool['load_before']:.1f})", ""]
    outputs = list(next(iter(cands.values()))["per_output"])
    head = "  ".join(f"{r + ' ' + o:>13s}" for r in runs for o in outputs)
    width = max(len(n) for n in cands) + 2
    lines.append(f"{'candidate':<{width}s} {'LOO mean':>8s} " + " ".join(f"{o:>6s}" for o in outputs) + f"  {head}  "
                 + "  ".join(f"{test_run + ' ' + o:>9s}" for o in outputs) + "   fits CPU s")
    order = sorted(cands, key=lambda n: -(cands[n]["mean"] if cands[n]["mean"] is not None else -1e9))
    for name in order + ["lab"]:
        entry = lab if name == "lab" else cands[name]
        label = "lab (model)" if name == "lab" else name + (" *" if name == data["best"] else "")
        if entry["mean"] is None:
            lines.append(f"{label:<{width}s} failed: {entry['failures']}")
            continue
        lines.append(f"{label:<{width}s} {entry['mean']:8.1f} " + " ".join(f"{entry['per_output'][o]:6.1f}" for o in outputs)
                     + "  " + "  ".join(f"{d[o]:13.1f}" for d in entry["scores"] for o in outputs) + "  "
                     + "  ".join(f"{entry['test_scores'][0][o]:9.1f}" for o in outputs)
                     + (f"   {entry['cpu_seconds']:6.1f}" if name != "lab" else "   (not fitted)"))
    best = cands[data["best"]]
    lines += ["", f"picked: {data['best']} (* above); previous recipe: {PREVIOUS} "
              "(tanh Coulomb sign over 5 mm/s, command limit at 50 % of the largest)",
              f"{'run':<16s} {'cart':<5s} {'picked':>7s} {'previous':>8s} {'lab':>7s} {'picked - lab':>13s}"]
    ahead = 0
    pairs = [(r, i) for i, r in enumerate(runs)] + [(f"{test_run} (test)", None)]
    for run, i in pairs:
        for o in outputs:
            def at(entry: dict) -> float:
                return entry["scores"][i][o] if i is not None else entry["test_scores"][0][o]
            ours, theirs = at(best), at(lab)
            ahead += ours > theirs
            lines.append(f"{run:<16s} {o:<5s} {ours:7.1f} {at(cands[PREVIOUS]):8.1f} {theirs:7.1f} {ours - theirs:+13.1f}")
    unseen = _mean([best["test_scores"][0][o] for o in outputs] + [v for d in best["scores"] for v in d.values()])
    lines += [f"picked ahead of the lab's model on {ahead} of {len(pairs) * len(outputs)} run-carts; mean over "
              f"every held-out and test run-cart: picked {unseen:.1f} %, lab "
              f"{_mean([lab['test_scores'][0][o] for o in outputs] + [v for d in lab['scores'] for v in d.values()]):.1f} %"]
    return lines


def main() -> None:
    if not (ROOT / DATA / TEST).exists():
        print(f"the real recordings are not at {(ROOT / DATA).resolve()}: nothing measured, nothing written")
        return
    pool = _command([])
    serial = _command(["--workers", "1", "--json"])
    baseline = _interpreted()
    lines = _report(pool, serial, baseline)
    print("\n".join(lines))
    RESULTS.mkdir(exist_ok=True)
    atomic_write_text(RESULTS / "realrig.txt", "\n".join(lines) + "\n")
    atomic_write_text(RESULTS / "realrig.json", json.dumps(
        {"pool": {k: v for k, v in pool.items() if k != "stdout"}, "table": pool["stdout"],
         "serial": {k: v for k, v in serial.items() if k != "stdout"}, "cv": json.loads(serial["stdout"]),
         "baseline": {k: v for k, v in baseline.items() if k != "cv"}}, indent=1, allow_nan=False))


if __name__ == "__main__":
    main()
