"""Least-squares fits on synthetic logs (noise 2e-5 m, 22.75 µm quantisation, 1 kHz)."""

import dataclasses

import numpy as np
import pytest
from test_estimation_common import HANDOUT, TRUE, driven, released

from estimation import FitWarning, fit, free_oscillation, to_parameters
from estimation.results.integrity import overall_status
from lfjc_opt import Parameters


@pytest.fixture(scope="module")
def driven_fit():
    return fit(driven(0), HANDOUT, ("Ks", "Beq1", "Beq2"))


def test_driven_fit_finds_a_rig_away_from_the_defaults(driven_fit):
    r = driven_fit
    assert r.converged and r.status == "converged"
    assert r.estimates["Ks"] == pytest.approx(TRUE.Ks, rel=0.005)
    assert r.estimates["Beq1"] == pytest.approx(TRUE.Beq1, rel=0.02)
    assert r.estimates["Beq2"] == pytest.approx(TRUE.Beq2, rel=0.05)
    assert min(r.fit_percent.values()) > 99.0
    assert 0.8 < r.sigma2 < 1.2  # the noise levels estimated from the log are right
    assert r.rms["xc"] == pytest.approx(np.hypot(2e-5, TRUE.enc_res_c / np.sqrt(12)), rel=0.1)


def test_result_carries_uncertainty_and_maps_to_parameters(driven_fit):
    r = driven_fit
    for name in r.free:
        lo, hi = r.ci95[name]
        assert lo < r.estimates[name] < hi
        assert hi - lo == pytest.approx(2 * 1.959964 * r.stderr[name], rel=1e-6)
    assert np.allclose(np.diag(r.correlation), 1.0)
    assert np.all(np.abs(r.correlation) <= 1.0 + 1e-12)
    p = r.to_parameters()
    assert (p.Ks, p.Beq1, p.Beq2) == (r.estimates["Ks"], r.estimates["Beq1"], r.estimates["Beq2"])
    assert p.Mc == HANDOUT.Mc and p.Mc2 == HANDOUT.Mc2
    assert set(r.to_dict()) >= {"estimates", "stderr", "ci95", "fit_percent", "status", "iterations", "seconds"}


def test_confidence_intervals_are_calibrated_over_seeds():
    """95 % intervals of 3 parameters over 8 seeds: at least 20 of 24 cover the truth
    (P(<= 19) is under 1 % for calibrated intervals), and not all are wildly wide."""
    covered, widths = 0, []
    for seed in range(1, 9):
        r = fit(driven(seed, duration=5.0), HANDOUT, ("Ks", "Beq1", "Beq2"))
        for name in r.free:
            lo, hi = r.ci95[name]
            covered += lo <= getattr(TRUE, name) <= hi
            widths.append((hi - lo) / getattr(TRUE, name))
    assert covered >= 20
    assert max(widths) < 0.01


def test_multiple_shooting_agrees_with_single_shooting(driven_fit):
    r = fit(driven(0), HANDOUT, ("Ks", "Beq1", "Beq2"), shooting="multiple", segment=0.2)
    assert r.converged and r.segments == 50
    for name in r.free:
        assert r.estimates[name] == pytest.approx(driven_fit.estimates[name], rel=1e-6)
        assert r.stderr[name] == pytest.approx(driven_fit.stderr[name], rel=1e-3)


