"""The lab set's recipe on any rig of this type: 40 synthetic rigs, each fitted from its own lab set.

Rigs (:func:`lab_set_simulator.draw_rigs`, seed `SEED`): each of Mc, Mc2, Ks, Beq1, Beq2,
Fcoul1, Fcoul2 of the lab group's model (preset "lab": 0.312 V·s²/m, 0.169 V·s²/m, 25 V/m,
25.7 V·s/m, 2.6 V·s/m, 0.54 V, 0.054 V) times a log-uniform factor in ×0.3-×3, the spring
zero uniform in ±2 mm, the amplifier's saturation uniform in 4-10 V; the first three are the
softest spring (Ks × 1/3), a nearly frictionless load cart (Fcoul2 / 100) and the lowest
saturation (4 V). Each rig's lab set comes from the independent simulator
(:mod:`lab_set_simulator`: exact between stick and slip, the command clipped at the
saturation, 22.75 µm encoders, 2 µm position and 5 mV force noise): P control of the load cart
at 0.35 and 0.7 of the sampled loop's critical gain and of the IP02 cart at 0.7 of it, 4 s at
1 kHz each with reference steps; open-loop square waves driving the carts at 40 and 80 mm/s, 8 s
each, logged as velocities only. No sine runs: the two squares and the three loops are the set,
which keeps the run within about 10 minutes on 2 busy cores. The reference steps follow the
saturation, not the friction, so on a rig with a strong IP02 friction the stable loop may leave
the carts stuck throughout, as a student's first try may.

The recipe: ``fit(logs, preset("lab").params, free=FREE, input="force",
input_limit=rig saturation, **recipe_candidates()["stick-slip"])``, every run of the set in one
fit, started from the lab's model; the amplifier's saturation is the rig's known limit (the
recipe states none of its own). Figures: the share of usable fits (target >= 95 %); per
parameter the relative error of the estimate to the truth (the spring zero's error in mm) and
how often its robust 95 % interval holds the truth; the 0.2 s-ahead prediction fit
(:func:`estimation.selection.crossval.fold_score`) on a fresh closed-loop run of the same rig
(P control of the load cart at half the critical gain, new steps large enough to move the
carts, new noise); the fit's wall and CPU seconds; every failure with its status and problems.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/any_rig.py [--rigs N] [--workers W]``
(W processes, 2 by default). Writes ``benchmarks/results/any_rig.txt`` and ``.json``
(atomically); the machine's load average is printed with the timings. Controlled experiments
print their report and write nothing: ``--select 3,4,7`` fits only those rigs (by index),
``--ideal`` reads them with ideal sensors (no position or force noise, no quantisation), so
that what stays of an estimate's error is model error.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from lab_set_simulator import PARAMETERS, Rig, draw_rigs, held_out_run, lab_set  # noqa: E402

from estimation import EstimationError, FitResult, fit  # noqa: E402
from estimation.selection.candidates import recipe_candidates  # noqa: E402
from estimation.selection.crossval import fold_score  # noqa: E402
from lfjc_opt import preset  # noqa: E402
from lfjc_opt.io.files import atomic_write_text  # noqa: E402
from lfjc_opt.io.log import Log  # noqa: E402
from lfjc_opt.parallel.executors import InProcess, ProcessPool  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
N_RIGS, SEED = 40, 2024
FREE = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2")
TARGET_USABLE = 0.95
#: The share of robust 95 % intervals that should hold the truth (a little under 95 % is the
#: sampling of 40 rigs; above 98 % the intervals are too wide).
TARGET_COVERAGE = (0.85, 0.98)
#: Why the intervals miss, measured with ``--ideal`` (see :func:`coverage_verdict`).
MISS_CAUSE = (
    "what stays is model error, not noise: with ideal sensors (--ideal: no noise, no quantisation) the errors stay "
    "(--select 3,4,7: Mc +1.2, +0.1, +0.3 %;",
    "+1.0, +0.2, +0.2 % with the sensors' noise), while the intervals count the noise only and shrink with the data "
    "(Mc's robust standard error",
    "is 0.1-0.3 %). The prediction windows start at velocities estimated from the encoders' positions; where the "
    "IP02 cart's velocity changes",
    "within its time constant Mc/Beq1 (2-46 ms on these rigs) no local fit of the positions gives it exactly, and "
    "the error takes the same",
    "sign at every window started in such a transient (errors in variables in the windows' initial states): Mc is "
    "+1.5 % off on average on",
    "the six rigs of the shortest time constants (under 6 ms), +0.3 % on the six of the longest (over 29 ms). The "
    "load cart's Mc2, Ks, Beq2",
    "and Fcoul2, whose common scale only the IP02 cart's motion shows, err together (rig-03: -1.0, -0.9, -0.9, "
    "-0.9 %).",
)


def fit_recipe(rig: Rig, logs: list[Log]) -> FitResult:
    """The lab set's recipe on `logs`, started from the lab's model, with the rig's saturation."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an unusable fit says why in its status and problems
        return fit(logs, preset("lab").params, free=FREE, input="force", input_limit=rig.saturation,
                   **recipe_candidates()["stick-slip"])


