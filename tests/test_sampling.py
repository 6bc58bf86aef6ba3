"""Rigs drawn from a covariance or a box: moments, the truncation to physical rigs, bad input."""

import math

import numpy as np
import pytest

from lfjc_opt import LfjcError, Parameters
from lfjc_opt.rig.sampling import box_parameters, sample_parameters, with_values

P = Parameters.handout()


def test_draws_reproduce_mean_and_covariance_masses_through_offsets():
    names = ("Ks", "Beq2", "Mc2")
    mean = np.array([150.0, 1.2, 0.60])
    std = np.array([2.0, 0.01, 0.005])
    corr = np.array([[1.0, 0.6, -0.3], [0.6, 1.0, 0.0], [-0.3, 0.0, 1.0]])
    cov = np.outer(std, std) * corr
    rigs = sample_parameters(P, names, mean, cov, 4000, seed=3)
    X = np.array([[r.Ks, r.Beq2, r.Mc2] for r in rigs])
    assert len(rigs) == 4000 and all(r.Mc == P.Mc and r.Beq1 == P.Beq1 for r in rigs[:50])
    # Standard error of a mean is std / sqrt(4000) = std / 63: 4 of them is a wide margin.
    assert np.all(np.abs(X.mean(axis=0) - mean) < 4 * std / math.sqrt(4000))
    np.testing.assert_allclose(X.std(axis=0), std, rtol=0.05)
    np.testing.assert_allclose(np.corrcoef(X.T), corr, atol=0.05)
    assert rigs[0].Mc2_offset == pytest.approx(rigs[0].Mc2 - P.Mc2)
    again = sample_parameters(P, names, mean, cov, 5, seed=3)
    assert again == rigs[:5] and sample_parameters(P, names, mean, cov, 5, seed=4) != again


def test_truncation_resamples_to_the_truncated_normal():
    # Beq2 ~ N(0.1, 0.1²) cut at 0: mean mu + sigma phi(a) / (1 - Phi(a)) with a = -1 (closed form).
    rigs = sample_parameters(P, ["Beq2"], [0.1], [[0.01]], 4000, seed=1)
    b = np.array([r.Beq2 for r in rigs])
    a = -1.0
    phi, Phi = math.exp(-a * a / 2) / math.sqrt(2 * math.pi), 0.5 * (1 + math.erf(a / math.sqrt(2)))
    expected = 0.1 + 0.1 * phi / (1 - Phi)
    assert b.min() > 0.0 and np.mean(b == 0.0) == 0.0           # resampled, not clipped onto 0
    assert abs(b.mean() - expected) < 4 * 0.085 / math.sqrt(4000)


def test_box_is_uniform_within_its_bounds_and_cut_to_physical():
    rigs = box_parameters(P, {"Ks": 0.05, "Mc": 0.1}, 2000, seed=0)
    ks, mc = np.array([r.Ks for r in rigs]), np.array([r.Mc for r in rigs])
    assert ks.min() >= 152.0 and ks.max() <= 168.0 and abs(ks.mean() - 160.0) < 4 * 4.62 / math.sqrt(2000)
    assert mc.min() >= 0.9 * P.Mc and mc.max() <= 1.1 * P.Mc and np.ptp(mc) > 0.19 * P.Mc
    wide = box_parameters(P, {"Beq2": 1.5}, 500, seed=0)              # the box reaches below 0
    assert min(r.Beq2 for r in wide) >= 0.0 and max(r.Beq2 for r in wide) > 2.5


def test_with_values_sets_total_masses():
    rig = with_values(P, {"Mc": 1.3, "Mc2": 0.7, "Ks": 150.0})
    assert rig.Mc == pytest.approx(1.3) and rig.Mc2 == pytest.approx(0.7) and rig.Ks == 150.0


@pytest.mark.parametrize("call, message", [
    (lambda: sample_parameters(P, ["Kss"], [1.0], [[1.0]], 5, 0), "cannot vary ['Kss']; valid names"),
    (lambda: sample_parameters(P, ["Ks", "Ks"], [1.0, 1.0], np.eye(2), 5, 0), "distinct"),
    (lambda: sample_parameters(P, ["Mc", "Mc_offset"], [1.0, 0.0], np.eye(2), 5, 0), "Mc or Mc_offset"),
    (lambda: sample_parameters(P, ["Ks"], [1.0, 2.0], [[1.0]], 5, 0), "mean must have shape (1,)"),
    (lambda: sample_parameters(P, ["Ks", "Beq1"], [1.0, 2.0], [[1.0, 0.5], [0.0, 1.0]], 5, 0), "symmetric"),
    (lambda: sample_parameters(P, ["Ks", "Beq1"], [1.0, 2.0], [[1.0, 2.0], [2.0, 1.0]], 5, 0), "semidefinite"),
    (lambda: sample_parameters(P, ["Ks"], [160.0], [[np.nan]], 5, 0), "cov must be finite"),
    (lambda: sample_parameters(P, ["Ks"], [160.0], [[1.0]], 0, 0), "n (number of rigs)"),
    (lambda: sample_parameters(P, ["Ks"], [160.0], [[1.0]], 5, -1), "seed"),
    (lambda: sample_parameters(P, ["Ks"], [-50.0], [[1.0]], 5, 0), "physical rigs"),
    (lambda: box_parameters(P, {"Fcoul1": 0.1}, 5, 0), "nominal value of 0"),
    (lambda: box_parameters(P, {"Ks": -0.1}, 5, 0), "non-negative"),
])
def test_bad_input_is_our_error(call, message):
    with pytest.raises(LfjcError) as info:
        call()
    assert message in str(info.value)
