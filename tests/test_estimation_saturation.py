"""The actuator's saturation ``u_sat`` as a fitted parameter: on a synthetic lab set whose
amplifier clips at 4 V (the independent simulator ``benchmarks/lab_set_simulator.py``) the
fitted saturation's interval holds it; on a rig whose commands never reach its limit the answer
is one-sided (at least a value at or below the largest command, no upper end)."""

import dataclasses
import functools
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from estimation import fit
from estimation.selection.candidates import recipe_candidates
from lfjc_opt.model.eom import SATURATION_KNEE, dynamics, parameter_vector
from lfjc_opt.rig.model_files import load_model
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.presets import preset
from mpc.cli.options import model_with_vmax

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from lab_set_simulator import LAB, Rig, lab_set  # noqa: E402

FREE = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2", "u_sat")


@functools.lru_cache(maxsize=None)
def _fit(saturation: float):
    rig = Rig(**LAB, x2_offset=1e-3, saturation=saturation)
    logs = lab_set(rig, 7, duration=3.0, square_duration=4.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return logs, fit(logs, preset("lab").params, free=FREE, input="force", **recipe_candidates()["stick-slip"])


def test_the_model_clips_the_command_at_u_sat_and_passes_it_below():
    f = dynamics("force")
    p = parameter_vector(dataclasses.replace(Parameters(), u_sat=4.0))
    mass = Parameters().Mc
    for u, drive in ((2.0, 2.0), (3.8, 3.8), (6.0, 4.0), (-9.0, -4.0)):
        assert float(f(np.zeros(4), u, p)[2]) * mass == pytest.approx(drive, abs=1e-6)
    assert float(f(np.zeros(4), 4.0, p)[2]) * mass == pytest.approx(4.0 - SATURATION_KNEE * math.log(2), abs=1e-9)
    none = parameter_vector(Parameters())  # u_sat = inf: the command passes unchanged
    assert float(f(np.zeros(4), 50.0, none)[2]) * mass == pytest.approx(50.0, rel=1e-12)


def test_a_saturation_within_the_commands_is_identified_with_an_interval_that_holds_it(tmp_path):
    logs, result = _fit(4.0)
    assert max(float(np.max(np.abs(log.vm))) for log in logs) > 5.0  # the loops ask for more than 4 V
    assert result.usable, result.why_unusable()
    lo, hi = result.robust_ci95["u_sat"]
    assert lo <= 4.0 <= hi and hi - lo < 0.1
    row = next(r for r in result.to_dict()["parameters"] if r["name"] == "u_sat")
    assert math.isfinite(row["robust_ci95"][1])  # two-sided
    model = result.to_model()
    assert model.params.u_sat == pytest.approx(4.0, abs=0.05)
    assert model.limit == model.params.u_sat  # every controller's input limit is the plant's saturation
    assert model_with_vmax(model, None, "--params fitted.json").limit == model.params.u_sat
    model.save(tmp_path / "fitted.json")
    back = load_model(tmp_path / "fitted.json")
    assert back.params.u_sat == model.params.u_sat and back.limit == model.limit


def test_commands_that_never_reach_the_limit_give_the_one_sided_answer():
    logs, result = _fit(100.0)
    peak = max(float(np.max(np.abs(log.vm))) for log in logs)
    assert peak < 100.0
    assert result.usable, result.why_unusable()
    row = next(r for r in result.to_dict()["parameters"] if r["name"] == "u_sat")
    lo, hi = row["robust_ci95"]
    assert hi == math.inf and lo <= peak  # "at least lo": consistent with none up to the largest command
    assert lo <= 100.0  # the truth lies in it
    assert "∞)" in str(result)


def test_a_saturation_fit_started_from_the_fit_without_one_reaches_the_same_fit():
    logs, cold = _fit(4.0)
    options = dict(input="force", **recipe_candidates()["stick-slip"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        without = fit(logs, preset("lab").params, free=FREE[:-1], **options)
        warm = fit(logs, preset("lab").params, free=FREE, start=without, **options)
    assert without.usable and warm.usable, warm.why_unusable()
    assert warm.start == cold.start  # scaled as from the rig: the same problem
    assert warm.cost == pytest.approx(cold.cost, rel=1e-4)
    for name in FREE:  # the same estimates, well within their standard errors
        assert abs(warm.estimates[name] - cold.estimates[name]) <= 0.1 * cold.robust_stderr[name], name
