"""Subcommands of the estimation package: ``identify``, ``free-oscillation`` and ``fit``."""

from __future__ import annotations

import argparse

from lfjc_opt.cliutil import add_log_options, add_params_option, params_from_args, print_json, progress, read_logs, save_figure
from lfjc_opt.model import INPUT_KINDS

from estimation.closed_form import identify, oscillation_from_peaks
from estimation.fit import EXPERIMENT_KINDS, SHOOTING_METHODS, fit
from estimation.oscillation import REFINEMENTS, free_oscillation

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``identify``, ``free-oscillation`` and ``fit`` to the CLI's subparsers `sub`."""
    p = sub.add_parser("identify", help="Ks and Beq2 from two peaks and the period (handout Assignment 3)")
    p.add_argument("--p1", type=float, required=True, help="first positive peak above rest (m)")
    p.add_argument("--p2", type=float, required=True, help="next positive peak (m)")
    p.add_argument("--period", type=float, required=True, help="time between the peaks (s)")
    p.add_argument("--mc2", type=float, default=None, help="load-cart mass (kg); default: the handout's")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_identify)

    p = sub.add_parser("free-oscillation", help="closed-form Ks, Beq2 from a free-oscillation log (CSV)")
    p.add_argument("log", metavar="LOG", help="log (CSV or .mat) with t, vm, x2")
    add_log_options(p)
    add_params_option(p)
    p.add_argument("--refine", choices=REFINEMENTS, default="quadratic", help="peak refinement")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE", help="save a figure of the response, peaks and envelope")
    p.set_defaults(func=_free_oscillation)

    p = sub.add_parser("fit", help="least-squares fit of the two-mass model to logs (CSV)")
    p.add_argument("logs", metavar="LOG", nargs="+", help="logs, CSV or .mat (t, vm and any of xc, x2, dxc, dx2)")
    add_log_options(p)
    p.add_argument("--free", default=None, help="comma-separated parameters to fit (default: Ks,Beq1,Beq2; "
                   "Ks,Beq2 for a free oscillation)")
    add_params_option(p)
    p.add_argument("--experiment", choices=EXPERIMENT_KINDS, default="driven", help="what the logs record")
    p.add_argument("--unclamped", action="store_true", help="free oscillation with the IP02 cart free")
    p.add_argument("--shooting", choices=SHOOTING_METHODS, default="single", help="single or multiple shooting")
    p.add_argument("--segment", type=float, default=0.1, help="multiple-shooting segment length (s)")
    p.add_argument("--unjoined", action="store_true",
                   help="multiple shooting without continuity: a short-horizon fit (real logs with stick-slip)")
    p.add_argument("--input", choices=INPUT_KINDS, default="voltage",
                   help="what vm is: the motor voltage, or the cart force (a lab model in volt units)")
    p.add_argument("--out", metavar="FITTED.json", help="write the fitted Parameters JSON")
    p.add_argument("--plot", metavar="FILE", help="save a figure of measured vs fitted")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_fit)


def _identify(args: argparse.Namespace) -> int:
    identify(args.p1, args.p2, args.period, args.mc2)  # checks the peaks, period and mass
    osc = oscillation_from_peaks(args.p1 / args.p2, args.period, args.mc2)
    if args.json:
        print_json(osc.to_dict())
    else:
        print(f"Rp = {osc.Rp:.6g}, zeta = {osc.zeta:.6g}, wd = {osc.wd:.6g} rad/s, wn = {osc.wn:.6g} rad/s")
        print(f"Ks = {osc.Ks:.6g} N/m, Beq2 = {osc.Beq2:.6g} N·s/m (Mc2 = {osc.Mc2:.6g} kg)")
    return 0


def _free_oscillation(args: argparse.Namespace) -> int:
    params = params_from_args(args)
    (log,) = read_logs([args.log], args)
    result = free_oscillation(log, m_c2=params.Mc2, refine=args.refine)
    if args.plot:
        save_figure(result.plot(), args.plot)
    if args.json:
        print_json(result.to_dict())
    else:
        for label, osc in (("log-decrement regression", result.regression), ("two-peak (handout)", result.two_peak)):
            print(f"{label}: Ks = {osc.Ks:.6g} N/m, Beq2 = {osc.Beq2:.6g} N·s/m, zeta = {osc.zeta:.5g}, "
                  f"wn = {osc.wn:.6g} rad/s, wd = {osc.wd:.6g} rad/s")
        print(f"  {result.peak_times.size} peaks; regression stderr Ks = {result.stderr['Ks']:.3g} N/m, "
              f"Beq2 = {result.stderr['Beq2']:.3g} N·s/m")
    return 0


def _fit(args: argparse.Namespace) -> int:
    params = params_from_args(args)
    logs = read_logs(args.logs, args)
    clamped = args.experiment == "free-oscillation" and not args.unclamped
    if args.free is None:
        free = ("Ks", "Beq2") if args.experiment == "free-oscillation" else ("Ks", "Beq1", "Beq2")
    else:
        free = tuple(name.strip() for name in args.free.split(",") if name.strip())
    n = sum(log.n for log in logs)
    report = (lambda it, cost, gap: progress(f"iteration {it}: cost {cost:.6g}, max gap {gap:.2g}")) \
        if n > 20000 or args.shooting == "multiple" else None
    result = fit(logs, params, free, experiment=args.experiment, clamped=clamped, shooting=args.shooting,
                 segment=args.segment, continuity=not args.unjoined, input=args.input, callback=report)
    if args.plot:
        save_figure(result.plot(), args.plot)
    if args.json:
        print_json(result.to_dict())
    else:
        print(f"{result.status} after {result.iterations} iterations in {result.seconds:.2f} s "
              f"({result.shooting} shooting, {len(logs)} log(s))")
        for name in result.free:
            lo, hi = result.ci95[name]
            print(f"  {name} = {result.estimates[name]:.6g} ± {result.stderr[name]:.3g}  (95 %: {lo:.6g} … {hi:.6g})")
        print("  fit: " + ", ".join(f"{k} {v:.2f} %" for k, v in result.fit_percent.items()))
    if args.out:  # raises UnusableFitError (exit status 2) when the fit did not converge
        result.to_parameters().save(args.out)
        progress(f"wrote {args.out}")
    return 0 if result.converged else 1
