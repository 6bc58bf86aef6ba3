"""The h-ahead prediction metric and the prediction-error objective on synthetic logs
(noise 2e-5 m, 22.75 µm quantisation, 1 kHz), against closed forms where there are some."""

import dataclasses

import numpy as np
import pytest
from test_estimation_common import CHIRP, HANDOUT, TRUE, driven
from test_estimation_states import velocity_only

from estimation import EstimationError, FitWarning, fit, validate
from estimation.fitting.prediction import displacement_fit, prediction_fit, window_layout
from estimation.selection.crossval import fold_score
from lfjc_opt import synthesize
from lfjc_opt.simulation.plant import simulate_states

FREE = ("Ks", "Beq1", "Beq2")


@pytest.mark.parametrize("gain, expected", [(1.0, 100.0), (0.0, 0.0), (0.5, 50.0), (2.0, 0.0), (-1.0, -100.0)])
def test_displacement_fit_closed_forms(gain, expected):
    """A prediction of `gain` times the measured displacement scores 100 (1 - |1 - gain|)."""
    rng = np.random.default_rng(0)
    measured = np.cumsum(rng.normal(size=(7, 41)), axis=1) + rng.normal(size=(7, 1)) * 5
    predicted = measured[:, :1] + gain * (measured - measured[:, :1]) + 3.0  # an offset is not motion
    assert displacement_fit(measured, predicted) == pytest.approx(expected, abs=1e-9)


def test_window_layout_covers_the_log_with_windows_a_horizon_apart():
    starts, stops, tiles = window_layout(4001, 200, 50)
    assert starts[0] == 0 and starts[-1] == 3800 and np.all(np.diff(starts) == 50)
    assert np.all(np.asarray(stops) - np.asarray(starts) == 201) and stops[-1] <= 4001
    assert np.all(np.diff([starts[j] for j in tiles]) <= 200) and tiles[-1] == len(starts) - 1


def test_windows_further_apart_than_their_horizon_are_a_fit_too():
    """A window every 0.15 s of 0.1 s each: the samples between them are not fitted, and the
    reported trajectory predicts from each window's start to the next one's."""
    starts, stops, tiles = window_layout(5001, 100, 150)
    assert tiles == tuple(range(len(starts))) and len(set(tiles)) == len(tiles)
    log = driven(3, duration=3.0)
    r = fit(log, HANDOUT, FREE, objective="prediction", horizon=0.1, spacing=0.15)
    assert r.usable and r.simulated[0].shape == (log.n, 4)
    assert r.estimates["Ks"] == pytest.approx(TRUE.Ks, rel=0.02)


def test_prediction_fit_of_the_true_rig_is_near_perfect_and_a_wrong_rig_scores_lower():
    clean = synthesize("chirp", TRUE, duration=3.0, amplitude=3.0, noise=0.0, quantise=False, seed=1,
                       signal_options=CHIRP)
    right = prediction_fit(TRUE, clean)
    wrong = prediction_fit(dataclasses.replace(TRUE, Ks=0.7 * TRUE.Ks, Beq1=1.5 * TRUE.Beq1), clean)
    assert set(right) == {"xc", "x2"}
    assert min(right.values()) > 99.0  # only the start velocities, differentiated from positions, differ
    assert all(wrong[k] < right[k] - 5 for k in right)


@pytest.fixture(scope="module")
def prediction_result():
    return fit(driven(3, duration=4.0), HANDOUT, FREE, objective="prediction")


def test_prediction_objective_finds_the_rig_from_noisy_quantised_data(prediction_result):
    r = prediction_result
    assert r.usable and r.status == "converged"
    for name, tol in (("Ks", 0.01), ("Beq1", 0.03), ("Beq2", 0.1)):
        assert r.estimates[name] == pytest.approx(getattr(TRUE, name), rel=tol), name
    assert r.simulated[0].shape == (driven(3, duration=4.0).n, 4)  # the windows' predictions, tiled
    assert min(r.fit_percent.values()) > 95


def test_free_window_velocities_also_find_the_rig():
    r = fit(driven(3, duration=2.0), HANDOUT, FREE, objective="prediction", velocities="free", horizon=0.25,
            spacing=0.25)
    assert r.converged
    assert r.estimates["Ks"] == pytest.approx(TRUE.Ks, rel=0.01)


def test_a_bound_reaches_the_fit_and_an_estimate_on_it_is_not_usable():
    with pytest.warns(FitWarning, match="bound"):
        r = fit(driven(3, duration=2.0), HANDOUT, FREE, objective="prediction", bounds={"Ks": (150.0, 400.0)})
    assert r.estimates["Ks"] == pytest.approx(150.0)  # the truth (130) lies below the bound
    assert not r.usable


