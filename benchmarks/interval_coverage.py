"""Coverage of the 95 % intervals of `fit`: white-noise against autocorrelation-robust (HAC).

Studies on synthetic 3 s runs of a rig away from the handout's, each over seeds:

- coloured noise: AR(1) noise (coefficient `RHO` per 1 ms sample, standard deviation
  `COLOURED_STD`) added to both encoders, fitted with the right model;
- model error: PRBS runs (a new input per seed, so a new model error) on a rig with Coulomb
  friction (`FCOUL` N, `FCOUL` / 3 N), fitted with a model without it (viscous only); the truth
  of Ks is scored (the dampings absorb the friction: they have no true value).
- the prediction-error objective (0.2 s windows every 50 ms) on white and coloured noise,
  with each window's initial velocities fitted, and with them estimated from the positions
  (an errors-in-variables estimator: its bias is not in any interval).
- model error (over `--model-error-seeds`, 20 by default): 10 s PRBS runs
  (2 V, 20 ms holds) on a rig with Coulomb friction 0.3 N / 0.05 N fitted viscous, Ks scored:
  simulation objective; prediction with estimated velocities (the report says its interval
  does not hold); prediction with the velocities free; and the remedy the report names, a
  refit with the velocities free started at the estimated-velocity fit's rig.

Prints and writes ``benchmarks/results/coverage.txt``: for each study and interval kind, the
fraction of intervals that contain the truth (95 % is calibrated) and the mean width, each
robust one said to hold or not (85-98 %: ``BAND``), and how many hold.
Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/interval_coverage.py [--seeds N]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import warnings
from pathlib import Path

import numpy as np

from estimation import FitWarning, fit
from lfjc_opt.io.files import atomic_write_text
from lfjc_opt.io.log import Log
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.simulation.experiments import synthesize

HANDOUT = Parameters.handout()
TRUE = dataclasses.replace(HANDOUT, Ks=130.0, Beq1=4.2, Beq2=1.6)
FREE = ("Ks", "Beq1", "Beq2")
CHIRP = {"f0": 1.0, "f1": 10.0}
RHO, COLOURED_STD = 0.98, 1e-4
FCOUL = 0.3
PRBS_AMPLITUDE, PRBS_HOLD = 2.0, 0.02
DURATION = 3.0


def coloured_log(seed: int, duration: float = DURATION) -> Log:
    """A chirp run on TRUE with AR(1) noise on both positions."""
    log = synthesize("chirp", TRUE, duration=duration, seed=seed, signal_options=CHIRP)
    rng = np.random.default_rng(10_000 + seed)
    e = rng.standard_normal((log.n, 2)) * COLOURED_STD * np.sqrt(1 - RHO ** 2)
    for k in range(1, log.n):
        e[k] += RHO * e[k - 1]
    return dataclasses.replace(log, xc=log.xc + e[:, 0], x2=log.x2 + e[:, 1])


def coulomb_log(seed: int, duration: float = DURATION) -> Log:
    """A PRBS run (seeded: the model error differs from run to run) on TRUE with Coulomb
    friction on both carts (smooth sign at 5 mm/s)."""
    rig = dataclasses.replace(TRUE, Fcoul1=FCOUL, Fcoul2=FCOUL / 3, v_coulomb=5e-3)
    return synthesize("prbs", rig, duration=duration, amplitude=PRBS_AMPLITUDE, seed=seed,
                      signal_options={"hold": PRBS_HOLD})


def white_log(seed: int, duration: float = DURATION) -> Log:
    """A chirp run on TRUE with the default sensor (white noise and quantisation)."""
    return synthesize("chirp", TRUE, duration=duration, seed=seed, signal_options=CHIRP)


def model_error_log(seed: int) -> Log:
    """The model-error case: a 10 s PRBS run (2 V, 20 ms) on TRUE with Coulomb friction 0.3 N and
    0.05 N (smooth sign at 5 mm/s)."""
    rig = dataclasses.replace(TRUE, Fcoul1=FCOUL, Fcoul2=0.05, v_coulomb=5e-3)
    return synthesize("prbs", rig, duration=10.0, amplitude=PRBS_AMPLITUDE, seed=seed,
                      signal_options={"hold": PRBS_HOLD})


def model_error_study(seeds: range) -> list[tuple[str, str, str, int, int]]:
    """Robust 95 % coverage of Ks in the model-error case for each way of fitting it (see the
    module): per way, its line, its label, ``"robust"``, the intervals that hold the truth and their number."""
    ways = ("simulation", "prediction, velocities estimated", "prediction, velocities free",
            "refit at the estimate, velocities free")
    covered, widths, iterations = ({w: [] for w in ways} for _ in range(3))
    for seed in seeds:
        log = model_error_log(seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FitWarning)
            results = {ways[0]: fit(log, HANDOUT, FREE), ways[1]: fit(log, HANDOUT, FREE, objective="prediction"),
                       ways[2]: fit(log, HANDOUT, FREE, objective="prediction", velocities="free")}
            results[ways[3]] = fit(log, HANDOUT, FREE, objective="prediction", velocities="free",
                                   start=results[ways[1]].to_parameters())
        for way, r in results.items():
            lo, hi = r.robust_ci95["Ks"]
            covered[way].append(lo <= TRUE.Ks <= hi)
            widths[way].append(hi - lo)
            iterations[way].append(r.iterations)
    return [(f"{'Coulomb rig 0.3 / 0.05 N, PRBS 10 s, fitted viscous, Ks: ' + way:<84} robust  covered "
             f"{sum(covered[way]):4d}/{len(seeds):<4d} = {100 * np.mean(covered[way]):5.1f} %  mean width "
             f"{np.mean(widths[way]):.3g} N/m, {np.mean(iterations[way]):.1f} iterations; "
             f"{verdict(sum(covered[way]), len(seeds))}", f"model error, {way}", "robust", sum(covered[way]), len(seeds))
            for way in ways]


#: The coverage a calibrated 95 % interval shows over a few dozen seeds (the target band).
BAND = (0.85, 0.98)


def verdict(covered: int, total: int) -> str:
    """Whether a coverage of `covered` of `total` is within :data:`BAND`: said plainly."""
    share = covered / total
    if share < BAND[0]:
        return "does not hold (too narrow)"
    return "holds" if share <= BAND[1] else "holds (wide)"


def study(make, names: tuple[str, ...], seeds: range, **options) -> dict[str, tuple[int, int, float]]:
    """Per interval kind: (covered, total, mean relative width) over `seeds` for `names`, each
    log made by ``make(seed)`` and fitted with `options`."""
    out = {"white": [0, 0, []], "robust": [0, 0, []]}
    for seed in seeds:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FitWarning)
            r = fit(make(seed), HANDOUT, FREE, **options)
        for n in names:
            truth = getattr(TRUE, n)
            for kind, ci in (("white", r.ci95[n]), ("robust", r.robust_ci95[n])):
                out[kind][0] += ci[0] <= truth <= ci[1]
                out[kind][1] += 1
                out[kind][2].append((ci[1] - ci[0]) / truth)
    return {k: (c, t, float(np.mean(w))) for k, (c, t, w) in out.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--seeds", type=int, default=100, help="seeds per study")
    parser.add_argument("--model-error-seeds", type=int, default=20, help="seeds of the model-error case")
    args = parser.parse_args(argv)
    seeds = range(args.seeds)
    lines = [f"Coverage of 95 % intervals over {args.seeds} seeds, {DURATION:g} s runs, free {', '.join(FREE)}"]
    prediction = {"objective": "prediction"}
    records: list[tuple[str, str, int, int]] = []  # (label, interval kind, covered, total)
    for label, make, names, options in (
            (f"chirp, coloured AR(1) noise rho={RHO} std={COLOURED_STD:g} m", coloured_log, FREE, {}),
            (f"PRBS on a Coulomb rig ({FCOUL:g} N, {FCOUL / 3:g} N) fitted viscous, Ks", coulomb_log, ("Ks",), {}),
            ("chirp, white noise, prediction objective, velocities free", white_log, FREE,
             {**prediction, "velocities": "free"}),
            ("chirp, coloured noise, prediction objective, velocities free", coloured_log, FREE,
             {**prediction, "velocities": "free"}),
            ("chirp, white noise, prediction objective, velocities estimated", white_log, FREE, prediction)):
        for kind, (c, t, width) in study(make, names, seeds, **options).items():
            lines.append(f"{label:<64} {kind:<7} covered {c:4d}/{t:<4d} = {100 * c / t:5.1f} %  "
                         f"mean width {100 * width:.3g} % of truth"
                         + (f"; {verdict(c, t)}" if kind == "robust" else ""))
            records.append((label, kind, c, t))
    for line, *record in model_error_study(range(args.model_error_seeds)):
        lines.append(line)
        records.append(tuple(record))
    robust = [(label, c, t) for label, kind, c, t in records if kind == "robust"]
    missed = [label for label, c, t in robust if verdict(c, t).startswith("does not")]
    white = [(c, t) for _, kind, c, t in records if kind == "white"]
    white_held = sum(not verdict(c, t).startswith("does not") for c, t in white)
    lines.append(f"the robust intervals hold ({100 * BAND[0]:.0f}-{100 * BAND[1]:.0f} %) in {len(robust) - len(missed)} "
                 f"of {len(robust)} cases; the white-noise ones in {white_held} of {len(white)}")
    lines += [f"  does not hold: {label}" for label in missed]
    if any("velocities estimated" in label for label in missed):
        lines.append("  windows started at velocities estimated from the positions are an errors-in-variables "
                     "estimator: its bias is in no interval (the fit's report says so and names the remedy, a refit "
                     "with the window velocities free)")
    text = "\n".join(lines) + "\n"
    sys.stdout.write(text)
    out = Path(__file__).resolve().parent / "results" / "coverage.txt"
    out.parent.mkdir(exist_ok=True)
    atomic_write_text(out, text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
