"""The handout's closed-form identification (Assignment 3): peak ratio and period → Ks, Beq2.

The load cart against a clamped IP02 is a damped oscillator ``x2(t) = A e^{-zeta wn t}
cos(wd t + phi)``. Two positive peaks one damped period apart have the ratio
``Rp = p1 / p2 = exp(2 pi zeta / sqrt(1 - zeta^2))``, which inverts to

    zeta = |ln Rp| / sqrt(4 pi^2 + ln^2 Rp),   wd = 2 pi / period,   wn = wd / sqrt(1 - zeta^2),

and `lfjc_opt.analysis.physical_from_oscillation` gives ``Ks = Mc2 wn^2``,
``Beq2 = 2 zeta wn Mc2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from lfjc_opt.analysis import physical_from_oscillation
from lfjc_opt.parameters import Parameters
from lfjc_opt.validation import require_positive

from estimation.errors import EstimationError

__all__ = ["Oscillation", "identify", "oscillation_from_peaks"]


@dataclass(frozen=True)
class Oscillation:
    """A damped oscillation and the physical parameters it implies.

    Attributes
    ----------
    Rp : ratio of successive positive peaks (> 1).
    zeta : damping ratio.
    wn, wd : natural and damped frequency (rad/s).
    period : damped period (s).
    Ks : spring stiffness (N/m).
    Beq2 : load-cart viscous damping (N·s/m).
    Mc2 : load-cart mass used (kg).
    """

    Rp: float
    zeta: float
    wn: float
    wd: float
    period: float
    Ks: float
    Beq2: float
    Mc2: float

    def to_dict(self) -> dict[str, float]:
        """``{"Ks", "Beq2", "zeta", "wn", "wd", "Rp", "period"}`` as plain floats (SI units)."""
        return {"Ks": self.Ks, "Beq2": self.Beq2, "zeta": self.zeta, "wn": self.wn,
                "wd": self.wd, "Rp": self.Rp, "period": self.period}


def oscillation_from_peaks(Rp: float, period: float, m_c2: float | None = None) -> Oscillation:
    """The oscillation with peak ratio `Rp` (> 1) and damped `period` (s) on a load cart of `m_c2` kg.

    Raises
    ------
    EstimationError
        When ``Rp <= 1`` (no decay), or `period` or `m_c2` is not positive.
    """
    Rp = require_positive("Rp", Rp)
    if Rp <= 1.0:
        raise EstimationError(f"peak ratio Rp = p1/p2 must exceed 1 for a decaying oscillation, got {Rp!r}")
    period = require_positive("period", period)
    m_c2 = require_positive("m_c2", Parameters.handout().Mc2 if m_c2 is None else m_c2)
    log_rp = math.log(Rp)
    zeta = abs(log_rp) / math.sqrt(4.0 * math.pi**2 + log_rp**2)
    wd = 2.0 * math.pi / period
    wn = wd / math.sqrt(1.0 - zeta**2)
    Ks, Beq2 = physical_from_oscillation(wn, zeta, m_c2)
    return Oscillation(Rp=Rp, zeta=zeta, wn=wn, wd=wd, period=period, Ks=Ks, Beq2=Beq2, Mc2=m_c2)


def identify(p1: float, p2: float, period: float, m_c2: float | None = None) -> tuple[float, float]:
    """The handout's ``Identify(p1, p2, Period)``: Ks (N/m) and Beq2 (N·s/m) from two peaks.

    Parameters
    ----------
    p1, p2
        Heights of two successive positive peaks above the rest position (m), ``p1 > p2 > 0``.
    period
        Time between them (s), the damped period.
    m_c2
        Load-cart mass (kg); ``Parameters.handout().Mc2`` (0.5425 kg) when None.

    Returns
    -------
    (Ks, Beq2)
        Spring stiffness (N/m) and load-cart viscous damping (N·s/m).

    Raises
    ------
    EstimationError
        On a non-positive peak, ``p2 >= p1`` (no decay), or a non-positive period or mass.
    """
    for name, value in (("p1", p1), ("p2", p2)):
        require_positive(name, value)
    if p2 >= p1:
        raise EstimationError(f"p2 = {p2!r} must be smaller than p1 = {p1!r}: the peaks do not decay")
    osc = oscillation_from_peaks(p1 / p2, period, m_c2)
    return osc.Ks, osc.Beq2
