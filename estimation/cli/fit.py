"""Subcommands of the estimation package: ``identify``, ``free-oscillation`` and ``fit``."""

from __future__ import annotations

import argparse
import contextlib
import json
import warnings
from typing import TYPE_CHECKING, Any

from estimation.errors import EstimationError
from estimation.fitting.options import (
    EXPERIMENT_KINDS,
    MAX_STARTS,
    OBJECTIVES,
    PREDICTION_HORIZON,
    SHOOTING_METHODS,
    STICK_SOFTNESS,
    STOP_HANDLING,
    WINDOW_SPACING,
    WINDOW_VELOCITIES,
)
from estimation.oscillation.closed_form import identify, oscillation_from_peaks
from estimation.oscillation.peaks import REFINEMENTS, free_oscillation
from estimation.selection.options import EXTENDED_RECIPES, FALLBACK_RECIPES, RECIPES, WORKERS_PER_CORE
from lfjc_opt.cli.argtypes import bounded_int, positive_float, time_interval
from lfjc_opt.cli.log_options import add_log_options, read_logs
from lfjc_opt.cli.messages import Progress, progress, warn
from lfjc_opt.cli.outputs import jsonable, print_json, save_figure
from lfjc_opt.cli.rig_options import add_params_option, model_from_args, params_from_args
from lfjc_opt.cli.values import interval, parse_list, parse_map, positive
from lfjc_opt.errors import PlausibilityWarning
from lfjc_opt.io.files import JSON_SUFFIXES, atomic_write_text, same_file
from lfjc_opt.io.labset import LabSet, read_lab_set
from lfjc_opt.io.log import Log
from lfjc_opt.model.eom import INPUT_KINDS
from lfjc_opt.model.integrate import MAX_SUBSTEPS
from lfjc_opt.parallel.executors import InProcess, ProcessPool, default_workers
from lfjc_opt.rig.model_files import load_model
from lfjc_opt.rig.parameters import FRICTION_LAWS
from lfjc_opt.rig.presets import PRESETS
from lfjc_opt.rig.rig_model import field_units

