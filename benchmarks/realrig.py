"""The real two-cart rig: how well each ``--cv`` recipe predicts runs it was not fitted on,
against what it reaches on the run itself, against the lab group's model, the previous recipe
and four standard identifications; and the wall time of the README's command.

The lab set ``docs/labsets/mte360.toml`` (the recordings in ``shared/data/real/mte360-two-cart``
beside the checkout): the position runs 2-1 .. 2-4 under closed-loop P control, in groups 2-1,
2-2 + 2-3, 2-4, and the two velocity-only square waves, in every grey-box fit and never scored.
Every score is the 0.2 s-ahead prediction fit (%; windows every 0.05 s, each started at the
measured state, ``100 (1 - |dy - dy_hat| / |dy|)`` per cart xc, x2;
:func:`estimation.fitting.prediction.prediction_fit`), per held-out run-cart.

1. Per candidate of :func:`estimation.selection.candidates.recipe_candidates`, its fallback
   ones too (the README's options: the lab's rig as the start, Mc .. Fcoul2 free, force
   input; a fallback is picked only where no other fits every fold, as ``--cv`` picks): the leave-one-group-out
   score (the README command's folds), the leave-one-run-out score, the in-sample ceiling (the
   candidate fitted on that run alone, with the velocity runs, and scored on it), the gaps
   ceiling - held-out, and the fits' CPU seconds (each fit's own process time, in the pool's
   workers); the mean of each over the 8 run-carts.
2. The pick (the best leave-one-group-out mean; within ``TIE`` points the first listed wins, as
   ``--cv`` picks) against the lab group's model (the preset ``lab``, not fitted) on every
   run-cart, and the previous README recipe on the same folds: the stick-slip law, x2_offset free,
   the command saturating at 3.99 V, fitted on the position runs only, noise weighting.
3. The peers of ``benchmarks/peers.py`` (scipy least squares over the lab's structure, ARX,
   N4SID, and PBSID, a subspace method that holds under feedback), trained on the same folds'
   position runs (velocity runs give no spring deflection to start a window at) and scored the
   same way, in this process.
4. The README command as it is (``--workers`` default, from this checkout) and the same with two
   busy loops (``yes > /dev/null``) taking both cores: wall time against the 60 s target. Its
   ``--json`` scores must equal this script's leave-one-group-out scores to the last digit.

5. With ``--extended``: the optional candidates of
   ``estimation.selection.options.EXTENDED_RECIPES`` (stick-slip with the extended model's
   terms free: per-direction Coulomb levels, a cubic spring, position-dependent forces, a
   residual force of each cart's velocity under its Gaussian prior at 0), which
   ``--cv`` runs only when ``--candidates`` names them: their leave-one-group-out scores (what
   ``--cv`` picks by) and in-sample ceilings, added to the JSON written before and to the
   tables, never picked. Not
   run by default: their fits take up to six times as long as stick-slip's, and they do not
   beat it.
6. With ``--sines``: stick-slip with the open-loop sine runs 2-6 at 0.5-3 Hz (where the load
   cart moves; their first 4 s, velocities only) among the velocity runs, leave-one-group-out:
   whether the lab set should hold them.
7. With ``--prior``: stick-slip with the lab's model as a Gaussian prior (30 % of each value),
   leave-one-group-out: whether the recipe should take it. (The actuator's saturation ``u_sat``
   free is the ``saturation`` candidate of 1.)

The machine's load average (1 min) is printed with every timing: it is shared, so a time is
only comparable with one taken at a like load. Run: ``python benchmarks/realrig.py`` (about ten
minutes of CPU on 2 cores). Writes ``benchmarks/results/realrig.json`` (every measurement) and
``.txt`` (its tables), atomically; without the recordings it says so and writes nothing.
``python benchmarks/realrig.py --report`` prints and writes the tables again from the JSON;
``python benchmarks/realrig.py --extended`` adds the extended candidates to it (about six
minutes of CPU), ``--sines`` stick-slip with the sine runs 2-6 (6. above; a minute of CPU),
``--prior`` the model of 7. (about a minute of CPU).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from peers import PEERS, VALUES, score, simulate, windows

from estimation.fitting.prediction import prediction_fit
from estimation.selection.candidates import recipe_candidates
from estimation.selection.crossval import TIE, Fold, chained, run_chain
from estimation.selection.options import EXTENDED_RECIPES, FALLBACK_RECIPES
from lfjc_opt.io.files import atomic_write_text
from lfjc_opt.io.labset import LabSet, LabSetError, read_lab_set
from lfjc_opt.io.log import Log
from lfjc_opt.io.readers import read_log
from lfjc_opt.model.integrate import substeps_for
from lfjc_opt.parallel.executors import ProcessPool
from lfjc_opt.rig.presets import preset

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
LABSET = "docs/labsets/mte360.toml"
FREE = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2")
#: The README's command (run from the checkout; ``--out`` and ``--json`` are added).
COMMAND = ["lfjc-opt", "fit", "--set", LABSET, "--cv", "--reference", "lab"]
#: The previous README recipe (fitted on the position runs only).
PREVIOUS = {"objective": "prediction", "horizon": 0.2, "friction_law": "stick-slip", "also_free": ("x2_offset",),
            "input_limit": 3.99}
PREVIOUS_NAME = "previous recipe"
#: The fold kinds: leave-one-group-out, leave-one-run-out, the in-sample ceiling.
KINDS = {"logo": "leave-one-group-out", "loro": "leave-one-run-out", "ceiling": "in-sample ceiling"}
TARGET_WALL = 60.0
#: The sine runs ``--sines`` adds to the velocity runs (Hz: those whose load cart moves; the
#: first ``SINE_STOP`` s of each) and the name of that model in the tables.
SINES = ("0_5", "1_0", "1_5", "2_0", "2_5", "3_0")
SINE_STOP = 4.0
SINES_NAME = "stick-slip + sine runs 2-6"
#: ``--prior``: stick-slip with the lab's model as a Gaussian prior (30 % of each value as its
#: standard deviation): name -> the changes to stick-slip.
PRIOR = {"stick-slip + lab prior (30 %)": {"prior": "lab", "prior_sd": 0.3}}


def _load() -> float:
    return os.getloadavg()[0]


def _held(groups: list[str]) -> dict[str, list[tuple[int, ...]]]:
    """Per fold kind, the run indices each fold holds out (and, for the ceiling, fits alone)."""
    labels = list(dict.fromkeys(groups))
    return {"logo": [tuple(i for i, g in enumerate(groups) if g == label) for label in labels],
            "loro": [(i,) for i in range(len(groups))], "ceiling": [(i,) for i in range(len(groups))]}


def _train(runs: list[Log], held: tuple[int, ...], kind: str) -> tuple[Log, ...]:
    """The position runs a fold fits: the others, or for the ceiling the held run itself."""
    return tuple(runs[i] for i in held) if kind == "ceiling" else tuple(r for i, r in enumerate(runs) if i not in held)


def _optional(what: str) -> dict[str, dict]:
    """The never-picked models of ``--extended``, ``--sines`` or ``--prior``: name -> fit options."""
    every = recipe_candidates(extended=True)
    if what == "sines":
        return {SINES_NAME: every["stick-slip"]}
    if what == "prior":
        return {name: {**every["stick-slip"], **changes} for name, changes in PRIOR.items()}
    return {n: o for n, o in every.items() if n in EXTENDED_RECIPES}


OPTIONAL = ("extended", "sines", "prior")
#: The fold kinds of the never-picked models: leave-one-group-out (what ``--cv`` picks by), and for
#: the extended model's candidates their in-sample ceiling too (whether the model class or the
#: selection limits them).
OPTIONAL_KINDS = {"extended": ("logo", "ceiling"), "sines": ("logo",), "prior": ("logo",)}


def _greybox(runs: list[Log], extra: list[Log], folds: dict[str, list[tuple[int, ...]]],
             what: str | None = None, sines: Sequence[Log] = ()) -> dict:
    """Every grey-box fold (each candidate: every kind; the previous recipe: the held-out kinds)
    on a process pool: per model and kind, the scores per run (None: failed), failures and CPU s.
    With `what` (one of ``OPTIONAL``) only those never-picked models, in the kinds of
    ``OPTIONAL_KINDS``; `sines` join the velocity runs (``--sines``)."""
    common = {"params": preset("lab").params, "free": FREE, "input": "force"}
    every = recipe_candidates(extended=True, fallback=True)
    chosen = _optional(what) if what else {n: o for n, o in every.items() if n not in EXTENDED_RECIPES}
    extra = list(extra) + list(sines)
    models = {name: ({**common, **opts}, True, OPTIONAL_KINDS[what] if what else KINDS)
              for name, opts in chosen.items()}
    if not what:
        models[PREVIOUS_NAME] = ({**common, **PREVIOUS}, False, ("logo", "loro"))
    jobs = [(name, kind, Fold(name, opts, _train(runs, held, kind) + (tuple(extra) if with_extra else ()),
                             tuple(runs[i] for i in held), 0.2, 0.05, held))
            for name, (opts, with_extra, kinds) in models.items() for kind in kinds for held in folds[kind]]
    out = {name: {"options": _jsonable(opts), "with_velocity_runs": with_extra,
                  "optional": bool(what), "fallback": name in FALLBACK_RECIPES,
                  **{kind: {"scores": [None] * len(runs), "cpu_s": [], "failures": []} for kind in kinds}}
           for name, (opts, with_extra, kinds) in models.items()}
    load, t0 = _load(), time.perf_counter()
    # as ``--cv`` runs them: a candidate that is another with u_sat freed starts from its fit
    chains = chained([fold for _, _, fold in jobs])
    chains.sort(key=len, reverse=True)
    with ProcessPool() as pool:
        done = pool.map_unordered(run_chain, [tuple(jobs[i][2] for i in chain) for chain in chains])
        for i, outcome in ((i, one) for c, outs in done  # an error or WorkerLost stands for its whole chain
                           for i, one in zip(chains[c], outs if isinstance(outs, tuple) else [outs] * len(chains[c]))):
            name, kind, fold = jobs[i]
            entry = out[name][kind]
            if isinstance(outcome, BaseException):  # an error, or WorkerLost
                entry["failures"].append(f"{fold.held}: {outcome}")
                continue
            entry["cpu_s"].append(outcome.seconds)
            if outcome.failure:
                entry["failures"].append(f"{fold.held}: {outcome.failure}")
            for run, scores in zip(fold.held, outcome.scores):
                entry["scores"][run] = scores or None
                if any(not math.isfinite(v) for v in (scores or {}).values()):
                    entry["failures"].append(f"{fold.held}: the prediction of {runs[run].name} is not finite")
            print(f"  {name}, {KINDS[kind]}, held {', '.join(runs[j].name for j in fold.held)}: "
                  f"{outcome.seconds:.1f} s CPU", file=sys.stderr, flush=True)
    return {"models": out, "fits": len(jobs), "wall_s": time.perf_counter() - t0, "load_before": load,
            "load_after": _load()}


def _peers(runs: list[Log], folds: dict[str, list[tuple[int, ...]]]) -> dict:
    """Every peer on every fold (in this process): per peer and kind, scores per run and CPU s."""
    out: dict[str, dict] = {}
    load, t0 = _load(), time.perf_counter()
    for name, peer in PEERS.items():
        out[name] = {"what": peer.WHAT}
        for kind, helds in folds.items():
            entry = out[name][kind] = {"scores": [None] * len(runs), "cpu_s": [], "failures": []}
            for held in helds:
                c0 = time.process_time()
                model = peer.fit(list(_train(runs, held, kind)))
                for i in held:
                    entry["scores"][i] = score(runs[i], model.predict(runs[i]))
                entry["cpu_s"].append(time.process_time() - c0)
        print(f"  {name}: {sum(sum(out[name][k]['cpu_s']) for k in folds):.1f} s CPU", file=sys.stderr, flush=True)
    return {"models": out, "wall_s": time.perf_counter() - t0, "load_before": load, "load_after": _load()}


def _lab(runs: list[Log]) -> dict:
    """The lab group's model on every run, by the toolkit and by the peers' numpy RK4 (a check
    that the peers are scored as the toolkit scores)."""
    model = preset("lab")
    values = np.array([getattr(model.params, n) for n in VALUES])
    toolkit, numpy_rk4 = [], []
    for log in runs:
        substeps = substeps_for(log.Ts, model.params)
        toolkit.append(prediction_fit(model.params, log, input=model.input, substeps=substeps))
        starts, steps, X = windows(log)
        U = log.vm[starts[:, None] + np.arange(steps)[None, :]]
        numpy_rk4.append(score(log, simulate(values, X[starts], U, log.Ts, v_sign=model.params.v_coulomb)))
    return {"scores": toolkit, "numpy_rk4": numpy_rk4}


@contextmanager
def _busy(count: int) -> Iterator[None]:
    """`count` busy loops (``yes > /dev/null``) while the block runs, killed after it."""
    procs = [subprocess.Popen(["yes"], stdout=subprocess.DEVNULL) for _ in range(count)]
    try:
        yield
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()


def _command(busy: int) -> dict:
    """The README's command from the checkout (its ``--json`` output), with `busy` busy loops:
    wall seconds, the load average before and after, its cross-validation."""
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
               PYTHONPATH=os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p))
    with tempfile.TemporaryDirectory() as folder, _busy(busy):
        load = _load()
        t0 = time.perf_counter()
        proc = subprocess.run(COMMAND + ["--out", str(Path(folder) / "fitted.json"), "--json"], cwd=ROOT, env=env,
                              capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t0
        after = _load()
    cv = json.loads(proc.stdout)
    cv.pop("refit", None)
    return {"busy_loops": busy, "wall_s": wall, "load_before": load, "load_after": after, "cv": cv}


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (str, int, bool)) or value is None:
        return value
    return repr(value)


def _cells(scores: list[dict | None], carts: Sequence[str]) -> list[float | None]:
    """Scores per run-cart (run-major), None where a fit failed."""
    return [None if s is None else s.get(c) for s in scores for c in carts]


def _mean(cells: Sequence[float | None]) -> float | None:
    """The mean over the run-carts that have a score (None when none has)."""
    known = [c for c in cells if c is not None]
    return float(np.mean(known)) if known else None


def _complete(cells: Sequence[float | None]) -> float | None:
    """The mean when every run-cart has a score, else None (as ``--cv`` ranks a candidate)."""
    return None if any(c is None for c in cells) else _mean(cells)


def _minus(a: Sequence[float | None], b: Sequence[float | None]) -> list[float | None]:
    return [None if x is None or y is None else x - y for x, y in zip(a, b)]


def _f(value: float | None, width: int = 7) -> str:
    """A score (%) in `width` characters: '--' for none, '<-999' below -999 (the JSON has it)."""
    if value is None or value < -999:
        return f"{'--' if value is None else '<-999':>{width}s}"
    return f"{value:{width}.1f}"


def _fm(cells: Sequence[float | None], width: int) -> str:
    """The mean of `cells` in `width` characters, then a mark: '+' when some run-cart has no score."""
    return _f(_mean(cells), width) + ("+" if any(c is None for c in cells) else " ")


def _row(label: str, cells: Sequence[float | None], width: int) -> str:
    return f"  {label:<{width}s}" + "".join(_f(c) for c in cells) + "  " + _fm(cells, 8)


def _report(data: dict) -> list[str]:
    """The tables of the measurements `data` (what :func:`_measure` returns, or its JSON)."""
    carts, names, grey, peers, lab = data["carts"], data["runs"], data["greybox"], data["peers"], data["lab"]
    head = "".join(f"{n + ' ' + c:>7s}" for n in names for c in carts) + f"{'mean':>10s}"
    models = data["candidates"]
    listed = [n for n in models if n != PREVIOUS_NAME and not models[n].get("optional")]
    optional = [n for n in models if models[n].get("optional")]
    cells = {name: {k: _cells(models[name][k]["scores"], carts) for k in KINDS if k in models[name]} for name in models}
    cells.update({name: {k: _cells(peers["models"][name][k]["scores"], carts) for k in KINDS} for name in PEERS})
    lab_cells = _cells(lab["scores"], carts)
    ranked = {n: _complete(cells[n]["logo"]) for n in listed}
    cands = [n for n in listed if not models[n].get("fallback")]  # the fallbacks only where none of them fits
    cands = cands if any(ranked[n] is not None for n in cands) else listed
    top = max(ranked[n] for n in cands if ranked[n] is not None)
    best = next(n for n in cands if ranked[n] is not None and ranked[n] >= top - TIE)
    folds = _held(data["groups"])["logo"]
    lines = [data["machine"],
             f"lab set {LABSET}: position runs {', '.join(names)} (groups: "
             + "; ".join(" + ".join(names[i] for i in g) for g in folds)
             + f"), velocity runs {', '.join(data['extra'])} in every grey-box fit, never scored",
             "score: 0.2 s-ahead prediction fit (%), windows every 0.05 s from the measured state, per cart; "
             f"{KINDS['logo']} (LOGO) = the README command's folds, LORO = {KINDS['loro']}",
             f"grey-box fits: {grey['fits']} on a process pool, wall {grey['wall_s']:.1f} s, load "
             f"{grey['load_before']:.1f} -> {grey['load_after']:.1f}; peers: wall {peers['wall_s']:.1f} s in one "
             f"process, load {peers['load_before']:.1f} -> {peers['load_after']:.1f}",
             "'--': no score (the fit failed, said below the table); a mean marked '+' is over the run-carts "
             "that have one", "the in-sample ceiling is the recipe's own fit to that run (with the velocity runs): its "
             "objective is not the score, so it can fall below a held-out score", ""]

    def block(name: str, label: str, kinds: Sequence[str], entry: dict) -> None:
        width = 30
        lines.append(f"{label:<{width + 2}s}{head}")
        for k in kinds:
            lines.append(_row(KINDS[k], cells[name][k], width))
        if "ceiling" in kinds:
            for k in ("logo", "loro"):
                if k in kinds:
                    lines.append(_row(f"gap ceiling - {k.upper()}", _minus(cells[name]["ceiling"], cells[name][k]),
                                      width))
        lines.append("  fit CPU s: " + "; ".join(
            f"{KINDS[k]} {sum(entry[k]['cpu_s']):.1f} ({len(entry[k]['cpu_s'])} fits, "
            f"{np.mean(entry[k]['cpu_s']) if entry[k]['cpu_s'] else 0:.2f} a fit)" for k in kinds))
        for k in kinds:
            for failure in entry[k]["failures"]:
                lines.append(f"  failed ({KINDS[k]}): {failure}")
        lines.append("")

    lines.append("1. the --cv candidates (* the pick), per held-out run-cart")
    for name in listed:
        block(name, name + (" *" if name == best else "") + (" (fallback)" if models[name].get("fallback") else ""),
              list(KINDS), models[name])
    block(PREVIOUS_NAME, f"{PREVIOUS_NAME} (stick-slip, x2_offset, limit 3.99 V, position runs only)",
          ("logo", "loro"), models[PREVIOUS_NAME])
    if optional:
        lines.append("1b. never picked: the extended-model candidates (named by --candidates only, measured by "
                     "--extended), stick-slip with the sine runs 2-6 at " + ", ".join(SINES).replace("_", ".")
                     + f" Hz (their first {SINE_STOP:g} s) among the velocity runs (--sines), and stick-slip with "
                     "the lab's model as a prior (--prior)")
        for what in OPTIONAL:
            if what in data:
                lines.append(f"  --{what}: {data[what]['wall_s']:.1f} s wall, load {data[what]['load_before']:.1f} -> "
                             f"{data[what]['load_after']:.1f}")
        for name in optional:
            block(name, name, [k for k in KINDS if k in models[name]], models[name])
    lines.append("3. the peers (benchmarks/peers.py), trained on the same folds' position runs")
    for name in PEERS:
        block(name, name, list(KINDS), peers["models"][name])
    check = max(abs(a[c] - b[c]) for a, b in zip(lab["scores"], lab["numpy_rk4"]) for c in carts)
    lines += [f"{'lab (the preset, not fitted)':<32s}{head}", _row("as it is", lab_cells, 30),
              f"  the peers' numpy RK4 scorer on the lab's model gives the toolkit's scores within {check:.4f} "
              "points", ""]

    lines.append(f"means over the {len(lab_cells)} run-carts (%; gap = ceiling - held-out, per run-cart; CPU s a fit)")
    lines.append(f"  {'model':<32s}{'LOGO':>7s} {'LORO':>7s} {'ceiling':>8s} {'gap LOGO':>9s} {'gap LORO':>9s}"
                 f"{'CPU LOGO':>10s}{'CPU ceil':>10s}")
    every = {**models, **peers["models"]}
    for name in listed + [PREVIOUS_NAME] + optional + list(PEERS):
        c, e = cells[name], every[name]
        gaps = [_fm(_minus(c["ceiling"], c[k]), 9) if "ceiling" in c and k in c else f"{'':10s}"
                for k in ("logo", "loro")]
        cpu = [np.mean(e[k]["cpu_s"]) if k in e and e[k]["cpu_s"] else None for k in ("logo", "ceiling")]
        lines.append(f"  {name + (' *' if name == best else ''):<32s}{_fm(c['logo'], 7)}"
                     + (_fm(c["loro"], 7) if "loro" in c else f"{'':8s}")
                     + (_fm(c["ceiling"], 8) if "ceiling" in c else f"{'':9s}") + "".join(gaps)
                     + "".join(" " * 10 if v is None else f"{v:10.2f}" for v in cpu))
    lines += [f"  {'lab (not fitted)':<32s}{_fm(lab_cells, 7)}", ""]

    picked, previous = cells[best]["logo"], cells[PREVIOUS_NAME]["logo"]
    lines += [f"2. the pick, {best}, against the lab's model ({KINDS['logo']})",
              f"  {'run':<6s}{'cart':<6s}{'picked':>8s} {'lab':>8s} {'picked-lab':>12s} {'previous':>10s}"]
    ahead = 0
    for j, (ours, theirs, prev) in enumerate(zip(picked, lab_cells, previous)):
        ahead += ours is not None and ours > theirs
        lines.append(f"  {names[j // 2]:<6s}{carts[j % 2]:<6s}{_f(ours, 8)} {_f(theirs, 8)} "
                     f"{_f(None if ours is None else ours - theirs, 12)} {_f(prev, 10)}")
    lines += [f"  mean  {'':6s}{_fm(picked, 8)}{_fm(lab_cells, 8)}{_fm(_minus(picked, lab_cells), 12)}"
              f"{_fm(previous, 10)}",
              f"  the pick is ahead of the lab's model on {ahead} of {len(picked)} run-carts", ""]

    lines += [f"   peers beside the pick ({KINDS['logo']}, per run-cart)",
              f"  {'run-cart':<10s}{'picked':>8s} " + "".join(f"{n.split(' ')[0]:>15s} " for n in PEERS)
              + f"{'lab':>8s}"]
    for j in range(len(picked)):
        lines.append(f"  {names[j // 2] + ' ' + carts[j % 2]:<10s}{_f(picked[j], 8)} "
                     + "".join(_f(cells[n]["logo"][j], 15) + " " for n in PEERS) + _f(lab_cells[j], 8))
    lines += [f"  {'mean':<10s}{_fm(picked, 8)}" + "".join(_fm(cells[n]["logo"], 15) for n in PEERS)
              + _fm(lab_cells, 8), ""]

    lines.append("4. the README command (" + " ".join(COMMAND) + "; --workers default)")
    same = True
    for run in data["commands"]:
        cv = run["cv"]
        same &= cv["best"] == best and all(cv["candidates"][n]["scores"] == models[n]["logo"]["scores"]
                                           for n in cv["candidates"])
        label = f"with {run['busy_loops']} busy loops (yes > /dev/null)" if run["busy_loops"] else "alone"
        lines.append(f"  {label:<38s}"
                     f"wall {run['wall_s']:6.1f} s   load {run['load_before']:.1f} -> {run['load_after']:.1f}   "
                     f"target {TARGET_WALL:.0f} s: {'met' if run['wall_s'] <= TARGET_WALL else 'NOT met'}")
    lines.append("  its pick and leave-one-group-out scores equal this script's to the last digit: "
                 + ("yes" if same else "NO"))
    return lines


def _measure(lab_set: LabSet) -> dict:
    """Every measurement of the module's docstring on the lab set `lab_set` (JSON-ready)."""
    runs = [log for log in lab_set.train if log.xc is not None or log.x2 is not None]
    extra = [log for log in lab_set.train if log.xc is None and log.x2 is None]
    groups = lab_set.groups(runs)
    folds = _held(groups)
    grey = _greybox(runs, extra, folds)
    peers = _peers(runs, folds)
    lab = _lab(runs)
    commands = [_command(0), _command(2)]
    machine = (f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
               "OPENBLAS_NUM_THREADS=" + os.environ.get("OPENBLAS_NUM_THREADS", "unset"))
    return _jsonable({"machine": machine, "runs": [r.name for r in runs], "carts": ["xc", "x2"], "groups": groups,
                      "extra": [log.name for log in extra], "tie": TIE,
                      "greybox": {k: v for k, v in grey.items() if k != "models"}, "candidates": grey["models"],
                      "peers": peers, "lab": lab, "commands": commands})


