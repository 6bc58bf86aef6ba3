"""The handout's closed-form identification (Assignment 3): peak ratio and period → Ks, Beq2.

The load cart against a clamped IP02 is a damped oscillator ``x2(t) = A e^{-zeta wn t}
cos(wd t + phi)``. Two positive peaks one damped period apart have the ratio
``Rp = p1 / p2 = exp(2 pi zeta / sqrt(1 - zeta^2))``, which inverts to

    zeta = |ln Rp| / sqrt(4 pi^2 + ln^2 Rp),   wd = 2 pi / period,   wn = wd / sqrt(1 - zeta^2),

and `lfjc_opt.analysis.properties.physical_from_oscillation` gives ``Ks = Mc2 wn^2``,
``Beq2 = 2 zeta wn Mc2``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

from estimation.errors import EstimationError
from lfjc_opt.analysis.properties import physical_from_oscillation
from lfjc_opt.checks import require_positive
from lfjc_opt.errors import PlausibilityWarning
from lfjc_opt.rig.parameters import Parameters

__all__ = ["Oscillation", "identify", "oscillation_from_peaks"]

#: Largest plausible peak above rest (m): the load cart's spring travel is a few centimetres.
PLAUSIBLE_PEAK = 0.1
#: Plausible damped periods (s) of the load cart on its spring (about 0.37 s on the handout's rig).
PLAUSIBLE_PERIOD = (0.02, 5.0)
#: Plausible spring stiffnesses (N/m) of this kind of rig (160 N/m on the handout's).
PLAUSIBLE_KS = (1.0, 1e4)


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
        """The figures as a plain dict.

        Returns
        -------
        dict of str to float
            ``Ks`` (N/m), ``Beq2`` (N·s/m), ``zeta``, ``wn`` and ``wd`` (rad/s), ``Rp``, ``period`` (s).
        """
        return {"Ks": self.Ks, "Beq2": self.Beq2, "zeta": self.zeta, "wn": self.wn,
                "wd": self.wd, "Rp": self.Rp, "period": self.period}


def oscillation_from_peaks(Rp: float, period: float, m_c2: float | None = None) -> Oscillation:
    """The oscillation with peak ratio `Rp` and damped `period` on a load cart of `m_c2` kg.

    Parameters
    ----------
    Rp : float
        The ratio of two successive peaks, > 1.
    period : float
        The damped period (s), positive.
    m_c2 : float or None
        Load-cart mass (kg); ``Parameters.handout().Mc2`` when None.

    Returns
    -------
    Oscillation
        The damping ratio, natural and damped frequencies (rad/s), Ks (N/m) and Beq2 (N·s/m).

    Raises
    ------
    EstimationError
        When ``Rp <= 1`` (no decay), `period` or `m_c2` is not positive, or they give no finite
        stiffness.

    Warns
    -----
    PlausibilityWarning
        A Ks outside ``PLAUSIBLE_KS`` (a wrong unit, most likely).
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
    try:
        Ks, Beq2 = physical_from_oscillation(wn, zeta, m_c2)
    except OverflowError:
        Ks = Beq2 = math.inf
    if not (math.isfinite(Ks) and math.isfinite(Beq2) and Ks > 0):
        raise EstimationError(f"peak ratio {Rp!r}, period {period!r} s and mass {m_c2!r} kg give no finite "
                              f"stiffness (Ks = {Ks!r}): check the inputs and their units (m, s, kg)")
    if not PLAUSIBLE_KS[0] <= Ks <= PLAUSIBLE_KS[1]:
        warnings.warn(f"Ks = {Ks:.4g} N/m is outside {PLAUSIBLE_KS[0]:g} … {PLAUSIBLE_KS[1]:g} N/m, implausible for "
                      "this rig: check the units of the period (s) and the mass (kg)", PlausibilityWarning, stacklevel=2)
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
        On a non-positive peak, ``p2 >= p1`` (no decay), a non-positive period or mass, or
        inputs that give no finite stiffness.

    Warns
    -----
    PlausibilityWarning
        A peak over ``PLAUSIBLE_PEAK`` (mm given as m?), a period outside
        ``PLAUSIBLE_PERIOD`` (ms given as s?), or a Ks outside ``PLAUSIBLE_KS``.

    Examples
    --------
    >>> from estimation import identify
    >>> Ks, Beq2 = identify(0.0100, 0.0055, 0.31)  # peaks (m) and the period (s) between them
    >>> round(Ks, 1), round(Beq2, 2)
    (224.9, 2.09)
    """
    p1, p2 = (require_positive(name, value) for name, value in (("p1", p1), ("p2", p2)))
    if p2 >= p1:
        raise EstimationError(f"p2 = {p2!r} must be smaller than p1 = {p1!r}: the peaks do not decay")
    odd_peak = p1 > PLAUSIBLE_PEAK
    if odd_peak:
        warnings.warn(f"peak p1 = {p1:g} m is over {PLAUSIBLE_PEAK:g} m, more than the load cart's spring "
                      f"allows: were the peaks given in mm? (give metres: {p1 / 1e3:g} m)", PlausibilityWarning,
                      stacklevel=2)
    period = require_positive("period", period)
    odd_period = not PLAUSIBLE_PERIOD[0] <= period <= PLAUSIBLE_PERIOD[1]
    if odd_period:
        hint = f"in ms? (give seconds: {period / 1e3:g} s)" if period > PLAUSIBLE_PERIOD[1] else "check its unit (s)"
        warnings.warn(f"period {period:g} s is outside {PLAUSIBLE_PERIOD[0]:g} … {PLAUSIBLE_PERIOD[1]:g} s, the "
                      f"range of this rig's load-cart oscillation: {hint}", PlausibilityWarning, stacklevel=2)
    with warnings.catch_warnings():
        if odd_peak or odd_period:
            warnings.simplefilter("ignore", PlausibilityWarning)  # the cause is already named
        osc = oscillation_from_peaks(p1 / p2, period, m_c2)
    return osc.Ks, osc.Beq2
