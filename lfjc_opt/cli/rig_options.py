"""Options that name a rig: ``--params`` (a rig file, a fitted model or a preset) and the
rigs a command builds from it."""

from __future__ import annotations

import argparse
from pathlib import Path

from lfjc_opt.errors import ParameterError
from lfjc_opt.rig.model_files import load_model
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.presets import PRESETS
from lfjc_opt.rig.rig_model import RigModel

#: What ``--params`` takes, for the help texts.
PARAMS_HELP = f"rig parameters: a JSON file or a preset ({', '.join(PRESETS)})"


def add_params_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--params FILE`` to `parser` (a rig JSON or a preset's name; the handout's rig when absent)."""
    parser.add_argument("--params", metavar="FILE", help=f"{PARAMS_HELP}; default: the handout's rig")


def model_from_args(args: argparse.Namespace, default_input: str = "voltage") -> RigModel:
    """The rig named by ``--params`` (a file or a preset, :func:`lfjc_opt.rig.model_files.load_model`)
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
    """The rig `source` (a file or a preset, :func:`lfjc_opt.rig.model_files.load_model`; the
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
