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
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from lfjc_opt.errors import ParameterError
from lfjc_opt.validation import require_finite, require_nonnegative, require_positive

__all__ = ["Parameters", "BEQ_IP02", "BEQ_IP02_WITH_WEIGHT", "ENCODER_RESOLUTION"]

#: Viscous damping of the IP02 cart without / with its extra weight (N·s/m).
BEQ_IP02 = 4.3
BEQ_IP02_WITH_WEIGHT = 5.4
#: Cart encoder resolution: 4096 counts/rev on a 14.8 mm pinion (m/count).
ENCODER_RESOLUTION = 22.7485e-6

# Fields that may be zero (offsets, friction, efficiencies are checked separately).
_NONNEGATIVE = {
    "M_extra_weight_IP02", "M_extra_weight_LFJ", "M_spring", "M_spring_connecting_piece",
    "Beq1", "Beq2", "Fcoul1", "Fcoul2",
}
_SIGNED = {"Mc_offset", "Mc2_offset"}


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
        smooth sign ``tanh(v / v_coulomb)`` (m/s).
    enc_res_c, enc_res_2
        Encoder resolution of each cart (m/count).
    travel, x_safe
        Track travel (m) and the lab's safety limit from centre (m).
    v_max
        Amplifier / DAC voltage limit (V); the command is clipped to ±v_max.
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

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "n_extra_weights_LFJ":
                if isinstance(value, bool) or int(value) != value or value < 0:
                    raise ParameterError(f"n_extra_weights_LFJ must be a non-negative integer, got {value!r}")
            elif f.name in _SIGNED:
                require_finite(f.name, value)
            elif f.name in _NONNEGATIVE:
                require_nonnegative(f.name, value)
            else:
                require_positive(f.name, value)
        for name in ("eta_g", "eta_m"):
            if getattr(self, name) > 1.0:
                raise ParameterError(f"{name} is an efficiency and must be in (0, 1], got {getattr(self, name)!r}")
        if self.Mc <= 0.0:
            raise ParameterError(f"Mc must be positive, got {self.Mc!r} (Mc_offset={self.Mc_offset!r})")
        if self.Mc2 <= 0.0:
            raise ParameterError(f"Mc2 must be positive, got {self.Mc2!r} (Mc2_offset={self.Mc2_offset!r})")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def handout(cls, extra_weight: bool = True) -> "Parameters":
        """The handout's rig (the default); without the IP02 extra weight, Beq1 = 4.3 N·s/m."""
        if extra_weight:
            return cls()
        return cls(M_extra_weight_IP02=0.0, Beq1=BEQ_IP02)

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

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """All fields as a plain dict (SI units), the layout `from_dict` and the JSON files use."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Parameters":
        """Build from a dict of field values; missing fields keep the handout's defaults.

        Raises
        ------
        ParameterError
            On an unknown key (the message lists the valid ones) or an invalid value.
        """
        if not isinstance(data, dict):
            raise ParameterError(f"parameters must be a JSON object, got {type(data).__name__}")
        valid = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(valid))
        if unknown:
            raise ParameterError(f"unknown parameter(s) {unknown}; valid names: {', '.join(valid)}")
        return cls(**data)

    def save(self, path: str | Path) -> None:
        """Write the parameters to the JSON file `path`."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> "Parameters":
        """Read parameters from a JSON file written by `save` (or by hand, any subset of fields)."""
        try:
            data = json.loads(Path(path).read_text())
        except OSError as exc:
            raise ParameterError(f"cannot read parameter file {str(path)!r}: {exc.strerror}") from exc
        except json.JSONDecodeError as exc:
            raise ParameterError(f"parameter file {str(path)!r} is not valid JSON: {exc}") from exc
        return cls.from_dict(data)
