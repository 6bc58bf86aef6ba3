"""``lfjc-opt demo``: the main job on the built-in defaults, end to end.

Two synthetic lab experiments on the handout's rig (a clamped free oscillation and a voltage-
driven chirp over the CLI's default band, with encoder quantisation and noise) → the Assignment
2 model report → the closed-form identification of Ks and Beq2 (two peaks, and all peaks) → the
least-squares fit of Ks, Beq1, Beq2 with 95 % intervals → why MPC: a transfer across the track
to its safety limit at the full voltage, with rate and spring-deflection limits, where the MPC
built on the fitted model holds the limits on the true plant and the clipped LQR breaks them
(each limit's violations counted, the MPC's cost per step timed). Figures (PNG) and the
fitted parameters (JSON) go to the output folder (the figures to a folder of their own if asked:
``make docs`` regenerates the README's figures under ``docs/figures``); a file replaced is noted
on standard error. Printed values are in SI units, each with its unit.

This module is the application layer, above ``estimation`` and ``mpc`` (imported when the
demo runs).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

from lfjc_opt.cli.outputs import file_identities, note_replaced
from lfjc_opt.io.files import write_figure
from lfjc_opt.plotting import plot_log
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.simulation.experiments import synthesize

__all__ = ["register", "run_demo", "constrained_transfer"]

#: The constrained transfer of the closed-loop part: the load cart from DEMO_START (m) across the
#: track to 1 mm inside the safety limit x_safe, at the rig's full ±10 V, with a rate limit
#: (V per sample) and a spring-deflection limit (m). Chosen so that every limit binds: the clipped
#: LQR, which knows only the voltage limit, runs past each of them.
DEMO_START = -0.25
DEMO_DU_MAX = 0.5
DEMO_DEFLECTION_MAX = 0.02
#: Sample time (s), horizon (samples) and run length (s) of the closed loop.
DEMO_TS, DEMO_N, DEMO_DURATION = 0.01, 50, 3.0
#: The files the demo writes: logs and the fitted rig to --out, figures to --figures.
DEMO_DATA = ("free_oscillation.csv", "driven_chirp.csv", "fitted_parameters.json")
DEMO_FIGURES = ("free_oscillation_log.png", "driven_log.png", "free_oscillation_peaks.png", "fit.png",
                "mpc_vs_lqr.png")


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``demo`` to the CLI's subparsers `sub`."""
    p = sub.add_parser("demo", help="the whole chain on the handout's rig, figures to --out")
    p.add_argument("--out", default="out", metavar="DIR", help="folder for the logs, figures and JSON")
    p.add_argument("--figures", default=None, metavar="DIR", help="folder for the figures; default: --out")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    p.set_defaults(func=_demo_command, out_suffixes="folder")


def _demo_command(args: argparse.Namespace) -> int:
    """``lfjc-opt demo``: `run_demo` drawing without a display (matplotlib's Agg backend, chosen
    here, in the command, since the demo only writes its figures to files)."""
    import matplotlib  # noqa: PLC0415  (slow to import)

    matplotlib.use("Agg")
    return run_demo(Path(args.out), seed=args.seed, figures=Path(args.figures) if args.figures else None)


def _row(name: str, truth: float, value: float, unit: str, spread: float | None = None) -> str:
    err = 100.0 * (value - truth) / truth
    band = f" ± {1.96 * spread:.3g}" if spread is not None else ""
    return f"  {name:<5} truth {truth:9.4g} {unit:<6} estimate {value:9.5g}{band:<12} error {err:+7.3f} %"


def run_demo(out: Path, seed: int = 0, figures: Path | None = None) -> int:
    """Run the chain and write ``out/*.csv``, ``out/fitted_parameters.json`` and the figures
    ``*.png`` (each file atomically; a file replaced is noted on standard error).

    `seed` seeds the sensor noise of both experiments and of the closed loop; `figures` is the
    folder for the PNGs (`out` when None). The figures are drawn with the caller's matplotlib
    backend, which is left as it is, and closed once written.
    """
    import matplotlib.pyplot as plt  # noqa: PLC0415

    from estimation import fit, free_oscillation  # noqa: PLC0415  (application layer)
    from lfjc_opt.analysis.report import format_model_report, model_report  # noqa: PLC0415  (not for --help)

    figures = out if figures is None else figures
    for folder in (out, figures):
        folder.mkdir(parents=True, exist_ok=True)
    existing = file_identities([str(out / n) for n in DEMO_DATA] + [str(figures / n) for n in DEMO_FIGURES])
    truth = Parameters.handout()
    written: list[Path] = []

    def save(fig: Any, name: str) -> None:
        write_figure(fig, figures / name)
        plt.close(fig)
        written.append(figures / name)

    print("== 1. Model (handout Assignment 2) ==")
    print(format_model_report(model_report(truth)))

    free_log = synthesize("free-oscillation", truth, duration=5.0, seed=seed)
    driven_log = synthesize("chirp", truth, duration=10.0, amplitude=3.0, seed=seed + 1)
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

    print(f"\n== 3. Least squares: Ks, Beq1, Beq2 from the driven run ({driven_log.description}) ==")
    result = fit(driven_log, truth, free=("Ks", "Beq1", "Beq2"))
    print(f" status {result.status!r}, {result.iterations} iterations, {result.seconds:.2f} s; "
          f"fit {', '.join(f'{k} {v:.2f} %' for k, v in result.fit_percent.items())}")
    for name, unit in (("Ks", "N/m"), ("Beq1", "N·s/m"), ("Beq2", "N·s/m")):
        print(_row(name, getattr(truth, name), result.estimates[name], unit, result.stderr[name]))
    fitted = result.to_parameters()
    fitted.save(out / "fitted_parameters.json")
    written.append(out / "fitted_parameters.json")
    save(result.plot(), "fit.png")

    save(constrained_transfer(fitted, truth, seed), "mpc_vs_lqr.png")

    for folder in dict.fromkeys(p.parent for p in written):
        print(f"\nwrote to {folder}/: " + ", ".join(p.name for p in written if p.parent == folder))
    note_replaced(existing)
    return 0


