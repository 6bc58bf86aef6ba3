"""Bad input to the fit: clear errors naming the problem, never a NaN result."""

import dataclasses

import numpy as np
import pytest
from test_estimation_common import HANDOUT, driven, released

from estimation import EstimationError, fit
from lfjc_opt import LfjcError, Log


@pytest.fixture(scope="module")
def short():
    return driven(0, duration=1.0)


def test_driven_log_with_zero_input_is_rejected(short):
    silent = dataclasses.replace(short, vm=np.zeros(short.n))
    with pytest.raises(EstimationError, match="zero everywhere"):
        fit(silent, HANDOUT)


@pytest.mark.parametrize("free, words", [
    (("Ks", "stiffness"), "unknown parameter.*'stiffness'.*valid: Mc, Mc2, Ks"),
    (("Ks", "Ks"), "twice"),
    (("force_gain",), "unknown parameter"),
])
def test_unknown_or_repeated_free_names_are_rejected(short, free, words):
    with pytest.raises(EstimationError, match=words):
        fit(short, HANDOUT, free)


@pytest.mark.parametrize("params", ["lab", {"Ks": 150.0}])
def test_a_rig_that_is_not_parameters_is_rejected_naming_the_fix(short, params):
    with pytest.raises(EstimationError, match="params must be a Parameters.*load_model"):
        fit(short, params, ("Ks",))


def test_unidentifiable_names_in_a_clamped_fit_are_rejected():
    with pytest.raises(EstimationError, match=r"clamped \['Beq1'\] cannot be identified"):
        fit(released(0), HANDOUT, ("Ks", "Beq1"), experiment="free-oscillation")


@pytest.mark.parametrize("kwargs, words", [
    ({"experiment": "step-response"}, "unknown experiment 'step-response'"),
    ({"shooting": "triple"}, "unknown shooting 'triple'"),
    ({"outputs": ("dxc",)}, "has no dxc"),
    ({"outputs": ("theta",)}, r"unusable output\(s\) \['theta'\]"),
    ({"substeps": 0}, "substeps must be a positive integer"),
    ({"shooting": "multiple", "segment": -0.1}, "segment must be positive"),
    ({"input": "current"}, "unknown input kind 'current'"),
])
def test_bad_settings_are_rejected(short, kwargs, words):
    with pytest.raises(LfjcError, match=words):
        fit(short, HANDOUT, **kwargs)


@pytest.mark.parametrize("noise, words", [
    ({"xc": -1.0}, "noise level of xc must be positive, got -1.0"),
    ({"xc": 0.0}, "noise level of xc must be positive, got 0.0"),
    ({"xc": float("nan")}, "noise level of xc must be finite"),
    ({"xc": True}, "noise level of xc must be a number, got True"),
    ({"xq": 1e-5}, r"noise names \['xq'\], not fitted outputs; the fit's outputs: xc, x2"),
])
def test_noise_levels_are_checked(short, noise, words):
    with pytest.raises(EstimationError, match=words):
        fit(short, HANDOUT, noise=noise)


def test_a_given_noise_level_weights_its_output(short):
    """A level given for one output replaces its estimate; the other is still estimated."""
    estimated = fit(short, HANDOUT)
    given = fit(short, HANDOUT, noise={"xc": 2 * estimated.noise["xc"]})
    assert given.noise["xc"] == 2 * estimated.noise["xc"] and given.noise["x2"] == estimated.noise["x2"]
    assert given.usable


def test_closed_form_takes_numbers_only():
    from estimation import identify

    with pytest.raises(LfjcError, match="p1 must be a number, got '0.005'"):
        identify("0.005", "0.004", "0.36")
    with pytest.raises(LfjcError, match="period must be a number, got True"):
        identify(0.005, 0.004, True)


def test_too_few_samples_and_non_logs_are_rejected(short):
    tiny = short.window(0.0, 0.002)
    with pytest.raises(EstimationError, match="cannot determine"):
        fit(tiny, HANDOUT)
    with pytest.raises(EstimationError, match="one Log or a non-empty sequence"):
        fit([], HANDOUT)
    with pytest.raises(EstimationError, match="one Log"):
        fit(["run.csv"], HANDOUT)


def test_clamped_fit_needs_the_load_cart_position():
    log = released(0)
    with pytest.raises(EstimationError, match="none of the outputs x2, dx2"):
        fit(Log(t=log.t, vm=log.vm, xc=log.x2), HANDOUT, ("Ks",), experiment="free-oscillation")


@pytest.mark.parametrize("options", [dict(shooting="multiple", segment=0.002),
                                     dict(objective="prediction", spacing=0.001, velocities="free")])
def test_a_fit_too_large_for_memory_is_refused_before_anything_is_built(options):
    with pytest.raises(EstimationError, match="unknowns, more than the 4000"):
        fit(driven(0, duration=10.0), HANDOUT, **options)


def test_window_velocities_without_prediction_windows_are_refused():
    from test_estimation_common import HANDOUT, driven  # noqa: PLC0415

    from estimation import EstimationError, fit  # noqa: PLC0415

    with pytest.raises(EstimationError, match="velocities='free' sets the prediction windows"):
        fit(driven(1, duration=0.5), HANDOUT, ("Ks",), velocities="free")
