"""A rig with the input kind its numbers mean: rig files with an ``"input"`` entry, and named presets.

A voltage-input rig (the handout's, any plain `Parameters` file) is in SI units and models the
motor voltage through the motor. A force-input rig follows the lab's convention: the logged
command (V) is read as the cart force in volt units, so its masses, stiffness, damping and
friction are in volt units (V·s²/m, V/m, V·s/m, V: :func:`lfjc_opt.model.eom.unit_for_input`).
A file says which in its ``"input"`` entry, with a ``"units"`` entry to match; `Parameters.load`
refuses a force-input file, so a command that drives the motor voltage never reads one as SI.

Presets name the rigs the documentation uses: ``handout`` (the handout's rig) and ``lab`` (the
lab group's hand-identified model of the two-cart rig whose recordings the real-data examples
use). Wherever a command takes ``--params FILE``, a preset's name works too.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lfjc_opt.errors import ParameterError
from lfjc_opt.io.files import atomic_write_text, read_json
from lfjc_opt.model.eom import INPUT_KINDS, INPUT_NAMES, check_input_kind, unit_for_input
from lfjc_opt.rig.parameters import UNITS, Parameters, check_unit_entry
from lfjc_opt.rig.sampling import with_values

__all__ = ["RigModel", "PRESETS", "preset", "load_model", "save_model", "field_units"]


@dataclass(frozen=True)
class RigModel:
    """A rig and the input kind its values mean.

    Attributes
    ----------
    params : the rig's values (SI for a voltage input, volt units for a force input).
    input : ``"voltage"`` or ``"force"`` (:data:`lfjc_opt.model.eom.INPUT_KINDS`).
    name : the preset's name or the file it was read from ("" for one built in code).
    """

    params: Parameters
    input: str = "voltage"
    name: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.params, Parameters):
            raise ParameterError(f"a RigModel holds Parameters, got {type(self.params).__name__}")
        check_input_kind(self.input)

    @property
    def description(self) -> str:
        """One line: the name and what its input is, e.g. ``"lab (input: cart force Fc in the lab's volt units)"``."""
        return f"{self.name or 'rig'} (input: {INPUT_NAMES[self.input]})"

    def save(self, path: str | Path) -> None:
        """Write the rig to the JSON file `path` atomically, with its input kind (:func:`save_model`)."""
        save_model(self.params, path, self.input)


def field_units(input: str) -> dict[str, str]:
    """Unit of every `Parameters` field in a model of input kind `input` (see the module docstring)."""
    return {name: unit_for_input(unit, input) for name, unit in UNITS.items()}


def save_model(params: Parameters, path: str | Path, input: str = "voltage") -> None:
    """Write `params` to the JSON file `path` atomically with ``"input"`` and the ``"units"`` of
    that input kind: what :func:`load_model` reads back (and `Parameters.load` too, for a voltage)."""
    data = {"input": check_input_kind(input), "units": field_units(input), **params.to_dict()}
    atomic_write_text(path, json.dumps(data, indent=2, ensure_ascii=False) + "\n")


def _lab() -> Parameters:
    """The lab group's model, per metre: m1 = 3.1231e-4 V·s²/mm, m2 = 1.6865e-4 V·s²/mm,
    k = 0.025 V/mm, b1 = 0.0257 V·s/mm, b2 = 0.0026 V·s/mm, Coulomb d1 = 0.5431 V, d2 = 0.0543 V,
    the sign smoothed over 5 mm/s."""
    base = dataclasses.replace(Parameters.handout(), v_coulomb=5e-3)
    return with_values(base, {"Mc": 0.31231, "Mc2": 0.16865, "Ks": 25.0, "Beq1": 25.7, "Beq2": 2.6,
                              "Fcoul1": 0.5431, "Fcoul2": 0.0543})


#: Named rigs: name -> (input kind, what it is, how it is built).
PRESETS: dict[str, tuple[str, str, Callable[[], Parameters]]] = {
    "handout": ("voltage", "the handout's rig (Quanser IP02 + LFJC-E), SI units", Parameters.handout),
    "lab": ("force", "the lab group's hand-identified model of the MTE 360 two-cart rig (the real recordings): "
                     "the command read as the cart force in volt units, with Coulomb friction", _lab),
}


def preset(name: str) -> RigModel:
    """The named rig `name` (one of :data:`PRESETS`) with its input kind.

    Raises
    ------
    ParameterError
        An unknown name (the message lists the presets).
    """
    if name not in PRESETS:
        raise ParameterError(f"no preset rig {name!r}; presets: "
                             + "; ".join(f"{k}: {v[1]}" for k, v in PRESETS.items()))
    kind, _, build = PRESETS[name]
    return RigModel(build(), kind, name)


def load_model(source: str | Path, default_input: str = "voltage") -> RigModel:
    """The rig named by `source`: a preset's name (:data:`PRESETS`) or a rig JSON file.

    A file's ``"input"`` entry gives its input kind (`default_input` when it has none, as in a
    file written by `Parameters.save` or by hand); its ``"units"`` entry, when present, must be
    the units of that kind (:func:`field_units`; SI for a file that states no kind).

    Raises
    ------
    ParameterError
        An unreadable or invalid file (see `Parameters.from_dict`), an unknown input kind or
        units that do not match it, or a name that is both a preset and a file in this folder.
    """
    text = str(source)
    if text in PRESETS:
        if Path(text).exists():
            raise ParameterError(f"{text!r} names both the preset rig and a file in this folder: "
                                 f"write ./{text} for the file")
        return preset(text)
    data = read_json(source, "parameter file", ParameterError)
    try:
        return _from_dict(data, default_input, text)
    except ParameterError as exc:
        raise ParameterError(f"parameter file {text!r}: {exc}") from exc


def _from_dict(data: Any, default_input: str, name: str) -> RigModel:
    if not isinstance(data, dict):
        raise ParameterError(f"parameters must be a JSON object, got {type(data).__name__}")
    data = dict(data)
    stated = data.pop("input", None)
    if stated is not None and stated not in INPUT_KINDS:
        raise ParameterError(f"'input' is {stated!r}; valid kinds: {', '.join(INPUT_KINDS)}")
    check_unit_entry(data.pop("units", {}), field_units(stated or "voltage"))  # a plain file is in SI units
    return RigModel(Parameters.from_dict(data), stated or default_input, name)
