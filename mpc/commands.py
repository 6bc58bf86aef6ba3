"""``lfjc-opt mpc``: a closed-loop step of the MPC on the simulated rig, optionally vs the LQR."""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from lfjc_opt.cliutil import add_params_option, params_from_args, print_json, save_figure

from mpc.closedloop import simulate_closed_loop
from mpc.controller import MPC
from mpc.lqr import LQRController

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``mpc`` to the CLI's subcommands `sub`."""
    p = sub.add_parser("mpc", help="closed-loop step response of the MPC (optionally vs clipped LQR)")
    add_params_option(p)
    p.add_argument("--vmax", type=float, default=None, help="voltage limit (V); default: the rig's v_max")
    p.add_argument("--N", type=int, default=50, help="horizon (samples)")
    p.add_argument("--Ts", type=float, default=0.01, help="sample time (s)")
    p.add_argument("--step", type=float, default=0.1, help="load-cart target step (m)")
    p.add_argument("--duration", type=float, default=3.0, help="length of the run (s)")
    p.add_argument("--solver", default="osqp", help="QP solver: osqp (default) or a qpsolvers name")
    p.add_argument("--compare-lqr", action="store_true", help="also run the clipped LQR, same weights")
    p.add_argument("--plot", metavar="FILE", help="write the figure (PNG, PDF, …)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_mpc)


def _mpc(args: argparse.Namespace) -> int:
    params = params_from_args(args)
    if args.vmax is not None:
        params = dataclasses.replace(params, v_max=args.vmax)
    controllers = [("MPC", MPC(params, Ts=args.Ts, N=args.N, solver=args.solver))]
    if args.compare_lqr:
        controllers.append(("LQR (clipped)", LQRController(params, Ts=args.Ts)))
    runs = [(name, simulate_closed_loop(c, params, np.zeros(4), args.step, args.duration))
            for name, c in controllers]
    report = {name: run.metrics.as_dict() for name, run in runs}
    report["MPC"]["fallbacks"] = controllers[0][1].stats.fallbacks
    if args.json:
        print_json(report)
    else:
        for name, figures in report.items():
            print(f"{name}: " + ", ".join(_fmt(k, v) for k, v in figures.items()))
    if args.plot:
        from mpc.plotting import plot_closed_loop  # noqa: PLC0415  (imports matplotlib)

        save_figure(plot_closed_loop(runs), args.plot)
    return 0


_UNITS = {"overshoot": "%", "settling_time": "s", "iae": "m·s", "peak_deflection": "m",
          "peak_voltage": "V", "fraction_saturated": "", "step_time_p50": "s",
          "step_time_p99": "s", "step_time_max": "s", "fallbacks": ""}


def _fmt(key: str, value: float) -> str:
    return f"{key} = {value:.4g} {_UNITS.get(key, '')}".rstrip()
