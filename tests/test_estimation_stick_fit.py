"""Fits of the stick-slip law on synthetic logs of the independent event-based simulator
(tests/stick_slip_reference.py, encoder noise and 4.66 µm quantisation): the friction and
offset parameters recovered, the breakaway boundary, stops found and left out, a known stop
in the model, and the checks of the settings."""

import dataclasses
import warnings
from functools import lru_cache

import numpy as np
import pytest
import stick_slip_reference as reference

from estimation import EstimationError, FitWarning, fit, prediction_fit
from estimation.fitting.prediction import predict_windows
from estimation.preprocessing.stops import detect_stops
from lfjc_opt import Log, Parameters
from lfjc_opt.rig.sampling import with_values

TRUE = dict(Mc=0.97, Mc2=0.57, Ks=150.0, Beq1=5.0, Beq2=3.7, Fcoul1=0.6, Fcoul2=0.8, dF1=0.25, dF2=0.3, vs1=0.01,
            vs2=0.01, x2_offset=1.5e-3)
BASE = dataclasses.replace(Parameters.handout(), friction_law="stick-slip", enc_res_c=4.66e-6, enc_res_2=4.66e-6)
NAMES = {"dF1": "dFstatic1", "dF2": "dFstatic2", "vs1": "v_stribeck1", "vs2": "v_stribeck2"}
STOP = 6e-3


def rig(values: dict = TRUE, **extra) -> Parameters:
    """The toolkit's rig of the simulator's `values` (the same rig)."""
    return with_values(dataclasses.replace(BASE, **extra), {NAMES.get(k, k): v for k, v in values.items()})


