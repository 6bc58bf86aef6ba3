"""The lab set's recipe on the hardest rigs of ``benchmarks/any_rig.py``: the softest spring, a
nearly frictionless load cart and the lowest saturation, each fitted from its own shorter lab set
(3 s loops, 4 s squares) of the independent simulator ``benchmarks/lab_set_simulator.py``, which
is first checked against the event-based reference of ``tests/stick_slip_reference.py``."""

import dataclasses
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import stick_slip_reference as reference

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from any_rig import N_RIGS, SEED, coverage_verdict, evaluate  # noqa: E402
from lab_set_simulator import ENCODER, LAB, Rig, critical_gain, draw_rigs, lab_set, position_run, run  # noqa: E402

from estimation import fit  # noqa: E402
from lfjc_opt import preset  # noqa: E402

#: The benchmark's three hard corners (the first three of its rigs).
HARD = draw_rigs(N_RIGS, SEED)[:3]
#: Largest relative error of Ks, Mc and Mc2 on those rigs. Measured: at most 1.6 % (5.3 % when
#: the IP02 cart's window start velocities came from a quadratic across the command's steps),
#: where the lab's model, the fit's start, is 91-200 % off the truth in one of them on each rig.
TOLERANCE = 0.03
#: Lowest held-out 0.2 s-ahead prediction fit (%) on a fresh closed-loop run. Measured: 99.5-99.9 %
#: per cart, where the lab's model scores -308 to 83 %.
HELD_OUT_FLOOR = 97.0


def test_the_simulator_follows_the_event_based_reference_through_stick_slip_and_saturation():
    rig = Rig(**LAB, x2_offset=1e-3, saturation=1.5, force_noise=0.0)
    Ts, n = 1e-3, 800
    t = np.arange(n) * Ts
    u = 1.2 * np.sin(2 * np.pi * 1.3 * t) + 0.6 * np.sign(np.sin(2 * np.pi * 1.9 * t))
    _, _, states = run(rig, Ts, n, lambda k, y: u[k], seed=0)
    values = {name: getattr(rig, name) for name in LAB} | {"x2_offset": rig.x2_offset}
    expected = reference.simulate(values, Ts, np.clip(u, -rig.saturation, rig.saturation))
    assert np.max(np.abs(states - expected)) < 1e-9
    stuck = states[:, 2:] == 0.0
    assert 0.05 < stuck[:, 0].mean() < 0.95 and 0.05 < stuck[:, 1].mean() < 0.95  # both carts stick and slip
    assert np.mean(np.abs(u) > rig.saturation) > 0.05  # and the amplifier clips


def test_a_lab_set_holds_quantised_positions_and_velocities_as_their_backward_differences():
    rig = dataclasses.replace(HARD[0], force_noise=0.0)
    logs = lab_set(rig, 1, duration=1.0, square_duration=1.0)
    assert [log.name for log in logs] == ["cart2-stable", "cart2-limit", "cart1", "square-1", "square-2"]
    for log in logs[:3]:
        for x in (log.xc, log.x2):
            assert np.allclose(x / ENCODER, np.round(x / ENCODER), atol=1e-6) and np.ptp(x) > 10 * ENCODER
    for log in logs[3:]:
        assert log.xc is None and log.x2 is None
        for v in (log.dxc, log.dx2):
            counts = np.cumsum(v) * log.Ts / ENCODER
            assert np.allclose(counts, np.round(counts), atol=1e-6) and np.ptp(counts) > 10


@pytest.mark.parametrize("rig", HARD, ids=lambda rig: rig.name.split("(")[-1].rstrip(")"))
def test_the_recipe_gives_a_usable_model_of_a_hard_rig(rig):
    record = evaluate(rig, SEED, duration=3.0, square_duration=4.0)
    assert record["usable"], (record["status"], record["problems"])
    for name in ("Ks", "Mc", "Mc2"):
        assert abs(record["error"][name]) < TOLERANCE, (name, record["error"][name])
    assert min(record["held_out"].values()) > HELD_OUT_FLOOR, record["held_out"]


def test_windows_started_at_reference_steps_leave_the_ip02_mass_unbiased():
    """P control of each cart with reference steps: a window starts at every step, where the
    IP02 cart's acceleration jumps. With the carts' other parameters known, the IP02 cart's
    mass comes within 1 % of the truth and its interval holds it (measured: 0.07 %, robust
    standard error 0.16 %; 3.4 % off with the velocities of a quadratic across the steps)."""
    rig = Rig(**LAB, x2_offset=0.5e-3, saturation=6.0)
    gain = 0.7 * critical_gain(rig, 1e-3)
    levels = [0.01, -0.01, 0.005, 0.0]
    logs = [position_run(rig, cart, gain, levels, 3.0, 1e-3, seed, f"cart{cart}") for cart, seed in ((1, 5), (2, 15))]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = fit(logs, dataclasses.replace(preset("lab").params, x2_offset=rig.x2_offset),
                     free=("Mc", "Beq1", "Fcoul1"), input="force", input_limit=rig.saturation,
                     objective="prediction", friction_law="stick-slip")
    assert result.usable, result.why_unusable()
    assert abs(result.estimates["Mc"] / rig.Mc - 1.0) < 0.01
    lo, hi = result.robust_ci95["Mc"]
    assert lo <= rig.Mc <= hi


def test_the_report_says_plainly_which_intervals_do_not_hold():
    def figures(**coverage):
        return {"parameters": {name: {"coverage": c} for name, c in coverage.items()}}

    held = coverage_verdict(figures(Mc=0.9, Ks=0.95))
    assert len(held) == 1 and "NOT" not in held[0]
    missed = coverage_verdict(figures(Mc=0.1, Ks=0.9, Beq1=1.0))
    assert "do NOT hold for 2 of 3" in missed[0] and "Mc 10.0 %" in missed[0] and "Beq1 100.0 %" in missed[0]
    assert "Ks" not in missed[0] and len(missed) > 1  # and why
