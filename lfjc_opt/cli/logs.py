"""``lfjc-opt plot``: look at a recording (its figure and a summary of its columns), optionally
resampled, detrended or low-passed first, as MATLAB's ``plot(iddata)`` does."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from lfjc_opt.cli.argtypes import bounded_int, positive_float
from lfjc_opt.cli.log_options import add_log_options, read_logs
from lfjc_opt.cli.outputs import print_json, save_figure
from lfjc_opt.errors import LogError
from lfjc_opt.io.files import figure_formats
from lfjc_opt.io.log import Log, read_csv_table
from lfjc_opt.io.operations import DETREND_KINDS
from lfjc_opt.plotting import RUN_COLUMNS

#: SI unit of each log column.
COLUMN_UNITS = {"t": "s", "vm": "V", "xc": "m", "x2": "m", "dxc": "m/s", "dx2": "m/s"}


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``plot`` to the CLI's subparsers `sub`."""
    p = sub.add_parser("plot", help="figure and summary of a log (CSV or .mat), optionally resampled, "
                                    "detrended or low-passed")
    p.add_argument("log", metavar="LOG", help="log, CSV or .mat (t, vm and any of xc, x2, dxc, dx2)")
    add_log_options(p)
    grid = p.add_mutually_exclusive_group()
    grid.add_argument("--decimate", type=bounded_int(1, 1_000_000), default=None, metavar="Q",
                      help="keep every Q-th sample after an anti-alias filter (the input averaged over each Q)")
    grid.add_argument("--resample", type=positive_float, default=None, metavar="TS",
                      help="resample to this sample time (s)")
    p.add_argument("--detrend", choices=DETREND_KINDS, default=None, help="remove each signal's mean or line")
    p.add_argument("--lowpass", type=positive_float, default=None, metavar="HZ",
                   help="zero-phase low-pass of the signals at this cut-off (Hz)")
    p.add_argument("--out", required=True, metavar="FIG", help="the figure to write (PNG, PDF, SVG, …)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=_plot, out_suffixes=lambda args: tuple(f".{s}" for s in figure_formats()))


def column_summary(log: Log) -> dict[str, dict[str, Any]]:
    """Per column of `log`: its SI ``unit`` and its ``min``, ``max`` and ``mean``."""
    return {name: {"unit": COLUMN_UNITS[name], "min": float(np.min(values)), "max": float(np.max(values)),
                   "mean": float(np.mean(values))}
            for name in log.columns for values in (log.signal(name),)}


def run_columns(path: str, log: Log) -> dict[str, np.ndarray]:
    """The closed-loop columns (:data:`lfjc_opt.plotting.RUN_COLUMNS`: ``r``, ``disturbance``,
    ``d_hat``) of the CSV file `path` that `log` was read from, on `log`'s samples (interpolated
    in time when the log was resampled or cut); none for a ``.mat`` file or a plain log. The
    file is read in SI units, as ``lfjc-opt mpc --out`` writes it."""
    if Path(path).suffix.lower() != ".csv":
        return {}
    header, data, _ = read_csv_table(Path(path))
    if "t" not in header:
        return {}
    t = data[:, header.index("t")]
    return {name: np.interp(log.t, t, data[:, header.index(name)]) for name in RUN_COLUMNS if name in header}


def _plot(args: argparse.Namespace) -> int:
    (log,) = read_logs([args.log], args)
    done = []
    steps = (("--decimate", args.decimate, lambda x, q: x.decimate(q), "decimated by {}"),
             ("--resample", args.resample, lambda x, ts: x.resample(ts), "resampled to {:g} s"),
             ("--detrend", args.detrend, lambda x, kind: x.detrend(kind), "detrended ({})"),
             ("--lowpass", args.lowpass, lambda x, hz: x.filter(hz), "low-passed at {:g} Hz"))
    for option, value, apply, note in steps:
        if value is not None:
            try:
                log = apply(log, value)
            except LogError as exc:
                raise LogError(f"{option} {value}: {exc}") from exc
            done.append(note.format(value))
    summary = column_summary(log)
    if args.json:
        print_json({"name": log.name, "samples": log.n, "Ts": log.Ts, "duration": float(log.t[-1] - log.t[0]),
                    "description": log.description, "columns": summary})
    else:
        print(f"{args.log}: {log.n} samples at {1.0 / log.Ts:.6g} Hz over {log.t[-1] - log.t[0]:.6g} s")
        for line in log.description.splitlines():
            print(f"  {line}")
        print(f"  {'column':<7}{'unit':<6}{'min':>12}{'max':>12}{'mean':>12}")
        for name, row in summary.items():
            print(f"  {name:<7}{row['unit']:<6}{row['min']:>12.5g}{row['max']:>12.5g}{row['mean']:>12.5g}")
    fig = log.plot(extra={} if args.columns or args.units else run_columns(args.log, log))
    if done:
        top = fig.axes[0]
        top.set_title(f"{top.get_title()}\n{', '.join(done)} (see the summary)", fontsize=10)
        fig.tight_layout()
    save_figure(fig, args.out)
    return 0
