"""A rig with the input kind its numbers mean (:class:`RigModel`): a voltage-input rig in SI units,
or a force-input rig in the lab's volt units (the logged command read as the cart force, so its
masses, stiffness, damping and friction are in V·s²/m, V/m, V·s/m, V:
:func:`lfjc_opt.model.eom.unit_for_input`), with its input's limit and, for a fitted model,
its fit (:class:`lfjc_opt.rig.fit_info.FitInfo`). Its JSON form is what ``lfjc-opt fit --out``
writes and :func:`lfjc_opt.rig.model_files.load_model` reads."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lfjc_opt.checks import require_finite, require_positive
from lfjc_opt.errors import ParameterError
from lfjc_opt.io.files import atomic_write_text
from lfjc_opt.model.eom import INPUT_NAMES, check_input_kind, parameter_units, unit_for_input
from lfjc_opt.rig.fit_info import FitInfo
from lfjc_opt.rig.parameters import FILE_FORMAT, UNITS, Parameters

__all__ = ["RigModel"]

@dataclass(frozen=True)
class RigModel:
    """A rig, the input kind its values mean and its input's limit; for a fitted model, its fit.

    Attributes
    ----------
    params : the rig's values (SI for a voltage input, volt units for a force input), its
        friction law among them.
    input : ``"voltage"`` or ``"force"`` (``lfjc_opt.model.eom.INPUT_KINDS``).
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
        if self.fit is not None and self.fit.units != parameter_units(self.fit.free, self.input):
            raise ParameterError(f"fit.units {self.fit.units} are not those of a {self.input}-input model's "
                                 f"{list(self.fit.free)}: {parameter_units(self.fit.free, self.input)}")

    @classmethod
    def lumped(cls, Mc: float, Mc2: float, Ks: float, Beq1: float = 0.0, Beq2: float = 0.0, *,
               gain: float | None = None, input: str = "force", input_limit: float | None = None,
               name: str = "lumped") -> "RigModel":
        """A two-cart rig given by its lumped values.

        Another two-mass rig, or the Wie–Bernstein benchmark (``RigModel.lumped(Mc=1, Mc2=1,
        Ks=1)``), is the model::

            Mc  ddxc = gain u - Ks (xc - x2) - Beq1 dxc
            Mc2 ddx2 =          Ks (xc - x2) - Beq2 dx2

        Parameters
        ----------
        Mc, Mc2
            Moving masses of cart 1 (the driven one) and cart 2 (kg).
        Ks
            Spring stiffness between them (N/m), > 0.
        Beq1, Beq2
            Viscous damping of each cart (N·s/m), >= 0.
        gain
            Force on cart 1 per unit of the input (N per unit of u), > 0; 1 when None (u is the
            force in N). A force input only: a voltage input's gain is the IP02 motor's
            ``force_gain``, whose back-EMF adds to Beq1.
        input
            ``"force"`` (the default) or ``"voltage"`` (the IP02's motor drives cart 1).
        input_limit
            A force input's saturation (± units of u; None for none).
        name
            The model's name.

        Returns
        -------
        RigModel
            With viscous friction only; a force input's values are stored per unit of the input
            (divided by `gain`, as the lab's force models in volt units are).

        Raises
        ------
        ParameterError
            A value out of a rig's range (see :meth:`Parameters.lumped`), a gain that is not a
            positive number, a gain with a voltage input, or an unknown input kind.
        """
        check_input_kind(input)
        if input == "voltage":
            if gain is not None:
                raise ParameterError("a voltage input's gain is the IP02 motor's force_gain (from Rm, Kt, Kg, eta_g, "
                                     "eta_m, r_mp): give input='force' for a rig with its own input gain")
            return cls(Parameters.lumped(Mc, Mc2, Ks, Beq1, Beq2), "voltage", name)
        g = 1.0 if gain is None else require_positive("gain (N per unit of the input)", gain)
        values = [require_finite(n, v) / g for n, v in (("Mc", Mc), ("Mc2", Mc2), ("Ks", Ks), ("Beq1", Beq1),
                                                         ("Beq2", Beq2))]
        return cls(Parameters.lumped(*values), "force", name, input_limit)

    @property
    def limit(self) -> float:
        """The input's limit (V, or the force input's units): ``v_max`` for a voltage; for a force
        its input limit, else the largest command it was fitted on (``fit.command_peak``: the
        model is not known beyond it), else inf; in either case no more than the actuator's
        saturation ``params.u_sat`` (a command beyond it moves the carts no more)."""
        if self.input == "voltage":
            return min(self.params.v_max, self.params.u_sat)
        if self.input_limit is not None:
            return min(self.input_limit, self.params.u_sat)
        peak = None if self.fit is None else self.fit.command_peak
        return min(math.inf if peak is None else peak, self.params.u_sat)

    def with_limit(self, limit: float | None) -> "RigModel":
        """The model with `limit` (V or the force's units; None keeps its own) as its input limit:
        a voltage's v_max, a force's input limit.

        Parameters
        ----------
        limit : float or None
            The input limit (V, or the force's units), positive; None keeps the model's own.

        Returns
        -------
        RigModel
            A new model; this one is unchanged.
        """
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
        """The JSON form :func:`load_model` reads: ``"format"`` (the layout's version,
        ``lfjc_opt.rig.parameters.FILE_FORMAT``), ``"input"``, ``"input_limit"``, ``"units"``,
        the rig's fields, and ``"fit"`` for a fitted model.

        Returns
        -------
        dict
            JSON-ready.
        """
        limit = self.params.v_max if self.input == "voltage" else self.input_limit
        data = {"format": FILE_FORMAT, "input": self.input, "input_limit": limit, "units": field_units(self.input),
                **self.params.to_dict()}
        if self.fit is not None:
            data["fit"] = self.fit.to_dict()
        return data

    def save(self, path: str | Path) -> None:
        """Write the model to the JSON file `path` atomically (:meth:`to_dict`).

        Parameters
        ----------
        path : str or pathlib.Path
            The JSON file.
        """
        atomic_write_text(path, json.dumps(self.to_dict(), indent=2, ensure_ascii=False, allow_nan=False) + "\n")


def field_units(input: str) -> dict[str, str]:
    """Unit of every `Parameters` field in a model of input kind `input` (see the module docstring)."""
    return {name: unit_for_input(unit, input) for name, unit in UNITS.items()}


def save_model(params: Parameters, path: str | Path, input: str = "voltage") -> None:
    """Write `params` to the JSON file `path` atomically with ``"input"`` and the ``"units"`` of
    that input kind: what :func:`load_model` reads back (and `Parameters.load` too, for a voltage)."""
    RigModel(params, input).save(path)
