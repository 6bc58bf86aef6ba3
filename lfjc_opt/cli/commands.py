"""Subcommands of the plant: ``model`` (the Assignment 2 report; the Bode diagram, step
response, pole-zero map and damping table on request, :mod:`lfjc_opt.cli.analyses`) and
``simulate`` (a synthetic log: a generated experiment, or a model driven by a given command
as MATLAB's ``lsim``)."""

from __future__ import annotations

import argparse
import os

import numpy as np

from lfjc_opt.cli.analyses import add_analysis_options, print_analyses, wants_analyses
from lfjc_opt.cli.argtypes import finite_float, positive_float
from lfjc_opt.cli.messages import progress
from lfjc_opt.cli.outputs import input_files, note_replaced, output_folder
from lfjc_opt.cli.rig_options import add_params_option, model_from_args, params_from_args
from lfjc_opt.cli.tables import print_result
from lfjc_opt.cli.values import parse_list, parse_map, positive
from lfjc_opt.errors import OptionError, ParameterError
from lfjc_opt.io.files import check_output
from lfjc_opt.io.log import warn_input_kind
from lfjc_opt.io.readers import LOG_SUFFIXES, read_command, write_log
from lfjc_opt.simulation.experiments import EXPERIMENTS, signal_settings, synthesize
from lfjc_opt.simulation.plant import Sensor, simulate

#: ``simulate`` options that set a driven input's generator: option name -> (kinds, setting, help).
_SIGNAL_OPTIONS = {
    "f0": (("chirp",), "f0", "chirp: start frequency (Hz)"),
    "f1": (("chirp",), "f1", "chirp: end frequency (Hz)"),
    "hold": (("prbs",), "hold", "PRBS: shortest time between switches (s)"),
    "frequency": (("square", "sine"), "frequency", "square wave or sine: frequency (Hz)"),
    "t0": (("step",), "t0", "step: time of the step (s)"),
}
#: Where ``simulate --frequencies`` puts each run's frequency in an ``--out`` pattern.
FREQUENCY_FIELD = "{frequency}"
#: Name of each run of a sweep written into an ``--out`` folder.
SWEEP_NAME = "sine_{frequency}Hz.csv"
#: The units of the figures ``simulate --json`` gives of each file it wrote.
_WRITTEN_UNITS = {"rate": "Hz", "frequency": "Hz"}


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``model`` and ``simulate`` to the CLI's subparsers `sub`."""
    p = sub.add_parser("model", help="the linear model report (handout Assignment 2) with the --params model's "
                                     "input, or its Bode diagram, step response, poles and zeros, damping")
    add_params_option(p)
    add_analysis_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_model)

    p = sub.add_parser("simulate", help="write a synthetic lab log (CSV or .mat): a generated experiment, "
                                        "or the --params model driven by the command of --input FILE (lsim)")
    add_params_option(p)
    p.add_argument("--input", metavar="FILE", dest="command_file", default=None,
                   help="drive the model with this file's command (CSV or .mat: its t and vm columns, named "
                   "with --columns, e.g. vm=u): MATLAB's lsim. The model may take a force (the lab preset); "
                   "--kind, --duration, --rate, --amplitude and the signal options are then not used")
    p.add_argument("--columns", metavar="MAP", default=None,
                   help="with --input: our names to the file's, e.g. vm=u (CSV headers or .mat variables)")
    p.add_argument("--units", metavar="MAP", default=None,
                   help="with --input: units of the file's columns when not SI, e.g. t=ms,vm=mV")
    p.add_argument("--kind", choices=EXPERIMENTS, default="free-oscillation", help="experiment")
    p.add_argument("--duration", type=positive_float, default=5.0, help="length (s)")
    p.add_argument("--rate", type=positive_float, default=1000.0, help="sample rate (Hz)")
    p.add_argument("--amplitude", type=finite_float, default=3.0, help="input amplitude of a driven run (V)")
    for option, (kinds, setting, text) in _SIGNAL_OPTIONS.items():
        defaults = ", ".join(f"{signal_settings(k)[setting]:g}" + (f" ({k})" if len(kinds) > 1 else "") for k in kinds)
        p.add_argument(f"--{option.replace('_', '-')}", type=positive_float, default=None,
                       help=f"{text}; default: {defaults}")
    p.add_argument("--frequencies", metavar="F1,F2,...", default=None,
                   help="sine: a sweep, one run per frequency (Hz), each with its own seed (--seed + its index); "
                   f"--out is then a folder (runs named {SWEEP_NAME}) or a file pattern with {FREQUENCY_FIELD}")
    p.add_argument("--noise", type=finite_float, default=2e-5, help="position noise std (m)")
    p.add_argument("--no-quantise", action="store_true", help="do not quantise to encoder counts")
    p.add_argument("--x2-0", type=finite_float, default=0.01, help="free oscillation: initial load-cart offset (m)")
    p.add_argument("--unclamped", action="store_true", help="free oscillation with the IP02 cart free")
    p.add_argument("--seed", type=int, default=0, help="seed of noise and PRBS")
    p.add_argument("--out", required=True, metavar="FILE", help="log file to write (.csv or .mat); with "
                   f"--frequencies a folder or a pattern such as sweep/run_{FREQUENCY_FIELD}Hz.mat")
    p.add_argument("--json", action="store_true", help="print one JSON object (each file written: path, samples, rate)")
    p.set_defaults(func=_simulate, out_suffixes=_out_suffixes)