if TYPE_CHECKING:
    from estimation.frequency.measure import Measurement
    from estimation.results.fit_result import FitResult
    from estimation.selection.scores import CrossValidation


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``identify``, ``free-oscillation`` and ``fit`` to the CLI's subparsers `sub`."""
    p = sub.add_parser("identify", help="Ks and Beq2 from two peaks and the period (handout Assignment 3)")
    p.add_argument("--p1", type=float, required=True, help="first positive peak above rest (m)")
    p.add_argument("--p2", type=float, required=True, help="next positive peak (m)")
    p.add_argument("--period", type=float, required=True, help="time between the peaks (s)")
    p.add_argument("--mc2", type=float, default=None, help="load-cart mass (kg); default: the handout's")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_identify)

    p = sub.add_parser("free-oscillation", help="closed-form Ks, Beq2 from a free-oscillation log (CSV or .mat)")
    p.add_argument("log", metavar="LOG", help="log (CSV or .mat) with t, vm, x2")
    add_log_options(p)
    add_params_option(p)
    p.add_argument("--refine", choices=REFINEMENTS, default="quadratic", help="peak refinement")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE", help="save a figure of the response, peaks and envelope")
    p.set_defaults(func=_free_oscillation)

    p = sub.add_parser("fit", help="least-squares fit of the two-mass model to logs (CSV or .mat)")
    p.add_argument("logs", metavar="LOG", nargs="*", help="logs, CSV or .mat (t, vm and any of xc, x2, dxc, dx2); "
                   "or --set")
    p.add_argument("--set", metavar="LAB.toml", default=None,
                   help="a rig's lab set in place of LOG: every recording with its columns, units, role (train or "
                   "test), group and kind (time, or sine: a sine run whose frequency-response points refine the fit), "
                   "the rig to start from ([rig] params; default the preset lab, the command read "
                   "as the cart force in volt units) and what to free ([rig] free; default the masses, spring, "
                   "dampings and Coulomb levels); see lfjc_opt.io.labset")
    add_log_options(p)
    p.add_argument("--free", default=None, help="comma-separated parameters to fit (default: Ks,Beq1,Beq2; "
                   "Ks,Beq2 for a free oscillation; with --set the set's [rig] free, else "
                   "Mc,Mc2,Ks,Beq1,Beq2,Fcoul1,Fcoul2)")
    add_params_option(p)
    p.add_argument("--experiment", choices=EXPERIMENT_KINDS, default="driven", help="what the logs record")
    p.add_argument("--unclamped", action="store_true", help="free oscillation with the IP02 cart free")
    p.add_argument("--shooting", choices=SHOOTING_METHODS, default="single", help="single or multiple shooting")
    p.add_argument("--segment", type=float, default=0.1, help="multiple-shooting segment length (s)")
    p.add_argument("--unjoined", action="store_true",
                   help="multiple shooting without continuity: a short-horizon fit (real logs with stick-slip)")
    p.add_argument("--input", choices=INPUT_KINDS, default=None,
                   help="what vm is: the motor voltage, or the cart force (a lab model in volt units); "
                   "default: the --params model's input kind (voltage for a plain rig)")
    p.add_argument("--input-limit", type=float, default=None,
                   help="the command saturates at ± this (V) before it acts (an amplifier's limit); "
                   "default: the rig's v_max for a voltage, none for a force (a known limit of the rig's amplifier, "
                   "never a rule of the logs)")
    p.add_argument("--objective", choices=OBJECTIVES, default="simulation",
                   help="simulated outputs against the log, or prediction windows started at the measured "
                   "states (closed-loop and real logs)")
    p.add_argument("--horizon", type=positive_float, default=None,
                   help=f"prediction windows' length (s), for --objective prediction; also the --cv metric's "
                   f"horizon; default: {PREDICTION_HORIZON:g}")
    p.add_argument("--spacing", type=time_interval, default=None,
                   help=f"time between prediction windows (s), as --horizon; default: {WINDOW_SPACING:g}")
    p.add_argument("--window-velocities", choices=WINDOW_VELOCITIES, default="estimated",
                   help="prediction windows start at the estimated velocities, or fit them")
    p.add_argument("--v-coulomb", type=float, default=None,
                   help="velocity scale of the smooth Coulomb sign (m/s); default: the rig's")
    p.add_argument("--v-stribeck", type=positive_float, default=None,
                   help="both carts' Stribeck velocity (m/s: the speed over which a free breakaway excess "
                   "dFstatic decays); default: the rig's")
    p.add_argument("--friction-law", choices=FRICTION_LAWS, default=None,
                   help="viscous, smooth-coulomb (tanh over --v-coulomb, RK4) or stick-slip (a cart at rest holds "
                   "until its breakaway force Fcoul + dFstatic; free dFstatic1,dFstatic2 for static friction above "
                   "Coulomb); default: the rig's (smooth-coulomb)")
    p.add_argument("--stick-softness", metavar="LIST", default=None,
                   help="stick-slip only: the softness schedule the fit is continued through, smooth to sharp; "
                   f"default: {','.join(f'{v:g}' for v in STICK_SOFTNESS)}")
    p.add_argument("--stops", choices=STOP_HANDLING, default="keep",
                   help="detect: find carts held by a stop or obstruction (pushed at 3x their breakaway force or "
                   "more) with a first fit without held samples, and fit without them (they are reported)")
    p.add_argument("--substeps", type=bounded_int(1, MAX_SUBSTEPS), default=None,
                   help="RK4 substeps per sample; default: from the rig's rates")
    p.add_argument("--bounds", metavar="MAP", default=None,
                   help="bounds of free parameters in SI units, e.g. Ks=10:500,Mc=0.1: (an empty side is unbounded)")
    p.add_argument("--prior", metavar="RIG", default=None,
                   help="a preset or a rig file as a Gaussian prior on the free parameters (a MAP fit; with --set "
                   "default the set's [rig] prior); the report shows prior, posterior and the shift in prior sd")
    p.add_argument("--prior-sd", type=positive_float, default=None,
                   help="the prior's standard deviation as a fraction of each prior value (default 0.3)")
    p.add_argument("--starts", type=bounded_int(1, MAX_STARTS), default=None,
                   help="up to this many starts (the rig, then scaled ones), tried until one gives a usable fit "
                   "(default 1; --cv's candidates set 4)")
    p.add_argument("--max-iter", type=int, default=100, help="Gauss-Newton iteration limit")
    p.add_argument("--tol", type=float, default=1e-8, help="convergence tolerance (relative cost decrease)")
    p.add_argument("--cv", action="store_true",
                   help="choose the configuration by leave-one-run-out cross-validation over the logs "
                   "(--horizon-ahead prediction fit), then refit the best on all of them; the candidates set "
                   "the objective, window length and velocities, shooting and --v-coulomb, the other options hold")
    p.add_argument("--folds", choices=("runs", "groups"), default=None,
                   help="with --cv: hold out one run at a time, or one group of runs (a controller, an amplitude: "
                   "a lab set's 'group'); default: groups with --set, runs otherwise")
    p.add_argument("--extra", metavar="LOG", nargs="+", default=None,
                   help="with --cv: logs added to every training set, never scored")
    p.add_argument("--test", metavar="LOG", nargs="+", default=None,
                   help="with --cv: runs scored apart by every candidate fitted on all the logs, never used to "
                   "choose (what a new recording would score)")
    p.add_argument("--candidates", metavar="NAMES", default=None,
                   help="with --cv: the candidates to compare, comma-separated (default: these, in this order): "
                   + "; ".join(f"{name}: {what}" for name, what in RECIPES.items()).replace("%", "%%")
                   + "; then, only when none of them fits every fold: "
                   + "; ".join(f"{name}: {what}" for name, what in FALLBACK_RECIPES.items()).replace("%", "%%")
                   + "; and, named only: " + "; ".join(f"{name}: {what}" for name, (what, _) in EXTENDED_RECIPES.items()))
    p.add_argument("--reference", metavar="MODEL", action="append", default=None,
                   help=f"with --cv: a model scored as it is beside the candidates, never chosen: a rig file or a "
                   f"preset ({', '.join(PRESETS)}); repeatable")
    p.add_argument("--workers", type=bounded_int(1, 1024), default=None,
                   help=f"with --cv: processes the fits run on (default: one per chain of fits, at most "
                   f"{WORKERS_PER_CORE} per core, {WORKERS_PER_CORE * default_workers()} here; 1 runs them in this "
                   "process); the scores do not depend on it")
    p.add_argument("--out", metavar="FITTED.json",
                   help="write the fitted model (only for a usable fit): the rig with its input kind and limit, "
                   "friction law, and the fit's record (recipe, logs, fit %%, robust covariance, toolkit version), "
                   "which every --params reads")
    p.add_argument("--force", action="store_true",
                   help="write --out even when the fit is unusable, marked so in the file ('unusable_fit')")
    p.add_argument("--plot", metavar="FILE", help="save a figure of measured vs fitted")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_fit, out_suffixes=JSON_SUFFIXES)


