"""Real recordings (MTE 360 two-cart rig, ../shared/data/real/): fit on one run, validate on
another, against the lab's own hand-identified model.

The lab's model treats u (V) as the force: ``u = m1 ẍ1 + b1 ẋ1 + d1 sign(ẋ1) + k (x1 - x2)``,
``0 = m2 ẍ2 + b2 ẋ2 + d2 sign(ẋ2) + k (x2 - x1)``, with m1 = 3.1231e-4 V·s²/mm, m2 = 1.6865e-4,
b1 = 0.0257 V·s/mm, b2 = 0.0026, d1 = 0.5431 V, d2 = 0.0543 V, k = 0.025 V/mm. In SI lengths
(per m, not per mm) it is our model with ``input="force"``. The fit frees all seven of its
parameters (so the input's scale is free too) and uses multiple shooting over 0.1 s segments
without continuity: a short-horizon prediction-error fit that the stick-slip of real Coulomb
friction cannot make drift.

Run 2-2 (position loop on cart 2 at the stability limit: large, fast motion of both carts) is
fitted; run 2-1 (small gain, cart 2 sticks) is held out.
"""

import dataclasses
import warnings
from pathlib import Path

import pytest

from estimation import fit, to_parameters, validate
from lfjc_opt import Parameters

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real" / "mte360-two-cart"
COLUMNS = {"t": "t_exp", "vm": "u", "xc": "x1", "x2": "x2"}
MM = {"xc": 1e-3, "x2": 1e-3}
#: Smooth Coulomb sign over ±5 mm/s (the encoders' velocity resolution is 4.7 mm/s).
RIG = dataclasses.replace(Parameters.handout(), v_coulomb=5e-3)
LAB = to_parameters(RIG, {"Mc": 0.31231, "Mc2": 0.16865, "Ks": 25.0, "Beq1": 25.7, "Beq2": 2.6,
                          "Fcoul1": 0.5431, "Fcoul2": 0.0543})
FREE = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2")


def _load(relative: str):
    path = REAL / relative
    if not path.exists():
        pytest.skip(f"real recordings not found at {path} (see ../shared/data/real/README.md)")
    from lfjc_opt.matlog import load_mat  # noqa: PLC0415

    return load_mat(path, columns=COLUMNS, scale=MM)


@pytest.fixture(scope="module")
def real_fit():
    train = _load("2-2/2_2_0-265.mat")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a non-converged fit must not slip through
        return fit(train, LAB, FREE, input="force", shooting="multiple", segment=0.1, continuity=False,
                   substeps=2)


def test_real_fit_converges_and_fits_its_own_run(real_fit):
    assert real_fit.converged and real_fit.usable
    assert min(real_fit.fit_percent.values()) > 95.0
    assert all(v > 0 for k, v in real_fit.estimates.items() if k in ("Mc", "Mc2", "Ks"))


def test_fitted_model_predicts_the_held_out_run_better_than_the_labs(real_fit):
    held_out = _load("2-1/2_1.mat")
    ours = validate(real_fit, held_out, substeps=2)
    lab = validate(LAB, held_out, input="force", substeps=2)
    for name in ("xc", "x2"):
        assert ours.prediction_fit[name] > lab.prediction_fit[name] + 10
        assert ours.free_run_fit[name] > lab.free_run_fit[name]
    assert ours.prediction_fit["x2"] > 50.0
