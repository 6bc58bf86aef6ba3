"""The moving-horizon estimator: the steady-state Kalman filter on the linear model, friction
that steps mid-run, stuck carts, and its errors. Data with encoder noise and quantisation."""

import dataclasses

import numpy as np
import pytest

from lfjc_opt import Parameters
from lfjc_opt.model.eom import MODEL_PARAMETERS
from lfjc_opt.simulation.plant import Plant, Sensor
from mpc import MHE, MPC, KalmanFilter, SampleModel, StepInputError, WeightError, simulate_closed_loop

RIG = dataclasses.replace(Parameters.handout(), Fcoul1=0.8, Fcoul2=1.0, v_coulomb=1e-3)
Ts = 0.01


def measured(plants, inputs, seed):
    """Encoder readings (n, 2) and true states (n, 4) of a run from rest: `plants[k]` steps
    sample k with `inputs[k]` (V)."""
    sensor, rng = Sensor(), np.random.default_rng(seed)
    quantise = sensor.quantiser(RIG)
    noise = sensor.noise((len(inputs), 2), rng)
    x, ys, xs = np.zeros(4), [], []
    for k, u in enumerate(inputs):
        xs.append(x)
        ys.append(quantise(x[:2] + noise[k]))
        x = plants[k].step(x, u)
    return np.array(ys), np.array(xs)


def estimate(estimators, ys, inputs):
    """Each estimator's states (n, 4) over the run, started at the first reading."""
    out = []
    for est in estimators:
        est.reset(np.array([ys[0, 0], ys[0, 1], 0.0, 0.0]))
        rows = []
        for y, u in zip(ys, inputs):
            rows.append(est.correct(y)[0])
            est.predict(u)
        out.append(np.array(rows))
    return out


@pytest.mark.parametrize("M", [10, 50])
def test_on_the_linear_model_it_is_the_steady_state_kalman_filter(M):
    """No free parameter, the exact ZOH map, the filter's noise and its prior as arrival cost:
    the same estimates to rounding, while the window fills and once it is full."""
    rig = Parameters.handout()
    rng = np.random.default_rng(3)
    inputs = np.clip(3.0 * np.sin(0.02 * np.arange(300)) + rng.normal(0.0, 1.0, 300), -10, 10)
    ys, xs = measured([Plant(rig, Ts)] * 300, inputs, seed=3)
    kf = KalmanFilter(rig, Ts)
    mhe = MHE(rig, Ts, M, estimate=(), input_std=0.5, sample_model=SampleModel.linear(rig, Ts))
    x_kf, x_mhe = estimate([kf, mhe], ys, inputs)
    scale = np.max(np.abs(x_kf), axis=0)
    assert np.max(np.abs(x_mhe - x_kf) / scale) < 1e-9
    assert np.max(np.abs(x_kf[:, 2:] - xs[:, 2:])) > 1e-3            # a real estimation problem


def test_friction_that_steps_by_half_is_tracked_within_a_second():
    """Coulomb friction 0.8 / 1.0 N steps to 1.2 / 1.5 N at 4 s, under a ±3 V square wave:
    one second later both estimates are within 5 % of the new values, and stay there."""
    stepped = dataclasses.replace(RIG, Fcoul1=1.2, Fcoul2=1.5)
    n, k_step = 700, 400
    rng = np.random.default_rng(0)
    inputs = 3.0 * np.sign(np.sin(2 * np.pi * np.arange(n) * Ts)) + 0.5 * rng.normal(size=n)
    ys, _ = measured([Plant(RIG, Ts)] * k_step + [Plant(stepped, Ts)] * (n - k_step), inputs, seed=0)
    mhe = MHE(RIG, Ts)
    mhe.reset(np.zeros(4))
    est = []
    for y, u in zip(ys, inputs):
        mhe.correct(y)
        est.append([mhe.estimates["Fcoul1"], mhe.estimates["Fcoul2"]])
        mhe.predict(u)
    est = np.array(est)
    assert np.all(np.abs(est[200:k_step] - [0.8, 1.0]) < 0.05)           # before: the nominal values
    after = est[k_step + 100:]                                          # 1 s after the step on
    assert np.all(np.abs(after / [1.2, 1.5] - 1.0) < 0.05)
    assert mhe.failures == 0


