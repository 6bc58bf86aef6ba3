"""The two-mass equations of motion, written once in CasADi symbols.

State ``x = [xc, x2, dxc, dx2]`` (m, m, m/s, m/s); input ``u`` is the motor voltage Vm (V,
``input="voltage"``, through the motor model of the handout's Eq. [4]) or the cart force Fc
(``input="force"``, the lab's convention: the logged command in V read as a force in volt
units, so the parameters are in volt units, see :func:`parameter_units`); ``p`` is the named
parameter vector :data:`MODEL_PARAMETERS`.

    Mc  ddxc = Fc - Ks (xc - x2) - Beq1 dxc - Fcoul1 tanh(dxc / v_coulomb)
    Mc2 ddx2 =      Ks (xc - x2) - Beq2 dx2 - Fcoul2 tanh(dx2 / v_coulomb)
    Fc = force_gain Vm - emf_damping dxc          (voltage input)

The same expression serves simulation, linearisation, least-squares fitting and MPC.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from lfjc_opt.errors import InputKindError
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.validation import require_positive

__all__ = [
    "MODEL_PARAMETERS", "PARAMETER_UNITS", "STATE_NAMES", "STATE_UNITS", "INPUT_KINDS",
    "INPUT_UNITS", "INPUT_NAMES", "parameter_vector", "dynamics", "check_input_kind", "parameter_units",
    "unit_for_input",
]

#: Names of the entries of the model's parameter vector ``p``, in order.
MODEL_PARAMETERS: tuple[str, ...] = (
    "Mc", "Mc2", "Ks", "Beq1", "Beq2", "force_gain", "emf_damping", "Fcoul1", "Fcoul2",
)
PARAMETER_UNITS: dict[str, str] = {
    "Mc": "kg", "Mc2": "kg", "Ks": "N/m", "Beq1": "N·s/m", "Beq2": "N·s/m",
    "force_gain": "N/V", "emf_damping": "N·s/m", "Fcoul1": "N", "Fcoul2": "N",
}
STATE_NAMES: tuple[str, ...] = ("xc", "x2", "dxc", "dx2")
STATE_UNITS: tuple[str, ...] = ("m", "m", "m/s", "m/s")
INPUT_KINDS: tuple[str, ...] = ("voltage", "force")
#: Unit of the input ``u`` by input kind: a log's ``vm`` is in V either way; a force input reads it
#: as the cart force in the lab's volt units (the force 1 V of command stands for).
INPUT_UNITS: dict[str, str] = {"voltage": "V", "force": "V"}
#: What the input is, by input kind: the words of printed text and figure labels.
INPUT_NAMES: dict[str, str] = {"voltage": "motor voltage Vm", "force": "cart force Fc in the lab's volt units"}


def check_input_kind(input: str) -> str:
    """Return `input` if it is a known input kind, else raise InputKindError listing them."""
    if input not in INPUT_KINDS:
        raise InputKindError(f"unknown input kind {input!r}; valid kinds: {', '.join(INPUT_KINDS)}")
    return input


def parameter_vector(params: Parameters, *, coulomb: bool = True) -> np.ndarray:
    """The model's parameter vector ``p`` (9,) for the rig `params`, ordered as :data:`MODEL_PARAMETERS`.

    With ``coulomb=False`` the Coulomb terms are zeroed (the linear model ignores them).
    """
    values = {
        "Mc": params.Mc, "Mc2": params.Mc2, "Ks": params.Ks, "Beq1": params.Beq1,
        "Beq2": params.Beq2, "force_gain": params.force_gain, "emf_damping": params.emf_damping,
        "Fcoul1": params.Fcoul1 if coulomb else 0.0, "Fcoul2": params.Fcoul2 if coulomb else 0.0,
    }
    return np.array([values[name] for name in MODEL_PARAMETERS])


@lru_cache(maxsize=None)
def dynamics(input: str = "voltage", *, clamp_cart: bool = False, v_coulomb: float = 1e-3,
             coulomb: bool = True) -> ca.Function:
    """The ODE right-hand side as a CasADi Function ``f(x[4], u, p[9]) -> dx/dt[4]``.

    Parameters
    ----------
    input
        ``"voltage"`` (u = Vm in V) or ``"force"`` (u = Fc, in the unit of the rig's forces: volt
        units for the lab's models, N for a rig in SI units).
    clamp_cart
        Hold the IP02 cart still (xc and dxc do not change): the free-oscillation experiment.
    v_coulomb
        Velocity scale of the smooth Coulomb sign ``tanh(v / v_coulomb)`` (m/s).
    coulomb
        False leaves the Coulomb terms out of the expression (``p``'s Fcoul entries are then
        ignored): the same values for a rig without Coulomb friction, in fewer instructions.
    """
    check_input_kind(input)
    require_positive("v_coulomb", v_coulomb)
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u")
    p = ca.SX.sym("p", len(MODEL_PARAMETERS))
    Mc, Mc2, Ks, Beq1, Beq2, force_gain, emf_damping, Fcoul1, Fcoul2 = ca.vertsplit(p)
    xc, x2, dxc, dx2 = ca.vertsplit(x)
    Fc = force_gain * u - emf_damping * dxc if input == "voltage" else u
    spring = Ks * (xc - x2)
    friction1 = Beq1 * dxc + (Fcoul1 * ca.tanh(dxc / v_coulomb) if coulomb else 0)
    friction2 = Beq2 * dx2 + (Fcoul2 * ca.tanh(dx2 / v_coulomb) if coulomb else 0)
    ddxc = (Fc - spring - friction1) / Mc
    ddx2 = (spring - friction2) / Mc2
    if clamp_cart:
        rhs = ca.vertcat(0, dx2, 0, ddx2)
    else:
        rhs = ca.vertcat(dxc, dx2, ddxc, ddx2)
    return ca.Function("f", [x, u, p], [rhs], ["x", "u", "p"], ["xdot"])


#: With ``input="force"`` the log's input is a force in volt units: N becomes V in every unit.
_FORCE_UNITS = {"kg": "V·s²/m", "N/m": "V/m", "N·s/m": "V·s/m", "N": "V"}


def unit_for_input(unit: str, input: str) -> str:
    """The SI `unit` of a rig quantity as it reads in a model of input kind `input`: unchanged for
    ``"voltage"``; for ``"force"`` (a force in the lab's volt units) N becomes V (kg: V·s²/m,
    N/m: V/m, N·s/m: V·s/m, N: V; other units unchanged)."""
    return _FORCE_UNITS.get(unit, unit) if check_input_kind(input) == "force" else unit


def parameter_units(names: tuple[str, ...], input: str) -> dict[str, str]:
    """Unit of each parameter in `names` for a model with input kind `input`: SI for
    ``"voltage"``; for ``"force"`` the units of a lab model whose force is given in volts."""
    return {n: unit_for_input(PARAMETER_UNITS[n], input) for n in names}
