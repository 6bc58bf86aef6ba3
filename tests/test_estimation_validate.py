"""Validation on a held-out log: free-run fit and 0.2 s-ahead prediction fit."""

import pytest
from test_estimation_common import HANDOUT, TRUE, driven

from estimation import EstimationError, fit, validate


@pytest.fixture(scope="module")
def fitted():
    return fit(driven(5, duration=4.0), HANDOUT, ("Ks", "Beq1", "Beq2"))


def test_fitted_model_predicts_a_held_out_log_better_than_the_start(fitted):
    held_out = driven(6, duration=4.0)
    ours, start = validate(fitted, held_out), validate(HANDOUT, held_out)
    for name in ("xc", "x2"):
        assert ours.free_run_fit[name] > 99.0
        assert ours.prediction_fit[name] > 95.0
        assert ours.free_run_fit[name] > start.free_run_fit[name] + 5
        assert ours.prediction_fit[name] > start.prediction_fit[name]
    assert validate(TRUE, held_out).free_run_fit["x2"] == pytest.approx(ours.free_run_fit["x2"], abs=0.05)
    assert ours.horizon == pytest.approx(0.2)
    assert set(ours.to_dict()) == {"free_run_fit", "prediction_fit", "horizon", "spacing"}


def test_validate_rejects_bad_settings(fitted):
    log = driven(6, duration=4.0)
    with pytest.raises(EstimationError, match="horizon 10.0 s"):
        validate(fitted, log, horizon=10.0)
    with pytest.raises(EstimationError, match="spacing must be positive"):
        validate(fitted, log, spacing=0.0)
    with pytest.raises(EstimationError, match="has no dxc"):
        validate(fitted, log, outputs=("dxc",))