def test_v_coulomb_is_a_fit_option_that_the_fitted_rig_keeps():
    rig = dataclasses.replace(TRUE, Fcoul1=0.3, v_coulomb=4e-3)
    log = driven(4, duration=1.5, rig=rig)
    r = fit(log, HANDOUT, ("Ks", "Beq1", "Fcoul1"), objective="prediction", v_coulomb=4e-3, substeps=2)
    assert r.params.v_coulomb == 4e-3 and r.to_parameters().v_coulomb == 4e-3
    assert r.estimates["Fcoul1"] == pytest.approx(0.3, rel=0.1)


@pytest.mark.parametrize("options, message", [
    ({"objective": "windows"}, "unknown objective 'windows'"),
    ({"objective": "prediction", "shooting": "multiple"}, "has its own windows"),
    ({"objective": "prediction", "velocities": "fitted"}, "unknown velocities"),
    ({"objective": "prediction", "horizon": 10.0}, "horizon 10.0 s"),
    ({"bounds": {"Mc": (0.1, 2.0)}}, "not free"),
    ({"bounds": {"Ks": (200.0, 100.0)}}, "need lower < upper"),
    ({"bounds": {"Ks": (200.0, 300.0)}}, "outside its bounds"),
    ({"bounds": {"Ks": 5.0}}, "must be a pair"),
    ({"max_iter": 0}, "max_iter must be a positive integer"),
    ({"tol": -1.0}, "tol"),
])
def test_bad_settings_are_clear_errors(options, message):
    with pytest.raises(EstimationError, match=message):
        fit(driven(3, duration=2.0), HANDOUT, FREE, **options)


def test_a_velocity_only_log_is_fitted_on_its_rebuilt_positions():
    log = velocity_only(driven(3, duration=2.0))
    for objective in ("simulation", "prediction"):
        r = fit(log, HANDOUT, FREE, objective=objective)
        assert r.converged, objective
        assert set(r.fit_percent) == {"xc", "x2"}
        for name, tol in (("Ks", 0.01), ("Beq1", 0.03), ("Beq2", 0.1)):
            assert r.estimates[name] == pytest.approx(getattr(TRUE, name), rel=tol), (objective, name)
    with pytest.raises(EstimationError, match="has no positions"):
        prediction_fit(TRUE, log)
    v = validate(r, log)  # scored by its free run only: the windows need measured positions
    assert v.prediction_fit == {} and set(v.free_run_fit) == {"dxc", "dx2"}  # noisy backward differences
    with pytest.raises(EstimationError, match="velocity-only logs measure"):
        fit(log, HANDOUT, FREE, objective="prediction", velocities="free")


def test_an_input_limit_fits_a_force_command_that_clips_below_its_largest_value():
    """A ±3 (V as force) chirp through an amplifier that clips at ±2: the fit with the limit
    finds the rig, the fit without it is biased and predicts worse; the result keeps the limit."""
    command = driven(3, duration=2.0)
    X = simulate_states(TRUE, command.t, np.clip(command.vm, -2.0, 2.0), input="force")
    rng = np.random.default_rng(5)
    measured = np.round((X[:, :2] + rng.normal(0.0, 2e-5, X[:, :2].shape)) / 22.75e-6) * 22.75e-6
    log = dataclasses.replace(command, xc=measured[:, 0], x2=measured[:, 1])
    options = {"objective": "prediction", "input": "force"}
    limited = fit(log, HANDOUT, FREE, input_limit=2.0, **options)
    plain = fit(log, HANDOUT, FREE, **options)
    assert limited.usable and limited.input_limit == 2.0 and plain.input_limit is None
    for name, tol in (("Ks", 0.01), ("Beq1", 0.03), ("Beq2", 0.1)):
        assert limited.estimates[name] == pytest.approx(getattr(TRUE, name), rel=tol), name
    assert abs(plain.estimates["Beq1"] / TRUE.Beq1 - 1) > 0.1  # the clipped force read as damping
    score, unlimited = fold_score(limited, log), fold_score(plain, log)
    assert min(score.values()) > 95 and all(score[k] > unlimited[k] + 1 for k in score)
    starts, measured_w, predicted = limited.predict(log)
    assert 100 * (1 - np.linalg.norm(predicted[..., 0] - measured_w[..., 0]) / np.linalg.norm(
        measured_w[..., 0] - measured_w[:, :1, 0])) == pytest.approx(score["xc"])
    assert validate(limited, log).prediction_fit == pytest.approx(score)
    free_run = limited.simulate(log, np.zeros(4))
    assert np.allclose(free_run, limited.model().simulate(log.t, log.vm), atol=1e-9)
    assert np.max(np.abs(free_run[:, :2] - X[:, :2])) < 1e-3  # the clipped force drives both


def test_an_input_limit_on_a_voltage_input_is_the_fitted_rigs_v_max():
    r = fit(driven(3, duration=1.0), HANDOUT, FREE, objective="prediction", input_limit=2.5)
    assert r.to_parameters().v_max == 2.5 and r.input_limit is None
    with pytest.raises(EstimationError, match="input_limit"):
        fit(driven(3, duration=1.0), HANDOUT, FREE, input_limit=-1.0)
