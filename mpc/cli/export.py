"""``lfjc-opt export``: the MPC (and its Kalman filter), or with ``--nonlinear`` the NMPC (and
its MHE), as a C99 library for a real-time target."""

from __future__ import annotations

import argparse
import math
from typing import Any

from lfjc_opt.cli.argtypes import bounded_int
from lfjc_opt.cli.messages import progress
from lfjc_opt.cli.tables import print_result
from mpc.cli.options import add_controller_options, controller_from_args, rig_from_args
from mpc.errors import ExportError
from mpc.export.options import ROWS

#: The --estimator choices: none, a Kalman filter, one with an input-disturbance state.
ESTIMATORS = ("none", "kf", "kf+d")


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``export`` to the CLI's subcommands `sub`."""
    p = sub.add_parser("export", help="the MPC as a C99 library (DAQP inside) for QUARC/Simulink or a microcontroller")
    add_controller_options(p)
    p.add_argument("--estimator", choices=ESTIMATORS, default="kf",
                   help="the estimator inside the C step: none (the caller gives the state), a steady-state "
                        "Kalman filter on the two positions, or one with an input-disturbance state")
    p.add_argument("--iter-limit", type=bounded_int(1, 1_000_000), default=None,
                   help="DAQP's iteration cap per solve, the C step's only fallback trigger (it has no clock); "
                        "default: DAQP's own")
    p.add_argument("--nonlinear", action="store_true",
                   help="the nonlinear MPC (real-time iteration on the rig's friction model) and, unless "
                        "--estimator none, its moving-horizon estimator (--mhe-window samples)")
    p.add_argument("--mhe-window", type=bounded_int(1, 200), default=50,
                   help="with --nonlinear: the MHE's window (transitions); default: 50")
    p.add_argument("--name", default="lfjc_mpc", help="prefix of the C symbols and files")
    p.add_argument("--rows", choices=ROWS, default="const",
                   help="the solver's general rows (rate and soft limits) and DAQP's scaled form of them as "
                        "constant data (const: no RAM) or built at init from the rows' segments (init: less code "
                        "+ data, as much more RAM)")
    p.add_argument("--build", action="store_true",
                   help="also build the static library with the system compiler and print its code size")
    p.add_argument("--out", metavar="DIR", required=True,
                   help="folder to write the library into: a new or empty one, or a previous export (replaced "
                        "as a whole); a folder holding other files is refused, nothing in it touched")
    p.add_argument("--json", action="store_true", help="print one JSON object (the files, the summary, the sizes in bytes)")
    p.set_defaults(func=_export, out_suffixes="folder")


def _export(args: argparse.Namespace) -> int:
    # The command's work, not its --help (the export's sources module loads urllib, ssl, tarfile).
    from mpc.estimators.kalman import KalmanFilter  # noqa: PLC0415
    from mpc.export.generate import export_c  # noqa: PLC0415

    model = rig_from_args(args)
    if args.nonlinear:
        return _export_nonlinear(args, model)
    options = {} if args.iter_limit is None else {"solver_options": {"iter_limit": args.iter_limit}}
    controller = controller_from_args(args, model, solver="daqp", deadline=math.inf, **options)
    estimator = None if args.estimator == "none" else KalmanFilter(model, args.Ts, disturbance=args.estimator == "kf+d")
    files = export_c(controller, args.out, estimator=estimator, name=args.name, rows=args.rows)
    progress(f"replaced the previous export in {args.out}" if files.replaced else f"wrote {args.out}")
    shown = (files.c, files.h, files.makefile, files.readme, files.main_loop, files.bench, files.bench_input,
             files.sfunction)
    return _report(args, files, files.summary, shown, f"{args.name}_t", [f"{args.name}.o"], args.name + ".o",
                   {"replaced": files.replaced})