def evaluate(rig: Rig, seed: int = SEED, **lab: Any) -> dict[str, Any]:
    """Simulate `rig`'s lab set (:func:`lab_set_simulator.lab_set` with `lab`), fit the recipe on
    it and score it on a fresh closed-loop run: a JSON-ready record (estimates, truth, robust
    intervals, held-out fit %, times, status and problems)."""
    logs = lab_set(rig, seed, **lab)
    held_out = held_out_run(rig, seed + 1000, duration=lab.get("duration", 4.0))
    truth = rig.truth()
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        result = fit_recipe(rig, logs)
    except EstimationError as exc:  # the fit refused the set: a failure of the recipe, with its reason
        return {"rig": rig.name, "truth": truth, "saturation": rig.saturation, "usable": False, "status": "refused",
                "problems": [str(exc)], "fit_wall_s": time.perf_counter() - wall,
                "fit_cpu_s": time.process_time() - cpu, "saturated_share": _saturated(rig, logs), "estimates": {},
                "error": {}, "covered": {}, "robust_ci95": {}, "held_out": {}, "held_out_mean": None}
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    record: dict[str, Any] = {
        "rig": rig.name, "truth": truth, "saturation": rig.saturation, "usable": result.usable,
        "status": result.status, "problems": [f"{p.code}: {p.message}" for p in result.problems],
        "fit_wall_s": wall, "fit_cpu_s": cpu, "iterations": result.iterations,
        "saturated_share": _saturated(rig, logs),
        "estimates": {k: float(v) for k, v in result.estimates.items()},
        "fit_percent": {k: float(v) for k, v in result.fit_percent.items()},
    }
    ci = result.robust_ci95 if np.all(np.isfinite(list(result.robust_stderr.values()))) else {}
    record["robust_ci95"] = {k: [float(lo), float(hi)] for k, (lo, hi) in ci.items()}
    record["covered"] = {k: bool(ci[k][0] <= truth[k] <= ci[k][1]) for k in PARAMETERS if k in ci}
    record["error"] = {k: error(k, result.estimates[k], truth[k]) for k in PARAMETERS if k in result.estimates}
    score = fold_score(result, held_out)
    record["held_out"] = {k: float(v) for k, v in score.items()}
    record["held_out_mean"] = float(np.mean(list(score.values()))) if score else None
    return record


def _saturated(rig: Rig, logs: list[Log]) -> float:
    """The share of the logged commands past the rig's saturation."""
    return float(np.mean(np.concatenate([np.abs(log.vm) > rig.saturation for log in logs])))


def error(name: str, estimate: float, truth: float) -> float:
    """The estimate's error: relative to the truth, the spring zero's in mm."""
    return (estimate - truth) * 1e3 if name == "x2_offset" else (estimate - truth) / truth


def _one(rig: Rig) -> dict[str, Any]:
    return evaluate(rig)


