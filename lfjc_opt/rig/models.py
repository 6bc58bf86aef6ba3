"""A rig with the input kind its numbers mean: rig files with an ``"input"`` entry, fitted-model
files, and named presets.

A voltage-input rig (the handout's, any plain `Parameters` file) is in SI units and models the
motor voltage through the motor. A force-input rig follows the lab's convention: the logged
command (V) is read as the cart force in volt units, so its masses, stiffness, damping and
friction are in volt units (V·s²/m, V/m, V·s/m, V: :func:`lfjc_opt.model.eom.unit_for_input`).
A file says which in its ``"input"`` entry, with a ``"units"`` entry to match; `Parameters.load`
refuses a force-input file, so a command that drives the motor voltage never reads one as SI.

A fitted model (what ``lfjc-opt fit --out`` writes, :class:`RigModel` with a :class:`FitInfo`)
also carries the input's limit (``"input_limit"``: the force command's saturation; a voltage's
is the rig's ``v_max``), its friction law (the rig's ``friction_law``), and under ``"fit"`` what
made it and what it promises: the toolkit version, the objective and recipe, the logs, the fit
% per output, the free parameters with their estimates, units and robust covariance, the stops
left out. Every command that takes ``--params`` reads it with its input and limit.

Presets name the rigs the documentation uses: ``handout`` (the handout's rig) and ``lab`` (the
lab group's hand-identified model of the two-cart rig whose recordings the real-data examples
use). Wherever a command takes ``--params FILE``, a preset's name works too.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np

from lfjc_opt.errors import ParameterError
from lfjc_opt.io.files import atomic_write_text, read_json
from lfjc_opt.model.eom import INPUT_KINDS, INPUT_NAMES, check_input_kind, unit_for_input
from lfjc_opt.rig.parameters import UNITS, Parameters, check_unit_entry
from lfjc_opt.rig.sampling import with_values

__all__ = ["RigModel", "FitInfo", "PRESETS", "preset", "load_model", "save_model", "field_units", "TOOLKIT"]

#: The toolkit and its version, as a fitted-model file records it.
TOOLKIT = f"lfjc-opt {version('lfjc-opt')}"


@dataclass(frozen=True)
class FitInfo:
    """What a fitted model came from and what it promises (the ``"fit"`` entry of its file).

    Attributes
    ----------
    free : the fitted parameters, in order; estimates, units : their values and units.
    covariance : (p, p) their covariance (`covariance_kind`: "robust", the autocorrelation-robust
        sandwich, or "white"), in the units², ordered as `free`: what sampling draws from.
    fit_percent : per output, the fit (%) over the logs fitted.
    logs : the logs it came from (files or names).
    objective : the fit's objective; recipe : its options (windows, friction law, softness, ...).
    status : the fit's status (``"converged"`` for a usable fit).
    stops : the stops left out of the fit (dicts of :class:`estimation.preprocessing.stops.Stop`).
    toolkit : the toolkit and version that made it.
    """

    free: tuple[str, ...]
    estimates: dict[str, float]
    units: dict[str, str]
    covariance: np.ndarray
    covariance_kind: str = "robust"
    fit_percent: dict[str, float] = field(default_factory=dict)
    logs: tuple[str, ...] = ()
    objective: str = ""
    recipe: dict[str, Any] = field(default_factory=dict)
    status: str = "converged"
    stops: tuple[dict[str, Any], ...] = ()
    toolkit: str = TOOLKIT

    def __post_init__(self) -> None:
        free = tuple(str(n) for n in self.free)
        object.__setattr__(self, "free", free)
        try:
            cov = np.asarray(self.covariance, dtype=float).reshape(len(free), len(free))
            estimates = {n: float(self.estimates[n]) for n in free}
        except (KeyError, TypeError, ValueError) as exc:
            raise ParameterError(f"a fitted model's 'fit' entry needs an estimate of each of {list(free)} and a "
                                 f"{len(free)}x{len(free)} covariance: {exc}") from exc
        object.__setattr__(self, "covariance", cov)
        object.__setattr__(self, "estimates", estimates)
        object.__setattr__(self, "logs", tuple(str(v) for v in self.logs))
        object.__setattr__(self, "stops", tuple(dict(v) for v in self.stops))

    @property
    def sampleable(self) -> bool:
        """Whether rigs can be drawn from it: a usable fit with a finite covariance."""
        return self.status == "converged" and bool(self.free) and bool(np.all(np.isfinite(self.covariance)))

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (the covariance as nested lists; a non-finite entry as None)."""
        data = dataclasses.asdict(self)
        data["free"], data["logs"], data["stops"] = list(self.free), list(self.logs), list(self.stops)
        data["covariance"] = [[v if math.isfinite(v) else None for v in row] for row in self.covariance.tolist()]
        return data

    @classmethod
    def from_dict(cls, data: Any) -> "FitInfo":
        """Read the JSON form of :meth:`to_dict`.

        Raises
        ------
        ParameterError
            Not an object, an unknown key, or estimates and covariance that do not fit together.
        """
        if not isinstance(data, Mapping):
            raise ParameterError(f"'fit' must be an object (a fitted model's record), got {type(data).__name__}")
        valid = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - valid)
        if unknown or "free" not in data:
            raise ParameterError(f"'fit' has unknown entries {unknown} or lacks 'free'; valid: {', '.join(sorted(valid))}")
        values = dict(data)
        values["covariance"] = [[math.nan if v is None else v for v in row] for row in values.get("covariance", [])]
        return cls(**values)


