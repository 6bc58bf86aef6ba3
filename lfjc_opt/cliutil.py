"""Helpers shared by the command-line subcommands of every package."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np

from lfjc_opt.errors import LogError
from lfjc_opt.log import Log
from lfjc_opt.parameters import Parameters
from lfjc_opt.readers import read_log

__all__ = [
    "add_params_option", "params_from_args", "add_log_options", "read_logs", "print_json", "jsonable",
    "progress", "save_figure",
]


def add_params_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--params FILE`` to `parser` (a Parameters JSON; the handout's rig when absent)."""
    parser.add_argument("--params", metavar="FILE", help="rig parameters (JSON); default: the handout's rig")


def params_from_args(args: argparse.Namespace) -> Parameters:
    """The rig named by ``--params``, or the handout's."""
    return Parameters.load(args.params) if args.params else Parameters.handout()


def add_log_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--columns`` and ``--units`` to `parser`: how to read the logs' names and units."""
    parser.add_argument("--columns", metavar="MAP", default=None,
                        help="our names to the file's, e.g. vm=u,xc=x1,x2=x2 (CSV headers or .mat variables)")
    parser.add_argument("--units", metavar="MAP", default=None,
                        help="units of the file's columns when not SI, e.g. xc=mm,x2=counts")


def _mapping(text: str | None, option: str) -> dict[str, str]:
    if not text:
        return {}
    pairs = [item.split("=", 1) for item in text.split(",") if item.strip()]
    bad = [item for item, pair in zip(text.split(","), pairs) if len(pair) != 2]
    if bad:
        raise LogError(f"{option} takes name=value pairs separated by commas, got {bad[0]!r}")
    return {k.strip(): v.strip() for k, v in pairs}


def read_logs(paths: list[str], args: argparse.Namespace) -> list[Log]:
    """Read the log files `paths` (CSV or .mat) with the mapping given by ``--columns``/``--units`` in `args`."""
    columns, units = _mapping(args.columns, "--columns"), _mapping(args.units, "--units")
    return [read_log(path, columns=columns, units=units) for path in paths]


def save_figure(fig: Any, path: str) -> None:
    """Save the matplotlib Figure `fig` to `path` (format from its suffix) and say so on stderr."""
    fig.savefig(path, dpi=120)
    progress(f"wrote {path}")


def jsonable(obj: Any) -> Any:
    """`obj` with numpy scalars/arrays (nested in dicts, lists, tuples) turned into plain JSON types."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def print_json(obj: Any) -> None:
    """Print one JSON object on standard output."""
    print(json.dumps(jsonable(obj), indent=2))


def progress(message: str) -> None:
    """Report progress of a long command: `message` on standard error."""
    print(message, file=sys.stderr, flush=True)