def _identify(args: argparse.Namespace) -> int:
    identify(args.p1, args.p2, args.period, args.mc2)  # checks the peaks, period and mass; warns on units
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PlausibilityWarning)  # said once, by identify
        osc = oscillation_from_peaks(args.p1 / args.p2, args.period, args.mc2)
    if args.json:
        print_json(osc.to_dict())
    else:
        print(f"Rp = {osc.Rp:.6g}, zeta = {osc.zeta:.6g}, wd = {osc.wd:.6g} rad/s, wn = {osc.wn:.6g} rad/s")
        print(f"Ks = {osc.Ks:.6g} N/m, Beq2 = {osc.Beq2:.6g} N·s/m (Mc2 = {osc.Mc2:.6g} kg)")
    return 0


def _free_oscillation(args: argparse.Namespace) -> int:
    params = params_from_args(args)
    (log,) = read_logs([args.log], args)
    result = free_oscillation(log, m_c2=params.Mc2, refine=args.refine)
    if args.plot:
        save_figure(result.plot(), args.plot)
    if args.json:
        print_json(result.to_dict())
    else:
        for label, osc in (("log-decrement regression", result.regression), ("two-peak (handout)", result.two_peak)):
            print(f"{label}: Ks = {osc.Ks:.6g} N/m, Beq2 = {osc.Beq2:.6g} N·s/m, zeta = {osc.zeta:.5g}, "
                  f"wn = {osc.wn:.6g} rad/s, wd = {osc.wd:.6g} rad/s")
        print(f"  {result.peak_times.size} peaks; regression stderr Ks = {result.stderr['Ks']:.3g} N/m, "
              f"Beq2 = {result.stderr['Beq2']:.3g} N·s/m")
        (t1, t2), (p1, p2) = result.peak_times[:2], result.peak_heights[:2]
        print(f"  the handout's two peaks: p1 = {p1:.6g} m at {t1:.4f} s, p2 = {p2:.6g} m at {t2:.4f} s "
              f"(period {t2 - t1:.6g} s)")
    return 0


