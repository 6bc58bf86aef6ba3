"""What a fit says of what the data do not determine: the direction (a combination of
parameters) named with how to fix it, and a friction the data cannot tell from 0 noted with
the upper limit they give, which does not make the fit unusable."""

import numpy as np
from test_estimation_common import HANDOUT, driven

from estimation import fit
from estimation.results.integrity import undetermined_direction


def test_the_least_determined_direction_names_the_parameters_that_trade_off():
    # Mc2 and Ks nearly collinear (correlation 0.999), Beq2 apart
    cov = np.array([[1.0, 0.999, 0.0], [0.999, 1.0, 0.0], [0.0, 0.0, 1.0]]) * np.outer([1e-3, 2.0, 0.1], [1e-3, 2.0, 0.1])
    text = undetermined_direction(("Mc2", "Ks", "Beq2"), cov)
    assert text == "+0.71 Mc2 +0.71 Ks (they move together)"
    cov[0, 1] = cov[1, 0] = -cov[0, 1]
    assert undetermined_direction(("Mc2", "Ks", "Beq2"), cov).endswith("(one grows as the other falls)")


def test_a_friction_the_data_cannot_tell_from_zero_is_noted_not_a_failure():
    # the true rig has no Coulomb friction; 0.3 s of a chirp leaves the load cart's level open
    result = fit(driven(4, duration=0.3), HANDOUT, ("Ks", "Beq1", "Beq2", "Fcoul2"), objective="prediction",
                 friction_law="smooth-coulomb")
    assert result.usable, result.why_unusable()
    assert result.status == "poorly_determined"  # usable, but it promises less than "converged"
    note = next(n for n in result.notes if n.startswith("poorly determined: Fcoul2"))
    assert "consistent with their physical bound 0" in note and "at most" in note and "hold one of them" in note


def test_a_covariance_beyond_floating_point_is_named_not_a_linear_algebra_error():
    """A covariance whose off-diagonal entries overflowed (finite variances, inf or nan between
    them) has no correlation to decompose: its parameters are named as undetermined (a fit on a
    synthetic lab set raised numpy's LinAlgError from eigvalsh there before)."""
    from estimation.results.integrity import _identifiability  # noqa: PLC0415

    cov = np.array([[1.0, np.inf, 0.0], [np.inf, 1.0, 0.0], [0.0, 0.0, 1.0]])
    reasons = _identifiability(("Mc2", "Ks", "Beq2"), np.array([0.1, 20.0, 1.0]), np.array([1.0, 1.0, 0.1]), cov)
    assert reasons and "do not determine Mc2, Ks" in reasons[0] and "not finite" in reasons[0]
