"""Reading a rig by name: a preset's (:data:`lfjc_opt.rig.presets.PRESETS`) or a rig JSON file's,
with the input kind the file states (a plain `Parameters` file, a force-input rig, a fitted
model with its input limit and fit). Every command that takes ``--params`` reads it here;
`Parameters.load` refuses a force-input file, so a command that drives the motor voltage never
reads one as SI."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

from lfjc_opt.errors import FitStatusWarning, ParameterError
from lfjc_opt.io.files import read_json
from lfjc_opt.model.eom import INPUT_KINDS
from lfjc_opt.rig.fit_info import FitInfo
from lfjc_opt.rig.parameters import Parameters, check_file_format, check_unit_entry
from lfjc_opt.rig.presets import PRESETS, preset
from lfjc_opt.rig.rig_model import RigModel, field_units

__all__ = ["load_model"]

def load_model(source: str | Path, default_input: str = "voltage") -> RigModel:
    """The rig named by `source`: a preset's name (:data:`PRESETS`) or a rig JSON file.

    A file's ``"input"`` entry gives its input kind (`default_input` when it has none, as in a
    file written by `Parameters.save` or by hand); its ``"units"`` entry, when present, must be
    the units of that kind (``field_units``; SI for a file that states no kind). Its
    ``"format"`` must be one this toolkit reads (none: format 1), and its ``"fit"`` entry a
    valid :class:`FitInfo`. A fitted model whose fit's status is not ``"converged"`` is read,
    with a :class:`lfjc_opt.errors.FitStatusWarning` naming the status.

    Parameters
    ----------
    source : str or pathlib.Path
        A preset's name, or the path of a rig file (``Parameters.save``, ``RigModel.save``
        or a fit's output).
    default_input : str
        The input kind of a file that states none: ``"voltage"`` or ``"force"``.

    Returns
    -------
    RigModel
        The rig with its input kind (and, for a fitted model, its fit).

    Raises
    ------
    ParameterError
        An unreadable or invalid file (see `Parameters.from_dict` and `FitInfo`, naming the
        entry), a newer format, an unknown input kind or units that do not match it, or a name
        that is both a preset and a file in this folder.

    Examples
    --------
    >>> from lfjc_opt import load_model
    >>> load_model("handout").input
    'voltage'
    """
    text = str(source)
    if text in PRESETS:
        if Path(text).exists():
            raise ParameterError(f"{text!r} names both the preset rig and a file in this folder: "
                                 f"write ./{text} for the file")
        return preset(text)
    data = read_json(source, "parameter file", ParameterError)
    try:
        model = _from_dict(data, default_input, text)
    except ParameterError as exc:
        raise ParameterError(f"parameter file {text!r}: {exc}") from exc
    if model.fit is not None and model.fit.status == "poorly_determined":
        warnings.warn(f"parameter file {text!r} is a fitted model with a poorly determined damping or friction "
                      f"(status {model.fit.status!r}): see its fit's notes", FitStatusWarning, stacklevel=2)
    elif model.fit is not None and model.fit.status != "converged":
        warnings.warn(f"parameter file {text!r} is a fitted model whose fit did not converge (status "
                      f"{model.fit.status!r}): its values may not describe the rig; refit it before relying on it",
                      FitStatusWarning, stacklevel=2)
    return model


def _from_dict(data: Any, default_input: str, name: str) -> RigModel:
    if not isinstance(data, dict):
        raise ParameterError(f"parameters must be a JSON object, got {type(data).__name__}")
    check_file_format(data)
    data = dict(data)
    stated = data.pop("input", None)
    if stated is not None and stated not in INPUT_KINDS:
        raise ParameterError(f"'input' is {stated!r}; valid kinds: {', '.join(INPUT_KINDS)}")
    check_unit_entry(data.pop("units", {}), field_units(stated or "voltage"))  # a plain file is in SI units
    limit, fit = data.pop("input_limit", None), data.pop("fit", None)
    kind = stated or default_input
    params = Parameters.from_dict(data)
    return RigModel(params, kind, name, None if kind == "voltage" and limit == params.v_max else limit,
                    None if fit is None else FitInfo.from_dict(fit))
