"""Options that read logs: ``--columns``, ``--units``, ``--start`` and ``--stop``, and reading
the log files a command names with them."""

from __future__ import annotations

import argparse

from lfjc_opt.cli.argtypes import finite_float
from lfjc_opt.cli.values import parse_map
from lfjc_opt.errors import LogError
from lfjc_opt.io.log import Log
from lfjc_opt.io.readers import read_log


def add_log_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--columns``, ``--units``, ``--start`` and ``--stop`` to `parser`: how to read the
    logs' names and units, and which part of them to keep."""
    parser.add_argument("--columns", metavar="MAP", default=None,
                        help="our names to the file's, e.g. vm=u,xc=x1,x2=x2 (CSV headers or .mat variables)")
    parser.add_argument("--units", metavar="MAP", default=None,
                        help="units of the file's columns when not SI, e.g. xc=mm,x2=counts,t=ms")
    parser.add_argument("--start", type=finite_float, default=None, metavar="S",
                        help="keep the logs from this time on (s, on the log's clock); default: the first sample")
    parser.add_argument("--stop", type=finite_float, default=None, metavar="S",
                        help="keep the logs up to this time (s); default: the last sample")


def read_logs(paths: list[str], args: argparse.Namespace) -> list[Log]:
    """Read the log files `paths` (CSV or .mat) with the mapping given by ``--columns``/``--units`` in `args`,
    trimmed to ``--start``/``--stop`` (`Log.trim`)."""
    columns = parse_map(args.columns, "--columns", example="vm=u,xc=x1,x2=x2", allow_empty=True)
    units = parse_map(args.units, "--units", example="xc=mm,x2=mm,t=ms", allow_empty=True)
    start, stop = getattr(args, "start", None), getattr(args, "stop", None)
    logs = []
    for path in paths:
        log = read_log(path, columns=columns, units=units)
        if start is not None or stop is not None:
            try:
                log = log.trim(start, stop)
            except LogError as exc:
                raise LogError(f"--start/--stop on {path}: {exc}") from exc
        logs.append(log)
    return logs
