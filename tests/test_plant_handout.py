"""The handout's Assignment 2 table, computed by the toolkit from Parameters.handout()."""

import numpy as np
import pytest

from lfjc_opt import Parameters, observability_rank, poles, stability, state_space, system_type
from lfjc_opt.analysis.report import HANDOUT_OUTPUTS

# The handout's printed table (6.2, question 3).
A_HANDOUT = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                      [-139.665, 139.665, -11.456, 0], [294.931, -294.931, 0, -2.028]])
B_HANDOUT = np.array([0, 0, 1.505, 0])
POLES_HANDOUT = np.array([0, -2.347 + 20.275j, -2.347 - 20.275j, -8.790])


def test_masses_match_handout():
    p = Parameters.handout()
    assert round(p.Mc, 4) == 1.1456
    assert round(p.Mc2, 4) == 0.5425
    assert p.force_gain == pytest.approx(1.7236, abs=1e-4)
    assert p.emf_damping == pytest.approx(7.7236, abs=1e-4)
    assert p.M_rotor == pytest.approx(0.1331, abs=1e-4)


def test_A_B_match_handout_table():
    # The handout computed A with Mc rounded to 1.1456 kg and the force gain to 1.7236 N/V;
    # the unrounded values differ in the third decimal by at most 0.003 (A31: 160/1.14563).
    m = state_space(Parameters.handout())
    np.testing.assert_allclose(m.A, A_HANDOUT, rtol=3e-5, atol=1e-3)
    np.testing.assert_allclose(m.B.ravel(), B_HANDOUT, atol=1e-3)
    # With the handout's rounded mass the same expressions give the printed A exactly.
    rounded = state_space(Parameters(Mc_offset=1.1456 - Parameters().Mc))
    np.testing.assert_array_equal(np.round(rounded.A, 3), A_HANDOUT)


def test_poles_stability_type_observability():
    m = state_space(Parameters.handout())
    np.testing.assert_allclose(poles(m), POLES_HANDOUT, atol=1e-3)
    verdict = stability(m)
    assert not verdict.stable
    assert "origin" in verdict.reason
    assert system_type(m) == 1
    assert observability_rank(m, HANDOUT_OUTPUTS["C1"]) == 4
    assert observability_rank(m, HANDOUT_OUTPUTS["C2"]) == 3


def test_free_oscillation_values_from_errata():
    from lfjc_opt import oscillation_from_physical
    p = Parameters.handout()
    wn, zeta = oscillation_from_physical(p.Ks, p.Beq2, p.Mc2)
    assert wn == pytest.approx(17.17, abs=0.01)
    assert zeta == pytest.approx(0.059, abs=5e-4)
    assert 2 * np.pi / (wn * np.sqrt(1 - zeta**2)) == pytest.approx(0.366, abs=1e-3)
