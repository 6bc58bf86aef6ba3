"""Named rigs the documentation uses: ``handout`` (the handout's rig) and ``lab`` (the lab group's
hand-identified model of the two-cart rig whose recordings the real-data examples use).
Wherever a command takes ``--params FILE``, a preset's name works too."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from lfjc_opt.errors import ParameterError
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.rig_model import RigModel
from lfjc_opt.rig.sampling import with_values

__all__ = ["PRESETS", "preset"]

def _lab() -> Parameters:
    """The lab group's model, per metre: m1 = 3.1231e-4 V·s²/mm, m2 = 1.6865e-4 V·s²/mm,
    k = 0.025 V/mm, b1 = 0.0257 V·s/mm, b2 = 0.0026 V·s/mm, Coulomb d1 = 0.5431 V, d2 = 0.0543 V,
    the sign smoothed over 5 mm/s."""
    base = dataclasses.replace(Parameters.handout(), v_coulomb=5e-3)
    return with_values(base, {"Mc": 0.31231, "Mc2": 0.16865, "Ks": 25.0, "Beq1": 25.7, "Beq2": 2.6,
                              "Fcoul1": 0.5431, "Fcoul2": 0.0543})


#: Named rigs: name -> (input kind, what it is, how it is built); :func:`preset` reads them.
PRESETS: dict[str, tuple[str, str, Callable[[], Parameters]]] = {
    "handout": ("voltage", "the handout's rig (Quanser IP02 + LFJC-E), SI units", Parameters.handout),
    "lab": ("force", "the lab group's hand-identified model of the MTE 360 two-cart rig (the real recordings): "
                     "the command read as the cart force in volt units, with Coulomb friction", _lab),
}


def preset(name: str) -> RigModel:
    """The named rig `name` with its input kind.

    Parameters
    ----------
    name : str
        One of :data:`PRESETS`: ``"handout"`` (the handout's rig, SI units, a voltage input)
        or ``"lab"`` (the lab group's model of the real rig, a force input in volt units).

    Returns
    -------
    RigModel
        The rig, its input kind and name.

    Raises
    ------
    ParameterError
        An unknown name (the message lists the presets).

    Examples
    --------
    >>> from lfjc_opt import preset
    >>> model = preset("lab")
    >>> model.input, model.params.Ks
    ('force', 25.0)
    """
    if name not in PRESETS:
        raise ParameterError(f"no preset rig {name!r}; presets: "
                             + "; ".join(f"{k}: {v[1]}" for k, v in PRESETS.items()))
    kind, _, build = PRESETS[name]
    return RigModel(build(), kind, name)