def _report(args: argparse.Namespace, files: Any, summary: str, shown: tuple[Any, ...], struct: str, own: list[str],
            what: str, extra: dict[str, Any] | None = None, heap: bool = False) -> int:
    """Print what an export wrote (`files`, those `shown`, its `summary`), the RAM of one
    `struct` and, with ``--build``, the code + data size of the objects `own` (named `what`)
    and DAQP's; with `heap` (an export whose init allocates DAQP's workspace) that RAM too,
    measured by its main loop with ``--build``; `extra` goes into the JSON after the summary.
    Returns 0."""
    from mpc.export.binding import build, object_sizes  # noqa: PLC0415

    result: dict[str, Any] = {"folder": str(args.out), "summary": summary, **(extra or {}),
                              "files": [p.name for p in shown] + [f"{files.daqp.name}/"]}
    lines = [f"exported: {summary}", f"files: {', '.join(p.name for p in shown)}, {files.daqp.name}/ (DAQP's sources)",
             _ram_line(result, args.out, args.name, struct, files.ram_estimate)
             + (", and DAQP's workspace that its init allocates (--build measures it)" if heap and not args.build else "")]
    if args.build:
        build(args.out, "all")
        lines.append(_code_size(result, object_sizes(args.out), own, what))
        if heap:
            lines.append(_heap_line(result, args.out))
    else:
        lines.append(f"build: make -C {args.out} (--build: also the code + data size from `size`)")
    print_result(result, args.json, "\n".join(lines))
    return 0


def _ram_line(result: dict[str, Any], folder: str, name: str, struct: str, estimate: int) -> str:
    """The RAM line: sizeof(`struct`) as this machine's compiler lays it out (the header
    ``<name>.h`` in `folder`), else the export's `estimate` (bytes), the figure put into `result`."""
    from mpc.export.binding import compiler, struct_size  # noqa: PLC0415

    ram, note = estimate, "no C compiler here to measure it"
    if compiler() is not None:
        try:
            ram, note = struct_size(folder, name, struct), ""
        except ExportError as exc:
            note = str(exc)
    result["ram_bytes"], result["ram_measured"] = ram, not note
    return (f"RAM: sizeof({struct}) = {ram / 1024:.1f} kB (this machine's compiler)" if not note
            else f"RAM: about {ram / 1024:.1f} kB for one {struct} ({note})")


def _heap_line(result: dict[str, Any], folder: str) -> str:
    """The RAM the init allocates (DAQP's workspace), as the export's main loop measures it,
    beside the struct's; the figure (bytes, None where not measurable) put into `result`."""
    from mpc.export.binding import init_heap_bytes  # noqa: PLC0415

    result["heap_bytes"] = heap = init_heap_bytes(folder)
    if heap is None:
        return "RAM allocated at init (DAQP's workspace): not measurable here (`./main_loop` counts it with glibc 2.33)"
    return (f"RAM allocated at init (DAQP's workspace): {heap / 1024:.1f} kB, measured by ./main_loop; "
            f"{(result['ram_bytes'] + heap) / 1024:.1f} kB with the struct")


def _code_size(result: dict[str, Any], sizes: dict[str, int], own: list[str], what: str) -> str:
    """The code + data line of ``--build`` (flash: the constants are there, not in the RAM
    line's struct), its figures (bytes) put into `result`: the objects `own` (the controller's,
    named `what` in the line) and the rest of `sizes` (DAQP's)."""
    mine = sum(sizes.pop(name) for name in own)
    daqp = sum(sizes.values())
    result |= {"code_data_bytes": mine + daqp, "controller_bytes": mine, "daqp_bytes": daqp}
    return (f"code + data: {(mine + daqp) / 1024:.1f} kB, flash: the code and every constant ({what} "
            f"{mine / 1024:.1f} kB, DAQP {daqp / 1024:.1f} kB)")


def _export_nonlinear(args: argparse.Namespace, model: Any) -> int:
    """``--nonlinear``: the NMPC (and its MHE) exported, built with --build."""
    from mpc.estimators.mhe import MHE  # noqa: PLC0415
    from mpc.export.generate import export_c  # noqa: PLC0415
    from mpc.nonlinear.rti import NMPC  # noqa: PLC0415

    if args.estimator == "kf+d":
        raise ExportError("--nonlinear takes --estimator none or kf (the MHE in its place)")
    controller = controller_from_args(args, model, NMPC, deadline=math.inf, iter_limit=args.iter_limit)
    estimator = None if args.estimator == "none" else MHE(model, args.Ts, args.mhe_window)
    files = export_c(controller, args.out, estimator=estimator, name=args.name)
    progress(f"wrote {args.out}")
    summary = files.summary + ("" if estimator is None else f", MHE M={args.mhe_window}")
    shown = (files.c, files.h, files.model_c, files.makefile, files.readme, files.main_loop, files.bench,
             files.bench_input, files.sfunction)
    return _report(args, files, summary, shown, f"{args.name}_loop_t" if estimator is not None else f"{args.name}_t",
                   [f"{args.name}.o", f"{args.name}_model.o"], "controller and generated model", heap=True)
