"""Helpers shared by the command-line subcommands of every package."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np

from lfjc_opt.parameters import Parameters

__all__ = ["add_params_option", "params_from_args", "print_json", "jsonable", "progress"]


def add_params_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--params FILE`` to `parser` (a Parameters JSON; the handout's rig when absent)."""
    parser.add_argument("--params", metavar="FILE", help="rig parameters (JSON); default: the handout's rig")


def params_from_args(args: argparse.Namespace) -> Parameters:
    """The rig named by ``--params``, or the handout's."""
    return Parameters.load(args.params) if args.params else Parameters.handout()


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
