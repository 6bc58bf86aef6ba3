"""Real recordings (MTE 360 two-cart rig, ../shared/data/real/): the cross-validated recipe
against the lab's own hand-identified model.

The lab's model treats u (V) as the force: ``u = m1 ẍ1 + b1 ẋ1 + d1 sign(ẋ1) + k (x1 - x2)``,
``0 = m2 ẍ2 + b2 ẋ2 + d2 sign(ẋ2) + k (x2 - x1)``, with m1 = 3.1231e-4 V·s²/mm, m2 = 1.6865e-4,
b1 = 0.0257 V·s/mm, b2 = 0.0026, d1 = 0.5431 V, d2 = 0.0543 V, k = 0.025 V/mm. In SI lengths
(per m, not per mm) it is our model with ``input="force"``.

The recipe is the candidate ``lfjc-opt fit --set docs/labsets/mte360.toml --cv`` picks
(:func:`estimation.selection.candidates.recipe_candidates`): force input, all seven parameters
and the spring zero free from the lab's values, the prediction-error objective over 0.2 s
windows every 50 ms started at the measured states, the stick-slip law, no input limit, the
position runs 2-1 .. 2-4 and the velocity squares at 1.5 and 2.0 V in one fit. Scored by
leave-one-group-out on the 0.2 s-ahead prediction fit: the stable cart-2 loop (2-1), the
cart-2 loop at its limit (2-2, 2-3) and the cart-1 loop (2-4) each held out whole.
"""

import math
import warnings

import numpy as np
import pytest
from test_estimation_common import HANDOUT

from estimation import EstimationError, FitWarning, fit, prediction_fit
from estimation.preprocessing.states import positions_from_velocities
from estimation.results.integrity import overall_status
from estimation.selection.candidates import recipe_candidates
from estimation.selection.crossval import fold_score
from lfjc_opt import preset

COLUMNS = {"t": "t_exp", "vm": "u", "xc": "x1", "x2": "x2"}
MM = {"xc": 1e-3, "x2": 1e-3}
VELOCITY = {"columns": {"t": "t", "vm": "u", "dxc": "v1", "dx2": "v2"}, "units": {"dxc": "mm/s", "dx2": "mm/s"}}
RUNS = {"2-1": "2-1/2_1.mat", "2-2": "2-2/2_2_0-265.mat", "2-3": "2-3/2_3_0-270.mat", "2-4": "2-4/2_4_0-270.mat"}
SQUARES = ("2-5/1_5V/2-5a.mat", "2-5/2_0V/2-5a.mat")
#: The folds: each controller held out whole.
GROUPS = (("2-1",), ("2-2", "2-3"), ("2-4",))
FREE = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2")
LAB = preset("lab").params  # the lab group's model: a force input in volt units


def _load(root, relative: str, **mapping):
    from lfjc_opt.io.matlog import load_mat  # noqa: PLC0415

    return load_mat(root / relative, **(mapping or {"columns": COLUMNS, "scale": MM}))


def _fit(logs, recipe):
    with warnings.catch_warnings():
        warnings.simplefilter("error", FitWarning)  # a fit that is not usable must not slip through
        return fit(logs, LAB, **recipe)


@pytest.fixture(scope="module")
def runs():
    from conftest import REAL_DATA  # noqa: PLC0415

    if not REAL_DATA.is_dir():
        pytest.skip(f"real recordings not found at {REAL_DATA} (see ../shared/data/real/README.md)")
    return REAL_DATA, {k: _load(REAL_DATA, v) for k, v in RUNS.items()}


@pytest.fixture(scope="module")
def recipe():
    return {"free": FREE, "input": "force", **recipe_candidates()["stick-slip"]}


@pytest.fixture(scope="module")
def folds(runs, recipe):
    root, logs = runs
    squares = [_load(root, path, **VELOCITY).trim(0.0, 4.0) for path in SQUARES]
    return {group: (_fit([log for k, log in logs.items() if k not in group] + squares, recipe), group)
            for group in GROUPS}


def test_leave_one_group_out_prediction_fit_is_above_65_percent_and_beats_the_labs_model(runs, folds):
    _, logs = runs
    ours, lab = [], []
    for result, group in folds.values():
        assert result.usable and result.input_limit is None
        for name in group:
            score = fold_score(result, logs[name])
            theirs = prediction_fit(LAB, logs[name], input="force", substeps=2)
            assert set(score) == {"xc", "x2"}
            assert all(score[k] > theirs[k] for k in score), name  # on every run-cart
            ours += list(score.values())
            lab += list(theirs.values())
    assert np.mean(ours) >= 65.0  # 71.4 % when measured (every run-cart 41-89 %)
    assert np.mean(lab) < 35.0  # the lab's: 28.5 %


def test_a_velocity_only_run_rebuilds_the_encoder_positions_exactly(runs):
    """Run 2-6 logs v1, v2 only: backward differences of the encoders, so their running sums
    fall on the encoders' 4.6592 µm grid (the quantum the position runs show)."""
    root, logs = runs
    quantum = float(np.min(np.diff(np.unique(logs["2-2"].xc))))
    log = _load(root, "2-6/2_6-3_0Hz.mat", columns={"vm": "u", "dxc": "v1", "dx2": "v2"},
                units={"dxc": "mm/s", "dx2": "mm/s"})
    assert log.xc is None and log.x2 is None
    rebuilt = positions_from_velocities(log)
    for name in ("xc", "x2"):
        steps = getattr(rebuilt, name) / quantum
        assert np.max(np.abs(steps - np.round(steps))) < 1e-6
    with pytest.raises(EstimationError, match="has no positions"):
        prediction_fit(LAB, log, input="force")


def test_a_velocity_only_run_fits_with_the_position_runs_masses_and_alone_is_unusable(runs, folds):
    """Run 2-5 (a ±1.75 V square wave, velocities only): cart 1's Coulomb force and the command
    keep one sign together, so the input's scale (all masses, spring and damping at once) is not
    determined. Fitted alone the result says so; with the masses of the lab set's fit held it
    agrees with that fit within two combined robust standard errors, the IP02 cart's Coulomb
    level within three (the open-loop square's friction sits below the set's)."""
    root, _ = runs
    log = _load(root, "2-5/1_75V/2-5a.mat", columns={"vm": "u", "dxc": "v1", "dx2": "v2"},
                units={"dxc": "mm/s", "dx2": "mm/s"}).trim(0.0, 4.0)  # two periods
    position, _ = folds[GROUPS[1]]
    options = {"input": "force", "objective": "prediction", "v_coulomb": 5e-3, "substeps": 2}
    with pytest.warns(FitWarning, match="not determined by the data: Mc"):
        alone = fit(log, HANDOUT, FREE, **options)
    assert "unidentifiable" in {p.code for p in alone.problems} and not alone.usable
    assert alone.status == overall_status(alone.solver_status, alone.problems)
    assert any("fix the masses" in note for note in alone.notes)
    rest = tuple(n for n in FREE if n not in ("Mc", "Mc2"))
    held = fit(log, position.to_parameters(), rest, **options)
    assert held.usable
    far = {name: abs(held.estimates[name] - position.estimates[name])
                 / math.hypot(held.robust_stderr[name], position.robust_stderr[name]) for name in rest}
    # measured: Ks 1.3, Beq1 1.9, Beq2 1.6, Fcoul1 2.7, Fcoul2 0.5 combined robust standard errors
    assert all(v < 3.0 for v in far.values()) and sum(v < 2.0 for v in far.values()) >= 4, far
