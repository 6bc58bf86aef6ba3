"""``lfjc-opt mpc``: a closed-loop step of the MPC (or the nonlinear MPC) on the simulated rig,
optionally vs the LQR;
a plant apart from the controller's model, a reference trajectory from a CSV, an input
disturbance, offset-free estimation, and the trajectories, settings and gains as output."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

from lfjc_opt.cli.argtypes import bounded_int, finite_float, positive_float
from lfjc_opt.cli.messages import progress
from lfjc_opt.cli.outputs import save_figure
from lfjc_opt.cli.tables import figures_table, print_result
from lfjc_opt.cli.values import number
from lfjc_opt.io.log import read_csv_table
from mpc.cli.options import (
    add_controller_options,
    add_state_options,
    check_step,
    controller_from_args,
    plant_from_args,
    rig_from_args,
    state_limits_from_args,
)
from mpc.closedloop.options import RUN_SUFFIXES
from mpc.control.options import DEFAULT_SOLVER
from mpc.errors import MPCError
from mpc.nonlinear.options import MAX_NONLINEAR_HORIZON, MAX_RTI_ITERATIONS

#: How a reference CSV's targets reach the controller's samples: a straight line between its
#: points, or each value held until the next point (a set-point schedule).
REFERENCE_INTERPOLATIONS = ("linear", "previous")
#: The load-cart step (m) and the run's length (s) when neither --step nor --reference is given.
DEFAULT_STEP = 0.1
DEFAULT_DURATION = 3.0


def _solver(name: str) -> str:
    """``--solver``'s value, one of `available_solvers` (looked up only when the option is given: it
    imports every QP solver installed)."""
    from mpc.solvers.registry import available_solvers  # noqa: PLC0415  (not for --help)

    valid = available_solvers()
    if name not in valid:
        raise argparse.ArgumentTypeError(f"invalid choice: {name!r} (choose from {', '.join(valid)})")
    return name


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``mpc`` to the CLI's subcommands `sub`."""
    p = sub.add_parser("mpc", help="closed-loop step response of the MPC or NMPC (optionally vs clipped LQR)")
    add_controller_options(p)
    p.add_argument("--solver", default=None, type=_solver, metavar="NAME",
                   help=f"QP solver of the MPC: daqp, osqp or another that qpsolvers finds installed; default: "
                   f"{DEFAULT_SOLVER} (the nonlinear MPC's QPs are DAQP's only)")
    p.add_argument("--deadline", type=positive_float, default=None,
                   help="time budget of one controller step (s); default: Ts / 2. Steps over it are "
                   "counted (late_steps); with --realtime they fall back")
    p.add_argument("--realtime", action="store_true",
                   help="enforce the deadline as on the rig: a late solve applies the fallback (the "
                   "results then depend on this machine's load)")
    target = p.add_mutually_exclusive_group()
    target.add_argument("--step", type=finite_float, default=None,
                        help=f"target step (m) of the load cart (or of the --reference-on quantity); default: "
                        f"{DEFAULT_STEP:g}")
    target.add_argument("--reference", metavar="CSV", default=None,
                        help="target trajectory of the load cart (or of the --reference-on quantity): a CSV with "
                        "columns t (s) and r (m)")
    p.add_argument("--reference-interp", choices=REFERENCE_INTERPOLATIONS, default="linear",
                   help="--reference between its points: a straight line, or each value held (a set-point "
                   "schedule); before its first and after its last point the end values hold")
    p.add_argument("--preview", action="store_true",
                   help="the MPC sees the target over its horizon (it acts ahead of a change); the LQR cannot")
    add_state_options(p)
    p.add_argument("--duration", type=positive_float, default=None,
                   help=f"length of the run (s); default: the reference's last time, or {DEFAULT_DURATION:g}")
    p.add_argument("--plant", metavar="FILE", default=None,
                   help="the true rig the controller runs on (a voltage-input rig file or preset), e.g. the "
                   "handout's values under a fitted model; default: the --params rig")
    p.add_argument("--disturbance", type=disturbance_option, default=None, metavar="V[@T]",
                   help="input disturbance added to the command at the amplifier (V): constant, or from T s on, "
                   "e.g. 0.5 or 0.5@1.5")
    p.add_argument("--offset-free", action="store_true",
                   help="the Kalman filter estimates the input disturbance and the controllers cancel it")
    p.add_argument("--nonlinear", action="store_true",
                   help="the nonlinear MPC on the rig's friction model (real-time iteration) instead of the MPC; "
                        f"N at most {MAX_NONLINEAR_HORIZON}")
    p.add_argument("--estimator", choices=("kalman", "mhe"), default=None,
                   help="the MPC's (or NMPC's) state estimator: the steady-state Kalman filter, or moving-horizon "
                        "estimation of the state, the friction, Ks and an input offset; default: mhe with "
                        "--nonlinear, else kalman (the LQR keeps the Kalman filter)")
    p.add_argument("--rti-iterations", type=bounded_int(1, MAX_RTI_ITERATIONS), default=None, metavar="K",
                   help="RTI iterations per sample of the nonlinear MPC; default: 1")
    p.add_argument("--compare-lqr", action="store_true", help="also run the clipped LQR, same weights")
    p.add_argument("--plot", metavar="FILE", help="write the figure (PNG, PDF, …)")
    p.add_argument("--out", metavar="FILE", default=None,
                   help="write the trajectories (t, r, disturbance, vm, states, measurements, estimates, step "
                   "times; the LQR's prefixed lqr_): .csv, .mat or .json")
    p.add_argument("--json", action="store_true", help="print one JSON object (with the settings and gains)")
    p.set_defaults(func=_mpc, out_suffixes=RUN_SUFFIXES)