def _windows(args: argparse.Namespace) -> tuple[float, float]:
    """``--horizon`` and ``--spacing`` (s), defaults filled in; given without the prediction
    objective or --cv, where nothing uses them, they warn."""
    unused = [f"--{k}" for k in ("horizon", "spacing") if getattr(args, k) is not None]
    if unused and args.objective != "prediction" and not args.cv:
        warnings.warn(f"{' and '.join(unused)} ignored: the prediction windows are used only by --objective "
                      "prediction and --cv", PlausibilityWarning, stacklevel=2)
    return (PREDICTION_HORIZON if args.horizon is None else args.horizon,
            WINDOW_SPACING if args.spacing is None else args.spacing)


def _distinct(paths: list[str], extra: list[str]) -> None:
    """Refuse a log file given twice (a run counted twice halves its errors; --cv would score a
    run on itself, or fit its test run)."""
    listed = paths + extra
    for i, path in enumerate(listed):
        for other in listed[:i]:
            if same_file(path, other):
                raise EstimationError(f"the log {path!r} is given twice{' (as LOG and --extra or --test)' if path in extra else ''}: "
                                      "each run counts once (--cv would score a run against itself)")


#: What a fit of a lab set frees when neither ``--free`` nor the set's ``[rig] free`` says.
LAB_SET_FREE = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2")


def _lab_set(args: argparse.Namespace) -> LabSet | None:
    """The lab set of ``--set`` (None without it), checked against the options it replaces; its
    rig (else the preset ``lab``: the command read as the cart force in volt units, a gain of 1)
    becomes ``--params`` when none is given, its ``free`` (else :data:`LAB_SET_FREE`) ``--free``."""
    if args.set is None:
        if not args.logs:
            raise EstimationError("name the logs to fit (LOG ...) or a lab set (--set LAB.toml)")
        if args.folds is not None:
            raise EstimationError("--folds groups needs the groups of a lab set (--set); runs is the default")
        return None
    given = [name for name, value in (("LOG", args.logs), ("--columns", args.columns), ("--units", args.units),
                                      ("--extra", args.extra), ("--test", args.test)) if value]
    if given:
        raise EstimationError(f"--set names the logs with their columns, units and roles: leave out {', '.join(given)}")
    lab = read_lab_set(args.set)
    for note in lab.notes:
        progress(f"note: {note}")
    if args.params is None:  # the set's, else a two-cart lab rig whose command is the cart's force in volts
        args.params = lab.params or "lab"
    if args.free is None:  # the set's, else the whole two-mass model
        args.free = ",".join(lab.free or LAB_SET_FREE)
    if args.prior is None:
        args.prior = lab.prior
    return lab


