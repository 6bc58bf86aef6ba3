"""``lfjc-opt robustness``: the MPC and the clipped LQR on many rigs around a fit or a nominal rig."""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lfjc_opt.checks import as_matrix, require_finite, require_nonnegative
from lfjc_opt.cli.argtypes import bounded_int, finite_float, positive_float
from lfjc_opt.cli.messages import Progress, progress, warn
from lfjc_opt.cli.outputs import jsonable, print_json
from lfjc_opt.cli.rig_options import add_params_option
from lfjc_opt.cli.values import fraction, nonnegative, parse_list, parse_map
from lfjc_opt.errors import LfjcError, OutputError, ParameterError
from lfjc_opt.io.files import atomic_folder, atomic_open, atomic_write_text, csv_cell, read_json, write_figure
from lfjc_opt.model.eom import PARAMETER_UNITS, unit_for_input
from lfjc_opt.parallel.executors import DaskCluster, InProcess, ProcessPool, default_workers
from lfjc_opt.rig.model_files import load_model
from lfjc_opt.rig.parameters import UNITS, Parameters
from lfjc_opt.rig.rig_model import RigModel
from lfjc_opt.rig.sampling import box_parameters, rig_values, sample_parameters, with_values
from mpc.cli.options import check_step, model_with_vmax, rig_from_args
from mpc.robustness.options import MAX_RIGS, SCENARIOS

if TYPE_CHECKING:
    from mpc.robustness.summary import RobustnessResult

#: Output files written into ``--out DIR``.
OUTPUTS = {"summary": "summary.json", "samples": "samples.csv", "plot": "robustness.png"}
#: Rows of the printed table (figures that follow from the inputs alone): metric, label, unit
#: (SI). The timing figures are printed on a line of their own.
_ROWS = (("overshoot", "overshoot", "%"), ("settling_time", "settling time", "s"), ("iae", "IAE x2", "m·s"),
         ("peak_deflection", "peak deflection", "m"), ("peak_position", "peak position", "m"),
         ("time_saturated", "time saturated", "s"), ("limit_violations", "limit violations", "samples"),
         ("fallbacks", "fallbacks", "steps"))
_METRIC_UNITS = {metric: unit for metric, _, unit in _ROWS}
#: SI unit of a rig quantity a study varies (fields and the derived masses; read for the input kind).
_RIG_UNITS = {**UNITS, **PARAMETER_UNITS}


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``robustness`` to the CLI's subcommands `sub`."""
    p = sub.add_parser("robustness", help="Monte-Carlo closed loop: MPC vs clipped LQR on rigs drawn around a "
                       "fit (its covariance), a box around a rig, or a list of rigs")
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--fit", metavar="FIT.json", help="a fitted model (the file `lfjc-opt fit --out` writes: "
                        "its input kind and limit, drawn from its robust covariance) or the JSON of `lfjc-opt fit "
                        "--json`: the controllers use its estimates, the rigs are drawn from its covariance (the rest "
                        "of the rig: --params, else the rig the fit started from)")
    source.add_argument("--spread", metavar="MAP", help="a box of relative half-widths around the rig, "
                        "e.g. Ks=5%%,Mc2=10%% (or fractions: Ks=0.05)")
    source.add_argument("--rigs", metavar="RIGS.json", help="a JSON list of rigs, each a Parameters object "
                        "(any subset of fields, the rest from the nominal rig)")
    add_params_option(p)
    p.add_argument("--n", type=bounded_int(1, MAX_RIGS), default=1000,
                   help=f"number of rigs drawn (--fit, --spread), at most {MAX_RIGS}")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws and of the sensor noise")
    p.add_argument("--scenario", choices=tuple(SCENARIOS), default="step",
                   help="step; switches (target ±step every second); disturbance (1 V input offset at 2 s)")
    p.add_argument("--step", type=finite_float, default=None, help="load-cart target step (m); default 0.1")
    p.add_argument("--duration", type=finite_float, default=None, help="run length (s); default: the scenario's")
    p.add_argument("--Ts", type=positive_float, default=0.01, help="sample time (s)")
    p.add_argument("--N", type=int, default=50, help="MPC horizon (samples)")
    p.add_argument("--vmax", type=finite_float, default=None, help="voltage limit (V); default: the rig's v_max")
    p.add_argument("--x-max", type=finite_float, default=None, help="MPC soft position limit (m); default: none")
    p.add_argument("--deflection-max", type=finite_float, default=None, help="MPC soft deflection limit (m)")
    p.add_argument("--coulomb", metavar="F1,F2", default=None,
                   help="Coulomb friction (N) of the IP02 and load carts on every true rig")
    p.add_argument("--offset-free", action="store_true", help="estimate an input disturbance (always on for "
                   "the disturbance scenario)")
    p.add_argument("--executor", choices=("process", "dask", "inprocess"), default=None,
                   help="process pool (default), Dask (default with --scheduler), or this process")
    p.add_argument("--workers", type=int, default=None, help=f"processes; default: the cores ({default_workers()})")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="Dask scheduler, e.g. tcp://HOST:8786 (default: a LocalCluster of --workers)")
    p.add_argument("--chunk", type=int, default=20, help="rigs per task (the controllers are built once per task)")
    p.add_argument("--out", metavar="DIR", help=f"write {', '.join(OUTPUTS.values())} into this folder")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_robustness, out_suffixes="folder")