@dataclass(frozen=True)
class RigModel:
    """A rig, the input kind its values mean and its input's limit; for a fitted model, its fit.

    Attributes
    ----------
    params : the rig's values (SI for a voltage input, volt units for a force input), its
        friction law among them.
    input : ``"voltage"`` or ``"force"`` (:data:`lfjc_opt.model.eom.INPUT_KINDS`).
    name : the preset's name or the file it was read from ("" for one built in code).
    input_limit : a force input's saturation (±, its units; None for none). A voltage input's
        limit is the rig's ``v_max``: None, or that value.
    fit : what the model was fitted from and its covariance (None for a rig not fitted).
    """

    params: Parameters
    input: str = "voltage"
    name: str = ""
    input_limit: float | None = None
    fit: FitInfo | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.params, Parameters):
            raise ParameterError(f"a RigModel holds Parameters, got {type(self.params).__name__}")
        check_input_kind(self.input)
        if self.input_limit is not None:
            limit = self.input_limit
            if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not 0.0 < limit < math.inf:
                raise ParameterError(f"input_limit must be a positive number (the input's saturation), got {limit!r}")
            if self.input == "voltage" and limit != self.params.v_max:
                raise ParameterError(f"input_limit {limit!r} V of a voltage input differs from the rig's v_max "
                                     f"{self.params.v_max!r} V: a voltage input's limit is its v_max")
            object.__setattr__(self, "input_limit", float(limit))
        if self.fit is not None and not isinstance(self.fit, FitInfo):
            raise ParameterError(f"a RigModel's fit is a FitInfo, got {type(self.fit).__name__}")

    @property
    def limit(self) -> float:
        """The input's saturation (V, or the force input's units): ``v_max`` for a voltage, the
        input limit (inf when none) for a force."""
        if self.input == "voltage":
            return self.params.v_max
        return math.inf if self.input_limit is None else self.input_limit

    def with_limit(self, limit: float | None) -> "RigModel":
        """The model with `limit` (V or the force's units; None keeps its own) as its input limit:
        a voltage's v_max, a force's input limit."""
        if limit is None:
            return self
        if self.input == "voltage":
            return dataclasses.replace(self, params=dataclasses.replace(self.params, v_max=limit))
        return dataclasses.replace(self, input_limit=limit)

    @property
    def description(self) -> str:
        """One line: the name and what its input is, e.g. ``"lab (input: cart force Fc in the lab's volt units)"``."""
        limit = "" if self.input_limit is None or self.input == "voltage" else f", limited to ±{self.input_limit:g}"
        return f"{self.name or 'rig'} (input: {INPUT_NAMES[self.input]}{limit})"

    def to_dict(self) -> dict[str, Any]:
        """The JSON form :func:`load_model` reads: ``"input"``, ``"input_limit"``, ``"units"``,
        the rig's fields, and ``"fit"`` for a fitted model."""
        limit = self.params.v_max if self.input == "voltage" else self.input_limit
        data = {"input": self.input, "input_limit": limit, "units": field_units(self.input), **self.params.to_dict()}
        if self.fit is not None:
            data["fit"] = self.fit.to_dict()
        return data

    def save(self, path: str | Path) -> None:
        """Write the model to the JSON file `path` atomically (:meth:`to_dict`)."""
        atomic_write_text(path, json.dumps(self.to_dict(), indent=2, ensure_ascii=False, allow_nan=False) + "\n")


def field_units(input: str) -> dict[str, str]:
    """Unit of every `Parameters` field in a model of input kind `input` (see the module docstring)."""
    return {name: unit_for_input(unit, input) for name, unit in UNITS.items()}


def save_model(params: Parameters, path: str | Path, input: str = "voltage") -> None:
    """Write `params` to the JSON file `path` atomically with ``"input"`` and the ``"units"`` of
    that input kind: what :func:`load_model` reads back (and `Parameters.load` too, for a voltage)."""
    RigModel(params, input).save(path)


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
    limit, fit = data.pop("input_limit", None), data.pop("fit", None)
    kind = stated or default_input
    params = Parameters.from_dict(data)
    return RigModel(params, kind, name, None if kind == "voltage" and limit == params.v_max else limit,
                    None if fit is None else FitInfo.from_dict(fit))