def _fit(args: argparse.Namespace) -> int:
    # The command's work, not its --help.
    from estimation.fitting.least_squares import fit  # noqa: PLC0415
    from estimation.frequency.refine import with_frequency_points  # noqa: PLC0415
    from estimation.results.report import format_report  # noqa: PLC0415

    lab = _lab_set(args)
    start = model_from_args(args)
    params, kind = start.params, args.input or start.input
    limit = args.input_limit
    if limit is None and kind == "force" and start.input == "force":
        limit = start.input_limit  # a fitted force model's own limit
    softness = None if args.stick_softness is None else parse_list(args.stick_softness, "--stick-softness", positive,
                                                                    example="1,0.1,0.03", unique=False)
    _distinct(list(args.logs), list(args.extra or ()) + list(args.test or ()))
    args.horizon, args.spacing = _windows(args)
    for name in ("extra", "test", "candidates", "reference", "workers", "folds"):
        if getattr(args, name) is not None and not args.cv:
            raise EstimationError(f"--{name} goes with --cv" + (" (without it, list every log to fit)"
                                                                  if name == "extra" else ""))
    clamped = args.experiment == "free-oscillation" and not args.unclamped
    if args.free is None:
        free = ("Ks", "Beq2") if args.experiment == "free-oscillation" else ("Ks", "Beq1", "Beq2")
    else:
        free = parse_list(args.free, "--free", example="Ks,Beq1,Beq2")
    options = dict(params=params, free=free, experiment=args.experiment, clamped=clamped, shooting=args.shooting,
                   segment=args.segment, continuity=not args.unjoined, input=kind, objective=args.objective,
                   horizon=args.horizon, spacing=args.spacing, velocities=args.window_velocities,
                   v_coulomb=args.v_coulomb, v_stribeck=args.v_stribeck, friction_law=args.friction_law, stick_softness=softness, stops=args.stops,
                   input_limit=limit, substeps=args.substeps,
                   bounds=parse_map(args.bounds, "--bounds", interval, example="Ks=10:500,Mc=0.1:", allow_empty=True),
                   max_iter=args.max_iter, tol=args.tol, **({} if args.starts is None else {"starts": args.starts}),
                   **({} if args.prior is None else {"prior": args.prior}),
                   **({} if args.prior_sd is None else {"prior_sd": args.prior_sd}))
    # one status line on stderr once the command runs over a second, from the reading of the logs on
    with Progress("fit", start=f"reading {len(args.logs) if lab is None else len(lab.logs)} log(s)") as show:
        logs = read_logs(args.logs, args) if lab is None else lab.train
        samples = sum(log.n for log in logs)
        show(f"cross-validating {len(logs)} runs ({samples} samples)" if args.cv else
             f"setting up the fit of {', '.join(free)} to {len(logs)} log(s), {samples} samples")
        points = _sine_points(lab, show)
        if args.cv:
            cv = _cross_validate(args, logs, options, show, lab, points)
            result = cv.refit
        else:
            joined = args.shooting == "multiple" and not args.unjoined and args.objective == "simulation"
            result = fit(logs, callback=lambda it, cost, gap: show(
                f"iteration {it}: cost {cost:.6g}" + (f", max gap {gap:.2g}" if joined else "")), **options)
            if points is not None and result.usable:
                show(f"refining by the frequency-response points of {len(lab.sines)} sine run(s)")
                result = with_frequency_points(result, points)
    if args.plot:
        save_figure(result.plot(), args.plot)
    if args.json:
        print_json({**cv.to_dict(), "refit": result.to_dict(cli=True)} if args.cv else result.to_dict(cli=True))
    else:
        if args.cv:
            folds = "leave-one-group-out" if cv.groups else "leave-one-run-out"
            print(f"{folds} cross-validation over {len(cv.runs)} runs, {args.horizon:g} s-ahead prediction "
                  f"fit (%, windows every {args.spacing:g} s)"
                  + (f"; {len(cv.extra) - len(cv.still)} velocity-only log(s) in every fit"
                     if len(cv.extra) > len(cv.still) else "")
                  + (f"; {', '.join(cv.still)} in every fit, never scored (no cart moved measurably)"
                     if cv.still else "")
                  + (f"; {len(lab.sines)} sine run(s) as frequency-response points in every fit" if points is not None else "")
                  + (f"; test {', '.join(cv.test_runs)} scored apart, never used to choose" if cv.test_runs else "")
                  + (f"; no other candidate fitted every fold: the fallback {', '.join(cv.fallback)} tried"
                     if cv.fallback else ""))
            print(cv.table())
            print(f"best: {cv.best} (means within {cv.tie:g} points of the best tie; the first listed wins)")
            print(f"refit of {cv.best} on all runs: {cv.recipe_text()}")
        print(format_report(result, cli=True))
    if args.out:
        sources = args.logs + list(args.extra or ()) if lab is None else [str(e.path) for e in lab.logs
                                                                           if e.role == "train"]
        _write_fitted(result, args.out, args.force, sources)
    return 0 if result.usable else 1


