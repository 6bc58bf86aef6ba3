"""The README's real-rig command on lab sets of rigs it has never seen, written as a lab writes them.

For each of the first ``--rigs`` rigs of :func:`lab_set_simulator.draw_rigs` (seed 2024, as
``benchmarks/any_rig.py``: the softest spring, a nearly frictionless load cart and the lowest
saturation first), the independent simulator's lab set goes to disk as a lab records it: one CSV
per run (``t_exp``, ``u`` in V, ``x1``, ``x2`` in mm; the velocity squares ``t``, ``u``, ``v1``,
``v2`` in mm/s) and a ``lab.toml`` naming them, started from the preset ``lab`` with the
two-mass model free, no group, no saturation stated. Two sets per rig: ``loops``, the three
closed-loop P runs alone (the other cohort's first try), and ``full``, the loops and the two
velocity squares. Then, as a user would, in subprocesses:

    lfjc-opt fit --set lab.toml --cv --reference lab --out fitted.json --json
    lfjc-opt compare held.csv --params fitted.json --params lab --horizon 0.2 --json

the second scoring the fitted file (its own one-sample step, 0.2 s ahead from the measured
state) on a fresh closed-loop run of the rig (:func:`lab_set_simulator.held_out_run`) beside
the lab group's model. Figures per rig and set: the command's exit code, the picked candidate
and its cross-validation mean, the held-out fit per cart against the lab model's, the fitted
saturation against the truth, the errors of Ks, Mc and Mc2; and the share of sets that gave a
model and their mean held-out fit.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/unseen_rig.py [--rigs N]`` (6 by
default: about 15 minutes of CPU on 2 cores). Writes ``benchmarks/results/unseen_rig.txt`` and
``.json`` (atomically).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from lab_set_simulator import Rig, draw_rigs, held_out_run, lab_set  # noqa: E402

from lfjc_opt.io.files import atomic_write_text  # noqa: E402
from lfjc_opt.io.log import Log  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
N_RIGS, SEED = 6, 2024
FREE = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2")
SETS = ("loops", "full")
POSITIONS = 'columns = {t = "t_exp", vm = "u", xc = "x1", x2 = "x2"}\nunits = {xc = "mm", x2 = "mm"}\n'
VELOCITIES = 'columns = {t = "t", vm = "u", dxc = "v1", dx2 = "v2"}\nunits = {dxc = "mm/s", dx2 = "mm/s"}\n'


def _write_positions(log: Log, path: Path) -> None:
    rows = np.column_stack([log.t, log.vm, 1e3 * log.xc, 1e3 * log.x2])
    np.savetxt(path, rows, delimiter=",", header="t_exp,u,x1,x2", comments="", fmt="%.9g")


def _write_velocities(log: Log, path: Path) -> None:
    rows = np.column_stack([log.t, log.vm, 1e3 * log.dxc, 1e3 * log.dx2])
    np.savetxt(path, rows, delimiter=",", header="t,u,v1,v2", comments="", fmt="%.9g")


def write_lab_set(rig: Rig, seed: int, folder: Path, which: str) -> Path:
    """`rig`'s lab set (the loops, or with ``which == "full"`` the squares too) as CSV files and
    a ``lab.toml`` in `folder`, and the held-out run as ``held.csv``: the lab set's path."""
    folder.mkdir(parents=True, exist_ok=True)
    logs = lab_set(rig, seed)
    entries = [f'[rig]\nparams = "lab"\nfree = {json.dumps(list(FREE))}\n']
    for log in logs if which == "full" else logs[:3]:
        path = folder / f"{log.name}.csv"
        position = log.xc is not None
        (_write_positions if position else _write_velocities)(log, path)
        entries.append(f'[[log]]\npath = "{path.name}"\nname = "{log.name}"\n'
                       + (POSITIONS if position else VELOCITIES) + 'role = "train"\n')
    _write_positions(held_out_run(rig, seed + 1000), folder / "held.csv")
    (folder / "lab.toml").write_text("\n".join(entries), encoding="utf-8")
    return folder / "lab.toml"


