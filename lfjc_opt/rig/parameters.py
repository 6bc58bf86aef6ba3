"""Physical parameters of the IP02 cart + LFJC-E load cart rig, with the handout's defaults.

Sources of every default (see the project's errata): Quanser ``config_ip02.m`` (2012) for the
IP02 and its motor; the lab handout for Beq with the extra weight (5.4 N·s/m), Ks = 160 N/m and
Beq2 = 1.1 N·s/m; the handout's masses fix the LFJC-E sums
``M_spring_connecting_piece + M_spring/2 = 0.0725 kg`` and
``M_cart_LFJ + 2*M_extra_weight_LFJ = 0.470 kg``, which are the defaults here.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from lfjc_opt.checks import require_finite
from lfjc_opt.errors import ParameterError
from lfjc_opt.io.files import atomic_write_text, read_json

__all__ = ["Parameters"]

#: Version of the layout of the rig and fitted-model JSON files this toolkit writes (their
#: ``"format"`` entry) and the newest it reads; a file without the entry is format 1.
FILE_FORMAT = 1

#: Viscous damping of the IP02 cart without / with its extra weight (N·s/m).
BEQ_IP02 = 4.3
BEQ_IP02_WITH_WEIGHT = 5.4
#: Cart encoder resolution: 4096 counts/rev on a 14.8 mm pinion (m/count).
ENCODER_RESOLUTION = 22.7485e-6

#: The friction laws a rig may state (:attr:`Parameters.friction_law`): viscous damping only; a
#: smooth Coulomb (and Stribeck) term ``g(v) tanh(v / v_coulomb)`` integrated by RK4; or the
#: stick-slip law, a time-stepping (backward-Euler) Coulomb/static step that holds a cart at
#: rest while the force on it stays within its breakaway force.
FRICTION_LAWS = ("viscous", "smooth-coulomb", "stick-slip")
#: One-sided position limits (end stops, bumpers) of each cart, in the encoders' frame (m).
STOP_FIELDS = ("xc_min", "xc_max", "x2_min", "x2_max")
#: Lightest cart (kg) of a physical rig, for each cart's own mass and each moving total (Mc, Mc2):
#: a gram, far below any bench cart, far above a mass in a wrong unit (0.47 g written for 0.47 kg
#: passes, 1e-300 kg does not: the model would divide by it).
MIN_MASS = 1e-3

#: Physical range ``(low, high, low_inclusive)`` of every field, in the field's SI unit: wide
#: enough for any bench rig of this kind, narrow enough to catch a wrong unit or a typo.
RANGES: dict[str, tuple[float, float, bool]] = {
    "Rm": (0.0, 100.0, False), "Kt": (0.0, 1.0, False), "Km": (0.0, 1.0, False),
    "Jm": (0.0, 1e-2, False), "Kg": (0.0, 100.0, False), "eta_g": (0.0, 1.0, False),
    "eta_m": (0.0, 1.0, False), "r_mp": (0.0, 0.1, False), "M_cart_IP02": (MIN_MASS, 50.0, True),
    "M_extra_weight_IP02": (0.0, 50.0, True), "Beq1": (0.0, 1e3, True), "M_cart_LFJ": (MIN_MASS, 50.0, True),
    "M_extra_weight_LFJ": (0.0, 50.0, True), "n_extra_weights_LFJ": (0, 10, True),
    "M_spring": (0.0, 10.0, True), "M_spring_connecting_piece": (0.0, 10.0, True),
    "Ks": (0.0, 1e5, False), "Beq2": (0.0, 1e3, True), "Mc_offset": (-50.0, 50.0, True),
    "Mc2_offset": (-50.0, 50.0, True), "Fcoul1": (0.0, 100.0, True), "Fcoul2": (0.0, 100.0, True),
    "v_coulomb": (0.0, 1.0, False), "enc_res_c": (0.0, 1e-2, False), "enc_res_2": (0.0, 1e-2, False),
    "travel": (0.0, 10.0, False), "x_safe": (0.0, 5.0, False), "v_max": (0.0, 100.0, False),
    "dFstatic1": (0.0, 100.0, True), "dFstatic2": (0.0, 100.0, True), "v_stribeck1": (0.0, 1.0, False),
    "v_stribeck2": (0.0, 1.0, False), "x2_offset": (-1.0, 1.0, True), "u_offset": (-10.0, 10.0, True),
    **{name: (-10.0, 10.0, True) for name in STOP_FIELDS},
}

# ---------------------------------------------------------------- the actuator's saturation
#: The actuator's fields that may be infinite (none): ``u_sat``, the command's saturation (V),
#: which a fit may identify (an amplifier's voltage or current limit).
ACTUATOR_FIELDS = ("u_sat",)
RANGES["u_sat"] = (0.0, math.inf, False)

#: The extended model's terms (0 = off, the plain model; see :mod:`lfjc_opt.model.eom`): the
#: half-difference of each cart's Coulomb levels forward and backward, the spring's cubic term
#: and a position-dependent force on each cart.
EXTENDED_FIELDS = ("dFcoul1", "dFcoul2", "Ks3", "Ktrack1", "Ktrack2")
RANGES.update({"dFcoul1": (-100.0, 100.0, True), "dFcoul2": (-100.0, 100.0, True), "Ks3": (-1e9, 1e9, True),
               "Ktrack1": (-1e4, 1e4, True), "Ktrack2": (-1e4, 1e4, True)})
#: The residual force's velocity scales (m/s): cart i feels ``-sum_k Fres{i}_{k} bump(v_i / s_k)``
#: (``lfjc_opt.model.eom.residual_forces``), one weight per cart and scale: the slow and the fast
#: half of the closed-loop runs' speeds. A bump at 10 mm/s, below the encoders' velocity
#: resolution per sample (23 mm/s at 1 kHz), keeps the stick-slip fit from converging (it acts
#: at every stick and slip), and one at 300 mm/s is a viscous term at the rig's speeds (it trades with Beq).
RESIDUAL_SCALES = (0.03, 0.1)
#: The residual force's weights (N: the peak of each bump; 0 = none, the plain model), per cart
#: then per scale of ``RESIDUAL_SCALES``.
RESIDUAL_FIELDS = tuple(f"Fres{cart}_{k}" for cart in (1, 2) for k in range(1, len(RESIDUAL_SCALES) + 1))
RANGES.update({name: (-100.0, 100.0, True) for name in RESIDUAL_FIELDS})
#: SI unit of every numeric field (all but `friction_law`), written beside the values in saved JSON files.
UNITS: dict[str, str] = {
    "Rm": "ohm", "Kt": "N·m/A", "Km": "V·s/rad", "Jm": "kg·m²", "Kg": "1", "eta_g": "1", "eta_m": "1",
    "r_mp": "m", "M_cart_IP02": "kg", "M_extra_weight_IP02": "kg", "Beq1": "N·s/m", "M_cart_LFJ": "kg",
    "M_extra_weight_LFJ": "kg", "n_extra_weights_LFJ": "1", "M_spring": "kg",
    "M_spring_connecting_piece": "kg", "Ks": "N/m", "Beq2": "N·s/m", "Mc_offset": "kg", "Mc2_offset": "kg",
    "Fcoul1": "N", "Fcoul2": "N", "v_coulomb": "m/s", "enc_res_c": "m/count", "enc_res_2": "m/count",
    "travel": "m", "x_safe": "m", "v_max": "V", "dFstatic1": "N", "dFstatic2": "N",
    "v_stribeck1": "m/s", "v_stribeck2": "m/s", "x2_offset": "m", "u_offset": "V", **{name: "m" for name in STOP_FIELDS},
    "u_sat": "V",
    "dFcoul1": "N", "dFcoul2": "N", "Ks3": "N/m³", "Ktrack1": "N/m", "Ktrack2": "N/m",
    **{name: "N" for name in RESIDUAL_FIELDS},
}

#: Derived quantities users reach for by name, and how a rig file sets them instead.
_DERIVED_HINTS = {
    "Mc": "Mc is derived (IP02 cart + its weight + rotor + spring share); set M_cart_IP02, "
          "M_extra_weight_IP02 or Mc_offset",
    "Mc2": "Mc2 is derived (load cart + its weights + spring share); set M_cart_LFJ, "
           "M_extra_weight_LFJ, n_extra_weights_LFJ or Mc2_offset",
    "force_gain": "force_gain is derived from Rm, Kt, Kg, eta_g, eta_m and r_mp",
    "emf_damping": "emf_damping is derived from Rm, Kt, Km, Kg, eta_g, eta_m and r_mp",
    "Fstatic1": "Fstatic1 is derived (the breakaway force Fcoul1 + dFstatic1); set dFstatic1",
    "Fstatic2": "Fstatic2 is derived (the breakaway force Fcoul2 + dFstatic2); set dFstatic2",
    "unusable_fit": "this file holds the rig of a fit marked unusable (written by `fit --force`); "
                    "remove its 'unusable_fit' entry to use it anyway",
}


def _checked(name: str, value: Any) -> float | int | str:
    """`value` of field `name` as a plain float (an int for the weight count, a name for the
    friction law), within RANGES; a stop may be ±inf (none), and None reads as none."""
    if name == "friction_law":
        if value not in FRICTION_LAWS:
            raise ParameterError(f"friction_law must be one of {', '.join(FRICTION_LAWS)}, got {value!r}")
        return str(value)
    if name in STOP_FIELDS and (value is None or (isinstance(value, (float, np.floating)) and math.isinf(value))):
        none = -math.inf if name.endswith("_min") else math.inf
        if value is not None and value != none:
            raise ParameterError(f"{name} must be a position (m) or {none} (no stop), got {value!r}")
        return none
    if name in ACTUATOR_FIELDS and (value is None or value == math.inf):
        return math.inf  # no saturation (None in a file)
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    v = require_finite(name, value)
    lo, hi, inclusive = RANGES[name]
    if v < lo or (v == lo and not inclusive) or v > hi:
        low = "[" if inclusive else "("
        what = "positive" if lo == 0.0 and not inclusive else "non-negative" if lo == 0.0 else "in range"
        unit = "" if UNITS[name] == "1" else f" {UNITS[name]}"
        raise ParameterError(f"{name} must be {what}, within {low}{lo:g}, {hi:g}]{unit}, got {v!r}")
    if name == "n_extra_weights_LFJ":
        if v != int(v):
            raise ParameterError(f"n_extra_weights_LFJ must be a non-negative integer, got {value!r}")
        return int(v)
    return v


def check_file_format(data: dict[str, Any]) -> None:
    """Check the ``"format"`` entry of the rig JSON object `data` (1 when absent): a positive
    integer no newer than :data:`FILE_FORMAT`.

    Raises
    ------
    ParameterError
        Naming the format: not a positive integer, or newer than this toolkit reads.
    """
    stated = data.get("format", 1)
    if isinstance(stated, bool) or not isinstance(stated, int) or stated < 1:
        raise ParameterError(f"'format' must be a positive integer (the file layout's version), got {stated!r}")
    if stated > FILE_FORMAT:
        raise ParameterError(f"the file is in format {stated}, newer than this lfjc-opt reads (format "
                             f"{FILE_FORMAT} and older): it was written by a newer lfjc-opt; update lfjc-opt "
                             "to read it")


def check_unit_entry(units: Any, expected: dict[str, str]) -> None:
    """Check a rig file's ``"units"`` entry `units` against the `expected` unit of each field.

    Raises
    ------
    ParameterError
        When `units` is not a mapping, names a field that is not a parameter, or gives a unit
        other than the expected one (values are documented by it, never converted).
    """
    if not isinstance(units, dict):
        raise ParameterError(f"'units' must map field names to units, got {type(units).__name__}")
    wrong = {k: v for k, v in units.items() if expected.get(k, object()) != v}
    if wrong:
        name = next(iter(wrong))
        found = f"its unit is {expected[name]!r}" if name in expected else "it is not a parameter"
        raise ParameterError(f"'units' gives {name} as {wrong[name]!r}, but {found}; values are read "
                             f"in these units only")


@dataclass(frozen=True)
class Parameters:
    """The rig, in SI units. Frozen: use ``dataclasses.replace(p, Ks=...)`` for a changed rig.

    Attributes
    ----------
    Rm, Kt, Km, Jm, Kg, eta_g, eta_m, r_mp
        IP02 motor: armature resistance (Ω), torque constant (N·m/A), back-EMF constant
        (V·s/rad), rotor inertia (kg·m²), gear ratio, gearbox and motor efficiencies, pinion
        radius (m).
    M_cart_IP02, M_extra_weight_IP02
        IP02 cart mass with its connectors, and its extra weight (kg; 0 when not mounted).
    Beq1
        Viscous damping of the IP02 cart as configured (N·s/m): 5.4 with the weight, 4.3 without.
    M_cart_LFJ, M_extra_weight_LFJ, n_extra_weights_LFJ
        LFJC-E load cart, one of its extra weights (kg), and how many are mounted.
    M_spring, M_spring_connecting_piece
        Spring and connecting-piece masses (kg); the Hint 2 formulas split them between carts.
    Ks, Beq2
        Spring stiffness (N/m) and the load cart's viscous damping (N·s/m).
    Mc_offset, Mc2_offset
        Mass not in the tables (kg), added to `Mc` and `Mc2`; a fit of the masses sets them.
    Fcoul1, Fcoul2, v_coulomb
        Optional Coulomb friction force on each cart (N, 0 = off) and the velocity scale of its
        smooth sign ``tanh(v / v_coulomb)`` (m/s; the smooth-coulomb law's only).
    friction_law
        One of ``FRICTION_LAWS``: ``"viscous"`` (no Coulomb term: Fcoul and dFstatic must be
        0), ``"smooth-coulomb"`` (the default: ``g(v) tanh(v / v_coulomb)``, RK4) or
        ``"stick-slip"`` (a time-stepping step that holds a cart at rest while the force on it
        is within its breakaway force; ``lfjc_opt.model.integrate.stick_slip_sample``).
    dFstatic1, dFstatic2
        Breakaway (static) friction above the Coulomb level (N, >= 0): the breakaway force is
        ``Fstatic = Fcoul + dFstatic``, and the friction level ``g(v) = Fcoul + dFstatic
        exp(-(v / v_stribeck)²)`` falls to Fcoul once the cart slides (Stribeck).
    v_stribeck1, v_stribeck2
        Stribeck velocity of that decay (m/s).
    x2_offset
        Spring zero (m): the spring force is ``Ks (xc - x2 - x2_offset)``. The encoders' zeros
        act only through their difference, which this is (carts zeroed with the spring
        stretched or compressed).
    u_offset
        Input offset (V): an amplifier bias added to the command after its saturation.
    xc_min, xc_max, x2_min, x2_max
        One-sided stops (m, in the encoders' frame; ±inf = none): an end of the track or a
        bumper holds the cart there (an inelastic contact). Only the stick-slip law has them.
    enc_res_c, enc_res_2
        Encoder resolution of each cart (m/count).
    travel, x_safe
        Track travel (m) and the lab's safety limit from centre (m).
    v_max
        Amplifier / DAC voltage limit (V); the command is clipped to ±v_max.
    u_sat
        The actuator's saturation (V, the command's units; inf = none, None in a file): the
        drive sees the command clipped to ±u_sat (``lfjc_opt.model.eom.saturation``), a
        limit a fit identifies from where the response stops growing with the command.
    dFcoul1, dFcoul2
        Per-direction Coulomb friction (N): the level is ``Fcoul + dFcoul`` moving forward,
        ``Fcoul - dFcoul`` backward (a level below 0 acts as 0); 0 = the same both ways.
    Ks3
        The spring's cubic term (N/m³): its force is ``Ks d + Ks3 d³`` at the deflection d.
    Ktrack1, Ktrack2
        A position-dependent force on each cart, ``-Ktrack x`` (N/m; a cable's or the track's
        pull toward the encoder's zero); 0 = none.
    Fres1_1, Fres1_2, Fres2_1, Fres2_2
        A small residual force on each cart, a smooth function of its velocity (N): cart i
        feels ``-sum_k Fres{i}_{k} bump(v / s_k)``, ``bump(z) = z exp((1 - z²) / 2)`` (odd, 0 at
        rest, peak 1 at z = 1) at the scales s_k of ``RESIDUAL_SCALES`` (30 and 100 mm/s):
        a positive weight is an extra drag peaking at that speed (a low-speed friction curve the
        Coulomb, Stribeck and viscous terms miss); 0 = none.

    Raises
    ------
    ParameterError
        A value out of its physical range, or Coulomb terms with the viscous law (naming the field).

    Examples
    --------
    >>> from dataclasses import replace
    >>> from lfjc_opt import Parameters
    >>> rig = replace(Parameters(), Ks=200.0)
    >>> round(rig.Mc, 4), round(rig.Mc2, 4), rig.Ks
    (1.1456, 0.5425, 200.0)
    """

    Rm: float = 2.6
    Kt: float = 0.00767
    Km: float = 0.00767
    Jm: float = 3.9e-7
    Kg: float = 3.71
    eta_g: float = 1.0
    eta_m: float = 1.0
    r_mp: float = 6.35e-3
    M_cart_IP02: float = 0.57
    M_extra_weight_IP02: float = 0.37
    Beq1: float = BEQ_IP02_WITH_WEIGHT
    M_cart_LFJ: float = 0.470
    M_extra_weight_LFJ: float = 0.0
    n_extra_weights_LFJ: int = 2
    M_spring: float = 0.0
    M_spring_connecting_piece: float = 0.0725
    Ks: float = 160.0
    Beq2: float = 1.1
    Mc_offset: float = 0.0
    Mc2_offset: float = 0.0
    Fcoul1: float = 0.0
    Fcoul2: float = 0.0
    v_coulomb: float = 1e-3
    enc_res_c: float = ENCODER_RESOLUTION
    enc_res_2: float = ENCODER_RESOLUTION
    travel: float = 0.814
    x_safe: float = 0.3
    v_max: float = 10.0
    friction_law: str = "smooth-coulomb"
    dFstatic1: float = 0.0
    dFstatic2: float = 0.0
    v_stribeck1: float = 0.01
    v_stribeck2: float = 0.01
    x2_offset: float = 0.0
    u_offset: float = 0.0
    xc_min: float = -math.inf
    xc_max: float = math.inf
    x2_min: float = -math.inf
    x2_max: float = math.inf
    # the actuator
    u_sat: float = math.inf
    # the extended model's terms (EXTENDED_FIELDS), 0 = the plain model
    dFcoul1: float = 0.0
    dFcoul2: float = 0.0
    Ks3: float = 0.0
    Ktrack1: float = 0.0
    Ktrack2: float = 0.0
    # the residual force's weights (RESIDUAL_FIELDS), 0 = none
    Fres1_1: float = 0.0
    Fres1_2: float = 0.0
    Fres2_1: float = 0.0
    Fres2_2: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _checked(f.name, getattr(self, f.name)))
        self._check_friction()
        if self.x_safe > self.travel / 2.0:
            raise ParameterError(f"x_safe ({self.x_safe!r} m from centre) must lie within half the travel "
                                 f"({self.travel / 2.0!r} m)")
        for total, offset in (("Mc", "Mc_offset"), ("Mc2", "Mc2_offset")):
            mass = getattr(self, total)
            if not mass >= MIN_MASS:
                raise ParameterError(f"{total} must be at least {MIN_MASS:g} kg (a physical cart), got {mass!r} kg "
                                     f"({offset}={getattr(self, offset)!r})")

    def _check_friction(self) -> None:
        """The friction law's terms and the stops agree with the law (see the class docstring)."""
        coulomb = {n: getattr(self, n) for n in ("Fcoul1", "Fcoul2", "dFstatic1", "dFstatic2", "dFcoul1", "dFcoul2")
                   if getattr(self, n)}
        if self.friction_law == "viscous" and coulomb:
            raise ParameterError(f"friction_law 'viscous' has no Coulomb or breakaway friction, but {coulomb} "
                                 "is given: set friction_law to smooth-coulomb or stick-slip, or those to 0")
        stops = {n: getattr(self, n) for n in STOP_FIELDS if math.isfinite(getattr(self, n))}
        if stops and self.friction_law != "stick-slip":
            raise ParameterError(f"stops {stops} act in the stick-slip law's step only: set friction_law to "
                                 "stick-slip (with Fcoul1 = Fcoul2 = 0 it is viscous)")
        for cart in ("xc", "x2"):
            if not getattr(self, f"{cart}_min") < getattr(self, f"{cart}_max"):
                raise ParameterError(f"{cart}_min ({getattr(self, f'{cart}_min')!r} m) must lie below "
                                     f"{cart}_max ({getattr(self, f'{cart}_max')!r} m)")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def handout(cls, extra_weight: bool = True) -> "Parameters":
        """The handout's rig (the default); without the IP02 extra weight, Beq1 = 4.3 N·s/m.

        Parameters
        ----------
        extra_weight : bool
            Whether the IP02 cart carries its extra weight.

        Returns
        -------
        Parameters
            The handout's values.
        """
        if extra_weight:
            return cls()
        return cls(M_extra_weight_IP02=0.0, Beq1=BEQ_IP02)

    @classmethod
    def lumped(cls, Mc: float, Mc2: float, Ks: float, Beq1: float = 0.0, Beq2: float = 0.0) -> "Parameters":
        """A rig given by its lumped values, in SI units: the moving masses `Mc` and `Mc2` (kg),
        the spring `Ks` (N/m) and the viscous damping `Beq1`, `Beq2` (N·s/m; the motor's back-EMF
        comes on top of Beq1 under a voltage input), viscous friction only. The IP02's motor
        and parts stay (they set the voltage input's gain); `Mc_offset` and `Mc2_offset` make
        up the masses. For a force input and an input gain, see :meth:`lfjc_opt.RigModel.lumped`.

        Parameters
        ----------
        Mc, Mc2 : float
            Moving mass of the IP02 cart and of the load cart (kg).
        Ks : float
            Spring stiffness (N/m).
        Beq1, Beq2 : float
            Viscous damping of each cart (N·s/m).

        Returns
        -------
        Parameters
            The rig, its ``Mc`` and ``Mc2`` equal to `Mc` and `Mc2`.

        Raises
        ------
        ParameterError
            A value that is not a finite number, or out of a rig's range (a mass below
            ``MIN_MASS`` or more than 50 kg from the IP02's, Ks <= 0, a negative damping).
        """
        values = {name: require_finite(name, value) for name, value in
                  (("Mc", Mc), ("Mc2", Mc2), ("Ks", Ks), ("Beq1", Beq1), ("Beq2", Beq2))}
        base = cls(Ks=values["Ks"], Beq1=values["Beq1"], Beq2=values["Beq2"], friction_law="viscous")
        for total in ("Mc", "Mc2"):
            if not values[total] >= MIN_MASS:
                raise ParameterError(f"{total} must be at least {MIN_MASS:g} kg (a physical cart), got {values[total]!r}")
        try:
            return dataclasses.replace(base, Mc_offset=values["Mc"] - base.Mc, Mc2_offset=values["Mc2"] - base.Mc2)
        except ParameterError as exc:
            raise ParameterError(f"masses Mc = {values['Mc']!r} kg, Mc2 = {values['Mc2']!r} kg are beyond a rig's "
                                 f"range: {exc}") from exc

    # ------------------------------------------------------------------ derived values
    @property
    def M_rotor(self) -> float:
        """Rotor inertia reflected to the cart, ``eta_g Kg² Jm / r_mp²`` (kg)."""
        return self.eta_g * self.Kg**2 * self.Jm / self.r_mp**2

    @property
    def Mc(self) -> float:
        """IP02 cart's total moving mass by the handout's Hint 2 (kg); 1.1456 for the handout."""
        return (self.M_cart_IP02 + self.M_extra_weight_IP02 + self.M_rotor
                + self.M_spring_connecting_piece + self.M_spring / 2.0 + self.Mc_offset)

    @property
    def Mc2(self) -> float:
        """Load cart's total moving mass by the handout's Hint 2 (kg); 0.5425 for the handout."""
        return (self.M_cart_LFJ + self.n_extra_weights_LFJ * self.M_extra_weight_LFJ
                + self.M_spring_connecting_piece + self.M_spring / 2.0 + self.Mc2_offset)

    @property
    def force_gain(self) -> float:
        """Motor force per volt, ``eta_g Kg eta_m Kt / (Rm r_mp)`` (N/V); 1.7236 for the handout."""
        return self.eta_g * self.Kg * self.eta_m * self.Kt / (self.Rm * self.r_mp)

    @property
    def emf_damping(self) -> float:
        """Back-EMF damping, ``eta_g Kg² eta_m Kt Km / (Rm r_mp²)`` (N·s/m); 7.7236 for the handout."""
        return self.eta_g * self.Kg**2 * self.eta_m * self.Kt * self.Km / (self.Rm * self.r_mp**2)

    @property
    def Fstatic1(self) -> float:
        """Breakaway force of the IP02 cart, ``Fcoul1 + dFstatic1`` (N)."""
        return self.Fcoul1 + self.dFstatic1

    @property
    def Fstatic2(self) -> float:
        """Breakaway force of the load cart, ``Fcoul2 + dFstatic2`` (N)."""
        return self.Fcoul2 + self.dFstatic2

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """All fields as a plain dict (SI units, see ``UNITS``), the layout `from_dict` reads;
        a stop that is not there (±inf) and no saturation (inf) are None, so the dict is strict JSON.

        Returns
        -------
        dict
            Field name -> value (SI units); strict JSON.
        """
        return {k: (None if k in STOP_FIELDS + ACTUATOR_FIELDS and math.isinf(v) else v)
                for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Parameters":
        """Build from a dict of field values; missing fields keep the handout's defaults.

        An optional ``"format"`` entry must be one this toolkit reads (``check_file_format``).
        An optional ``"units"`` entry (as `save` writes) must give each named field its SI unit
        from ``UNITS``; it documents the file and is checked, not converted. An optional
        ``"input"`` entry must be ``"voltage"``: a model of another input kind (the
        lab's force in volt units) is read by :func:`lfjc_opt.rig.model_files.load_model`. A fitted
        model's entries (``"fit"``, its record, and ``"input_limit"``, which for a voltage is the
        rig's v_max) are not the rig's: they are checked and left out.

        Parameters
        ----------
        data : dict
            Field name to value (SI units), and the optional entries above.

        Returns
        -------
        Parameters
            The rig.

        Raises
        ------
        ParameterError
            On a newer file format, an unknown key (the message lists the valid ones, and says
            how derived quantities such as ``Mc`` are set), a value that is not a number, out of its
            physical range, a unit that is not ours, or an input kind other than the voltage.
        """
        if not isinstance(data, dict):
            raise ParameterError(f"parameters must be a JSON object, got {type(data).__name__}")
        check_file_format(data)
        data = dict(data)
        data.pop("format", None)
        units = data.pop("units", {})
        kind = data.pop("input", "voltage")
        if kind != "voltage":
            raise ParameterError(f"these parameters describe a model whose input is {kind!r}, not the motor voltage "
                                 "(e.g. the cart force in the lab's volt units): read them with "
                                 "lfjc_opt.rig.model_files.load_model, or give them where a force input is taken "
                                 "(fit, bode)")
        data.pop("fit", None)
        limit = data.pop("input_limit", None)
        valid = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(valid))
        if unknown:
            hints = "".join(f"; {_DERIVED_HINTS[k]}" for k in unknown if k in _DERIVED_HINTS)
            raise ParameterError(f"unknown parameter(s) {unknown}{hints}; valid names: {', '.join(valid)}")
        check_unit_entry(units, UNITS)
        params = cls(**data)
        if limit is not None and limit != params.v_max:
            raise ParameterError(f"input_limit {limit!r} V differs from v_max {params.v_max!r} V: a voltage input's "
                                 "limit is the rig's v_max")
        return params

    def save(self, path: str | Path) -> None:
        """Write the parameters to the JSON file `path` atomically, with a ``"units"`` entry.

        Parameters
        ----------
        path : str or pathlib.Path
            The JSON file.
        """
        atomic_write_text(path, json.dumps({"units": UNITS, **self.to_dict()}, indent=2, ensure_ascii=False) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> "Parameters":
        """Read parameters from a JSON file written by `save` (or by hand, any subset of fields).

        Parameters
        ----------
        path : str or pathlib.Path
            The JSON file.

        Returns
        -------
        Parameters
            The rig the file describes.

        Raises
        ------
        ParameterError
            When the file cannot be read, is not UTF-8 JSON, or holds invalid parameters.
        """
        data = read_json(path, "parameter file", ParameterError)
        try:
            return cls.from_dict(data)
        except ParameterError as exc:
            raise ParameterError(f"parameter file {str(path)!r}: {exc}") from exc