def _sine_points(lab: LabSet | None, show: Progress) -> Measurement | None:
    """The frequency response of the sine runs of `lab` (``kind = "sine"``); None when it has none."""
    if lab is None or not lab.sines:
        return None
    # The command's work, not its --help.
    from estimation.frequency.measure import measure  # noqa: PLC0415

    show(f"measuring the frequency response of {len(lab.sines)} sine run(s)")
    return measure(lab.sines, method="sine")


def _cross_validate(args: argparse.Namespace, logs: list[Log], options: dict[str, Any],
                    show: Progress, lab: LabSet | None,
                    points: Measurement | None = None) -> CrossValidation:
    """``fit --cv``: the candidates (``--candidates``) compared on `logs` with the ``--extra``,
    ``--test`` and ``--reference`` of `args`, on ``--workers`` processes; with a lab set `lab`
    its velocity-only training logs are in every fit (never scored), its test logs scored
    apart, and its groups held out whole (``--folds groups``, the default); the frequency-response
    `points` of its sine runs refine every fit (never scored)."""
    # The command's work, not its --help.
    from estimation.selection.candidates import recipe_candidates, select_candidates  # noqa: PLC0415
    from estimation.selection.crossval import cross_validate  # noqa: PLC0415

    if lab is None:
        extra, test, groups = read_logs(list(args.extra or ()), args), read_logs(list(args.test or ()), args), None
    else:
        extra = [log for log in logs if log.xc is None and log.x2 is None]
        logs = [log for log in logs if log.xc is not None or log.x2 is not None]
        test = [log for log in lab.test if log.xc is not None or log.x2 is not None]
        groups = lab.groups(logs) if args.folds != "runs" else None
    candidates, fallback = recipe_candidates(), recipe_candidates(fallback=True)
    fallback = {name: opts for name, opts in fallback.items() if name not in candidates}
    if args.candidates is not None:  # exactly those named, the extended-model recipes too
        fallback = {}
        candidates = select_candidates(recipe_candidates(extended=True, fallback=True),
                                       parse_list(args.candidates, "--candidates", example="stick-slip,smooth-coulomb"))
    references = {model.name: model for model in (load_model(m, options["input"]) for m in args.reference or ())}
    # by default cross_validate's own pool, sized by the chains of fits it runs
    executor = None if args.workers is None else InProcess() if args.workers == 1 else ProcessPool(args.workers)
    with executor or contextlib.nullcontext():
        return cross_validate(logs, candidates, extra=extra, test=test, references=references, horizon=args.horizon,
                              spacing=args.spacing, common=options, executor=executor, groups=groups, points=points,
                              fallback=fallback, callback=lambda done, total, name, what, score: show.count(
                                  done, total, f"{name}, {what}: " + (", ".join(f"{k} {v:.1f} %" for k, v in score.items())
                                                                      or "failed"), "fit"))


def _write_fitted(result: FitResult, path: str, force: bool, logs: list[str]) -> None:
    """Write the fitted model to `path` when the fit is usable (:meth:`FitResult.to_model`: with
    the `logs` it came from); an unusable one only with `force`, marked by an ``unusable_fit``
    entry (which ``--params`` refuses)."""
    if result.usable:
        result.to_model(path, logs).save(path)
        progress(f"wrote {path}")
    elif force:  # the estimates may be outside the physical ranges: written as numbers, unchecked
        data = result.params.to_dict()
        data.update({k: v for k, v in result.estimates.items() if k in data})
        for mass in ("Mc", "Mc2"):
            if mass in result.estimates:
                data[f"{mass}_offset"] += result.estimates[mass] - getattr(result.params, mass)
        data = {"input": result.input, "units": field_units(result.input), **data,
                "unusable_fit": {"status": result.status, "why": result.why_unusable()}}
        atomic_write_text(path, json.dumps(jsonable(data), indent=2, ensure_ascii=False, allow_nan=False) + "\n")
        warn(f"wrote {path} from an UNUSABLE fit (--force), marked 'unusable_fit' in the file")
    else:
        warn(f"{path} not written: the fit is unusable (--force writes it, marked)")
