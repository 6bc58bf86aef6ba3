"""``lfjc-opt mpc``: a closed-loop step of the MPC on the simulated rig, optionally vs the LQR."""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from lfjc_opt.cli.util import (
    add_params_option,
    bounded_int,
    finite_float,
    params_from_args,
    positive_float,
    print_json,
    save_figure,
)
from lfjc_opt.cli.values import number, parse_list
from mpc.control.baseline import LQRController
from mpc.control.controller import DEFAULT_SOLVER, MAX_HORIZON, MPC
from mpc.control.weights import DEFAULT_Q, DEFAULT_R
from mpc.errors import MPCError
from mpc.simulation.closed_loop import simulate_closed_loop
from mpc.solvers.registry import available_solvers

__all__ = ["register"]

#: Most samples a run may have (duration / Ts), checked before anything is allocated.
MAX_SAMPLES = 1_000_000


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``mpc`` to the CLI's subcommands `sub`."""
    p = sub.add_parser("mpc", help="closed-loop step response of the MPC (optionally vs clipped LQR)")
    add_params_option(p)
    p.add_argument("--vmax", type=positive_float, default=None,
                   help="voltage limit of the rig and the controller (V); default: the rig's v_max")
    p.add_argument("--N", type=bounded_int(1, MAX_HORIZON), default=50, help="horizon (samples)")
    p.add_argument("--ts", "--Ts", dest="Ts", type=positive_float, default=0.01, help="sample time (s)")
    p.add_argument("--q", default=",".join(f"{v:g}" for v in DEFAULT_Q), metavar="QXC,QX2,QDXC,QDX2",
                   help="diagonal of the state weight Q over xc, x2, dxc, dx2 (1/m², s²/m²)")
    p.add_argument("--r", type=positive_float, default=DEFAULT_R, help="voltage weight R (1/V²)")
    p.add_argument("--du-max", type=positive_float, default=None, help="input-rate limit (V per sample); default: none")
    p.add_argument("--x-max", type=positive_float, default=None, help="soft limit on both cart positions (m); default: none")
    p.add_argument("--deflection-max", type=positive_float, default=None,
                   help="soft limit on the spring deflection xc - x2 (m); default: none")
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
    params = params_from_args(args)
    if args.vmax is not None:
        params = dataclasses.replace(params, v_max=args.vmax)
    q = parse_list(args.q, "--q", number, count=4, example="10,200,0.5,0.5", unique=False)
    controller = MPC(params, Ts=args.Ts, N=args.N, Q=q, R=args.r, du_max=args.du_max, x_max=args.x_max,
                     deflection_max=args.deflection_max, solver=args.solver, deadline=args.deadline)
    controllers = [("MPC", controller)]
    if args.compare_lqr:
        controllers.append(("LQR (clipped)", LQRController(params, Ts=args.Ts, Q=q, R=args.r)))
    runs = [(name, simulate_closed_loop(c, params, np.zeros(4), args.step, args.duration))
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