def disturbance_option(text: str) -> tuple[float, float]:
    """argparse type of ``--disturbance``: its value `text`, ``V`` (from the start) or ``V@T``
    (from T s on), as (V, T)."""
    value, at, when = text.partition("@")
    try:
        volts, start = number(value.strip()), number(when.strip()) if at else 0.0
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: {exc}; give V or V@T, e.g. 0.5 or 0.5@1.5") from None
    if start < 0.0:
        raise argparse.ArgumentTypeError(f"{text!r}: the disturbance's start time must be >= 0 s")
    return volts, start


def read_reference(path: str, interpolation: str = "linear") -> tuple[np.ndarray, np.ndarray]:
    """The reference trajectory in the CSV file `path`: its ``t`` (s, non-decreasing; a time
    given twice is a jump) and ``r`` (m) columns, checked.

    Parameters
    ----------
    path
        The CSV file (a header naming ``t`` and ``r``; other columns are ignored).
    interpolation
        One of :data:`REFERENCE_INTERPOLATIONS`, checked here.

    Raises
    ------
    MPCError
        No ``t`` or ``r`` column, fewer than one row, or times that decrease.
    LogError
        An unreadable or malformed CSV (from the log reader).
    """
    if interpolation not in REFERENCE_INTERPOLATIONS:
        raise MPCError(f"unknown interpolation {interpolation!r}; valid: {', '.join(REFERENCE_INTERPOLATIONS)}")
    header, data, _ = read_csv_table(Path(path))
    missing = [name for name in ("t", "r") if name not in header]
    if missing:
        raise MPCError(f"reference {path!r} has no column {', '.join(missing)}; it has {', '.join(header)} "
                       "(give t in s and r in m)")
    t, r = data[:, header.index("t")], data[:, header.index("r")]
    back = np.flatnonzero(np.diff(t) < 0.0)
    if back.size:
        k = int(back[0])
        raise MPCError(f"reference {path!r}: time goes back from t = {t[k]:g} s to {t[k + 1]:g} s (row {k + 2})")
    return t, r


