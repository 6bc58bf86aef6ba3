"""Real recordings (MTE 360 two-cart rig, ../shared/data/real/): the cross-validated recipe
against the lab's own hand-identified model.

The lab's model treats u (V) as the force: ``u = m1 ẍ1 + b1 ẋ1 + d1 sign(ẋ1) + k (x1 - x2)``,
``0 = m2 ẍ2 + b2 ẋ2 + d2 sign(ẋ2) + k (x2 - x1)``, with m1 = 3.1231e-4 V·s²/mm, m2 = 1.6865e-4,
b1 = 0.0257 V·s/mm, b2 = 0.0026, d1 = 0.5431 V, d2 = 0.0543 V, k = 0.025 V/mm. In SI lengths
(per m, not per mm) it is our model with ``input="force"``.

The recipe is the candidate of :func:`estimation.selection.candidates.recipe_candidates` that
``lfjc-opt fit --cv`` picks on runs 2-2, 2-3, 2-4: force input, all seven parameters free from
the handout's values, the prediction-error objective over 0.2 s windows every 50 ms started at
the measured states, Coulomb sign smoothed over 5 mm/s, and the command saturating at half the
largest logged one (3.99 V: run 2-2 commands up to 8 V). Scored by leave-one-run-out on the
0.2 s-ahead prediction fit, and on run 2-1 (a small gain, cart 2 sticking), which no fold sees.
"""

import math
import warnings

import numpy as np
import pytest
from test_estimation_common import HANDOUT

from estimation import EstimationError, FitWarning, fit, prediction_fit
from estimation.preprocessing.states import positions_from_velocities
from estimation.results.integrity import overall_status
from estimation.selection.candidates import peak_input, recipe_candidates
from estimation.selection.crossval import fold_score
from lfjc_opt import preset

COLUMNS = {"t": "t_exp", "vm": "u", "xc": "x1", "x2": "x2"}
MM = {"xc": 1e-3, "x2": 1e-3}
RUNS = {"2-2": "2-2/2_2_0-265.mat", "2-3": "2-3/2_3_0-270.mat", "2-4": "2-4/2_4_0-270.mat"}
FREE = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2")
#: The candidate ``--cv`` picks on runs 2-2, 2-3, 2-4 (83.8 % mean, against 81.1 % without the limit).
PICK = "limit-50"
LAB = preset("lab").params  # the lab group's model: a force input in volt units


def _load(root, relative: str, **mapping):
    from lfjc_opt.io.matlog import load_mat  # noqa: PLC0415

    return load_mat(root / relative, **(mapping or {"columns": COLUMNS, "scale": MM}))


def _fit(logs, recipe):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a fit that is not usable must not slip through
        return fit(logs, HANDOUT, **recipe)


@pytest.fixture(scope="module")
def runs():
    from conftest import REAL_DATA  # noqa: PLC0415

    if not REAL_DATA.is_dir():
        pytest.skip(f"real recordings not found at {REAL_DATA} (see ../shared/data/real/README.md)")
    return REAL_DATA, {k: _load(REAL_DATA, v) for k, v in RUNS.items()}


@pytest.fixture(scope="module")
def recipe(runs):
    _, logs = runs
    return {"free": FREE, "input": "force", "substeps": 2,
            **recipe_candidates(peak_input(list(logs.values())))[PICK]}


@pytest.fixture(scope="module")
def folds(runs, recipe):
    _, logs = runs
    return {held: (_fit([log for k, log in logs.items() if k != held], recipe), logs[held]) for held in logs}


def test_leave_one_run_out_prediction_fit_is_above_80_percent_and_beats_the_labs_model(folds):
    ours, lab = {"xc": [], "x2": []}, []
    for result, held in folds.values():
        assert result.usable and result.input_limit == 3.99
        score = fold_score(result, held, substeps=2)
        theirs = prediction_fit(LAB, held, input="force", substeps=2)
        assert set(score) == {"xc", "x2"}
        assert all(score[k] > theirs[k] for k in score)  # on every run-cart
        for k, v in score.items():
            ours[k].append(v)
        lab += list(theirs.values())
    assert all(np.mean(v) >= 80.0 for v in ours.values())  # per cart: xc 81.2, x2 86.3 % when measured
    assert sum(lab) / len(lab) < 70.0  # the lab's: 63.3 %


def test_every_fold_predicts_the_unseen_run_2_1_better_than_the_lab(runs, folds):
    root, _ = runs
    held = _load(root, "2-1/2_1.mat")
    theirs = prediction_fit(LAB, held, input="force", substeps=2)
    for result, _ in folds.values():
        ours = fold_score(result, held, substeps=2)
        assert all(ours[k] > theirs[k] for k in ours)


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
    determined. Fitted alone the result says so; with the masses of a position-run fit held it
    agrees with that fit within two robust standard errors."""
    root, _ = runs
    log = _load(root, "2-5/1_75V/2-5a.mat", columns={"vm": "u", "dxc": "v1", "dx2": "v2"},
                units={"dxc": "mm/s", "dx2": "mm/s"}).trim(0.0, 4.0)  # two periods
    position, _ = folds["2-2"]
    options = {"input": "force", "objective": "prediction", "v_coulomb": 5e-3, "substeps": 2,
               "input_limit": position.input_limit}
    with pytest.warns(FitWarning, match="not determined by the data: Mc"):
        alone = fit(log, HANDOUT, FREE, **options)
    assert "unidentifiable" in {p.code for p in alone.problems} and not alone.usable
    assert alone.status == overall_status(alone.solver_status, alone.problems)
    assert any("fix the masses" in note for note in alone.notes)
    rest = tuple(n for n in FREE if n not in ("Mc", "Mc2"))
    held = fit(log, position.to_parameters(), rest, **options)
    assert held.usable
    for name in rest:
        spread = math.hypot(held.robust_stderr[name], position.robust_stderr[name])
        assert abs(held.estimates[name] - position.estimates[name]) < 2 * spread, name
