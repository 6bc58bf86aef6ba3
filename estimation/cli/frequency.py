"""The ``bode`` subcommand: measured frequency response of logs against models, and its fit."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

import numpy as np

from estimation.errors import FrequencyError
from estimation.frequency.options import FREQUENCY_FREE, FREQUENCY_METHODS
from lfjc_opt.analysis.gains import gain_db, gain_unit
from lfjc_opt.cli.analyses import add_db_option
from lfjc_opt.cli.argtypes import finite_float, positive_float
from lfjc_opt.cli.log_options import add_log_options, read_logs
from lfjc_opt.cli.messages import progress, warn
from lfjc_opt.cli.outputs import print_json, save_figure
from lfjc_opt.cli.rig_options import PARAMS_HELP, models_from_args
from lfjc_opt.cli.tables import format_table
from lfjc_opt.cli.values import parse_list
from lfjc_opt.io.files import JSON_SUFFIXES
from lfjc_opt.io.log import warn_input_kind
from lfjc_opt.model.eom import INPUT_KINDS, INPUT_NAMES, parameter_units
from lfjc_opt.model.linear import state_space
from lfjc_opt.rig.rig_model import RigModel, save_model

if TYPE_CHECKING:
    from estimation.frequency.compare import Merit
    from estimation.frequency.fit import FrequencyFit
    from estimation.frequency.measure import Measurement


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``bode`` to the CLI's subparsers `sub`."""
    p = sub.add_parser("bode", help="measured frequency response of logs (sine runs, chirp/PRBS) against models")
    p.add_argument("logs", metavar="LOG", nargs="+", help="logs, CSV or .mat: sine runs (one frequency each) "
                   "or broadband runs; t, vm and any of xc, x2, dxc, dx2")
    add_log_options(p)
    p.add_argument("--params", metavar="FILE", action="append", default=None,
                   help=f"a model to compare ({PARAMS_HELP}); repeat for several; default: the handout's rig")
    p.add_argument("--input", choices=INPUT_KINDS, default=None,
                   help="input kind of the models that state none (the handout's rig, a plain rig file): the "
                   "motor voltage, or the cart force (a lab model in volt units); default: voltage. A model "
                   "file or preset that states its kind keeps it")
    p.add_argument("--outputs", default=None, help="comma-separated outputs (default: every signal of the logs)")
    p.add_argument("--method", choices=FREQUENCY_METHODS, default="auto",
                   help="sine (one point per log), welch (cross-spectra), or auto (by each log's input)")
    p.add_argument("--transient", type=finite_float, default=None, metavar="S",
                   help="time cut from the start of each sine run (s); default: found from the data")
    p.add_argument("--segment", type=positive_float, default=None, metavar="S",
                   help="Welch segment length (s); default: an eighth of each broadband log")
    p.add_argument("--simulate", action="store_true",
                   help="also judge each model by simulating the logs' inputs (Coulomb friction included) "
                   "and estimating its response as the rig's was")
    p.add_argument("--fit", metavar="FREE", default=None,
                   help=f"fit these parameters (some of {','.join(FREQUENCY_FREE)}) to the points, "
                   "starting from the first model (and its input kind); an unusable fit exits with status 1")
    p.add_argument("--out", metavar="FITTED.json", help="with --fit: write the fitted rig JSON (only for a usable fit)")
    p.add_argument("--plot", metavar="FILE", help="save the Bode figure")
    add_db_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_bode, out_suffixes=JSON_SUFFIXES)