def read_fit(path: str) -> tuple[list[str], np.ndarray, np.ndarray, RigModel | Parameters | None]:
    """Names, estimates (p,), covariance (p, p) and the rig from the file `path`: a fitted model
    (the file of ``lfjc-opt fit --out``: its fit's estimates and robust covariance, and the
    fitted model with its input kind and limit), or the JSON of ``lfjc-opt fit --json``.

    A fitted model's covariance is its fit's robust one; for the JSON of ``fit --json`` it is the
    file's ``covariance`` when present (ordered as ``estimates``), else
    ``diag(stderr) correlation diag(stderr)``, and the rig is the one it started from, its
    ``base_params`` (None when absent). Every value is read strictly: numbers must be JSON
    numbers (``true`` or ``"160"`` are not), standard errors non-negative.

    Raises
    ------
    ParameterError
        The file cannot be read, is not such a JSON, holds a value that is not what it must be
        (naming it), or the fit is not usable (not converged).
    """
    data = read_json(path, "fit file", ParameterError)
    if isinstance(data, dict) and "fit" in data:
        model = load_model(path)
        info = model.fit
        if not info.sampleable:
            raise ParameterError(f"fit file {path!r}: the fitted model has no finite covariance to draw rigs from "
                                 f"(status {info.status!r})")
        return list(info.free), np.array([info.estimates[n] for n in info.free]), info.covariance, model
    missing = [k for k in ("estimates", "stderr") if not isinstance(data, dict) or k not in data]
    if missing or ("correlation" not in data and "covariance" not in data):
        raise ParameterError(f"fit file {path!r} lacks {missing or ['correlation or covariance']}; "
                             "expected the JSON printed by `lfjc-opt fit --json`")
    if data.get("converged") is False or data.get("usable") is False:
        raise ParameterError(f"fit file {path!r}: the fit did not converge (status {data.get('status')!r}); "
                             "its uncertainty says nothing about the rig")
    try:
        estimates = _numbers(data["estimates"], "estimates", None)
        names = list(estimates)
        mean = np.array(list(estimates.values()))
        if "covariance" in data:
            cov = as_matrix(data["covariance"], (len(names), len(names)), "covariance")
        else:
            std = np.array(list(_numbers(data["stderr"], "stderr", names).values()))
            cov = np.outer(std, std) * as_matrix(data["correlation"], (len(names), len(names)), "correlation")
    except LfjcError as exc:
        raise ParameterError(f"fit file {path!r}: {exc}") from None
    base = data.get("base_params")
    if base is not None and not isinstance(base, dict):
        raise ParameterError(f"fit file {path!r}: base_params must be an object of rig fields, got {base!r}")
    return names, mean, cov, Parameters.from_dict(base) if base is not None else None


def _numbers(values: Any, what: str, names: list[str] | None) -> dict[str, float]:
    """`values`, a JSON object of name -> number, as floats (the `names`, in that order, when
    given); a standard error must be non-negative."""
    if not isinstance(values, dict) or not values:
        raise ParameterError(f"{what} must be a non-empty object of name: number, got {values!r}")
    if names is not None and sorted(values) != sorted(names):
        raise ParameterError(f"{what} names {sorted(values)}, the estimates {sorted(names)}")
    check = require_nonnegative if what == "stderr" else require_finite
    return {k: check(f"{what} of {k}", values[k]) for k in (names or list(values))}


