"""``lfjc-opt mpc``: a closed-loop step of the MPC on the simulated rig, optionally vs the LQR."""

from __future__ import annotations

import argparse

import numpy as np

from lfjc_opt.cli.util import finite_float, positive_float, print_json, save_figure
from mpc.cli.options import add_controller_options, controller_from_args, rig_from_args
from mpc.control.baseline import LQRController
from mpc.control.controller import DEFAULT_SOLVER
from mpc.errors import MPCError
from mpc.simulation.closed_loop import simulate_closed_loop
from mpc.solvers.registry import available_solvers

__all__ = ["register"]

#: Most samples a run may have (duration / Ts), checked before anything is allocated.
MAX_SAMPLES = 1_000_000


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``mpc`` to the CLI's subcommands `sub`."""
    p = sub.add_parser("mpc", help="closed-loop step response of the MPC (optionally vs clipped LQR)")
    add_controller_options(p)
    p.add_argument("--solver", default=DEFAULT_SOLVER, choices=available_solvers(), help="QP solver")
    p.add_argument("--deadline", type=positive_float, default=None,
                   help="time budget of one controller step (s); default: Ts / 2")
    p.add_argument("--step", type=finite_float, default=0.1, help="load-cart target step (m)")
    p.add_argument("--duration", type=positive_float, default=3.0, help="length of the run (s)")
    p.add_argument("--compare-lqr", action="store_true", help="also run the clipped LQR, same weights")
    p.add_argument("--plot", metavar="FILE", help="write the figure (PNG, PDF, …)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_mpc)


def _mpc(args: argparse.Namespace) -> int:
    if args.duration / args.Ts > MAX_SAMPLES:
        raise MPCError(f"--duration {args.duration:g} s at --ts {args.Ts:g} s is {args.duration / args.Ts:.3g} "
                       f"samples; at most {MAX_SAMPLES} per run")
    model = rig_from_args(args)
    controller = controller_from_args(args, model, solver=args.solver, deadline=args.deadline)
    controllers = [("MPC", controller)]
    if args.compare_lqr:
        controllers.append(("LQR (clipped)", LQRController(model, Ts=args.Ts, Q=controller.Q, R=args.r)))
    runs = [(name, simulate_closed_loop(c, model, np.zeros(4), args.step, args.duration))
            for name, c in controllers]
    report = {name: run.metrics.as_dict() for name, run in runs}
    stats = controller.stats
    report["MPC"] |= {"solver": controller.solver, "deadline": controller.deadline,
                      "fallbacks": stats.fallbacks, "deadline_misses": stats.deadline_misses,
                      "backend_errors": stats.backend_errors}
    if args.json:
        print_json(report)
    else:
        for name, figures in report.items():
            print(f"{name}: " + ", ".join(_fmt(k, v) for k, v in figures.items()))
    if args.plot:
        from mpc.simulation.plotting import plot_closed_loop  # noqa: PLC0415  (imports matplotlib)

        save_figure(plot_closed_loop(runs), args.plot)
    return 0


_UNITS = {"overshoot": "%", "settling_time": "s", "iae": "m·s", "peak_deflection": "m",
          "peak_voltage": "V", "fraction_saturated": "", "step_time_p50": "s",
          "step_time_p99": "s", "step_time_max": "s", "deadline": "s"}


def _fmt(key: str, value: object) -> str:
    if isinstance(value, float):
        return f"{key} = {value:.4g} {_UNITS.get(key, '')}".rstrip()
    return f"{key} = {value}"