def _command(args: list[str], cwd: Path) -> tuple[int, Any, str, float]:
    """Run ``lfjc-opt ARGS`` in `cwd`: exit code, its JSON (None if none), stderr's tail, wall s."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "1")}
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "lfjc_opt", *args], cwd=cwd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    try:
        data = json.loads(done.stdout)
    except json.JSONDecodeError:
        data = None
    return done.returncode, data, done.stderr.strip().splitlines()[-1:] and done.stderr.strip().splitlines()[-1], wall


def evaluate(rig: Rig, seed: int, which: str, root: Path) -> dict[str, Any]:
    """The README command on `rig`'s `which` set and the fitted file's held-out score: a record."""
    folder = root / f"{rig.name.split()[0]}-{which}"
    write_lab_set(rig, seed, folder, which)
    code, cv, err, wall = _command(["fit", "--set", "lab.toml", "--cv", "--reference", "lab", "--out", "fitted.json",
                                    "--json", "-q"], folder)
    record: dict[str, Any] = {"rig": rig.name, "set": which, "exit": code, "wall_s": wall, "error": None if code == 0 else err,
                              "truth": {k: getattr(rig, k) for k in (*FREE, "x2_offset", "saturation")}}
    if code != 0 or cv is None:
        return record
    record["picked"] = cv["best"]
    record["cv_mean"] = cv["candidates"][cv["best"]]["mean"]
    record["still"] = cv.get("still", [])
    estimates = cv["refit"]["estimates"] if "estimates" in cv["refit"] else {}
    record["estimates"] = estimates
    record["errors"] = {k: estimates[k] / getattr(rig, k) - 1.0 for k in ("Ks", "Mc", "Mc2") if k in estimates}
    code, scores, err, _ = _command(["compare", "held.csv", "--columns", "t=t_exp,vm=u,xc=x1,x2=x2", "--units",
                                     "xc=mm,x2=mm", "--params", "fitted.json", "--params", "lab", "--horizon", "0.2",
                                     "--json", "-q"], folder)
    record["held_out"] = scores["fit"]["fitted"] if code == 0 else None
    record["lab_held_out"] = scores["fit"]["lab"] if code == 0 else None
    if code != 0:
        record["error"] = err
    return record


def row(r: dict[str, Any]) -> str:
    """One record's line of the table."""
    if r.get("held_out") is None:
        return f"{r['rig']:28s} {r['set']:5s} {r['exit']:4d} no model: {r['error']}"
    est, err = r["estimates"], r["errors"]
    u_sat = est.get("u_sat")
    return (f"{r['rig']:28s} {r['set']:5s} {r['exit']:4d} {r['picked']:14s} {r['cv_mean']:6.1f} "
            f"{r['held_out']['xc']:8.1f} {r['held_out']['x2']:8.1f} {r['lab_held_out']['xc']:8.1f} "
            f"{r['lab_held_out']['x2']:8.1f} " + (f"{u_sat:6.2f}" if u_sat is not None else f"{'none':>6s}")
            + f" {r['truth']['saturation']:6.2f} "
            + " ".join(f"{100 * err[k]:+6.1f}" for k in ("Ks", "Mc", "Mc2")) + f" {r['wall_s']:6.1f}"
            + (f"   still: {', '.join(r['still'])}" if r.get("still") else ""))


def report(records: list[dict[str, Any]], seconds: float) -> str:
    """The tables of `records`."""
    lines = [f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
             f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}; load average "
             + " ".join(f"{v:.2f}" for v in os.getloadavg()),
             "the README command (lfjc-opt fit --set lab.toml --cv --reference lab) on lab sets of rigs it has never "
             "seen (benchmarks/lab_set_simulator.py, seed 2024, positions in mm, no saturation stated); "
             "loops = the three closed-loop P runs alone, full = with the two velocity squares",
             "held-out: the fitted file's 0.2 s-ahead prediction fit (%) on a fresh closed-loop run, per cart, "
             "beside the lab group's model; errors relative to the truth (%)", ""]
    head = (f"{'rig':28s} {'set':5s} {'exit':>4s} {'picked':14s} {'cv %':>6s} {'held xc':>8s} {'held x2':>8s} "
            f"{'lab xc':>8s} {'lab x2':>8s} {'u_sat':>6s} {'truth':>6s} {'Ks %':>6s} {'Mc %':>6s} {'Mc2 %':>6s} "
            f"{'wall s':>6s}")
    lines.append(head)
    lines += [row(r) for r in records]
    lines.append("")
    for which in SETS:
        rows = [r for r in records if r["set"] == which]
        scored = [r for r in rows if r.get("held_out") is not None]
        mean = np.mean([v for r in scored for v in r["held_out"].values()]) if scored else float("nan")
        lab = np.mean([v for r in scored for v in r["lab_held_out"].values()]) if scored else float("nan")
        ahead = sum(r["held_out"][c] > r["lab_held_out"][c] for r in scored for c in ("xc", "x2"))
        lines.append(f"{which}: a model on {len(scored)} of {len(rows)} sets; held-out mean {mean:.1f} % "
                     f"(lab model {lab:.1f} %), ahead of the lab model on {ahead} of {2 * len(scored)} run-carts")
    lines.append(f"whole run {seconds:.0f} s wall")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rigs", type=int, default=N_RIGS)
    args = parser.parse_args()
    t0 = time.perf_counter()
    rigs = draw_rigs(40, SEED)[:args.rigs]
    with tempfile.TemporaryDirectory() as tmp:
        records = []
        for j, rig in enumerate(rigs):
            for which in SETS:
                records.append(evaluate(rig, SEED + j, which, Path(tmp)))
                print(row(records[-1]), flush=True)
    text = report(records, time.perf_counter() - t0)
    RESULTS.mkdir(exist_ok=True)
    atomic_write_text(RESULTS / "unseen_rig.json", json.dumps(records, indent=1) + "\n")
    atomic_write_text(RESULTS / "unseen_rig.txt", text)
    print(text)


if __name__ == "__main__":
    main()