def test_masses_and_coulomb_terms_can_be_free():
    rig = dataclasses.replace(TRUE, Mc_offset=0.08, Fcoul1=0.3, Fcoul2=0.05, v_coulomb=1e-2)
    start = dataclasses.replace(HANDOUT, v_coulomb=1e-2, Fcoul1=0.1, Fcoul2=0.02)
    r = fit(driven(0, duration=5.0, rig=rig), start, ("Mc", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2"))
    assert r.converged
    assert r.estimates["Mc"] == pytest.approx(rig.Mc, rel=0.01)
    assert r.estimates["Ks"] == pytest.approx(rig.Ks, rel=0.005)
    assert r.estimates["Fcoul1"] == pytest.approx(rig.Fcoul1, rel=0.1)
    assert r.estimates["Fcoul2"] == pytest.approx(rig.Fcoul2, rel=0.2)
    assert r.to_parameters().Mc == pytest.approx(r.estimates["Mc"], rel=1e-12)


def test_several_experiments_share_parameters_and_outputs_may_be_a_subset():
    logs = [driven(3, duration=3.0), driven(4, duration=3.0)]
    both = fit(logs, HANDOUT, ("Ks", "Beq1", "Beq2"))
    x2_only = fit(logs, HANDOUT, ("Ks", "Beq1", "Beq2"), outputs=("x2",))
    assert both.converged and x2_only.converged
    assert len(both.initial_states) == 2 and set(x2_only.fit_percent) == {"x2"}
    for r in (both, x2_only):
        assert r.estimates["Ks"] == pytest.approx(TRUE.Ks, rel=0.01)
    assert x2_only.stderr["Beq1"] > both.stderr["Beq1"]  # less data, wider interval


def test_explicit_noise_levels_weight_the_outputs():
    log = driven(0, duration=3.0)
    r = fit(log, dataclasses.replace(TRUE, Ks=160.0), ("Ks",), noise={"xc": 1e-3, "x2": 2.1e-5})
    assert r.noise["xc"] == 1e-3 and r.converged
    assert r.sigma2 < 0.6  # xc's residuals are far below the stated 1 mm


# ------------------------------------------------------------------ free oscillation
def test_free_oscillation_least_squares_within_0_3_and_2_percent():
    r = fit(released(0), HANDOUT, ("Ks", "Beq2"), experiment="free-oscillation")
    assert r.converged and r.clamped
    assert r.estimates["Ks"] == pytest.approx(HANDOUT.Ks, rel=0.003)
    assert r.estimates["Beq2"] == pytest.approx(HANDOUT.Beq2, rel=0.02)


def test_least_squares_spread_is_smaller_than_the_closed_forms():
    """Monte Carlo over 5 seeds: the LS spread on Ks and Beq2 is below the closed forms'."""
    ls, two_peak, regression = [], [], []
    for seed in range(10, 15):
        log = released(seed)
        r = fit(log, HANDOUT, ("Ks", "Beq2"), experiment="free-oscillation")
        fo = free_oscillation(log)
        ls.append([r.estimates["Ks"], r.estimates["Beq2"]])
        two_peak.append([fo.two_peak.Ks, fo.two_peak.Beq2])
        regression.append([fo.Ks, fo.Beq2])
    s_ls, s_two, s_reg = (np.std(a, axis=0, ddof=1) for a in (ls, two_peak, regression))
    assert np.all(s_ls < s_reg) and np.all(s_reg < s_two)


def test_unclamped_release_biases_the_closed_form_but_not_the_two_mass_fit():
    log = released(0, clamp_cart=False)
    fo = free_oscillation(log)
    assert abs(fo.Ks / HANDOUT.Ks - 1) > 0.05  # the closed form assumes a clamped IP02
    r = fit(log, HANDOUT, ("Ks", "Beq2"), experiment="free-oscillation", clamped=False)
    assert r.converged and not r.clamped
    assert r.estimates["Ks"] == pytest.approx(HANDOUT.Ks, rel=0.003)
    assert r.estimates["Beq2"] == pytest.approx(HANDOUT.Beq2, rel=0.03)


# ------------------------------------------------------------------ failure is visible
def test_a_fit_that_does_not_converge_is_marked_unusable():
    with pytest.warns(FitWarning, match="did not converge"):
        r = fit(driven(0, duration=3.0), HANDOUT, ("Ks", "Beq1", "Beq2"), max_iter=1)
    # the solver's stop is recorded; the status names it unless the estimates have a problem of
    # their own, which comes first whatever path the solver took (overall_status)
    assert not r.converged and not r.usable and r.solver_status == "max_iterations"
    assert r.status == overall_status("max_iterations", r.problems)
    with pytest.raises(Exception, match="not usable"):
        r.to_parameters()


def test_to_parameters_moves_masses_through_their_offsets():
    p = to_parameters(HANDOUT, {"Mc": 1.3, "Mc2": 0.4, "Ks": 100.0})
    assert (p.Mc, p.Mc2, p.Ks) == pytest.approx((1.3, 0.4, 100.0), rel=1e-12)
    assert p.M_cart_IP02 == HANDOUT.M_cart_IP02 and isinstance(p, Parameters)
