"""The options that define an MPC on the command line, shared by the commands that build one
(``mpc``, ``export``): the rig, horizon, sample time, weights and limits."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any, Callable

from lfjc_opt.cli.util import add_params_option, bounded_int, params_from_args, positive_float
from lfjc_opt.cli.values import number, parse_list
from lfjc_opt.rig.parameters import Parameters
from mpc.control.controller import MAX_HORIZON, MPC
from mpc.control.weights import DEFAULT_Q, DEFAULT_R

__all__ = ["add_controller_options", "rig_from_args", "controller_from_args"]


def add_controller_options(p: argparse.ArgumentParser) -> None:
    """Add ``--params``, ``--vmax``, ``--N``, ``--ts``, ``--q``, ``--r``, ``--du-max``,
    ``--x-max`` and ``--deflection-max`` to `p`."""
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


def rig_from_args(args: argparse.Namespace) -> Parameters:
    """The rig of ``--params``, with ``--vmax`` as its voltage limit when given."""
    params = params_from_args(args)
    return params if args.vmax is None else dataclasses.replace(params, v_max=args.vmax)


def controller_from_args(args: argparse.Namespace, params: Parameters, kind: Callable[..., Any] = MPC,
                         **options: Any) -> Any:
    """The controller `kind` (:class:`mpc.MPC`, or :class:`mpc.NMPC`, which takes the same
    options) of the options of :func:`add_controller_options` on the rig `params`, with the
    further keyword arguments `options` (solver, deadline, iterations, ...)."""
    q = parse_list(args.q, "--q", number, count=4, example="10,200,0.5,0.5", unique=False)
    return kind(params, Ts=args.Ts, N=args.N, Q=q, R=args.r, du_max=args.du_max, x_max=args.x_max,
                deflection_max=args.deflection_max, **options)
