"""Subcommands of the plant: ``model`` (the Assignment 2 report) and ``simulate`` (a synthetic log)."""

from __future__ import annotations

import argparse

from lfjc_opt.cliutil import add_params_option, params_from_args, print_json
from lfjc_opt.experiments import EXPERIMENTS, synthesize
from lfjc_opt.report import format_model_report, model_report

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``model`` and ``simulate`` to the CLI's subparsers `sub`."""
    p = sub.add_parser("model", help="the linear model report (handout Assignment 2)")
    add_params_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_model)

    p = sub.add_parser("simulate", help="write a synthetic lab log (CSV)")
    add_params_option(p)
    p.add_argument("--kind", choices=EXPERIMENTS, default="free-oscillation", help="experiment")
    p.add_argument("--duration", type=float, default=5.0, help="length (s)")
    p.add_argument("--rate", type=float, default=1000.0, help="sample rate (Hz)")
    p.add_argument("--amplitude", type=float, default=3.0, help="input amplitude of a driven run (V)")
    p.add_argument("--noise", type=float, default=2e-5, help="position noise std (m)")
    p.add_argument("--no-quantise", action="store_true", help="do not quantise to encoder counts")
    p.add_argument("--x2-0", type=float, default=0.01, help="free oscillation: initial load-cart offset (m)")
    p.add_argument("--unclamped", action="store_true", help="free oscillation with the IP02 cart free")
    p.add_argument("--seed", type=int, default=0, help="seed of noise and PRBS")
    p.add_argument("--out", required=True, metavar="FILE", help="CSV file to write")
    p.set_defaults(func=_simulate)


def _model(args: argparse.Namespace) -> int:
    report = model_report(params_from_args(args))
    if args.json:
        print_json(report)
    else:
        print(format_model_report(report))
    return 0


def _simulate(args: argparse.Namespace) -> int:
    log = synthesize(args.kind, params_from_args(args), duration=args.duration, rate=args.rate,
                     amplitude=args.amplitude, noise=args.noise, quantise=not args.no_quantise,
                     seed=args.seed, x2_0=args.x2_0, clamp_cart=False if args.unclamped else None)
    log.to_csv(args.out)
    print(f"wrote {args.out}: {args.kind}, {log.n} samples at {1.0 / log.Ts:.0f} Hz")
    return 0