def _sine_runs() -> list[Log]:
    """The open-loop sine runs of :data:`SINES` beside the lab set's recordings (velocities only,
    mm/s), their first :data:`SINE_STOP` s."""
    folder = (ROOT / LABSET).parent / "../../../shared/data/real/mte360-two-cart/2-6"  # as the lab set's paths
    return [dataclasses.replace(read_log(folder / f"2_6-{f}Hz.mat", columns={"t": "t", "vm": "u", "dxc": "v1",
                                                                             "dx2": "v2"},
                                         units={"dxc": "mm/s", "dx2": "mm/s"}).trim(None, SINE_STOP),
                                name=f"2-6 {f.replace('_', '.')} Hz") for f in SINES]


def _extend(data: dict, lab_set: LabSet, what: str) -> dict:
    """`data` (the JSON written before) with the never-picked models of `what` (one of
    ``OPTIONAL``) measured on the same folds, in place of their earlier measurement."""
    runs = [log for log in lab_set.train if log.xc is not None or log.x2 is not None]
    extra = [log for log in lab_set.train if log.xc is None and log.x2 is None]
    grey = _greybox(runs, extra, _held(lab_set.groups(runs)), what, _sine_runs() if what == "sines" else ())
    models = {n: m for n, m in data["candidates"].items() if n not in _optional(what)}
    return _jsonable({**data, "candidates": {**models, **grey["models"]},
                      what: {k: v for k, v in grey.items() if k != "models"}})


def main() -> None:
    if sys.argv[1:] == ["--report"]:  # the tables again from the measurements already written
        data = json.loads((RESULTS / "realrig.json").read_text())
    elif sys.argv[1:] in ([f"--{what}"] for what in OPTIONAL):  # added to the measurements written before
        try:
            lab_set = read_lab_set(ROOT / LABSET)
        except LabSetError as exc:
            print(f"the real recordings cannot be read ({exc}): nothing measured, nothing written")
            return
        data = _extend(json.loads((RESULTS / "realrig.json").read_text()), lab_set, sys.argv[1][2:])
        atomic_write_text(RESULTS / "realrig.json", json.dumps(data, indent=1, allow_nan=False))
    else:
        try:
            lab_set = read_lab_set(ROOT / LABSET)
        except LabSetError as exc:
            print(f"the real recordings cannot be read ({exc}): nothing measured, nothing written")
            return
        data = _measure(lab_set)
        RESULTS.mkdir(exist_ok=True)
        atomic_write_text(RESULTS / "realrig.json", json.dumps(data, indent=1, allow_nan=False))
    lines = [line.rstrip() for line in _report(data)]
    print("\n".join(lines))
    atomic_write_text(RESULTS / "realrig.txt", "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