def _rigs(args: argparse.Namespace, base: RigModel) -> tuple[RigModel, list[Any]]:
    """The nominal model (with its input kind and limit) and the true rigs asked for."""
    if args.fit:
        names, mean, cov, started = read_fit(args.fit)
        fitted = started if isinstance(started, RigModel) or started is None else RigModel(started)
        if fitted is not None and not args.params:
            base = model_with_vmax(fitted, args.vmax, f"--fit {args.fit}")
        elif isinstance(started, RigModel) and base.input != started.input:
            raise ParameterError(f"--params {args.params} is {base.description}, but --fit {args.fit} is "
                                 f"{started.description}: give a rig of the fit's input kind")
        nominal = dataclasses.replace(base, params=with_values(base.params, dict(zip(names, mean))), fit=None)
        rigs: list[Any] = sample_parameters(base.params, names, mean, cov, args.n, args.seed)
    elif args.spread is not None:
        nominal, rigs = base, box_parameters(base.params, parse_map(args.spread, "--spread", fraction,
                                                                    example="Ks=10%,Mc2=10%"), args.n, args.seed)
    else:
        nominal, rigs = base, _read_rigs(args.rigs)
    if args.coulomb:
        f1, f2 = parse_list(args.coulomb, "--coulomb", nonnegative, count=2, example="1.0,0.2 (N)", unique=False)
        rigs = [dataclasses.replace(r, Fcoul1=f1, Fcoul2=f2) if isinstance(r, Parameters)
                else {**r, "Fcoul1": f1, "Fcoul2": f2} for r in rigs]
    return nominal, rigs


def _read_rigs(path: str) -> list[dict[str, float]]:
    """The rigs of the file `path`: a JSON list of objects, each the quantities that differ from
    the nominal rig (``{}`` is the nominal rig; names and numbers checked here, naming the rig
    and the key); an optional ``"units"`` entry, as a saved rig file has, must give SI units."""
    data = read_json(path, "rigs file", ParameterError)
    if not isinstance(data, list) or not data or not all(isinstance(r, dict) for r in data):
        raise ParameterError(f"rigs file {path!r} must hold a non-empty JSON list of objects (one per rig)")
    rigs = []
    for i, rig in enumerate(data):
        units = rig.get("units", {})
        try:
            if not isinstance(units, dict) or any(UNITS.get(k, object()) != v for k, v in units.items()):
                raise ParameterError(f"'units' must give rig fields their SI units (e.g. 'Ks': {UNITS['Ks']!r}), "
                                     f"got {units!r}")
            rigs.append(rig_values({k: v for k, v in rig.items() if k != "units"}))
        except ParameterError as exc:
            raise ParameterError(f"rigs file {path!r}, rig {i}: {exc}") from None
    return rigs


def _executor(args: argparse.Namespace) -> Any:
    kind = args.executor or ("dask" if args.scheduler else "process")
    if args.scheduler and kind != "dask":
        raise ParameterError("--scheduler is a Dask scheduler address: use it with --executor dask")
    if kind == "dask":
        return DaskCluster(args.scheduler, args.workers)
    return ProcessPool(args.workers) if kind == "process" else InProcess()


def _out_folder(args: argparse.Namespace) -> Path | None:
    """The folder ``--out`` names (a symbolic link's target), checked before any work: its
    parent must be a writable folder, and an existing folder may hold only a previous run's
    files (it is replaced as a whole)."""
    if args.out is None:
        return None
    if not args.out:
        raise OutputError("--out is empty: give a folder name")
    folder = Path(os.path.realpath(args.out))
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"--out {args.out!r} is a file; it must be a folder")
    if not folder.parent.is_dir():
        raise OutputError(f"--out {args.out!r}: folder {str(folder.parent)!r} does not exist")
    if not os.access(folder.parent, os.W_OK):
        raise OutputError(f"--out {args.out!r}: folder {str(folder.parent)!r} is not writable")
    for path in (p for p in (args.fit, args.rigs, args.params) if p):
        if Path(os.path.realpath(path)).is_relative_to(folder):
            raise OutputError(f"--out {args.out!r} holds the input {path!r} and is replaced as a whole; "
                              "choose another folder")
    if folder.is_dir():
        foreign = sorted(set(os.listdir(folder)) - set(OUTPUTS.values()))
        if foreign:
            raise OutputError(f"--out {args.out!r} holds files other than a robustness run's "
                              f"({', '.join(foreign[:5])}{', …' if len(foreign) > 5 else ''}); it is replaced as "
                              "a whole, so give a new or empty folder")
    return folder