def summary(records: list[dict[str, Any]]) -> dict[str, Any]:
    """The figures over all rigs: usable share, per-parameter error and coverage (usable fits),
    held-out fit and fit times."""
    usable = [r for r in records if r["usable"]]
    per: dict[str, Any] = {}
    for name in PARAMETERS:
        errors = np.array([r["error"][name] for r in usable if name in r["error"]])
        covered = [r["covered"][name] for r in usable if name in r["covered"]]
        per[name] = {"median_abs_error": float(np.median(np.abs(errors))) if errors.size else None,
                     "max_abs_error": float(np.max(np.abs(errors))) if errors.size else None,
                     "mean_error": float(np.mean(errors)) if errors.size else None,
                     "coverage": float(np.mean(covered)) if covered else None, "n": len(covered)}
    held = [r["held_out_mean"] for r in usable]
    return {"rigs": len(records), "usable": len(usable), "usable_share": len(usable) / len(records),
            "target_usable_share": TARGET_USABLE, "parameters": per,
            "held_out_mean": float(np.mean(held)) if held else None,
            "held_out_min": float(np.min(held)) if held else None,
            "fit_wall_s_median": float(np.median([r["fit_wall_s"] for r in records])),
            "fit_wall_s_max": float(np.max([r["fit_wall_s"] for r in records])),
            "fit_cpu_s_median": float(np.median([r["fit_cpu_s"] for r in records])),
            "failures": [{"rig": r["rig"], "status": r["status"], "problems": r["problems"]}
                         for r in records if not r["usable"]]}


def coverage_verdict(figures: dict[str, Any]) -> list[str]:
    """Whether the robust intervals hold the truth as often as they should (:data:`TARGET_COVERAGE`)
    for every parameter, said plainly; where they do not, which parameters and why (:data:`MISS_CAUSE`)."""
    low, high = TARGET_COVERAGE
    off = {name: p["coverage"] for name, p in figures["parameters"].items()
           if p["coverage"] is not None and not low <= p["coverage"] <= high}
    target = f"{_pct(low, digits=0)}-{_pct(high, digits=0)} %"
    if not off:
        return [f"intervals: every parameter's robust 95 % interval holds the truth on {target} of the rigs"]
    listed = ", ".join(f"{name} {_pct(c)} %" for name, c in off.items())
    return [f"intervals: the robust 95 % intervals do NOT hold for {len(off)} of {len(figures['parameters'])} "
            f"parameters (share holding the truth, target {target}): {listed};"] + ["  " + line for line in MISS_CAUSE]


def _pct(v: float | None, scale: float = 100.0, digits: int = 1) -> str:
    return "-" if v is None else f"{v * scale:.{digits}f}"


