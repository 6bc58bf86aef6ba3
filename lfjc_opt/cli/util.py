"""Helpers shared by the command-line subcommands of every package."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from lfjc_opt.cli.messages import Progress, progress, set_quiet, warn
from lfjc_opt.cli.values import parse_map
from lfjc_opt.errors import LogError, OutputError, ParameterError
from lfjc_opt.io.files import check_output, figure_formats, same_file, write_figure
from lfjc_opt.io.log import Log
from lfjc_opt.io.readers import read_log
from lfjc_opt.rig.models import PRESETS, RigModel, load_model
from lfjc_opt.rig.parameters import Parameters

__all__ = [
    "add_params_option", "params_from_args", "model_from_args", "rig_from_source", "models_from_args",
    "voltage_params", "PARAMS_HELP", "add_log_options", "read_logs", "print_json", "jsonable",
    "progress", "save_figure", "output_folder", "check_output_files", "file_identities", "note_replaced", "input_files", "Progress", "set_quiet", "warn",
    "finite_float", "positive_float", "bounded_int",
]

#: What ``--params`` takes, for the help texts.
PARAMS_HELP = f"rig parameters: a JSON file or a preset ({', '.join(PRESETS)})"


def add_params_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--params FILE`` to `parser` (a rig JSON or a preset's name; the handout's rig when absent)."""
    parser.add_argument("--params", metavar="FILE", help=f"{PARAMS_HELP}; default: the handout's rig")


def model_from_args(args: argparse.Namespace, default_input: str = "voltage") -> RigModel:
    """The rig named by ``--params`` (a file or a preset, :func:`lfjc_opt.rig.models.load_model`)
    with its input kind, or the handout's rig; a file that states no input kind has `default_input`."""
    if not args.params:
        return RigModel(Parameters.handout(), default_input, "handout")
    return load_model(args.params, default_input)


def params_from_args(args: argparse.Namespace) -> Parameters:
    """The voltage-input rig named by ``--params`` (a file or a preset), or the handout's
    (:func:`voltage_params`)."""
    return voltage_params(args.params, "--params")


def voltage_params(source: str | None, option: str = "--params") -> Parameters:
    """The voltage-input rig `source` (a file or a preset) given with the option `option`, or
    the handout's when None.

    Raises
    ------
    ParameterError
        When `source` names a model of another input kind (the lab's force in volt units): its
        values are not SI, and this command drives the motor voltage.
    """
    model = rig_from_source(source)
    if model.input != "voltage":
        raise ParameterError(f"{option} {source}: {model.description}: its values are in volt units, and "
                             f"this command drives the motor voltage; use it with fit, bode, compare, model, mpc, "
                             f"export or robustness, which take a force input")
    return model.params


def rig_from_source(source: str | None, input: str | None = None, option: str = "--params") -> RigModel:
    """The rig `source` (a file or a preset, :func:`lfjc_opt.rig.models.load_model`; the
    handout's when None) with its input kind: a file that states none takes `input` (voltage
    when None).

    Raises
    ------
    ParameterError
        An unreadable rig, or one that states another input kind than `input` (given with
        `option`): its numbers mean that kind's units, so it is refused, not reread.
    """
    if not source:
        return RigModel(Parameters.handout(), input or "voltage", "handout")
    model = load_model(source, input or "voltage")
    if input and model.input != input:
        raise ParameterError(f"--input {input}, but {option} {source} is {model.description}; leave --input out "
                             "to use each model with its own input kind")
    return model


def models_from_args(args: argparse.Namespace) -> dict[str, RigModel]:
    """The rigs of a repeatable ``--params`` (the handout's rig when none), each with its input
    kind (``--input`` for those that state none, :func:`rig_from_source`), by label: a file's
    stem or a preset's name, primed where it repeats."""
    if not args.params:
        return {"handout": rig_from_source(None, args.input)}
    models: dict[str, RigModel] = {}
    for source in args.params:
        label = Path(source).stem
        while label in models:
            label += "'"
        models[label] = rig_from_source(source, args.input)
    return models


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


def input_files(args: argparse.Namespace) -> list[str]:
    """The files a parsed command reads: its ``log``/``logs``/``extra`` arguments, ``--params``,
    ``--plant`` and ``--reference``."""
    found: list[str] = []
    for name in ("log", "logs", "extra", "params", "plant", "reference"):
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


def finite_float(text: str) -> float:
    """argparse type: a finite number (NaN and inf are refused with a clear message); `text` is the option's value."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0; `text` is the option's value."""
    value = finite_float(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} is not positive")
    return value


def bounded_int(low: int, high: int) -> Callable[[str], int]:
    """argparse type: an integer within ``[low, high]`` (a size to check before allocating)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value} is outside [{low}, {high}]")
        return value
    parse.__name__ = "integer"
    return parse
