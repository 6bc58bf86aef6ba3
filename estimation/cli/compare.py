"""``lfjc-opt compare``: rig files against one log (MATLAB's ``compare``): the fit % of each
model per output, and the overlay figure."""

from __future__ import annotations

import argparse

from estimation.fitting.options import WINDOW_SPACING
from lfjc_opt.cli.argtypes import positive_float, time_interval
from lfjc_opt.cli.log_options import add_log_options, read_logs
from lfjc_opt.cli.outputs import print_json, save_figure
from lfjc_opt.cli.rig_options import PARAMS_HELP, models_from_args
from lfjc_opt.model.eom import INPUT_KINDS


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``compare`` to the CLI's subparsers `sub`."""
    p = sub.add_parser("compare", help="models against a log: fit %% per model and output, and an overlay figure")
    p.add_argument("log", metavar="LOG", help="log, CSV or .mat (t, vm and any of xc, x2, dxc, dx2)")
    add_log_options(p)
    p.add_argument("--params", metavar="FILE", action="append", default=None,
                   help=f"a model to compare ({PARAMS_HELP}); repeat for several; default: the handout's rig")
    p.add_argument("--horizon", type=positive_float, default=None, metavar="S",
                   help="compare the S-ahead predictions from the measured state (the --cv metric); "
                   "default: free-run simulations from a fitted initial state")
    p.add_argument("--spacing", type=time_interval, default=WINDOW_SPACING, metavar="S",
                   help="time between prediction windows (s)")
    p.add_argument("--input", choices=INPUT_KINDS, default=None,
                   help="input kind of the models that state none (the handout's rig, a plain rig file): the "
                   "motor voltage, or the cart force (a lab model in volt units); default: voltage. A model "
                   "file or preset that states its kind keeps it")
    p.add_argument("--input-limit", type=positive_float, default=None,
                   help="a force command saturates at ± this before it acts (the fit's --input-limit)")
    p.add_argument("--clamped", action="store_true", help="the IP02 cart was held (a clamped free oscillation)")
    p.add_argument("--plot", metavar="FILE", help="save the overlay figure")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_compare)


def _compare(args: argparse.Namespace) -> int:
    from estimation.selection.comparison import compare_models  # noqa: PLC0415  (the command's work, not its --help)

    (log,) = read_logs([args.log], args)
    result = compare_models(log, models_from_args(args), horizon=args.horizon, spacing=args.spacing,
                            clamped=args.clamped, input_limit=args.input_limit)
    if args.json:
        print_json(result.to_dict())
    else:
        print(f"{args.log}: {log.n} samples at {1.0 / log.Ts:.6g} Hz; {result.measure}")
        print(result.table())
    if args.plot:
        save_figure(result.plot(), args.plot)
    return 0
