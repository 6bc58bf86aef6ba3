"""What a command writes: its output files checked before the work, the note of those it
replaced, output folders, figures and JSON on standard output."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from lfjc_opt.cli.messages import progress
from lfjc_opt.errors import OutputError
from lfjc_opt.io.files import check_output, figure_formats, same_file, write_figure


def input_files(args: argparse.Namespace) -> list[str]:
    """The files a parsed command reads: its ``log``/``logs``/``extra`` arguments, ``--params``,
    ``--plant``, ``--reference`` and ``simulate --input``."""
    found: list[str] = []
    for name in ("log", "logs", "extra", "params", "plant", "reference", "command_file"):
        value = getattr(args, name, None)
        found += [value] if isinstance(value, str) else list(value or [])
    return found


def check_output_files(args: argparse.Namespace) -> dict[str, tuple[int, int]]:
    """Check the output files of a parsed command before it starts work.

    ``--plot`` must name a figure format matplotlib writes; ``--out`` a suffix among the
    command's ``out_suffixes`` default (any when absent; a command whose ``--out`` is a folder
    sets ``out_suffixes`` to ``"folder"``, and one whose ``--out`` depends on other options to a
    function of the parsed `args` giving either). Neither may be an input file.

    Returns
    -------
    dict
        The outputs that exist already, each with its (device, inode): pass it to
        `note_replaced` after the command to say which were replaced.

    Raises
    ------
    OutputError
        Naming the option, the file and the reason (over an input, unsupported format, no folder).
    """
    inputs = input_files(args)
    plot = getattr(args, "plot", None)
    outputs: list[tuple[str, str, tuple[str, ...] | None]] = []
    if plot is not None:
        outputs.append(("--plot", plot, tuple(f".{s}" for s in figure_formats())))
    out, suffixes = getattr(args, "out", None), getattr(args, "out_suffixes", None)
    if callable(suffixes):
        suffixes = suffixes(args)
    if out is not None and suffixes != "folder":
        outputs.append(("--out", out, suffixes))
    if plot and out and same_file(plot, out):
        raise OutputError(f"--plot and --out name the same file {plot!r}")
    existing = file_identities([path for option, path, allowed in outputs
                                if check_output(path, inputs=inputs, suffixes=allowed, what=option)])
    for option, path, _ in outputs:
        if path in existing and _is_stdout(existing[path]):
            raise OutputError(f"{option} {path!r} is where standard output goes: the file would replace "
                              "what the command prints; choose another file")
    return existing


def file_identities(paths: list[str]) -> dict[str, tuple[int, int]]:
    """The (device, inode) of each of `paths` that exists, before a command writes them: pass
    it to `note_replaced` afterwards."""
    existing: dict[str, tuple[int, int]] = {}
    for path in paths:
        try:
            stat = os.stat(path)
        except OSError:
            continue
        existing[str(path)] = (stat.st_dev, stat.st_ino)
    return existing


def _is_stdout(identity: tuple[int, int]) -> bool:
    """Whether the file of (device, inode) `identity` is the one standard output is redirected to."""
    try:
        out = os.fstat(sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # no real file behind stdout (a test's capture)
        return False
    return (out.st_dev, out.st_ino) == identity


def note_replaced(existing: dict[str, tuple[int, int]]) -> None:
    """Say on standard error which of the `existing` outputs (from `check_output_files`) a command
    replaced: an atomic write gives the path a new file, so a changed inode tells."""
    for path, identity in existing.items():
        try:
            stat = os.stat(path)
        except OSError:
            continue
        if (stat.st_dev, stat.st_ino) != identity:
            print(f"lfjc-opt: note: replaced the existing file {path}", file=sys.stderr)


def output_folder(path: str, option: str = "--out") -> Path:
    """The folder `path` an option writes into, made when absent (its parent must exist).

    Raises
    ------
    OutputError
        When `path` is a file, or its parent folder does not exist.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{option} {path!r} is a file; it must be a folder")
    if not folder.exists():
        if not folder.parent.is_dir():
            raise OutputError(f"{option} {path!r}: folder {str(folder.parent)!r} does not exist")
        folder.mkdir()
    return folder


def save_figure(fig: Any, path: str) -> None:
    """Save the matplotlib Figure `fig` to `path` (format from its suffix) atomically and say so on stderr."""
    write_figure(fig, path)
    progress(f"wrote {path}")


def jsonable(obj: Any) -> Any:
    """`obj` with numpy scalars/arrays (nested in dicts, lists, tuples) turned into plain JSON
    types; a non-finite float (NaN, ±inf: a run that never settled, an undefined error) becomes
    None (JSON ``null``), since strict JSON has no such numbers."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def print_json(obj: Any) -> None:
    """Print one strict JSON object on standard output (non-finite numbers as ``null``)."""
    print(json.dumps(jsonable(obj), indent=2, allow_nan=False))