def _bode(args: argparse.Namespace) -> int:
    # The command's work, not its --help.
    from estimation.frequency.compare import compare, simulated_measurement  # noqa: PLC0415
    from estimation.frequency.fit import frequency_fit  # noqa: PLC0415
    from estimation.frequency.measure import measure  # noqa: PLC0415

    if args.out and not args.fit:
        raise FrequencyError("--out writes the fitted parameters: it needs --fit")
    logs = read_logs(args.logs, args)
    outputs = parse_list(args.outputs, "--outputs", example="xc,x2") if args.outputs else None
    result = measure(logs, outputs, method=args.method, transient=args.transient, segment=args.segment)
    models = models_from_args(args)
    for label, model in models.items():                 # once per model: the first log that says otherwise
        stated = next((log for log in logs if log.input not in (None, model.input)), None)
        if stated is not None:
            warn_input_kind(stated.input, model.input, label, f"log {stated.name!r}")
    fitted = None
    if args.fit:
        first = next(iter(models.values()))
        fitted = frequency_fit(result.points, first.params, parse_list(args.fit, "--fit", example="Ks,Beq1,Beq2"),
                               input=first.input)
        if fitted.converged or fitted.status == "poor_fit":  # a poor fit is drawn, to compare
            models["frequency fit"] = RigModel(fitted.to_parameters(accept_poor_fit=True), fitted.input, "frequency fit")
    spaces = {label: state_space(m.params, m.input) for label, m in models.items()}
    simulated = None
    if args.simulate:
        simulated = {label: simulated_measurement(m, logs, result) for label, m in models.items()}
    merits = compare(result.points, spaces)
    merits_simulated = compare(result.points, spaces, simulated=simulated) if simulated else None
    if args.plot:
        from estimation.frequency.bode import bode_figure  # noqa: PLC0415  (the figure's, not --help's)

        save_figure(bode_figure(result, spaces, simulated=simulated, db=args.db), args.plot)
    if args.json:
        print_json({"runs": [r.to_dict() for r in result.sine_runs],
                    "points": {k: v.to_dict() for k, v in result.points.items()},
                    "models": {k: v.to_dict() for k, v in merits.items()},
                    "models_simulated": {k: v.to_dict() for k, v in (merits_simulated or {}).items()},
                    "model_inputs": {k: m.input for k, m in models.items()},
                    "fit": fitted.to_dict() if fitted else None, "input": next(iter(models.values())).input})
    else:
        _print_text(result, models, merits, merits_simulated, fitted, args.db)
    if fitted is not None and args.out:
        if fitted.converged:
            save_model(fitted.to_parameters(), args.out, fitted.input)
            progress(f"wrote {args.out}")
        else:
            warn(f"{args.out} not written: the frequency fit is not usable (status {fitted.status!r})")
    return 1 if fitted is not None and not fitted.converged else 0


def _gain_text(gain: float, std: float, db: bool) -> str:
    """A gain (m/V) and its standard error as text: in m/V, or with `db` in dB re 1 m/V (the
    error to first order, 20 / ln 10 · std / gain dB)."""
    if db:
        return f"{float(gain_db(gain)):.2f} ± {20.0 / np.log(10.0) * std / gain:.2g}"
    return f"{gain:.4g} ± {std:.2g}"


def _print_text(result: Measurement, models: dict[str, RigModel], merits: dict[str, Merit],
                merits_simulated: dict[str, Merit] | None, fitted: FrequencyFit | None, db: bool) -> None:
    kind = next(iter(models.values())).input
    for run in sorted(result.sine_runs, key=lambda r: r.frequency):
        parts = [f"{name} {_gain_text(p.gain, p.gain_std, db)} {gain_unit(name, kind, db)}, "
                 f"{p.phase:+.1f} ± {p.phase_std:.2g}°" for name, p in run.outputs.items()]
        parts += [f"{name} unresolved" for name in run.unresolved]
        print(f"{run.name}: {run.frequency:.4g} Hz, transient {run.transient:.2f} s cut, {run.periods} periods: "
              + "; ".join(parts))
    for name, pts in result.points.items():
        if pts.coherence is not None:
            print(f"{name}: {pts.frequency.size} Welch bins {pts.frequency.min():.3g} … "
                  f"{pts.frequency.max():.3g} Hz, "
                  f"median coherence {float(np.median(pts.coherence)):.3f}")
    print("models: " + "; ".join(f"{label}: input {INPUT_NAMES[m.input]}" for label, m in models.items()))
    print(format_table(["model", "response", "gain RMS (dB)", "phase RMS (°)", "chi2", "points"],
                       [[label, title, f"{m.gain_rms_db:.2f}", f"{m.phase_rms_deg:.1f}", m.chi2, m.n_points]
                        for title, table in (("transfer function", merits), ("simulated", merits_simulated or {}))
                        for label, m in table.items()], digits=3))
    if fitted is not None:
        units = parameter_units(fitted.free, fitted.input)
        print(f"frequency fit: {fitted.status} after {fitted.iterations} iterations, chi2 {fitted.sigma2:.3g}")
        print(format_table(["parameter", "estimate", "std err", "unit", "95 % interval"],
                           [[name, fitted.estimates[name], float(f"{fitted.stderr[name]:.3g}"), units[name],
                             "{:.6g} … {:.6g}".format(*fitted.ci95[name])] for name in fitted.free], digits=6))