def _targets(t: np.ndarray, r: np.ndarray, interpolation: str, grid: np.ndarray) -> np.ndarray:
    """The reference (`t`, `r`) on the controller's samples `grid` (s)."""
    if interpolation == "previous":
        return r[np.clip(np.searchsorted(t, grid, side="right") - 1, 0, r.size - 1)]
    return np.interp(grid, t, r)


def _mpc(args: argparse.Namespace) -> int:
    # The command's work, not its --help.
    from mpc.closedloop.loop import closed_loop_samples, simulate_closed_loop  # noqa: PLC0415
    from mpc.closedloop.metrics import steady_state  # noqa: PLC0415
    from mpc.closedloop.records import write_runs  # noqa: PLC0415
    from mpc.control.baseline import LQRController  # noqa: PLC0415
    from mpc.estimators.kalman import KalmanFilter  # noqa: PLC0415
    from mpc.estimators.mhe import MHE  # noqa: PLC0415
    from mpc.nonlinear.rti import NMPC  # noqa: PLC0415

    reference = read_reference(args.reference, args.reference_interp) if args.reference else None
    if args.duration is None:
        args.duration = float(reference[0][-1]) if reference is not None and reference[0][-1] > 0 else DEFAULT_DURATION
    closed_loop_samples(args.duration, args.Ts)          # before the controller is built
    model = rig_from_args(args)
    plant = plant_from_args(args, model)
    if args.step is not None:
        check_step(args.step, plant.params)
    if args.rti_iterations is not None and not args.nonlinear:
        raise MPCError("--rti-iterations sets the nonlinear MPC's iterations: give --nonlinear with it")
    if args.nonlinear and args.solver not in (None, "daqp"):
        raise MPCError(f"--solver {args.solver}: the nonlinear MPC solves its QPs with DAQP only; leave --solver "
                       "out with --nonlinear")
    args.solver = args.solver or DEFAULT_SOLVER
    if args.nonlinear and args.N > MAX_NONLINEAR_HORIZON:
        raise MPCError(f"--N {args.N}: the nonlinear MPC's horizon is at most {MAX_NONLINEAR_HORIZON}")
    args.estimator = args.estimator or ("mhe" if args.nonlinear else "kalman")
    state_limits = state_limits_from_args(args)
    if args.nonlinear and (state_limits or args.reference_on != "x2"):
        raise MPCError("--state-limit, --state-limit-soft and --reference-on set the MPC's state limits and "
                       "reference; the nonlinear MPC takes neither: leave them out with --nonlinear")
    if args.compare_lqr and args.reference_on != "x2":
        raise MPCError(f"--compare-lqr: the clipped LQR sets the load cart's target only, not --reference-on "
                       f"{args.reference_on}: leave one out")
    if args.nonlinear:
        name = "NMPC"
        controller = controller_from_args(args, model, NMPC, iterations=args.rti_iterations or 1,
                                          deadline=args.deadline, realtime=args.realtime)
    else:
        name, controller = "MPC", controller_from_args(args, model, solver=args.solver, deadline=args.deadline,
                                                       realtime=args.realtime, state_limits=state_limits,
                                                       reference=args.reference_on)
    controllers = [(name, controller)]
    if args.compare_lqr:
        controllers.append(("LQR (clipped)", LQRController(model, Ts=args.Ts, Q=controller.Q, R=args.r)))
    n = int(round(args.duration / args.Ts))
    grid = np.arange(n) * controller.Ts
    target = DEFAULT_STEP if args.step is None else args.step
    if reference is not None:
        target = _targets(*reference, args.reference_interp, grid)
    volts, start = args.disturbance or (0.0, 0.0)
    disturbance = np.where(grid >= start, volts, 0.0)
    estimators = [MHE(model, controller.Ts) if args.estimator == "mhe" and c is controller
                  else KalmanFilter(controller.model, controller.Ts, disturbance=args.offset_free) for _, c in controllers]
    runs = [(name, simulate_closed_loop(c, plant, np.zeros(4), target, args.duration, estimator=kf,
                                        disturbance=disturbance, preview=args.preview and c is controller))
            for (name, c), kf in zip(controllers, estimators)]
    window = min(0.5, args.duration / 2)
    report = {label: run.metrics.as_dict() | steady_state(run, window).as_dict() for label, run in runs}
    stats = controller.stats
    report[name] |= {"solver": "daqp" if args.nonlinear else controller.solver, "estimator": args.estimator,
                     "deadline": controller.deadline, "realtime": controller.realtime, "fallbacks": stats.fallbacks,
                     "backend_errors": stats.backend_errors, "late_steps": stats.late_steps}
    if args.nonlinear:
        report[name]["rti_iterations"] = controller.iterations
    settings = _settings(args, controller, estimators[0])
    print_result(report | {"settings": settings}, args.json,
                 lambda: "\n".join([figures_table(report, _UNITS), *_scenario_lines(args, runs)]))
    if args.out:
        prefixes = [("", runs[0][1])] + [("lqr_", run) for _, run in runs[1:]]
        write_runs(prefixes, args.out, description=_describe(settings))
        progress(f"wrote {args.out}")
    if args.plot:
        from mpc.closedloop.plotting import plot_closed_loop, scenario_title  # noqa: PLC0415  (imports matplotlib)

        title = scenario_title(runs)
        if args.reference:
            first = runs[0][1]
            title = (" vs ".join(name for name, _ in runs) + f": reference {args.reference} ({args.reference_interp}"
                     + (", previewed by the MPC" if args.preview else "") + f"), ±{first.u_max:g} V limit, "
                     f"Ts = {1e3 * controller.Ts:g} ms")
        extras = ([f"plant {args.plant}"] if args.plant else []) + (
            [f"{args.disturbance[0]:g} V input disturbance from {args.disturbance[1]:g} s"] if args.disturbance else []
        ) + (["offset-free"] if args.offset_free else [])
        lim = controller.limits
        drawn = lim if lim.states or (lim.x_max, lim.deflection_max, lim.du_max) != (None, None, None) else None
        save_figure(plot_closed_loop(runs, title=title + ("\n" + "; ".join(extras) if extras else ""),
                                     window=math.inf if args.reference or args.disturbance else None, limits=drawn),
                    args.plot)
    return 0


