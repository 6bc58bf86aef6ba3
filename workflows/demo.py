"""``lfjc-opt demo``: the main job on the built-in defaults, end to end.

Two synthetic lab experiments on the handout's rig (a clamped free oscillation and a voltage-
driven chirp, with encoder quantisation and noise) → the Assignment 2 model report → the
closed-form identification of Ks and Beq2 (two peaks, and all peaks) → the least-squares fit of
Ks, Beq1, Beq2 with 95 % intervals → an MPC built on the fitted model, run on the true plant
with the voltage limit active, beside the clipped LQR. Figures (PNG) and the fitted parameters
(JSON) go to the output folder (the figures to a folder of their own if asked: ``make docs``
regenerates the README's figures under ``docs/figures``). Printed values are in SI units, each
with its unit.

This module is the application layer: it is the one place in ``lfjc_opt`` that uses the
``estimation`` and ``mpc`` packages (imported when the demo runs).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from lfjc_opt.analysis.report import format_model_report, model_report
from lfjc_opt.io.files import write_figure
from lfjc_opt.plotting import plot_log
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.simulation.experiments import synthesize

__all__ = ["register", "run_demo", "DEMO_V_MAX", "DEMO_STEP"]

#: Voltage limit of the closed-loop part (V): low enough that a 0.1 m step saturates.
DEMO_V_MAX = 5.0
#: Load-cart target step (m).
DEMO_STEP = 0.1


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``demo`` to the CLI's subparsers `sub`."""
    p = sub.add_parser("demo", help="the whole chain on the handout's rig, figures to --out")
    p.add_argument("--out", default="out", metavar="DIR", help="folder for the logs, figures and JSON")
    p.add_argument("--figures", default=None, metavar="DIR", help="folder for the figures; default: --out")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    p.set_defaults(func=lambda args: run_demo(Path(args.out), seed=args.seed,
                                              figures=Path(args.figures) if args.figures else None),
                   out_suffixes="folder")


def _row(name: str, truth: float, value: float, unit: str, spread: float | None = None) -> str:
    err = 100.0 * (value - truth) / truth
    band = f" ± {1.96 * spread:.3g}" if spread is not None else ""
    return f"  {name:<5} truth {truth:9.4g} {unit:<6} estimate {value:9.5g}{band:<12} error {err:+7.3f} %"


def run_demo(out: Path, seed: int = 0, figures: Path | None = None) -> int:
    """Run the chain and write ``out/*.png``, ``out/*.csv`` and ``out/fitted_parameters.json``
    (each file atomically).

    `seed` seeds the sensor noise of both experiments and of the closed loop; `figures` is the
    folder for the PNGs (`out` when None).
    """
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    from estimation import fit, free_oscillation  # noqa: PLC0415  (application layer)
    from mpc import MPC, LQRController  # noqa: PLC0415
    from mpc.simulation.closed_loop import simulate_closed_loop  # noqa: PLC0415
    from mpc.simulation.plotting import plot_closed_loop, scenario_title  # noqa: PLC0415

    figures = out if figures is None else figures
    for folder in (out, figures):
        folder.mkdir(parents=True, exist_ok=True)
    truth = Parameters.handout()
    written: list[Path] = []

    def save(fig: Any, name: str) -> None:
        write_figure(fig, figures / name)
        plt.close(fig)
        written.append(figures / name)

    print("== 1. Model (handout Assignment 2) ==")
    print(format_model_report(model_report(truth)))

    free_log = synthesize("free-oscillation", truth, duration=5.0, seed=seed)
    driven_log = synthesize("chirp", truth, duration=10.0, amplitude=3.0, seed=seed + 1,
                            signal_options={"f0": 0.5, "f1": 8.0})
    for log, name in ((free_log, "free_oscillation"), (driven_log, "driven_chirp")):
        log.to_csv(out / f"{name}.csv")
        written.append(out / f"{name}.csv")
    save(plot_log(free_log), "free_oscillation_log.png")
    save(plot_log(driven_log), "driven_log.png")

    print("\n== 2. Closed-form identification (Assignment 3), clamped free oscillation, 5 s ==")
    osc = free_oscillation(free_log, m_c2=truth.Mc2)
    for label, est in (("two peaks (handout's Identify)", osc.two_peak), ("all peaks (log decrement)", osc.regression)):
        print(f" {label}:")
        print(_row("Ks", truth.Ks, est.Ks, "N/m"))
        print(_row("Beq2", truth.Beq2, est.Beq2, "N·s/m"))
    save(osc.plot(), "free_oscillation_peaks.png")

    print("\n== 3. Least squares: Ks, Beq1, Beq2 from the driven run (10 s chirp, ±3 V) ==")
    result = fit(driven_log, truth, free=("Ks", "Beq1", "Beq2"))
    print(f" status {result.status!r}, {result.iterations} iterations, {result.seconds:.2f} s; "
          f"fit {', '.join(f'{k} {v:.2f} %' for k, v in result.fit_percent.items())}")
    for name, unit in (("Ks", "N/m"), ("Beq1", "N·s/m"), ("Beq2", "N·s/m")):
        print(_row(name, getattr(truth, name), result.estimates[name], unit, result.stderr[name]))
    fitted = result.to_parameters()
    fitted.save(out / "fitted_parameters.json")
    written.append(out / "fitted_parameters.json")
    save(result.plot(), "fit.png")

    print(f"\n== 4. MPC on the fitted model vs clipped LQR, true plant, {DEMO_STEP} m step, ±{DEMO_V_MAX} V ==")
    controller_model = dataclasses.replace(fitted, v_max=DEMO_V_MAX)
    plant = dataclasses.replace(truth, v_max=DEMO_V_MAX)
    mpc = MPC(controller_model, Ts=0.01, N=50)
    runs = [(name, simulate_closed_loop(controller, plant, np.zeros(4), DEMO_STEP, 3.0, seed=seed))
            for name, controller in (("MPC", mpc), ("LQR (clipped)", LQRController(controller_model, Ts=0.01)))]
    print(f"  {'':14} {'overshoot':>9} {'settling':>9} {'IAE x2':>11} {'peak defl.':>11} {'peak |Vm|':>10} {'saturated':>10}")
    for name, run in runs:
        m = run.metrics
        print(f"  {name:14} {m.overshoot:7.2f} % {m.settling_time:7.3f} s {m.iae:7.4f} m·s "
              f"{m.peak_deflection:9.5f} m {m.peak_voltage:8.2f} V {100 * m.fraction_saturated:8.1f} %")
    timing = runs[0][1].metrics
    print(f"  MPC step time: median {timing.step_time_p50:.2e} s, p99 {timing.step_time_p99:.2e} s; "
          f"solver fallbacks: {mpc.stats.fallbacks}")
    fig = plot_closed_loop(runs, title=f"{scenario_title(runs)}\nMPC (N = {mpc.N}) built on the fitted model, run on the true plant")
    save(fig, "mpc_vs_lqr.png")

    for folder in dict.fromkeys(p.parent for p in written):
        print(f"\nwrote to {folder}/: " + ", ".join(p.name for p in written if p.parent == folder))
    return 0
