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
from lfjc_opt.cli.values import interval, number, parse_list, parse_map
from lfjc_opt.errors import OptionError, ParameterError, PlausibilityWarning
from lfjc_opt.rig.limits import STATE_ROWS, StateLimit
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.rig_model import RigModel
from mpc.control.options import MAX_HORIZON
from mpc.control.weights import DEFAULT_Q, DEFAULT_R


def add_controller_options(p: argparse.ArgumentParser) -> None:
    """Add ``--params``, ``--vmax``, ``--N``, ``--ts``, ``--q``, ``--r``, ``--du-max``,
    ``--x-max``, ``--deflection-max`` and ``--blocks`` to `p`."""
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
    p.add_argument("--blocks", default=None, metavar="NZ|L1,L2,...",
                   help="move blocking of the linear MPC: the input held over NZ blocks of the horizon (as equal "
                   "as they come), or over blocks of these lengths (samples, summing to --N); default: none")


#: The quantities ``mpc --reference-on`` may set (the MPC's ``reference``).
REFERENCE_QUANTITIES = ("x2", "xc", "deflection")
#: The options of the limits on state quantities: option -> whether its limits are soft.
STATE_LIMIT_OPTIONS = {"--state-limit": False, "--state-limit-soft": True}


def add_state_options(p: argparse.ArgumentParser) -> None:
    """Add ``--state-limit``, ``--state-limit-soft`` (limits on any state quantity, the MPC's
    ``state_limits``) and ``--reference-on`` (the quantity the target sets, its ``reference``)
    to `p`."""
    names = ", ".join(STATE_ROWS)
    for option, soft in STATE_LIMIT_OPTIONS.items():
        p.add_argument(option, metavar="Q=LO:HI,...", default=None,
                       help=f"{'soft' if soft else 'hard'} limits on state quantities over the MPC's predictions, "
                       f"e.g. dxc=-0.5:0.5,dx2=:0.3 (m, m/s; a side left empty: no bound); quantities: {names}"
                       + ("; exceeded at soft_weight per unit and step" if soft else
                          "; a state that cannot meet one makes the step fall back"))
    p.add_argument("--reference-on", choices=REFERENCE_QUANTITIES, default="x2",
                   help="the quantity the target (--step, --reference) sets: the load cart's position x2, the IP02 "
                   "cart's xc, or the deflection xc - x2 (a model that holds one at rest only); default: x2")


def state_limits_from_args(args: argparse.Namespace) -> list[StateLimit]:
    """The :class:`lfjc_opt.rig.limits.StateLimit` of ``--state-limit`` (hard) and
    ``--state-limit-soft`` (soft), in that order.

    Raises
    ------
    OptionError
        An item that is not ``Q=LO:HI`` with a quantity of ``STATE_ROWS`` and lower < upper,
        one with no bound, or a quantity limited by both options.
    """
    limits: list[StateLimit] = []
    given: dict[str, str] = {}
    for option, soft in STATE_LIMIT_OPTIONS.items():
        items = parse_map(getattr(args, option[2:].replace("-", "_")), option, interval, example="dxc=-0.5:0.5",
                          allow_empty=True)
        for quantity, (lower, upper) in items.items():
            if quantity not in STATE_ROWS:
                raise OptionError(f"{option}: {quantity!r} is not a state quantity; give one of "
                                  f"{', '.join(STATE_ROWS)}, e.g. dxc=-0.5:0.5")
            if math.isinf(lower) and math.isinf(upper):
                raise OptionError(f"{option} {quantity}={lower}:{upper} sets no bound; give one, e.g. {quantity}=:0.5")
            if quantity in given:
                raise OptionError(f"{option} and {given[quantity]} both limit {quantity}: give it one limit")
            given[quantity] = option
            limits.append(StateLimit(quantity, lower, upper, soft=soft))
    return limits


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


def _whole(text: str) -> int:
    """One integer of ``--blocks``."""
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"{text!r} is not an integer") from None


def controller_from_args(args: argparse.Namespace, model: RigModel, kind: Callable[..., Any] | None = None,
                         **options: Any) -> Any:
    """The controller `kind` (:class:`mpc.MPC` when None, or :class:`mpc.NMPC`, which takes the
    same options) of the options of :func:`add_controller_options` on the rig model `model` (its
    input kind; ``u_max`` its input limit), with the further keyword arguments `options`
    (solver, deadline, iterations, ...)."""
    from mpc.control.controller import MPC  # noqa: PLC0415  (the command's work, not its --help)

    q = parse_list(args.q, "--q", number, count=4, example="10,200,0.5,0.5", unique=False)
    blocks = getattr(args, "blocks", None)
    if blocks is not None:
        if kind is not None and kind is not MPC:
            raise OptionError("--blocks sets the linear MPC's move blocking; the nonlinear MPC takes none: leave "
                              "it out with --nonlinear")
        lengths = parse_list(blocks, "--blocks", _whole, example="10 or 1,1,2,6,40", unique=False)
        options["blocks"] = lengths[0] if len(lengths) == 1 and "," not in blocks else lengths
    return (kind or MPC)(model, Ts=args.Ts, N=args.N, Q=q, R=args.r, du_max=args.du_max, x_max=args.x_max,
                deflection_max=args.deflection_max, **options)