def _robustness(args: argparse.Namespace) -> int:
    # The command's work, not its --help.
    from mpc.closedloop.loop import closed_loop_samples  # noqa: PLC0415
    from mpc.robustness.scenario import Scenario  # noqa: PLC0415
    from mpc.robustness.study import RobustnessSettings, run_robustness  # noqa: PLC0415

    base = rig_from_args(args)
    if args.step is not None:
        check_step(args.step, base.params)
    folder = _out_folder(args)
    changes = {k: v for k, v in (("step", args.step), ("duration", args.duration)) if v is not None}
    scenario = Scenario.named(args.scenario, **changes)
    settings = RobustnessSettings(Ts=args.Ts, N=args.N, x_max=args.x_max, deflection_max=args.deflection_max,
                                  offset_free=True if args.offset_free else None)
    closed_loop_samples(scenario.duration, settings.Ts)   # a run's length, before any rig is drawn
    what = f"reading the rigs of {args.rigs}" if args.rigs else f"drawing {args.n} rigs"
    with Progress("robustness", delay=0.5, start=what) as bar:
        nominal, rigs = _rigs(args, base)
        bar.update(f"building the controllers for {len(rigs)} rigs")
        with _executor(args) as executor:
            result = run_robustness(nominal, rigs, scenario, settings, executor=executor, seed=args.seed,
                                    chunk_size=args.chunk,
                                    progress=lambda done, total: bar.count(done, total, f"{scenario.name} scenario", "rig"))
    if folder is not None:
        _write(result, folder)
    if args.json:
        print_json(result.to_dict())
    else:
        print(_report(result))
    if not result.ok:
        warn(f"none of the {len(result.samples)} rigs ran (see the failures): no figure drawn; exit status 1")
        return 1
    return 0


def _write(result: RobustnessResult, folder: Path) -> None:
    """Write the run's files into `folder` as a whole (:func:`lfjc_opt.io.files.atomic_folder`):
    a reader sees the previous run's set or this one's, never a mix, and no stale figure."""
    with atomic_folder(folder) as staging:
        paths = {key: staging / name for key, name in OUTPUTS.items()}
        atomic_write_text(paths["summary"], json.dumps(jsonable(result.to_dict()), indent=2, ensure_ascii=False,
                                                       allow_nan=False) + "\n")
        with atomic_open(paths["samples"], "w", newline="") as fh:
            csv.writer(fh).writerows([csv_cell(v) for v in row] for row in result.csv_rows())
        if result.ok:
            from mpc.robustness.plotting import plot_robustness  # noqa: PLC0415  (imports matplotlib)

            write_figure(plot_robustness(result), paths["plot"])
    for name in OUTPUTS.values():
        if (folder / name).exists():
            progress(f"wrote {folder / name}")


def _report(result: RobustnessResult) -> str:
    from mpc.robustness.study import CONTROLLERS  # noqa: PLC0415  (the command's work, not its --help)

    counts = result.counts()
    s = result.scenario
    lines = [f"{len(result.samples)} rigs: " + ", ".join(f"{counts[k]} {k}" for k in ("ok", "nonphysical", "error",
                                                                                      "worker lost")),
             f"scenario {s.name}: target {s.step:g} m, {s.duration:g} s; {result.executor} with {result.workers} "
             f"worker(s): {result.seconds:.1f} s, {result.throughput:.0f} closed-loop s per s",
             f"{'':28}" + "".join(f"{c + ': median / p95 / worst':>40}" for c in CONTROLLERS)]
    summary = result.summary()
    for metric, label, unit in _ROWS:
        cells = ["{:>12.4g} {:>12.4g} {:>12.4g}".format(*(summary[c][metric][q] for q in ("median", "p95", "worst")))
                 for c in CONTROLLERS]
        lines.append(f"{f'{label} ({unit})':<28}" + "".join(f"{cell:>40}" for cell in cells))
    lines.append("unstable: " + ", ".join(f"{c} {counts['unstable ' + c]}" for c in CONTROLLERS))
    late = ", ".join(f"{c} " + " / ".join(f"{summary[c]['late_steps'][q]:.4g}" for q in ("median", "p95", "worst"))
                     for c in CONTROLLERS)
    lines.append(f"timing (varies with this machine's load): steps over {result.settings.budget:g} s per rig, "
                 f"median / p95 / worst: {late}")
    if result.ok:
        for metric in ("settling_time", "peak_deflection", "overshoot"):
            (worst,) = result.worst(metric, CONTROLLERS[0], 1)
            rig = ", ".join(f"{k} = {v:.6g} {unit_for_input(_RIG_UNITS.get(k, ''), result.settings.input)}".rstrip()
                            for k, v in worst["values"].items()) \
                or "the nominal rig"
            lines.append(f"worst {metric} (MPC): {worst['value']:.4g} {_METRIC_UNITS[metric]} at rig {worst['index']} ({rig})")
    for failure in result.failures()[:5]:
        lines.append(f"rig {failure['index']}: {failure['status']}: {failure['message']}")
    return "\n".join(lines)
