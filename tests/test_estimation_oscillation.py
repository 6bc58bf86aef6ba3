"""Free-oscillation analysis: peaks, the two-peak method, the log-decrement regression."""

import dataclasses

import numpy as np
import pytest
from test_estimation_common import HANDOUT, released

from estimation import EstimationError, NoOscillationError, free_oscillation
from lfjc_opt import Log, synthesize


@pytest.mark.parametrize("method", ["two_peak", "regression"])
def test_closed_form_within_2_and_5_percent(method):
    osc = getattr(free_oscillation(released(0)), method)
    assert osc.Ks == pytest.approx(HANDOUT.Ks, rel=0.02)
    assert osc.Beq2 == pytest.approx(HANDOUT.Beq2, rel=0.05)


def test_quadratic_refinement_beats_3_point_parabola():
    """Spread of the two-peak Ks over seeds: the ±25 ms quadratic fit averages the encoder steps."""
    spread = {refine: np.std([free_oscillation(released(s), refine=refine).two_peak.Ks for s in range(6)])
              for refine in ("quadratic", "parabolic")}
    assert spread["quadratic"] < spread["parabolic"] / 5


def test_regression_stderr_matches_its_spread_and_covers_truth():
    results = [free_oscillation(released(s)) for s in range(6)]
    ks = np.array([r.Ks for r in results])
    se = np.mean([r.stderr["Ks"] for r in results])
    assert 0.4 < np.std(ks, ddof=1) / se < 2.5
    assert np.mean(np.abs(ks - HANDOUT.Ks) < 3 * se) >= 5 / 6


def test_peaks_are_one_period_apart_and_decay():
    res = free_oscillation(released(1))
    assert np.all(np.diff(res.peak_heights) < 0)
    assert np.diff(res.peak_times[:6]) == pytest.approx(res.regression.period, rel=0.01)
    assert res.peak_heights[0] == pytest.approx(0.01 * np.exp(-res.regression.zeta * res.regression.wn * res.peak_times[0]), rel=0.01)


def test_rest_offset_is_removed():
    log = released(2)
    shifted = dataclasses.replace(log, x2=log.x2 + 0.1234)
    a, b = free_oscillation(log), free_oscillation(shifted)
    assert b.offset == pytest.approx(a.offset + 0.1234, abs=1e-9)
    assert b.Ks == pytest.approx(a.Ks, rel=1e-9)


def test_plot_has_labelled_axes(tmp_path):
    fig = free_oscillation(released(0)).plot()
    ax = fig.axes[0]
    assert "(s)" in ax.get_xlabel() and "(mm)" in ax.get_ylabel()
    fig.savefig(tmp_path / "fo.png")


def test_to_dict_has_the_cli_keys():
    d = free_oscillation(released(0)).to_dict()
    assert {"Ks", "Beq2", "zeta", "wn", "wd"} <= set(d)
    assert all(np.isfinite(v) for v in d["stderr"].values())


def test_overdamped_log_is_rejected():
    rig = dataclasses.replace(HANDOUT, Beq2=40.0)  # zeta ~ 2
    with pytest.raises(NoOscillationError, match="peak"):
        free_oscillation(synthesize("free-oscillation", rig, seed=0))


def test_too_short_a_log_has_too_few_peaks():
    log = released(0).window(0.0, 0.5)
    with pytest.raises(NoOscillationError, match="need at least 2"):
        free_oscillation(log)


def test_log_without_x2_and_bad_settings_are_rejected():
    log = released(0)
    with pytest.raises(EstimationError, match="no load-cart position x2"):
        free_oscillation(Log(t=log.t, vm=log.vm, xc=log.x2))
    with pytest.raises(EstimationError, match="unknown peak refinement 'cubic'"):
        free_oscillation(log, refine="cubic")


def test_growing_oscillation_is_rejected():
    log = released(0)
    growing = dataclasses.replace(log, x2=log.x2 * np.exp(1.5 * log.t))
    with pytest.raises(NoOscillationError, match="does not decay"):
        free_oscillation(growing, offset=0.0)