def constrained_transfer(fitted: Parameters, truth: Parameters, seed: int = 0) -> Any:
    """Part 4 of the demo: print the MPC built on `fitted` against the clipped LQR, both run on
    `truth`, on a transfer where every limit binds, and return its figure.

    The load cart goes from :data:`DEMO_START` to 1 mm inside the safety limit ``x_safe`` (the
    MPC's ``r_max``) at the rig's voltage limit, with the rate limit :data:`DEMO_DU_MAX` and the
    deflection limit :data:`DEMO_DEFLECTION_MAX`. The MPC solves every step exactly (no
    deadline), so the run is the same on any machine; its steps' wall and CPU times, and how
    many took longer than Ts/2, are printed.

    Parameters
    ----------
    fitted, truth
        The controllers' model (the fit) and the true plant (SI units).
    seed
        Seed of the encoder noise.

    Returns
    -------
    matplotlib.figure.Figure
        :func:`mpc.closedloop.plotting.plot_closed_loop` with the limits drawn.
    """
    from mpc import MPC, LQRController  # noqa: PLC0415  (application layer)
    from mpc.closedloop.loop import simulate_closed_loop  # noqa: PLC0415
    from mpc.closedloop.plotting import plot_closed_loop  # noqa: PLC0415
    from mpc.closedloop.violations import limit_violations  # noqa: PLC0415

    mpc = MPC(fitted, Ts=DEMO_TS, N=DEMO_N, du_max=DEMO_DU_MAX, x_max=truth.x_safe,
              deflection_max=DEMO_DEFLECTION_MAX, deadline=math.inf)
    limits = mpc.limits
    target = mpc.r_max
    x0 = np.array([DEMO_START, DEMO_START, 0.0, 0.0])
    runs = [(name, simulate_closed_loop(controller, truth, x0, target, DEMO_DURATION, seed=seed))
            for name, controller in (("MPC", mpc), ("LQR (clipped)", LQRController(fitted, Ts=DEMO_TS)))]
    print("\n== 4. Why MPC: a transfer across the track to its safety limit, MPC on the fitted model vs "
          "clipped LQR, true plant ==")
    print(f" load cart from {DEMO_START:g} m to {target:g} m ({truth.x_safe - target:.3g} m inside the "
          f"safety limit x_safe = {truth.x_safe:g} m), Ts = {DEMO_TS:g} s")
    print(f" limits: |Vm| <= {limits.u_max:g} V (amplifier), |ΔVm| <= {limits.du_max:g} V per sample, "
          f"|xc - x2| <= {limits.deflection_max:g} m (spring), |xc|, |x2| <= {limits.x_max:g} m (x_safe)")
    print(f" the MPC (N = {mpc.N}) holds the rate limit hard and the deflection and positions as soft "
          "limits; the clipped LQR knows only the voltage limit")
    print(f"  {'':14} {'overshoot':>9} {'settling':>9} {'IAE x2':>11} {'peak defl.':>11} {'peak |x|':>9} "
          f"{'peak |Vm|':>10} {'saturated':>10}")
    for name, run in runs:
        m = run.metrics
        print(f"  {name:14} {m.overshoot:7.2f} % {m.settling_time:7.3f} s {m.iae:7.4f} m·s "
              f"{m.peak_deflection:9.5f} m {np.max(np.abs(run.x[:, :2])):7.4f} m {m.peak_voltage:8.2f} V "
              f"{100 * m.fraction_saturated:8.1f} %")
    accounts = {name: limit_violations(run, limits) for name, run in runs}
    print(" limit violations, samples over the limit / peak excess:")
    per = {"rate": "/sample"}
    print(f"  {'':14} " + " ".join(f"{f'{v.name} ({v.limit:g} {v.unit}{per.get(v.name, str())})':>22}"
                                    for v in accounts["MPC"]))
    for name, account in accounts.items():
        print(f"  {name:14} " + " ".join(f"{f'{v.samples} / {v.peak_excess:.3g} {v.unit}':>22}" for v in account))
    wall, cpu = runs[0][1].step_time, runs[0][1].step_cpu
    print(f" MPC cost per step ({wall.size} steps, {mpc.solver}): wall median {np.median(wall):.2e} s, "
          f"p99 {np.percentile(wall, 99):.2e} s, max {wall.max():.2e} s; CPU median {np.median(cpu):.2e} s, "
          f"p99 {np.percentile(cpu, 99):.2e} s, max {cpu.max():.2e} s")
    print(f" steps over Ts/2 = {DEMO_TS / 2:g} s: {int(np.count_nonzero(wall > DEMO_TS / 2))} (wall); "
          f"solver fallbacks: {mpc.stats.fallbacks}")
    title = (f"MPC (N = {mpc.N}) on the fitted model vs clipped LQR, on the true plant:\n"
             f"the load cart from {1e3 * DEMO_START:+.0f} mm to {1e3 * target:+.0f} mm at ±{limits.u_max:g} V, "
             f"Ts = {1e3 * DEMO_TS:g} ms\n"
             f"limits: |ΔVm| ≤ {limits.du_max:g} V per sample, |xc - x2| ≤ {1e3 * limits.deflection_max:g} mm, "
             f"|xc|, |x2| ≤ {1e3 * limits.x_max:g} mm (x_safe)")
    return plot_closed_loop(runs, title=title, limits=limits)
