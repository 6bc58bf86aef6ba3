"""identify(): the handout's formulas, their inverse, and bad input."""

import math

import pytest

from estimation import EstimationError, identify, oscillation_from_peaks
from lfjc_opt import LfjcError, Parameters, oscillation_from_physical


def test_identify_is_the_handouts_formulas():
    p1, p2, period, m = 0.010, 0.0069, 0.366, 0.5425
    ln_rp = math.log(p1 / p2)
    zeta = abs(ln_rp) / math.sqrt(4 * math.pi**2 + ln_rp**2)
    wn = (2 * math.pi / period) / math.sqrt(1 - zeta**2)
    Ks, Beq2 = identify(p1, p2, period, m)
    assert Ks == pytest.approx(m * wn**2, rel=1e-14)
    assert Beq2 == pytest.approx(2 * zeta * wn * m, rel=1e-14)


def test_default_mass_is_the_handouts():
    assert identify(0.01, 0.007, 0.366) == identify(0.01, 0.007, 0.366, Parameters.handout().Mc2)


@pytest.mark.parametrize("Ks, Beq2, Mc2", [(160.0, 1.1, 0.5425), (40.0, 3.0, 0.29), (500.0, 0.2, 1.0)])
def test_identify_inverts_the_forward_relations(Ks, Beq2, Mc2):
    wn, zeta = oscillation_from_physical(Ks, Beq2, Mc2)
    wd = wn * math.sqrt(1 - zeta**2)
    period = 2 * math.pi / wd
    rp = math.exp(2 * math.pi * zeta / math.sqrt(1 - zeta**2))
    p1 = 0.01
    assert identify(p1, p1 / rp, period, Mc2) == pytest.approx((Ks, Beq2), rel=1e-12)
    osc = oscillation_from_peaks(rp, period, Mc2)
    assert (osc.zeta, osc.wn, osc.wd) == pytest.approx((zeta, wn, wd), rel=1e-12)


@pytest.mark.parametrize("args, words", [
    ((0.01, 0.01, 0.366), "do not decay"),
    ((0.007, 0.01, 0.366), "do not decay"),
    ((-0.01, 0.005, 0.366), "p1 must be positive"),
    ((0.01, 0.0, 0.366), "p2 must be positive"),
    ((0.01, 0.007, 0.0), "period must be positive"),
    ((0.01, 0.007, -1.0), "period must be positive"),
    ((0.01, 0.007, 0.366, 0.0), "m_c2 must be positive"),
    ((0.01, float("nan"), 0.366), "p2 must be finite"),
])
def test_identify_rejects_bad_input(args, words):
    with pytest.raises(LfjcError, match=words):
        identify(*args)


def test_no_decay_is_an_estimation_error():
    with pytest.raises(EstimationError):
        identify(0.01, 0.02, 0.366)