def report(records: list[dict[str, Any]], figures: dict[str, Any], wall: float, load: tuple[float, ...]) -> list[str]:
    """The text report: the figures, then a line per rig."""
    lines = [f"The stick-slip recipe on {figures['rigs']} synthetic rigs (seed {SEED}), started from the lab's model",
             f"usable fits: {figures['usable']}/{figures['rigs']} = {_pct(figures['usable_share'])} % "
             f"(target >= {_pct(TARGET_USABLE, digits=0)} %)",
             f"held-out 0.2 s-ahead prediction fit, mean over usable rigs and both carts: "
             f"{_pct(figures['held_out_mean'], 1.0)} % (lowest rig {_pct(figures['held_out_min'], 1.0)} %)",
             f"fit time per rig: median {figures['fit_wall_s_median']:.1f} s wall ({figures['fit_cpu_s_median']:.1f} s "
             f"CPU), max {figures['fit_wall_s_max']:.1f} s wall; whole run {wall:.0f} s wall; "
             f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores ({platform.node()})",
             "",
             "per parameter, over the usable fits: |error| median and max (relative, %; x2_offset in mm),",
             "mean error (bias), and the share of robust 95 % intervals that hold the truth",
             f"  {'':10s} {'median':>8s} {'max':>8s} {'mean':>8s} {'coverage':>9s}"]
    for name, p in figures["parameters"].items():
        scale = 1.0 if name == "x2_offset" else 100.0
        digits = 3 if name == "x2_offset" else 2
        lines.append(f"  {name:10s} {_pct(p['median_abs_error'], scale, digits):>8s} "
                     f"{_pct(p['max_abs_error'], scale, digits):>8s} "
                     f"{_pct(p['mean_error'], scale, digits):>8s} {_pct(p['coverage']):>7s} %")
    lines += coverage_verdict(figures)
    lines += ["", "failures (status: problems):"]
    lines += [f"  {f['rig']}: {f['status']}: {'; '.join(f['problems']) or '(solver)'}" for f in figures["failures"]] \
        or ["  none"]
    lines += ["", "per rig: truth Ks (V/m), Mc2, Fcoul2 (V), saturation (V), share of commands past it; status;",
              "Ks, Mc, Mc2 errors (%); intervals that miss (of 8); held-out fit xc/x2 (%); fit s wall",
              ]
    for r in records:
        t = r["truth"]
        missed = [k for k, c in r["covered"].items() if not c]
        e = r["error"]
        held = r["held_out"]
        lines.append(f"  {r['rig']:28s} Ks {t['Ks']:6.2f} Mc2 {t['Mc2']:.3f} Fc2 {t['Fcoul2']:.4f} "
                     f"sat {r['saturation']:4.1f} "
                     f"({_pct(r['saturated_share'])} %) {r['status']:12s} "
                     f"Ks {e.get('Ks', math.nan) * 100:+6.2f} Mc {e.get('Mc', math.nan) * 100:+6.2f} "
                     f"Mc2 {e.get('Mc2', math.nan) * 100:+6.2f} "
                     f"miss {len(missed)} {','.join(missed)} "
                     f"held {held.get('xc', math.nan):5.1f}/{held.get('x2', math.nan):5.1f} {r['fit_wall_s']:5.1f} s")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--rigs", type=int, default=N_RIGS)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--select", type=lambda text: [int(i) for i in text.split(",")], default=None,
                        help="fit only these rigs (indices, comma-separated); writes nothing")
    parser.add_argument("--ideal", action="store_true",
                        help="ideal sensors: no position or force noise, no quantisation; writes nothing")
    args = parser.parse_args()
    rigs = draw_rigs(max(args.rigs, max(args.select or [0]) + 1), SEED)
    controlled = args.select is not None or args.ideal
    if args.select is not None:
        rigs = [rigs[i] for i in args.select]
    if args.ideal:
        rigs = [dataclasses.replace(rig, noise=0.0, force_noise=0.0, encoder=0.0) for rig in rigs]
    start = time.perf_counter()
    records: list[dict[str, Any] | None] = [None] * len(rigs)
    executor = InProcess() if args.workers == 1 else ProcessPool(args.workers)
    with executor:
        for done, (i, outcome) in enumerate(executor.map_unordered(_one, rigs), 1):
            if isinstance(outcome, BaseException):
                raise outcome
            records[i] = outcome
            print(f"[{done}/{len(rigs)} {time.perf_counter() - start:5.0f} s] {outcome['rig']}: {outcome['status']}, "
                  f"held-out {_pct(outcome['held_out_mean'], 1.0)} %", file=sys.stderr, flush=True)
    wall = time.perf_counter() - start
    load = os.getloadavg()
    done_records = [r for r in records if r is not None]
    figures = summary(done_records)
    lines = report(done_records, figures, wall, load)
    if controlled:
        lines[0] += (f"; controlled run: rigs {','.join(map(str, args.select)) if args.select else 'all'}, "
                     f"{'ideal sensors' if args.ideal else 'realistic sensors'}")
    print("\n".join(lines))
    if controlled:
        return
    RESULTS.mkdir(exist_ok=True)
    atomic_write_text(RESULTS / "any_rig.txt", "\n".join(lines) + "\n")
    atomic_write_text(RESULTS / "any_rig.json", json.dumps(
        {"seed": SEED, "wall_s": wall, "load_average": list(load), "workers": args.workers, "summary": figures,
         "rigs": done_records}, indent=2) + "\n")


if __name__ == "__main__":
    main()
