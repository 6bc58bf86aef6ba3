"""Subcommands of the plant: ``model`` (the Assignment 2 report) and ``simulate`` (a synthetic log)."""

from __future__ import annotations

import argparse

from lfjc_opt.analysis.report import format_model_report, model_report
from lfjc_opt.cli.util import add_params_option, finite_float, params_from_args, positive_float, print_json, progress
from lfjc_opt.errors import ParameterError
from lfjc_opt.io.readers import LOG_SUFFIXES, write_log
from lfjc_opt.simulation.experiments import EXPERIMENTS, signal_settings, synthesize

__all__ = ["register"]

#: ``simulate`` options that set a driven input's generator: option name -> (kind, setting, help).
_SIGNAL_OPTIONS = {
    "f0": ("chirp", "f0", "chirp: start frequency (Hz)"),
    "f1": ("chirp", "f1", "chirp: end frequency (Hz)"),
    "hold": ("prbs", "hold", "PRBS: shortest time between switches (s)"),
    "frequency": ("square", "frequency", "square wave: frequency (Hz)"),
    "t0": ("step", "t0", "step: time of the step (s)"),
}


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``model`` and ``simulate`` to the CLI's subparsers `sub`."""
    p = sub.add_parser("model", help="the linear model report (handout Assignment 2)")
    add_params_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_model)

    p = sub.add_parser("simulate", help="write a synthetic lab log (CSV or .mat)")
    add_params_option(p)
    p.add_argument("--kind", choices=EXPERIMENTS, default="free-oscillation", help="experiment")
    p.add_argument("--duration", type=positive_float, default=5.0, help="length (s)")
    p.add_argument("--rate", type=positive_float, default=1000.0, help="sample rate (Hz)")
    p.add_argument("--amplitude", type=finite_float, default=3.0, help="input amplitude of a driven run (V)")
    for option, (kind, setting, text) in _SIGNAL_OPTIONS.items():
        default = signal_settings(kind)[setting]
        p.add_argument(f"--{option.replace('_', '-')}", type=positive_float, default=None,
                       help=f"{text}; default: {default:g}")
    p.add_argument("--noise", type=finite_float, default=2e-5, help="position noise std (m)")
    p.add_argument("--no-quantise", action="store_true", help="do not quantise to encoder counts")
    p.add_argument("--x2-0", type=finite_float, default=0.01, help="free oscillation: initial load-cart offset (m)")
    p.add_argument("--unclamped", action="store_true", help="free oscillation with the IP02 cart free")
    p.add_argument("--seed", type=int, default=0, help="seed of noise and PRBS")
    p.add_argument("--out", required=True, metavar="FILE", help="log file to write (.csv or .mat)")
    p.set_defaults(func=_simulate, out_suffixes=LOG_SUFFIXES)


def _model(args: argparse.Namespace) -> int:
    report = model_report(params_from_args(args))
    if args.json:
        print_json(report)
    else:
        print(format_model_report(report))
    return 0


def _signal_options(args: argparse.Namespace) -> dict[str, float]:
    """The generator settings given on the command line, checked to belong to ``--kind``."""
    options: dict[str, float] = {}
    for option, (kind, setting, _) in _SIGNAL_OPTIONS.items():
        value = getattr(args, option)
        if value is None:
            continue
        if kind != args.kind:
            raise ParameterError(f"--{option} sets the {kind} input, but --kind is {args.kind}")
        options[setting] = value
    return options


def _simulate(args: argparse.Namespace) -> int:
    log = synthesize(args.kind, params_from_args(args), duration=args.duration, rate=args.rate,
                     amplitude=args.amplitude, noise=args.noise, quantise=not args.no_quantise,
                     seed=args.seed, x2_0=args.x2_0, clamp_cart=False if args.unclamped else None,
                     signal_options=_signal_options(args))
    write_log(log, args.out)
    print(f"wrote {args.out}: {args.kind}, {log.n} samples at {1.0 / log.Ts:.0f} Hz")
    progress(f"  {log.description.splitlines()[0]}")
    return 0
