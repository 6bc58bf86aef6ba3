"""The ``stribeck`` candidate: stick-slip's fit with each cart's breakaway excess free, decaying
over a fixed Stribeck velocity (``v_stribeck``, a recipe field). On logs of the independent
event-based simulator (tests/stick_slip_reference.py) with such friction it recovers the
excesses; on a hard rig of the any-rig benchmark (a nearly frictionless load cart, whose
friction does not fall with speed) it is a usable model with the excess an estimate at 0."""

import dataclasses
import sys
import warnings
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
import stick_slip_reference as reference

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from any_rig import FREE, N_RIGS, SEED  # noqa: E402
from lab_set_simulator import draw_rigs, held_out_run, lab_set  # noqa: E402

from estimation import EstimationError, FitWarning, Recipe, fit, fold_score, recipe_candidates  # noqa: E402
from estimation.selection.options import STRIBECK_VELOCITY  # noqa: E402
from lfjc_opt import Log, Parameters, preset  # noqa: E402
from lfjc_opt.rig.sampling import with_values  # noqa: E402

#: A rig whose friction falls from breakaway to Coulomb over the candidate's Stribeck velocity.
TRUE = dict(Mc=0.97, Mc2=0.57, Ks=150.0, Beq1=5.0, Beq2=3.7, Fcoul1=0.6, Fcoul2=0.8, dF1=0.3, dF2=0.3,
            vs1=STRIBECK_VELOCITY, vs2=STRIBECK_VELOCITY, x2_offset=1.5e-3)
NAMES = {"dF1": "dFstatic1", "dF2": "dFstatic2", "vs1": "v_stribeck1", "vs2": "v_stribeck2"}
BASE = dataclasses.replace(Parameters.handout(), friction_law="stick-slip", enc_res_c=4.66e-6, enc_res_2=4.66e-6)


@lru_cache(maxsize=None)
def run(seed: int, duration: float = 3.0) -> Log:
    """A ±3 V PRBS force run of the simulator's rig `TRUE` (slow and fast sliding, sticking)."""
    rng = np.random.default_rng(seed)
    n = int(duration * 1000)
    u = np.repeat(rng.uniform(-3.0, 3.0, n // 60 + 1), 60)[:n]
    y = reference.measure(reference.simulate(TRUE, 1e-3, u), 2e-6, 4.66e-6, seed + 100)
    return Log(np.arange(n) * 1e-3, u, y[:, 0], y[:, 1], name=f"run {seed}")


def _stribeck(logs, start, free=FREE, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        return fit(logs, start, free, input="force", **{**recipe_candidates()["stribeck"], **options})


def test_the_candidate_frees_the_breakaway_excesses_at_its_stribeck_velocity():
    options = recipe_candidates()["stribeck"]
    assert options["v_stribeck"] == STRIBECK_VELOCITY == 0.05
    assert {"dFstatic1", "dFstatic2", "x2_offset"} <= set(options["also_free"])
    assert Recipe().replace(**options).changed()["v_stribeck"] == 0.05


def test_the_breakaway_excesses_are_recovered_from_a_rig_whose_friction_falls_with_speed():
    start = with_values(BASE, {"Mc": 1.1, "Mc2": 0.5, "Ks": 130.0, "Beq1": 6.0, "Beq2": 3.0, "Fcoul1": 0.5,
                               "Fcoul2": 0.9})  # no excess: dFstatic 0, the default Stribeck velocity
    result = _stribeck([run(1), run(2)], start)
    assert result.usable, result.why_unusable()
    fitted = result.to_parameters()
    assert fitted.v_stribeck1 == fitted.v_stribeck2 == STRIBECK_VELOCITY  # the fitted rig keeps it
    for name, true in (("dFstatic1", 0.3), ("dFstatic2", 0.3), ("Fcoul1", 0.6), ("Fcoul2", 0.8), ("Ks", 150.0)):
        assert result.estimates[name] == pytest.approx(true, rel=0.1), name
    plain = _stribeck([run(1), run(2)], start, also_free=("x2_offset",))  # the stick-slip candidate
    assert plain.usable
    held = run(3)
    assert fold_score(result, held)["xc"] > fold_score(plain, held)["xc"]
    # started from the stick-slip fit (as cross-validation does), from the schedule's second stage
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        resumed = fit([run(1), run(2)], start, FREE, input="force", **recipe_candidates()["stribeck"], start=plain)
    assert resumed.usable, resumed.why_unusable()
    assert resumed.cost <= 1.01 * result.cost
    for name in ("dFstatic1", "dFstatic2", "Fcoul1", "Fcoul2", "Ks"):
        assert resumed.estimates[name] == pytest.approx(result.estimates[name], rel=0.03), name


def test_a_rig_whose_friction_does_not_fall_with_speed_gives_a_usable_model_with_the_excess_at_0():
    rig = draw_rigs(N_RIGS, SEED)[1]  # the any-rig benchmark's nearly frictionless load cart
    assert "frictionless" in rig.name and rig.Fcoul2 < 1e-3
    logs = lab_set(rig, SEED, duration=3.0, square_duration=4.0)
    result = _stribeck(logs, preset("lab").params, input_limit=rig.saturation)
    assert result.usable, result.why_unusable()
    for name in ("Ks", "Mc", "Mc2"):
        assert result.estimates[name] == pytest.approx(getattr(rig, name), rel=0.03), name
    assert result.estimates["dFstatic2"] < 0.01  # a load cart without friction has no breakaway
    at_zero = [n for n in ("dFstatic1", "dFstatic2") if n in result.bound_hits]
    assert all(result.estimates[n] == 0.0 for n in at_zero)
    assert min(fold_score(result, held_out_run(rig, SEED + 1000, duration=3.0)).values()) > 97.0


def test_a_stribeck_velocity_that_is_not_positive_is_refused():
    with pytest.raises(EstimationError, match="v_stribeck must be positive"):
        fit(run(1), with_values(BASE, {"Fcoul1": 0.6}), ("Fcoul1",), input="force", objective="prediction",
            v_stribeck=0.0)
