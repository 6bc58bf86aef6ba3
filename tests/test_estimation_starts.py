"""Multi-start fits: a start in a wrong basin (a stiff spring, 1000 N/m against the rig's 130)
ends in a poor local minimum; with more starts the fit tries the nominal rig and scaled starts
until one is usable, keeps the usable one of least cost and says which starts reached it."""

import warnings

import pytest
from test_estimation_common import HANDOUT, TRUE, driven

from estimation import EstimationError, fit
from lfjc_opt.rig.sampling import with_values

LOG = driven(3, duration=2.0)
FREE = ("Mc2", "Ks", "Beq1", "Beq2")
#: A start in the wrong basin: the prediction fit from it ends at Ks ≈ 1700 N/m, fitting poorly.
WRONG = with_values(HANDOUT, {"Ks": 1000.0})


def test_one_start_in_a_wrong_basin_is_not_usable_and_more_starts_find_the_rig():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        one = fit(LOG, HANDOUT, FREE, start=WRONG, objective="prediction")
    assert not one.usable and one.estimates["Ks"] > 1000.0
    more = fit(LOG, HANDOUT, FREE, start=WRONG, objective="prediction", starts=4)
    assert more.usable and more.estimates["Ks"] == pytest.approx(TRUE.Ks, rel=0.02)
    assert more.cost < one.cost and more.settings["starts"] == 4
    note = more.notes[-1]
    assert note.startswith("2 start(s) tried") and "1 reached the kept cost" in note  # the nominal rig, second
    same = fit(LOG, HANDOUT, FREE, start=WRONG, objective="prediction", starts=4)
    assert same.estimates == more.estimates  # the same starts every time


def test_a_usable_first_start_is_the_only_one():
    result = fit(LOG, HANDOUT, FREE, objective="prediction", starts=5)
    assert result.usable and result.notes[-1].startswith("1 start(s) tried")


@pytest.mark.parametrize("starts", [0, 21, 1.5, True, "4"])
def test_a_bad_number_of_starts_is_a_clear_error(starts):
    with pytest.raises(EstimationError, match="starts must be an integer within"):
        fit(LOG, HANDOUT, FREE, objective="prediction", starts=starts)


def test_a_recipe_is_a_value_that_fit_takes_and_options_override():
    from estimation import Recipe  # noqa: PLC0415

    recipe = Recipe(objective="prediction", horizon=0.1)
    a = fit(LOG, HANDOUT, FREE, recipe)
    b = fit(LOG, HANDOUT, FREE, objective="prediction", horizon=0.1)
    assert a.estimates == b.estimates and a.settings["horizon"] == 0.1
    c = fit(LOG, HANDOUT, FREE, recipe, horizon=0.2)
    assert c.settings["horizon"] == 0.2 and c.estimates != a.estimates
    assert recipe.changed() == {"objective": "prediction", "horizon": 0.1}
    with pytest.raises(EstimationError, match=r"unknown fit option\(s\) \['horizn'\]"):
        fit(LOG, HANDOUT, FREE, recipe, horizn=0.2)
