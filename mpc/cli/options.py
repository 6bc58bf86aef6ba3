"""The options that define an MPC on the command line, shared by the commands that build one
(``mpc``, ``export``; ``robustness`` shares the voltage limit and the target): the rig, horizon,
sample time, weights and limits, checked against the rig as the API checks them (a
questionable value warns, naming the option)."""

from __future__ import annotations

import argparse
import dataclasses
import math
import warnings
from typing import Any, Callable

from lfjc_opt.cli.argtypes import bounded_int, positive_float
from lfjc_opt.cli.rig_options import add_params_option, model_from_args, rig_from_source
from lfjc_opt.cli.values import number, parse_list
from lfjc_opt.errors import ParameterError, PlausibilityWarning
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.rig_model import RigModel
from mpc.control.options import MAX_HORIZON
from mpc.control.weights import DEFAULT_Q, DEFAULT_R


def add_controller_options(p: argparse.ArgumentParser) -> None:
    """Add ``--params``, ``--vmax``, ``--N``, ``--ts``, ``--q``, ``--r``, ``--du-max``,
    ``--x-max`` and ``--deflection-max`` to `p`."""
    add_params_option(p)
    p.add_argument("--vmax", type=positive_float, default=None,
                   help="input limit of the rig and the controller (V): the motor voltage's, or a force model's "
                   "command; default: the model's (the rig's v_max, a fitted force model's input limit)")
    p.add_argument("--N", type=bounded_int(1, MAX_HORIZON), default=50, help="horizon (samples)")
    p.add_argument("--ts", "--Ts", dest="Ts", type=positive_float, default=0.01, help="sample time (s)")
    p.add_argument("--q", default=",".join(f"{v:g}" for v in DEFAULT_Q), metavar="QXC,QX2,QDXC,QDX2",
                   help="diagonal of the state weight Q over xc, x2, dxc, dx2 (1/m², s²/m²)")
    p.add_argument("--r", type=positive_float, default=DEFAULT_R, help="voltage weight R (1/V²)")
    p.add_argument("--du-max", type=positive_float, default=None, help="input-rate limit (V per sample); default: none")
    p.add_argument("--x-max", type=positive_float, default=None, help="soft limit on both cart positions (m); default: none")
    p.add_argument("--deflection-max", type=positive_float, default=None,
                   help="soft limit on the spring deflection xc - x2 (m); default: none")


def rig_from_args(args: argparse.Namespace) -> RigModel:
    """The rig model of ``--params`` (a rig file, a preset or a fitted model: with its input kind
    and limit), with ``--vmax`` as its input limit when given (the voltage's v_max,
    :func:`rig_with_vmax`, or a force input's limit)."""
    return model_with_vmax(model_from_args(args), args.vmax, f"--params {args.params}")


def plant_from_args(args: argparse.Namespace, model: RigModel) -> RigModel:
    """The true plant of ``--plant`` (a rig file or preset of the input kind of the controllers'
    `model`, with ``--vmax`` as its limit), or `model` itself when not given."""
    if not getattr(args, "plant", None):
        return model
    plant = rig_from_source(args.plant)
    if plant.input != model.input:
        raise ParameterError(f"--plant {args.plant} is {plant.description}, but the controllers' model is "
                             f"{model.description}: give a plant of the model's input kind")
    limit = args.vmax if args.vmax is not None or plant.input == "voltage" else model.input_limit
    return model_with_vmax(plant, limit, f"--plant {args.plant}")


def model_with_vmax(model: RigModel, vmax: float | None, what: str) -> RigModel:
    """`model` with the limit `vmax` (V; None keeps its own, through :func:`rig_with_vmax` for a
    voltage; a fitted force model without one takes the largest command it was fitted on,
    :attr:`lfjc_opt.rig.rig_model.RigModel.limit`); a force input needs one, and `what` (e.g. ``"--params FILE"``) names the model
    in the error when it has none."""
    if model.input == "voltage":
        return dataclasses.replace(model, params=rig_with_vmax(model.params, vmax))
    if vmax is None and model.input_limit is None:
        if math.isfinite(model.limit):  # a fit's: the largest command it was fitted on
            return model.with_limit(model.limit)
        raise ParameterError(f"{what}: {model.description}: its input has no limit (the fit saturated no "
                             "command); give the command's limit with --vmax (V)")
    return model.with_limit(vmax)


def rig_with_vmax(params: Parameters, vmax: float | None) -> Parameters:
    """`params` with the voltage limit ``--vmax`` `vmax` (V) as its ``v_max`` (unchanged when
    None). A limit above the rig's own ``v_max`` (its amplifier / DAC range, ±10 V on the
    handout's) warns: the simulated amplifier then delivers what the rig's would clip."""
    if vmax is None:
        return params
    if vmax > params.v_max:
        warnings.warn(f"--vmax {vmax:g} V is above the rig's v_max = {params.v_max:g} V (its amplifier / DAC "
                      f"range): the simulation lets the amplifier deliver ±{vmax:g} V where the rig's clips at "
                      f"±{params.v_max:g} V; set v_max in the rig's parameters (--params) if its amplifier really "
                      "allows more", PlausibilityWarning, stacklevel=2)
    return dataclasses.replace(params, v_max=vmax)


def check_step(step: float, params: Parameters) -> None:
    """Warn when the load-cart target ``--step`` `step` (m) lies beyond the safety limit
    ``x_safe`` of the rig `params` (the carts cannot get there without leaving the lab's safe
    range or the track)."""
    if abs(step) > params.x_safe:
        where = "beyond the track's end" if abs(step) > params.travel / 2 else "beyond the safety limit"
        warnings.warn(f"--step {step:g} m is {where}: the carts may move ±{params.x_safe:g} m from the centre "
                      f"(x_safe; the track ends at ±{params.travel / 2:g} m), so the run shows a cart driven "
                      "into the end stops, not a step response", PlausibilityWarning, stacklevel=2)


def controller_from_args(args: argparse.Namespace, model: RigModel, kind: Callable[..., Any] | None = None,
                         **options: Any) -> Any:
    """The controller `kind` (:class:`mpc.MPC` when None, or :class:`mpc.NMPC`, which takes the
    same options) of the options of :func:`add_controller_options` on the rig model `model` (its
    input kind; ``u_max`` its input limit), with the further keyword arguments `options`
    (solver, deadline, iterations, ...)."""
    from mpc.control.controller import MPC  # noqa: PLC0415  (the command's work, not its --help)

    q = parse_list(args.q, "--q", number, count=4, example="10,200,0.5,0.5", unique=False)
    return (kind or MPC)(model, Ts=args.Ts, N=args.N, Q=q, R=args.r, du_max=args.du_max, x_max=args.x_max,
                deflection_max=args.deflection_max, **options)
