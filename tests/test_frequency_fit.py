"""The frequency-domain fit: parameters from sine-sweep points, the joint time + frequency fit,
cross-validation on time-domain runs, and what a fit that cannot explain its points says."""

import dataclasses
import warnings
from functools import lru_cache

import numpy as np
import pytest
from test_frequency_common import HANDOUT, TRUE, sweep

from estimation import FitWarning, UnusableFitError, fit, validate
from estimation.errors import FrequencyError
from estimation.frequency.fit import frequency_fit, joint_fit
from estimation.frequency.measure import measure
from estimation.results.integrity import overall_status
from lfjc_opt import synthesize


@lru_cache(maxsize=None)
def _points():
    return measure(sweep()).points


@lru_cache(maxsize=None)
def _chirp(seed: int, duration: float = 6.0):
    return synthesize("chirp", TRUE, duration=duration, amplitude=3.0, seed=seed,
                      signal_options={"f0": 1.0, "f1": 10.0})


@pytest.mark.parametrize("free", [("Ks", "Beq1", "Beq2"), ("Mc", "Mc2", "Ks", "Beq1", "Beq2")])
def test_frequency_fit_recovers_the_rig(free):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ff = frequency_fit(_points(), HANDOUT, free)
    assert ff.converged and ff.status == "converged"
    assert 0.2 < ff.sigma2 < 3.0  # the points' uncertainties are right
    truth = {"Mc": TRUE.Mc, "Mc2": TRUE.Mc2, "Ks": TRUE.Ks, "Beq1": TRUE.Beq1, "Beq2": TRUE.Beq2}
    for name in free:
        assert ff.estimates[name] == pytest.approx(truth[name], rel=0.01), name
        assert abs(ff.estimates[name] - truth[name]) < 4 * ff.stderr[name], name
    rig = ff.to_parameters()
    assert rig.Ks == pytest.approx(ff.estimates["Ks"])
    assert set(ff.to_dict()) >= {"estimates", "stderr", "ci95", "sigma2", "status"}


def test_joint_fit_adds_the_time_domains_information_and_validates_on_time_runs():
    time_fit = fit(_chirp(1), HANDOUT, ("Ks", "Beq1", "Beq2"))
    freq = frequency_fit(_points(), HANDOUT, ("Ks", "Beq1", "Beq2"))
    joint = joint_fit(time_fit, _points())
    assert joint.converged and joint.joint and joint.n_residuals == freq.n_residuals + 3
    for name in ("Ks", "Beq1", "Beq2"):
        assert joint.estimates[name] == pytest.approx(getattr(TRUE, name), rel=0.01)
        assert joint.stderr[name] < min(freq.stderr[name], time_fit.stderr[name])
    # cross-validation: the rig fitted to the sweep predicts a time-domain run it never saw
    held_out = _chirp(7)
    v_freq, v_nominal = validate(freq.to_parameters(), held_out), validate(HANDOUT, held_out)
    for name in ("xc", "x2"):
        assert v_freq.free_run_fit[name] > 95.0
        assert v_freq.free_run_fit[name] > v_nominal.free_run_fit[name]


def test_a_model_that_cannot_explain_the_points_is_a_poor_fit():
    wrong = dataclasses.replace(HANDOUT, Beq1=2.0)  # Beq1 held far from the truth
    with pytest.warns(FitWarning, match="misses the points"):
        ff = frequency_fit(_points(), wrong, ("Ks",))
    assert ff.status == "poor_fit" and not ff.converged and ff.sigma2 > 10
    with pytest.raises(UnusableFitError, match="poor_fit"):
        ff.to_parameters()
    assert ff.to_parameters(accept_poor_fit=True).Beq1 == 2.0


def test_points_that_cannot_fix_every_parameter_are_unidentifiable():
    """x2/Vm = g Ks / (s D(s)) has four coefficients: it cannot fix all five physical parameters."""
    x2_only = {"x2": _points()["x2"]}
    with pytest.warns(FitWarning, match="'unidentifiable'"):
        ff = frequency_fit(x2_only, HANDOUT, ("Mc", "Mc2", "Ks", "Beq1", "Beq2"))
    assert "unidentifiable" in {p.code for p in ff.problems} and not ff.converged
    assert ff.status == overall_status("converged", ff.problems)    # an estimate problem, whatever the stop
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # with xc too it is identifiable
        assert frequency_fit(_points(), HANDOUT, ("Mc", "Mc2", "Ks", "Beq1", "Beq2")).converged


def test_bad_fit_requests_are_clear_errors():
    with pytest.raises(FrequencyError, match=r"unknown parameter\(s\) in free: \['Fcoul1'\]; valid: Mc, Mc2, Ks, Beq1, Beq2"):
        frequency_fit(_points(), HANDOUT, ("Fcoul1",))
    with pytest.raises(FrequencyError, match="twice"):
        frequency_fit(_points(), HANDOUT, ("Ks", "Ks"))
    with pytest.raises(FrequencyError, match="needs measured points"):
        frequency_fit({}, HANDOUT)
    one = {"xc": dataclasses.replace(_points()["xc"], frequency=np.array([2.0]), response=_points()["xc"].response[:1],
                                     gain_std=_points()["xc"].gain_std[:1], phase_std=_points()["xc"].phase_std[:1],
                                     sources=("a",))}
    with pytest.raises(FrequencyError, match="2 residuals cannot determine 3"):
        frequency_fit(one, HANDOUT, ("Ks", "Beq1", "Beq2"))
    with pytest.raises(FrequencyError, match="usable"):
        joint_fit("not a fit", _points())
