"""The two-mass equations of motion, written once in CasADi symbols.

State ``x = [xc, x2, dxc, dx2]`` (m, m, m/s, m/s); input ``u`` is the motor voltage Vm (V,
``input="voltage"``, through the motor model of the handout's Eq. [4]) or the cart force Fc
(``input="force"``, the lab's convention: the logged command in V read as a force in volt
units, so the parameters are in volt units, see :func:`parameter_units`); ``p`` is the named
parameter vector :data:`MODEL_PARAMETERS`.

    Mc  ddxc = Fc - S(d) - Ktrack1 xc - Beq1 dxc - g1(dxc) tanh(dxc / v_coulomb) - R1(dxc)
    Mc2 ddx2 =      S(d) - Ktrack2 x2 - Beq2 dx2 - g2(dx2) tanh(dx2 / v_coulomb) - R2(dx2)
    d = xc - x2 - x2_offset,   S(d) = Ks d + Ks3 d³       (the spring, with its cubic term)
    Fc = force_gain (sat(Vm) + u_offset) - emf_damping dxc    (voltage input; Fc = sat(u) + u_offset for a force)
    sat(u) = u clipped to ±u_sat, smoothed over SATURATION_KNEE (:func:`saturation`; u_sat = inf: none)
    g_i(v) = max(Fcoul_i ± dFcoul_i, 0) + dFstatic_i exp(-(v / v_stribeck_i)²)
        (the Stribeck level, + moving forward, - backward; Fcoul_i ± dFcoul_i without Stribeck)

``Ktrack_i`` is a position-dependent force on each cart (a cable's or the track's pull toward
the encoder's zero); ``Ks3``, ``dFcoul_i`` and ``Ktrack_i`` are 0 in the plain model, whose
values they then leave exactly as they are; ``extended=False`` leaves them out of the expression.
``R_i(v) = sum_k Fres{i}_{k} bump(v / s_k)`` is a small residual force, a smooth odd function of
the cart's velocity (``residual_forces``: a weighted sum of fixed bumps at the velocity
scales ``RESIDUAL_SCALES``, 0 at rest); its weights are 0 in the plain model, and
``residual=False`` leaves it out.

The same expression serves linearisation, least-squares fitting, MPC and the smooth-coulomb
law's simulation; it is also the smooth counterpart of the stick-slip law, whose exact
time-stepping step (:func:`lfjc_opt.model.integrate.stick_slip_sample`) takes the same ``p``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from lfjc_opt.checks import require_positive
from lfjc_opt.errors import InputKindError
from lfjc_opt.lazy import lazy_import
from lfjc_opt.rig.parameters import RESIDUAL_FIELDS, RESIDUAL_SCALES, Parameters

ca = lazy_import("casadi")

__all__ = ["MODEL_PARAMETERS", "STATE_NAMES", "parameter_vector", "dynamics"]


#: Names of the entries of the model's parameter vector ``p``, in order.
#: The stops (``xc_min, xc_max, x2_min, x2_max``, m; ±inf for none) act in the stick-slip step
#: only, ``stick_softness`` (dimensionless, 0 = exact) smooths that step for a fit, and
#: ``u_sat`` (V; inf for none) is the actuator's saturation of the command.
MODEL_PARAMETERS: tuple[str, ...] = (
    "Mc", "Mc2", "Ks", "Beq1", "Beq2", "force_gain", "emf_damping", "Fcoul1", "Fcoul2",
    "dFstatic1", "dFstatic2", "v_stribeck1", "v_stribeck2", "x2_offset", "u_offset", "u_sat",
    "xc_min", "xc_max", "x2_min", "x2_max",
) + (  # the extended model's terms (0 in the plain model): per-direction Coulomb, cubic spring, track forces
    "dFcoul1", "dFcoul2", "Ks3", "Ktrack1", "Ktrack2",
) + RESIDUAL_FIELDS + ("stick_softness",)  # and the residual force's weights
PARAMETER_UNITS: dict[str, str] = {
    "Mc": "kg", "Mc2": "kg", "Ks": "N/m", "Beq1": "N·s/m", "Beq2": "N·s/m",
    "force_gain": "N/V", "emf_damping": "N·s/m", "Fcoul1": "N", "Fcoul2": "N",
    "dFstatic1": "N", "dFstatic2": "N", "v_stribeck1": "m/s", "v_stribeck2": "m/s", "x2_offset": "m",
    "u_offset": "V", "u_sat": "V", "xc_min": "m", "xc_max": "m", "x2_min": "m", "x2_max": "m", "stick_softness": "1",
    "dFcoul1": "N", "dFcoul2": "N", "Ks3": "N/m³", "Ktrack1": "N/m", "Ktrack2": "N/m",
    **{name: "N" for name in RESIDUAL_FIELDS},
}
#: The state's entries, in order: the carts' positions (m) and velocities (m/s).
STATE_NAMES: tuple[str, ...] = ("xc", "x2", "dxc", "dx2")
STATE_UNITS: tuple[str, ...] = ("m", "m", "m/s", "m/s")
INPUT_KINDS: tuple[str, ...] = ("voltage", "force")
#: Unit of the input ``u`` by input kind: a log's ``vm`` is in V either way; a force input reads it
#: as the cart force in the lab's volt units (the force 1 V of command stands for).
INPUT_UNITS: dict[str, str] = {"voltage": "V", "force": "V"}
#: What the input is, by input kind: the words of printed text and figure labels.
INPUT_NAMES: dict[str, str] = {"voltage": "motor voltage Vm", "force": "cart force Fc in the lab's volt units"}
#: The input's symbol in text and figures, by input kind.
INPUT_SYMBOLS: dict[str, str] = {"voltage": "Vm", "force": "Fc"}


def check_input_kind(input: str) -> str:
    """Return `input` if it is a known input kind, else raise InputKindError listing them."""
    if input not in INPUT_KINDS:
        raise InputKindError(f"unknown input kind {input!r}; valid kinds: {', '.join(INPUT_KINDS)}")
    return input


def parameter_vector(params: Parameters, *, coulomb: bool = True, softness: float = 0.0) -> np.ndarray:
    """The model's parameter vector ``p`` (30,) for the rig `params`, ordered as :data:`MODEL_PARAMETERS`.

    Parameters
    ----------
    params : Parameters
        The rig.
    coulomb : bool
        False zeroes the Coulomb and breakaway terms and the residual force (the linear model
        ignores the low-speed friction).
    softness : float
        The stick-slip step's smoothing (0: exact, for simulation).

    Returns
    -------
    numpy.ndarray
        (30,) the values, in SI units (the force gain and back-EMF damping derived from the motor).
    """
    friction = coulomb and params.friction_law != "viscous"
    values = {
        "Mc": params.Mc, "Mc2": params.Mc2, "force_gain": params.force_gain, "emf_damping": params.emf_damping,
        "stick_softness": float(softness),
        **{n: getattr(params, n) for n in MODEL_PARAMETERS if hasattr(params, n) and n not in ("Mc", "Mc2")},
    }
    for name in ("Fcoul1", "Fcoul2", "dFstatic1", "dFstatic2", "dFcoul1", "dFcoul2"):
        values[name] = values[name] if friction else 0.0
    for name in RESIDUAL_FIELDS:
        values[name] = values[name] if coulomb else 0.0
    return np.array([values[name] for name in MODEL_PARAMETERS], dtype=float)


def named(p: ca.SX) -> dict[str, ca.SX]:
    """The entries of a symbolic parameter vector `p` (:data:`MODEL_PARAMETERS`) by name."""
    return dict(zip(MODEL_PARAMETERS, ca.vertsplit(p)))


#: Width (V) over which :func:`saturation` rounds the clip's corner: the smooth clip differs from
#: the exact one by at most ``ln 2`` of it (7 mV) at the corner and by under 1e-6 V from 0.14 V
#: away, far below any amplifier's accuracy, while its derivative in the limit is what a fit's
#: Jacobian needs (1 on a saturated sample, 0 on one well below).
SATURATION_KNEE = 0.01


def _softplus(z: ca.SX) -> ca.SX:
    """``log(1 + exp(z))`` without overflow (exact 0 at z = -inf)."""
    return ca.fmax(z, 0) + ca.log1p(ca.exp(-ca.fabs(z)))


def saturation(u: ca.SX, limit: ca.SX) -> ca.SX:
    """The command `u` (V) clipped to ±`limit` (V, > 0; inf for none), its corners rounded over
    :data:`SATURATION_KNEE`: ``u - k s((u - limit) / k) + k s((-u - limit) / k)``, s the
    softplus. Differentiable in both, and `u` itself (to rounding) while ``|u| < limit - 0.14 V``."""
    k = SATURATION_KNEE
    return u - k * _softplus((u - limit) / k) + k * _softplus((-u - limit) / k)


def external_forces(x: ca.SX, u: ca.SX, q: dict[str, ca.SX], input: str, *, emf: bool = True,
                    saturate: bool = True) -> tuple[ca.SX, ca.SX]:
    """The forces on the IP02 cart and the load cart other than their friction (N, or the input's
    units) at the state `x` (4,) under the input `u` of kind `input`, with the parameters `q`
    (:func:`named`): the drive (motor or force: the command saturated at ``u_sat`` by
    :func:`saturation`, then the input offset) less the spring, and the spring. With ``emf=False`` the motor's back-EMF damping ``emf_damping dxc`` is left out (a
    time-stepping step takes it implicitly, with the viscous damping); with ``saturate=False`` the
    saturation is left out of the expression (``q["u_sat"]`` ignored: a rig without one, in
    fewer instructions)."""
    xc, x2, dxc = x[0], x[1], x[2]
    drive = (saturation(u, q["u_sat"]) if saturate else u) + q["u_offset"]
    if input == "voltage":
        drive = q["force_gain"] * drive - (q["emf_damping"] * dxc if emf else 0)
    spring = q["Ks"] * (xc - x2 - q["x2_offset"])
    return drive - spring, spring


def extended_forces(x: ca.SX, q: dict[str, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """The extended model's forces on the IP02 cart and the load cart at the state `x` (4,),
    with the parameters `q` (:func:`named`): the spring's cubic term ``Ks3 d³`` (d = xc - x2 -
    x2_offset) and the position-dependent forces ``-Ktrack1 xc``, ``-Ktrack2 x2`` (a cable's or
    the track's pull toward the encoder's zero), in N."""
    cubic = q["Ks3"] * (x[0] - x[1] - q["x2_offset"]) ** 3
    return -cubic - q["Ktrack1"] * x[0], cubic - q["Ktrack2"] * x[1]


def bump(z: ca.SX) -> ca.SX:
    """``z exp((1 - z²) / 2)``: the residual force's basis function of the scaled velocity `z`
    (odd, 0 at z = 0 and far from it, its peak 1 at z = 1, its slope at 0 ``e^½``)."""
    return z * ca.exp(0.5 * (1 - z ** 2))


def residual_forces(x: ca.SX, q: dict[str, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """The residual force on the IP02 cart and the load cart at the state `x` (4,), with the
    parameters `q` (:func:`named`): ``-sum_k Fres{i}_{k} bump(v_i / s_k)`` (N) at cart i's velocity
    ``v_i``, s_k the velocity scales ``RESIDUAL_SCALES`` (:func:`bump`); a positive weight is a drag
    peaking at its scale. 0 at rest, so a cart's breakaway force is the friction's alone."""
    return tuple(-sum(q[f"Fres{cart}_{k}"] * bump(x[1 + cart] / s) for k, s in enumerate(RESIDUAL_SCALES, start=1))
                 for cart in (1, 2))


def friction_level(v: ca.SX, q: dict[str, ca.SX], cart: int, stribeck: bool,
                   direction: ca.SX | float | None = None) -> ca.SX:
    """The Coulomb friction level of cart `cart` (1 or 2) at velocity `v` (m/s), with the
    parameters `q` (:func:`named`): ``Fcoul``, or moving in `direction` (+1 forward, -1
    backward, or a smooth sign between; the extended model) ``max(Fcoul + direction dFcoul, 0)``;
    with `stribeck` plus the breakaway excess ``dFstatic exp(-(v / v_stribeck)²)`` (N)."""
    level = q[f"Fcoul{cart}"] if direction is None else ca.fmax(q[f"Fcoul{cart}"] + direction * q[f"dFcoul{cart}"], 0)
    if stribeck:
        level = level + q[f"dFstatic{cart}"] * ca.exp(-(v / q[f"v_stribeck{cart}"]) ** 2)
    return level


@lru_cache(maxsize=None)
def dynamics(input: str = "voltage", *, clamp_cart: bool = False, v_coulomb: float = 1e-3,
             coulomb: bool = True, stribeck: bool = False, saturation: bool = True,
             extended: bool = True, residual: bool = True) -> ca.Function:
    """The ODE right-hand side as a CasADi Function ``f(x[4], u, p[30]) -> dx/dt[4]``.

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
        False leaves the Coulomb terms out of the expression (``p``'s Fcoul, dFcoul and dFstatic entries
        are then ignored): the same values for a rig without Coulomb friction, in fewer
        instructions.
    stribeck
        Include the breakaway excess ``dFstatic exp(-(v / v_stribeck)²)`` in the Coulomb level
        (the smooth Stribeck law; with `coulomb` only). Without it ``p``'s dFstatic and
        v_stribeck entries are ignored.
    saturation
        Include the actuator's saturation at ``p``'s ``u_sat`` (False leaves it out: ``u_sat``
        is then ignored, as for a rig without one).
    extended
        Include the extended model's terms (per-direction Coulomb levels, the cubic spring, the
        position-dependent forces); False leaves them out (``p``'s dFcoul, Ks3 and Ktrack
        entries are then ignored): the plain model's expression, for a rig whose terms are 0.
    residual
        Include the residual force (``residual_forces``); False leaves it out (``p``'s Fres
        entries are then ignored), for a rig whose weights are 0.

    The stops and the stick softness of ``p`` do not act here (the stick-slip step has them).
    For a controller or estimator that integrates a continuous model (RK4), this with
    ``stribeck=True`` is the stick-slip law's smooth form, with the same parameters.

    Returns
    -------
    casadi.Function
        ``f(x, u, p)``: x (4,) the state (m, m, m/s, m/s), u the input, p (30,) from
        :func:`parameter_vector`; one Function per set of arguments (cached).
    """
    check_input_kind(input)
    require_positive("v_coulomb", v_coulomb)
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u")
    p = ca.SX.sym("p", len(MODEL_PARAMETERS))
    q = named(p)
    dxc, dx2 = x[2], x[3]
    F1, F2 = external_forces(x, u, q, input, saturate=saturation)
    if extended:
        E1, E2 = extended_forces(x, q)
        F1, F2 = F1 + E1, F2 + E2
    if residual:
        R1, R2 = residual_forces(x, q)
        F1, F2 = F1 + R1, F2 + R2
    sign1, sign2 = ca.tanh(dxc / v_coulomb), ca.tanh(dx2 / v_coulomb)
    friction1 = q["Beq1"] * dxc + (friction_level(dxc, q, 1, stribeck, sign1 if extended else None) * sign1
                                   if coulomb else 0)
    friction2 = q["Beq2"] * dx2 + (friction_level(dx2, q, 2, stribeck, sign2 if extended else None) * sign2
                                   if coulomb else 0)
    ddxc = (F1 - friction1) / q["Mc"]
    ddx2 = (F2 - friction2) / q["Mc2"]
    if clamp_cart:
        rhs = ca.vertcat(0, dx2, 0, ddx2)
    else:
        rhs = ca.vertcat(dxc, dx2, ddxc, ddx2)
    return ca.Function("f", [x, u, p], [rhs], ["x", "u", "p"], ["xdot"])


#: With ``input="force"`` the log's input is a force in volt units: N becomes V in every unit.
_FORCE_UNITS = {"kg": "V·s²/m", "N/m": "V/m", "N·s/m": "V·s/m", "N": "V", "N/m³": "V/m³"}


def unit_for_input(unit: str, input: str) -> str:
    """The SI `unit` of a rig quantity as it reads in a model of input kind `input`: unchanged for
    ``"voltage"``; for ``"force"`` (a force in the lab's volt units) N becomes V (kg: V·s²/m,
    N/m: V/m, N·s/m: V·s/m, N: V; other units unchanged)."""
    return _FORCE_UNITS.get(unit, unit) if check_input_kind(input) == "force" else unit


def parameter_units(names: tuple[str, ...], input: str) -> dict[str, str]:
    """Unit of each parameter in `names` for a model with input kind `input`: SI for
    ``"voltage"``; for ``"force"`` the units of a lab model whose force is given in volts."""
    return {n: unit_for_input(PARAMETER_UNITS[n], input) for n in names}