@lru_cache(maxsize=None)
def run(seed: int, duration: float = 3.5, stop: float | None = None, dF: bool = True) -> Log:
    """A ±3 V (or ±4 V with pushes into the stop at +`stop`) PRBS force run of the simulator."""
    rng = np.random.default_rng(seed)
    n = int(duration * 1000)
    values = TRUE if dF else {**TRUE, "dF1": 0.0, "dF2": 0.0}
    if stop is None:
        u = np.repeat(rng.uniform(-3.0, 3.0, n // 40 + 1), 40)[:n]
    else:
        t = np.arange(n) * 1e-3
        u = np.where(t % 1.5 > 1.2, 4.0, np.repeat(rng.uniform(-4.0, 4.0, n // 60 + 1), 60)[:n])
        values = {**values, "xc_max": stop}
    states = reference.simulate(values, 1e-3, u)
    y = reference.measure(states, 2e-6, 4.66e-6, seed + 100)
    return Log(np.arange(n) * 1e-3, u, y[:, 0], y[:, 1], name=f"run {seed}")


def _fit(logs, start, free, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        return fit(logs, start, free, input="force", objective="prediction", **options)


def test_the_friction_and_offset_parameters_are_recovered_within_5_percent():
    start = with_values(rig(), {"Fcoul1": 0.5, "Fcoul2": 0.9, "dFstatic1": 0.1, "dFstatic2": 0.1, "x2_offset": 0.0})
    free = ("Fcoul1", "Fcoul2", "dFstatic1", "dFstatic2", "x2_offset")
    result = _fit([run(1), run(2)], start, free)
    assert result.usable, result.why_unusable()
    truth = rig()
    for name in free:
        assert result.estimates[name] == pytest.approx(getattr(truth, name), rel=0.05), name
    assert result.settings["friction_law"] == "stick-slip" and result.settings["stick_softness"] == [1.0, 0.1, 0.03]
    text = str(result)
    assert "stick-slip friction" in text and "dFstatic1" in text and "x2_offset" in text
    assert "ranges: x2_offset [-0.01, 0.01] m" in text
    assert result.units["dFstatic1"] == "V" and result.units["x2_offset"] == "m"


def test_a_breakaway_at_the_coulomb_level_is_a_boundary_of_the_model_not_a_failure():
    logs = [run(3, dF=False)]
    result = _fit(logs, rig({**TRUE, "dF1": 0.05, "dF2": 0.05}), ("Ks", "Fcoul1", "Fcoul2", "dFstatic1", "dFstatic2"))
    assert result.usable, result.why_unusable()
    at_zero = [n for n in ("dFstatic1", "dFstatic2") if n in result.bound_hits]
    assert at_zero and all(result.estimates[n] == 0.0 for n in at_zero)
    assert any("physical boundary (at bound 0), not a" in n for n in result.notes)
    assert result.estimates["Ks"] == pytest.approx(150.0, rel=0.02)


@lru_cache(maxsize=None)
def stop_logs() -> tuple[Log, ...]:
    return run(5, stop=STOP, dF=False), run(6, stop=STOP, dF=False)


def test_stops_are_found_where_a_push_beyond_friction_holds_a_cart():
    truth = rig({**TRUE, "dF1": 0.0, "dF2": 0.0})
    for log in stop_logs():
        found = detect_stops(log, truth, "force")
        assert found and all(s.cart == 1 and s.side == 1 and s.push >= 1.0 for s in found)
        assert all(abs(s.position - STOP) < 1e-4 for s in found) and max(s.push for s in found) >= 3.0
        assert "cart 1 held at +6.00 mm" in found[0].describe() and found[0].run == log.name
    assert detect_stops(run(5, dF=False), truth, "force") == ()  # the same input without the stop
    assert detect_stops(run(1), rig(), "force") == ()  # friction alone holds the carts of a PRBS run


def test_a_fit_that_leaves_the_stops_out_recovers_the_rig_and_scores_without_them():
    free = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2")
    start = with_values(rig({**TRUE, "dF1": 0.0, "dF2": 0.0}), {"Mc": 1.1, "Mc2": 0.5, "Ks": 130.0, "Beq1": 6.0,
                                                                 "Beq2": 3.0, "Fcoul1": 0.5, "Fcoul2": 0.9})
    logs = stop_logs()
    bent = _fit(logs[:1], start, free, max_iter=20)  # the stops bend it (it runs to a bound, slowly)
    found = _fit(logs[:1], start, free, stops="detect")
    assert found.usable, found.why_unusable()
    truth = rig({**TRUE, "dF1": 0.0, "dF2": 0.0})
    errors = {n: abs(found.estimates[n] / getattr(truth, n) - 1.0) for n in free}
    assert max(errors[n] for n in ("Mc", "Mc2", "Ks", "Beq1", "Fcoul1")) < 0.1, errors
    assert not bent.usable or max(abs(bent.estimates[n] / getattr(truth, n) - 1.0) for n in free) > 0.3
    assert found.stops and all(abs(s.position - STOP) < 1e-4 for s in found.stops)
    assert found.settings["stops"] == "detect" and found.left_out > 0
    assert any(n.startswith("stop left out: run 5: cart 1 held at +6.00 mm") for n in found.notes)
    held_out = logs[1]
    assert found.stops_in(held_out)
    scored = found.score(held_out)
    every = prediction_fit(found.to_parameters(), held_out, input="force", substeps=found.substeps)
    assert scored["xc"] > every["xc"] + 5.0 and scored["xc"] > 80.0


def test_a_known_stop_in_the_rig_predicts_a_cart_against_it_staying():
    log = stop_logs()[0]
    with_stop = rig({**TRUE, "dF1": 0.0, "dF2": 0.0}, xc_max=STOP)
    starts, measured, predicted = predict_windows(with_stop, log, input="force")
    against = (np.abs(measured[:, 0, 0] - STOP) < 1e-5) & (log.vm[starts] > 3.0)
    assert against.sum() >= 3
    assert np.max(predicted[against, 1:, 0]) <= STOP + 1e-12  # never through it (sample 0: the measured start)
    held = np.abs(measured[against, :, 0] - STOP) < 1e-5  # where the cart stays, it predicts staying
    assert np.max(np.abs(predicted[against, :, 0] - STOP)[held]) < 1e-5
    _, _, free_run = predict_windows(rig({**TRUE, "dF1": 0.0, "dF2": 0.0}), log, input="force")
    assert np.max(free_run[against, -1, 0] - STOP) > 1e-3  # without the stop it would go on
    assert prediction_fit(with_stop, log, input="force")["xc"] > prediction_fit(
        rig({**TRUE, "dF1": 0.0, "dF2": 0.0}), log, input="force")["xc"] + 20.0


def test_the_settings_of_a_stick_slip_fit_are_checked():
    log = run(1)
    with pytest.raises(EstimationError, match="stick_softness must be positive numbers"):
        fit(log, rig(), ("Ks",), input="force", objective="prediction", stick_softness=(1.0, 0.0))
    with pytest.raises(EstimationError, match="stick_softness is the stick-slip law's"):
        fit(log, Parameters.handout(), ("Ks",), stick_softness=0.3)
    with pytest.raises(EstimationError, match="unknown stops 'mask'"):
        fit(log, rig(), ("Ks",), input="force", stops="mask")
    with pytest.raises(EstimationError, match=r"a mask of log 'run 1' must be booleans of shape \(3500,\)"):
        fit(log, rig(), ("Ks",), input="force", objective="prediction", mask=np.zeros(10, dtype=bool))
    with pytest.raises(EstimationError, match="only where every segment starts afresh"):
        fit(log, rig(), ("Ks",), input="force", mask=np.arange(log.n) < 100)
    with pytest.raises(EstimationError, match="friction_law must be one of"):
        fit(log, rig(), ("Ks",), input="force", friction_law="dry")