def _settings(args: argparse.Namespace, controller: Any, estimator: Any) -> dict[str, Any]:
    """The run's settings and the controller's and the estimator's gains, JSON-ready, SI units."""
    lim = controller.limits
    volts, start = args.disturbance or (0.0, 0.0)
    target: dict[str, Any] = ({"file": args.reference, "interpolation": args.reference_interp}
                              if args.reference else {"step": DEFAULT_STEP if args.step is None else args.step})
    return {
        "model": args.params or "handout", "plant": args.plant or args.params or "handout",
        "Ts": controller.Ts, "N": controller.N, "duration": args.duration, "Q": controller.Q, "R": controller.R,
        "limits": {"u_max": lim.u_max, "du_max": lim.du_max, "x_max": lim.x_max,
                   "deflection_max": lim.deflection_max,
                   "states": [{"quantity": s.quantity, "min": s.min, "max": s.max, "soft": s.soft} for s in lim.states]},
        "controller": "NMPC" if args.nonlinear else "MPC",
        **({"rti_iterations": controller.iterations} if args.nonlinear else {}),
        **({"blocks": list(controller.blocks)} if getattr(controller, "blocks", None) else {}),
        "soft_weight": controller.soft_weight, "solver": "daqp" if args.nonlinear else controller.solver,
        "deadline": controller.deadline if math.isfinite(controller.deadline) else None, "realtime": controller.realtime,
        "reference": target | {"quantity": args.reference_on, "preview": args.preview},
        "disturbance": {"value": volts, "from": start},
        "lqr": {"K": controller.lqr.K, "poles": [[float(z.real), float(z.imag)] for z in controller.lqr.poles]},
        **_estimator_settings(estimator),
        "units": {"Ts": "s", "duration": "s", "Q": "1/m², s²/m² (diagonal over xc, x2, dxc, dx2)", "R": "1/V²",
                  "u_max": "V", "du_max": "V per sample", "x_max": "m", "deflection_max": "m",
                  "states": "min, max in m (positions, deflection) or m/s (velocities)",
                  "deadline": "s", "disturbance": "V from s", "K": "V/m, V/m, V·s/m, V·s/m",
                  "L": "state correction per m of innovation in xc, x2: rows xc, x2 in 1, dxc, dx2 in 1/s, d in V/m"},
    }