@pytest.mark.parametrize("level", [0.0, 0.35])
def test_stuck_carts_velocities_stay_at_zero(level):
    """At rest, and with 0.35 V held (0.6 N, below cart 1's breakaway: it creeps under the
    smooth law at well under 1 mm/s): the MHE's velocities follow the truth within 0.5 mm/s
    (at rest within 0.2 mm/s), where the Kalman filter's follow the encoder noise."""
    inputs = np.full(300, level)
    ys, xs = measured([Plant(RIG, Ts)] * 300, inputs, seed=1)
    mhe, kf = MHE(RIG, Ts), KalmanFilter(RIG, Ts)
    x_mhe, x_kf = estimate([mhe, kf], ys, inputs)
    err_mhe = np.max(np.abs(x_mhe[100:, 2:] - xs[100:, 2:]))
    err_kf = np.max(np.abs(x_kf[100:, 2:] - xs[100:, 2:]))
    assert err_mhe < (2e-4 if level == 0.0 else 5e-4) and err_kf > 2e-3


def test_it_feeds_a_linear_mpc_through_the_unchanged_closed_loop():
    """As the Kalman filter does: the MHE's states and its offset estimate go to the MPC (d is
    the MHE's input offset), they follow the true plant (positions within 0.1 mm, velocities
    within 5 mm/s, no offset to find: |d| under 0.05 V), its friction and spring estimates stay
    at the rig's, and the load cart is driven most of the way to the 5 cm target in 1 s."""
    mhe = MHE(RIG, Ts)
    run = simulate_closed_loop(MPC(RIG, deadline=np.inf), RIG, np.zeros(4), 0.05, 1.0, estimator=mhe)
    assert run.d_hat[-1] == mhe.estimates["input_offset"] and np.any(run.d_hat != 0.0)
    error = np.max(np.abs(run.x_hat - run.x), axis=0)
    assert np.all(error[:2] < 1e-4) and np.all(error[2:] < 5e-3) and np.max(np.abs(run.d_hat)) < 0.05
    for name, value in (("Fcoul1", RIG.Fcoul1), ("Fcoul2", RIG.Fcoul2), ("Ks", RIG.Ks)):
        assert mhe.estimates[name] == pytest.approx(value, rel=0.05), name
    assert 0.045 < run.x[-1, 1] < 0.051


def test_bad_settings_and_input_are_named():
    with pytest.raises(WeightError, match="unknown parameter"):
        MHE(RIG, Ts, estimate=("Fcoul3",))
    with pytest.raises(WeightError, match="twice"):
        MHE(RIG, Ts, estimate=("Ks", "Ks"))
    with pytest.raises(WeightError, match="nominal value"):
        MHE(RIG, Ts, estimate=("Ks",), bounds={"Ks": (200.0, 300.0)})
    with pytest.raises(WeightError, match="M"):
        MHE(RIG, Ts, 0)
    with pytest.raises(WeightError, match="positive definite"):
        MHE(RIG, Ts, 5, initial_covariance=-np.eye(4))
    mhe = MHE(RIG, Ts, 5, estimate=("Fcoul2",), compile=False)
    with pytest.raises(StepInputError, match="follows correct"):
        mhe.predict(0.0)
    with pytest.raises(StepInputError, match="shape"):
        mhe.correct([0.0, np.nan])
    mhe.correct([0.0, 0.0])
    with pytest.raises(StepInputError, match="finite"):
        mhe.predict(np.inf)
    assert set(mhe.estimates) == {"Fcoul2"} and mhe.offset == 0.0 and mhe.parameters.shape == (len(MODEL_PARAMETERS),)


def test_state_bounds_hold():
    """A bound on a state is kept by every estimate (here the IP02 cart's speed, capped at
    5 mm/s while it really moves faster)."""
    inputs = np.full(100, 3.0)
    ys, xs = measured([Plant(RIG, Ts)] * 100, inputs, seed=2)
    mhe = MHE(RIG, Ts, 10, estimate=(), bounds={"dxc": (-5e-3, 5e-3)}, compile=False)
    (x_hat,) = estimate([mhe], ys, inputs)
    assert np.max(np.abs(x_hat[:, 2])) <= 5e-3 + 1e-15 < np.max(np.abs(xs[:, 2]))
    with pytest.raises(WeightError, match="neither a state"):
        MHE(RIG, Ts, 5, bounds={"speed": (0.0, 1.0)}, compile=False)
    with pytest.raises(WeightError, match="lower < upper"):
        MHE(RIG, Ts, 5, bounds={"x2": (1.0, 0.0)}, compile=False)