def _model(args: argparse.Namespace) -> int:
    from lfjc_opt.analysis.report import format_model_report, model_report  # noqa: PLC0415  (not for --help)

    if wants_analyses(args):
        return print_analyses(args)
    model = model_from_args(args)
    report = model_report(model.params, model.input)
    print_result(report, args.json, lambda: format_model_report(report))
    return 0


def _out_suffixes(args: argparse.Namespace) -> tuple[str, ...] | str:
    """What ``--out`` is: a log file, or (a sweep) a folder or pattern that `_sweep_paths` checks."""
    return "folder" if args.frequencies is not None else LOG_SUFFIXES


def _signal_options(args: argparse.Namespace) -> dict[str, float]:
    """The generator settings given on the command line, checked to belong to ``--kind``."""
    options: dict[str, float] = {}
    for option, (kinds, setting, _) in _SIGNAL_OPTIONS.items():
        value = getattr(args, option)
        if value is None:
            continue
        if args.kind not in kinds:
            raise ParameterError(f"--{option} sets the {' or '.join(kinds)} input, but --kind is {args.kind}")
        options[setting] = value
    return options


def _sweep_paths(args: argparse.Namespace, frequencies: list[float]) -> list[str]:
    """One output path per frequency: ``--out`` as a pattern with {frequency}, or a folder (made
    when absent) holding :data:`SWEEP_NAME` files; each checked as an output."""
    if FREQUENCY_FIELD in args.out:
        pattern = args.out
    else:
        pattern = str(output_folder(args.out) / SWEEP_NAME)
    paths = [pattern.replace(FREQUENCY_FIELD, f"{f:g}") for f in frequencies]
    if len(set(paths)) != len(paths):
        raise OptionError(f"--frequencies {args.frequencies}: two frequencies give the same file name")
    for path in paths:
        check_output(path, inputs=input_files(args), suffixes=LOG_SUFFIXES, what="--out")
    return paths


def _simulate_input(args: argparse.Namespace) -> int:
    """``simulate --input FILE``: the model driven by the file's command from rest, read by the
    encoders (``--noise``, ``--no-quantise``, ``--seed``)."""
    if args.frequencies is not None or any(getattr(args, option) is not None for option in _SIGNAL_OPTIONS):
        raise OptionError("--input takes the command from its file: leave out --frequencies and the signal options")
    model = model_from_args(args)
    columns = parse_map(args.columns, "--columns", example="vm=u", allow_empty=True)
    units = parse_map(args.units, "--units", example="t=ms", allow_empty=True)
    t, u, stated = read_command(args.command_file, columns=columns, units=units)
    warn_input_kind(stated, model.input, model.name or "handout", f"--input {args.command_file}")
    exact = simulate(model, u, t, name=os.path.splitext(os.path.basename(args.out))[0])
    log = Sensor(noise_std=args.noise, resolution=0.0 if args.no_quantise else None).read(
        exact, model.params, np.random.default_rng(args.seed))
    write_log(log, args.out)
    written = {"path": args.out, "input": args.command_file, "model": model.name or None, "samples": log.n,
               "rate": 1.0 / log.Ts}
    print_result({"written": [written], "units": _WRITTEN_UNITS}, args.json,
                 f"wrote {args.out}: {model.name or 'the model'} driven by the command of {args.command_file}, "
                 f"{log.n} samples at {1.0 / log.Ts:.6g} Hz")
    return 0


def _simulate(args: argparse.Namespace) -> int:
    if args.command_file is not None:
        return _simulate_input(args)
    params = params_from_args(args)
    options = _signal_options(args)
    if args.frequencies is None:
        runs = [(args.out, args.seed, options)]
    else:
        if args.kind != "sine" or args.frequency is not None:
            raise OptionError("--frequencies makes a sweep of sine runs: use it with --kind sine and without --frequency")
        frequencies = parse_list(args.frequencies, "--frequencies", positive, example="0.5,1,2,5,10")
        paths = _sweep_paths(args, frequencies)
        runs = [(path, args.seed + k, {**options, "frequency": f}) for k, (path, f) in enumerate(zip(paths, frequencies))]
    existing = {path: os.stat(path) for path, _, _ in runs if args.frequencies is not None and os.path.exists(path)}
    written, lines = [], []
    for path, seed, settings in runs:
        log = synthesize(args.kind, params, duration=args.duration, rate=args.rate,
                         amplitude=args.amplitude, noise=args.noise, quantise=not args.no_quantise,
                         seed=seed, x2_0=args.x2_0, clamp_cart=False if args.unclamped else None,
                         signal_options=settings)
        write_log(log, path)
        frequency = signal_settings("sine", settings)["frequency"] if args.kind == "sine" else None
        what = args.kind + ("" if frequency is None else f", {frequency:g} Hz")
        written.append({"path": path, "kind": args.kind, "frequency": frequency, "seed": seed, "samples": log.n,
                        "rate": 1.0 / log.Ts})
        lines.append(f"wrote {path}: {what}, {log.n} samples at {1.0 / log.Ts:.0f} Hz")
        progress(f"  {log.description.splitlines()[0]}")
    print_result({"written": written, "units": _WRITTEN_UNITS}, args.json, "\n".join(lines))
    note_replaced({path: (stat.st_dev, stat.st_ino) for path, stat in existing.items()})
    return 0
