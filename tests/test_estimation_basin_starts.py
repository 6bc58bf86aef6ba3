"""Starts that find the coupled basin: the load cart's rates in closed form (from sine runs'
response ratios or from the logged motion), points drawn within the bounds, and a multi-start
that does not stop at (nor keep) a decoupled minimum where a coupled one exists."""

import dataclasses
import warnings

import numpy as np
import pytest
from test_estimation_common import HANDOUT

from estimation import fit
from estimation.fitting.starts import (
    bounded_start,
    closed_form_start,
    is_decoupled,
    motion_rates,
    resonance_rates,
    sine_rates,
)
from lfjc_opt.rig.sampling import with_values
from lfjc_opt.simulation.experiments import synthesize

FREE = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2")
#: A heavily damped IP02 cart and a light load cart: the spring's force on the IP02 cart is small
#: beside its damping, so a start with a limp spring falls into a decoupled minimum.
TRUE = with_values(dataclasses.replace(HANDOUT, Ks=25.0, Beq1=40.0, Beq2=0.3, friction_law="stick-slip", Fcoul1=1.0,
                                       Fcoul2=0.002), {"Mc2": 0.1})
NOMINAL = with_values(dataclasses.replace(HANDOUT, friction_law="stick-slip", Fcoul1=0.5, Fcoul2=0.05, Beq1=20.0),
                      {"Ks": 0.12})
LOG = synthesize("chirp", TRUE, duration=2.0, amplitude=3.0, seed=3, signal_options={"f0": 1.0, "f1": 10.0})


def test_the_resonance_ratio_gives_the_load_cart_rates():
    rng = np.random.default_rng(0)
    k, b = 250.0, 3.0  # Ks / Mc2 (1/s²), Beq2 / Mc2 (1/s)
    f = np.array([0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0])
    w = 2 * np.pi * f
    ratio = k / (k - w ** 2 + 1j * b * w)
    noisy = ratio * (1 + 0.01 * rng.standard_normal(f.size))
    rates = resonance_rates(f, noisy, 0.01 * np.abs(ratio))
    assert rates.stiffness == pytest.approx(k, rel=0.02) and rates.damping == pytest.approx(b, rel=0.1)
    assert rates.resonance == pytest.approx(np.sqrt(rates.stiffness) / (2 * np.pi))
    assert resonance_rates(f[:1], ratio[:1], np.ones(1)) is None  # one point cannot give two rates


def test_sine_runs_and_the_logged_motion_give_the_same_rates():
    linear = dataclasses.replace(HANDOUT, Ks=80.0, Beq2=1.2)
    sines = [synthesize("sine", linear, duration=4.0, amplitude=2.0, seed=i, signal_options={"frequency": f})
             for i, f in enumerate((1.0, 1.5, 2.5, 3.0))]
    from_sines = sine_rates(sines)
    truth = linear.Ks / linear.Mc2
    assert from_sines is not None and "sine" in from_sines.source
    assert from_sines.stiffness == pytest.approx(truth, rel=0.05)
    from_motion = motion_rates([LOG])
    assert from_motion.stiffness == pytest.approx(TRUE.Ks / TRUE.Mc2, rel=0.05)
    assert from_motion.damping == pytest.approx(TRUE.Beq2 / TRUE.Mc2, rel=0.1)
    assert sine_rates([LOG]) is None  # a chirp is no sine run


def test_the_closed_form_start_takes_the_nominal_load_mass():
    rates = motion_rates([LOG])
    start = closed_form_start(NOMINAL, NOMINAL, FREE, rates)
    assert start.Mc2 == NOMINAL.Mc2 and start.Ks == pytest.approx(NOMINAL.Mc2 * rates.stiffness)
    assert start.Fcoul2 == pytest.approx(NOMINAL.Mc2 * rates.friction) and start.Beq1 == NOMINAL.Beq1


def test_points_drawn_within_bounds_stay_there_and_repeat():
    bounds = {"Ks": (0.1, np.inf), "Beq1": (0.0, np.inf), "x2_offset": (-0.01, 0.01), "Mc2": (1e-3, np.inf)}
    names = tuple(bounds)
    scales = {"x2_offset": 1e-3}
    draws = [bounded_start(NOMINAL, names, bounds, scales, np.random.default_rng(s)) for s in range(20)]
    for rig in draws:
        assert NOMINAL.Ks / 10 <= rig.Ks <= NOMINAL.Ks * 10 and -0.01 <= rig.x2_offset <= 0.01
    assert len({rig.Ks for rig in draws}) == 20 and len({rig.x2_offset for rig in draws}) == 20
    assert bounded_start(NOMINAL, names, bounds, scales, np.random.default_rng(3)) == draws[3]


def test_a_drawn_start_leaves_no_saturation_to_the_fit_scan():
    bounds = {"Ks": (0.1, np.inf), "u_sat": (0.5, 10.0)}  # a free u_sat within the commands
    drawn = bounded_start(NOMINAL, tuple(bounds), bounds, {"u_sat": 5.0}, np.random.default_rng(2))
    assert np.isinf(drawn.u_sat) and drawn.Ks != NOMINAL.Ks
    finite = bounded_start(dataclasses.replace(NOMINAL, u_sat=4.0), tuple(bounds), bounds, {}, np.random.default_rng(2))
    assert 0.5 <= finite.u_sat <= 10.0 and finite.u_sat != 4.0


def test_a_decoupled_minimum_is_named():
    bounds = {"Ks": (0.1, np.inf), "Mc2": (1e-3, np.inf)}
    assert is_decoupled({"Ks": 0.15, "Mc2": 0.5}, bounds, NOMINAL)
    assert is_decoupled({"Ks": 2000.0, "Mc2": 0.001}, bounds, NOMINAL)  # a load cart of no mass
    assert not is_decoupled({"Ks": 25.0, "Mc2": 0.1}, bounds, NOMINAL)


def test_the_multi_start_leaves_the_decoupled_minimum_for_the_coupled_one():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        one = fit(LOG, NOMINAL, FREE, objective="prediction")
    assert is_decoupled(one.estimates, one.bounds, NOMINAL)  # the nominal start's own minimum
    more = fit(LOG, NOMINAL, FREE, objective="prediction", starts=4)
    assert more.usable and not is_decoupled(more.estimates, more.bounds, NOMINAL)
    assert more.estimates["Ks"] == pytest.approx(TRUE.Ks, rel=0.1) and more.estimates["Mc2"] == pytest.approx(
        TRUE.Mc2, rel=0.1)
    assert more.cost < one.cost
    note = more.notes[-1]
    assert "closed form (the load cart's motion" in note and "1 reached the kept cost" in note