def _estimator_settings(estimator: Any) -> dict[str, Any]:
    """The estimator's entry of the settings: the Kalman filter's gain, or the MHE's window and
    estimated parameters."""
    from mpc.estimators.mhe import MHE  # noqa: PLC0415  (the command's work, not its --help)

    if isinstance(estimator, MHE):
        return {"mhe": {"M": estimator.M, "estimated": list(estimator.names), "offset_free": "input_offset" in estimator.names,
                        "iterations": estimator.iterations}}
    return {"kalman": {"L": estimator.L, "offset_free": estimator.disturbance,
                       "states": ["xc", "x2", "dxc", "dx2"] + (["d"] if estimator.disturbance else [])}}


def _describe(settings: dict[str, Any]) -> str:
    """One line naming the run for the trajectory file's header."""
    dist = settings["disturbance"]
    ref = settings["reference"]
    target = f"reference {ref['file']} ({ref['interpolation']})" if "file" in ref else f"step {ref['step']:g} m"
    return (f"closed loop: model {settings['model']}, plant {settings['plant']}, {target}, Ts {settings['Ts']:g} s, "
            f"N {settings['N']}, u_max {settings['limits']['u_max']:g} V, disturbance {dist['value']:g} V from "
            f"{dist['from']:g} s, offset-free {(settings.get('kalman') or settings['mhe'])['offset_free']}")


def _scenario_lines(args: argparse.Namespace, runs: list) -> list[str]:
    """What the new options changed, one line each, printed after the figures."""
    from mpc.closedloop.metrics import tracked  # noqa: PLC0415  (the command's work, not its --help)

    lines = []
    if args.plant:
        lines.append(f"plant: {args.plant} (the controllers' model: {args.params or 'the handout rig'})")
    if args.reference:
        lines.append(f"reference: {args.reference} ({args.reference_interp}), {args.duration:g} s"
                     + (", previewed by the MPC" if args.preview else ""))
    if args.disturbance:
        volts, start = args.disturbance
        lines.append(f"disturbance: {volts:g} V at the amplifier from {start:g} s")
    if args.offset_free:
        lines.append("offset-free: estimated disturbance at the end " + ", ".join(
            f"{name} {run.d_hat[-1]:.4g} V" for name, run in runs))
    if args.reference_on != "x2":
        lines.append(f"reference on: {args.reference_on} (the figures measure it)")
    if args.disturbance or args.reference or args.plant:
        lines.append(f"final tracking error {args.reference_on} - r: " + ", ".join(
            f"{name} {tracked(run.x, run.reference_row)[-1] - run.r[-1]:.3g} m" for name, run in runs))
    return lines


#: The units of the printed figures (the JSON's keys).
_UNITS = {"overshoot": "%", "settling_time": "s", "iae": "m·s", "peak_deflection": "m",
          "peak_voltage": "V", "fraction_saturated": "", "step_time_p50": "s",
          "step_time_p99": "s", "step_time_max": "s", "deadline": "s", "steady_state_error": "m",
          "limit_cycle_amplitude": "m", "fallbacks": "steps", "backend_errors": "steps", "late_steps": "steps"}
