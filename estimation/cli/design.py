"""The ``design`` subcommand: an optimal input for identifying the rig, as a CSV to play back."""

from __future__ import annotations

import argparse

from estimation.experiment_design.excitation import STANDARD_INPUTS, scaled_input
from estimation.experiment_design.fisher import CRITERIA, Information, information
from estimation.experiment_design.optimal import PARAMETRISATIONS, design
from estimation.experiment_design.result import Design, box_rigs
from lfjc_opt.cli.util import (
    add_params_option,
    finite_float,
    params_from_args,
    positive_float,
    print_json,
    progress,
    save_figure,
)
from lfjc_opt.cli.values import parse_list
from lfjc_opt.model.eom import PARAMETER_UNITS

__all__ = ["register"]

#: The standard inputs `--compare` prints, with their generators' settings.
COMPARED = {"prbs": {"hold": 0.05}, "chirp": {"f0": 0.2, "f1": 10.0}, "square": {"frequency": 2.0}}


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``design`` to the CLI's subparsers `sub`."""
    p = sub.add_parser("design", help="optimal input for identifying the rig's parameters within its limits")
    add_params_option(p)
    p.add_argument("--duration", type=positive_float, default=10.0, help="length of the run (s)")
    p.add_argument("--Ts", type=positive_float, default=1e-3, help="sample time of the lab software (s)")
    p.add_argument("--free", default="Ks,Beq1,Beq2", help="comma-separated parameters to identify")
    p.add_argument("--vmax", type=positive_float, default=None, help="voltage limit (V); default: the rig's v_max")
    p.add_argument("--x-max", type=positive_float, default=None,
                   help="track limit from centre (m); default: the rig's safety limit x_safe")
    p.add_argument("--margin", type=finite_float, default=0.02, help="kept clear of --x-max (m)")
    p.add_argument("--deflection-max", type=positive_float, default=None, help="spring-deflection limit (m)")
    p.add_argument("--hold", type=positive_float, default=0.02, help="length of each constant piece of the input (s)")
    p.add_argument("--criterion", choices=CRITERIA, default="D", help="D-, A- or E-optimal")
    p.add_argument("--parametrisation", choices=PARAMETRISATIONS, default="holds",
                   help="piecewise constant holds or a multisine")
    p.add_argument("--robust", type=positive_float, default=None, metavar="SPREAD",
                   help="average the criterion over the corners of a box ±SPREAD (a fraction) around the rig")
    p.add_argument("--compare", action="store_true",
                   help="also print the predicted precision of PRBS, chirp and square inputs under the same limits")
    p.add_argument("--out", metavar="INPUT.csv", help="write the input (t,vm) as a CSV to play back")
    p.add_argument("--plot", metavar="FILE", help="save a figure of the input, positions and deflection")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_design, out_suffixes=(".csv",))


def _comparison(result: Design) -> dict[str, Information]:
    duration = float(result.t[-1] - result.t[0])
    out = {}
    for kind in STANDARD_INPUTS:
        vm, _ = scaled_input(kind, result.params, result.limits, duration, result.log.Ts, **COMPARED[kind])
        out[kind] = information(vm, result.params, result.information.free, Ts=result.log.Ts)
    return out


def _design(args: argparse.Namespace) -> int:
    params = params_from_args(args)
    free = parse_list(args.free, "--free", example="Ks,Beq1,Beq2")
    rigs = box_rigs(params, free, args.robust) if args.robust is not None else None
    progress(f"designing a {args.duration:g} s {args.criterion}-optimal input for {', '.join(free)} …")
    result = design(params, free, args.duration, args.Ts, hold=args.hold, criterion=args.criterion,
                    parametrisation=args.parametrisation, v_max=args.vmax, x_max=args.x_max, margin=args.margin,
                    deflection_max=args.deflection_max, rigs=rigs)
    compared = _comparison(result) if args.compare else {}
    if args.out:
        result.to_csv(args.out)
        progress(f"wrote {args.out}")
    if args.plot:
        save_figure(result.plot(), args.plot)
    if args.json:
        data = result.to_dict()
        if compared:
            data["compared"] = {k: v.to_dict() for k, v in compared.items()}
        print_json(data)
        return 0
    print(f"{result.status} after {result.iterations} IPOPT iterations in {result.seconds:.1f} s; "
          f"peak |Vm| {max(abs(result.vm)):.2f} V, D value det(F)^(1/p) = {result.information.d_value:.4g}")
    for name, sd in result.stderr.items():
        print(f"  {name}: predicted std {sd:.3g} {PARAMETER_UNITS[name]} ({100 * result.relative_stderr[name]:.3g} %)")
    env = result.envelope
    print(f"  envelope: xc {1e3 * env['xc'][0]:.1f} … {1e3 * env['xc'][1]:.1f} mm, x2 {1e3 * env['x2'][0]:.1f} … "
          f"{1e3 * env['x2'][1]:.1f} mm, deflection {1e3 * env['deflection'][0]:.1f} … {1e3 * env['deflection'][1]:.1f} mm "
          f"(limit ±{1e3 * result.limits.position:.0f} mm)")
    for kind, info in compared.items():
        print(f"  {kind:6s} (largest amplitude within the limits): D value {info.d_value:.4g} "
              f"({result.information.d_value / info.d_value:.1f}x lower), worst relative std "
              f"{100 * info.worst_relative_stderr:.3g} % ({info.worst_relative_stderr / result.information.worst_relative_stderr:.1f}x)")
    return 0
