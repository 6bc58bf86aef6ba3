"""The ``design`` subcommand: an optimal input for identifying the rig, as a CSV to play back."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from estimation.experiment_design.options import CRITERIA, PARAMETRISATIONS, STANDARD_VARIANTS
from lfjc_opt.cli.argtypes import finite_float, positive_float
from lfjc_opt.cli.messages import progress, warn
from lfjc_opt.cli.outputs import print_json, save_figure
from lfjc_opt.cli.rig_options import add_params_option, params_from_args
from lfjc_opt.cli.tables import format_table
from lfjc_opt.cli.values import parse_list
from lfjc_opt.model.eom import PARAMETER_UNITS

if TYPE_CHECKING:
    from estimation.experiment_design.fisher import Information
    from estimation.experiment_design.result import Design

#: A design that takes a cart beyond this fraction of its position limit gets a warning.
NEAR_LIMIT = 0.95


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
    p.add_argument("--margin", type=finite_float, default=0.02,
                   help="kept clear of --x-max (m): the carts stay within x_max - margin")
    p.add_argument("--deflection-max", type=positive_float, default=None, help="spring-deflection limit (m)")
    p.add_argument("--hold", type=positive_float, default=0.02, help="length of each constant piece of the input (s)")
    p.add_argument("--criterion", choices=CRITERIA, default="D", help="D-, A- or E-optimal")
    p.add_argument("--parametrisation", choices=PARAMETRISATIONS, default="holds",
                   help="piecewise constant holds or a multisine")
    p.add_argument("--robust", type=positive_float, default=None, metavar="SPREAD",
                   help="average the criterion over the corners of a box ±SPREAD (a fraction) around the rig")
    p.add_argument("--compare", action="store_true",
                   help=f"also print the predicted precision of {len(STANDARD_VARIANTS)} standard inputs (PRBS, "
                   "chirps, square waves) scaled to the same limits, and the design against the best of them")
    p.add_argument("--out", metavar="INPUT.csv", help="write the input (t,vm) as a CSV to play back")
    p.add_argument("--plot", metavar="FILE", help="save a figure of the input, positions and deflection")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_design, out_suffixes=(".csv",))


def _comparison(result: Design) -> dict[str, tuple[float, Information]]:
    """Per standard input (:data:`STANDARD_VARIANTS`): its amplitude (V) within the design's
    limits and its information on the design's grid."""
    # The command's work, not its --help.
    from estimation.experiment_design.excitation import scaled_input  # noqa: PLC0415
    from estimation.experiment_design.fisher import information  # noqa: PLC0415

    duration = float(result.t[-1] - result.t[0])
    out = {}
    for label, (kind, options) in STANDARD_VARIANTS.items():
        vm, amplitude = scaled_input(kind, result.params, result.limits, duration, result.log.Ts, **options)
        out[label] = (amplitude, information(vm, result.params, result.information.free, Ts=result.log.Ts))
    return out


def _against_best(result: Design, compared: dict[str, tuple[float, Information]]) -> dict[str, Any]:
    """The design against the best standard input by each measure: the D value's ratio to the
    largest one, and the worst relative std's ratio (lower by) to the smallest one."""
    best_d = max(compared, key=lambda k: compared[k][1].d_value)
    best_worst = min(compared, key=lambda k: compared[k][1].worst_relative_stderr)
    design_info = result.information
    return {"d_ratio": design_info.d_value / compared[best_d][1].d_value, "d_best": best_d,
            "worst_ratio": compared[best_worst][1].worst_relative_stderr / design_info.worst_relative_stderr,
            "worst_best": best_worst}


def _warn_near_limit(result: Design, margin: float) -> None:
    """Warn when the design takes a cart next to its position limit (its safety limit less the margin)."""
    limits, env = result.limits, result.envelope
    reach = max(abs(v) for name in ("xc", "x2") for v in env[name])
    if limits.x_max is not None and reach >= NEAR_LIMIT * limits.position:
        warn(f"the design takes the carts to {reach:.3f} m, {limits.x_max - reach:.3f} m from the safety limit "
             f"±{limits.x_max:g} m (an optimal input uses all the room it is given, and a rig that differs from "
             f"its model goes further): keep a wider margin with --margin (now {margin:g} m) or a smaller --x-max")


def _design(args: argparse.Namespace) -> int:
    # The command's work, not its --help.
    from estimation.experiment_design.optimal import design  # noqa: PLC0415
    from estimation.experiment_design.result import box_rigs  # noqa: PLC0415

    params = params_from_args(args)
    free = parse_list(args.free, "--free", example="Ks,Beq1,Beq2")
    rigs = box_rigs(params, free, args.robust) if args.robust is not None else None
    progress(f"designing a {args.duration:g} s {args.criterion}-optimal input for {', '.join(free)} …")
    result = design(params, free, args.duration, args.Ts, hold=args.hold, criterion=args.criterion,
                    parametrisation=args.parametrisation, v_max=args.vmax, x_max=args.x_max, margin=args.margin,
                    deflection_max=args.deflection_max, rigs=rigs)
    _warn_near_limit(result, args.margin)
    compared = _comparison(result) if args.compare else {}
    if args.out:
        result.to_csv(args.out)
        progress(f"wrote {args.out}")
    if args.plot:
        save_figure(result.plot(compared={k: info for k, (_, info) in compared.items()} or None), args.plot)
    if args.json:
        data = result.to_dict()
        if compared:
            data["compared"] = {k: {"amplitude": a, **info.to_dict()} for k, (a, info) in compared.items()}
            data["against_best"] = _against_best(result, compared)
        print_json(data)
        return 0
    _print_text(result, compared)
    return 0


def _print_text(result: Design, compared: dict[str, tuple[float, Information]]) -> None:
    info = result.information
    print(f"{result.status} after {result.iterations} IPOPT iterations in {result.seconds:.1f} s; "
          f"peak |Vm| {max(abs(result.vm)):.2f} V, D value det(F)^(1/{len(info.free)}) = {info.d_value:.4g} "
          "(F: the information about the parameters relative to their nominal values)")
    print(format_table(["parameter", "predicted std", "unit", "relative (%)"],
                       [[name, sd, PARAMETER_UNITS[name], f"{100 * result.relative_stderr[name]:.2g}"]
                        for name, sd in result.stderr.items()], digits=3))
    env = result.envelope
    print("envelope: " + ", ".join(f"{name} {env[name][0]:.4f} … {env[name][1]:.4f} m" for name in ("xc", "x2", "deflection"))
          + f" (position limit ±{result.limits.position:g} m)")
    if not compared:
        return
    print(f"compared with {len(compared)} standard inputs, each at the largest amplitude within the same limits:")
    print(format_table(["input", "amplitude (V)", "D value", "design / input", "worst relative std (%)",
                        "input / design"],
                       [[label, f"{amplitude:.2f}", other.d_value, float(f"{info.d_value / other.d_value:.3g}"),
                         float(f"{100 * other.worst_relative_stderr:.2g}"),
                         float(f"{other.worst_relative_stderr / info.worst_relative_stderr:.3g}")]
                        for label, (amplitude, other) in compared.items()]))
    best = _against_best(result, compared)
    print(f"the design against the best of them: D value x{best['d_ratio']:.2g} ({best['d_best']}), "
          f"worst relative std x{best['worst_ratio']:.2g} smaller ({best['worst_best']})")
