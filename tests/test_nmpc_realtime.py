"""The NMPC's preparation and feedback phases apart, and the MHE's window pass split around
its newest measurement: the one-call step keeps every move of the implementation before the
split, and the phases apart are the one-call step where nothing changed between them."""

import math

import numpy as np
import pytest

from lfjc_opt import Parameters
from lfjc_opt.simulation.plant import Plant
from mpc import MHE, NMPC, SampleModel
from tests.nmpc_moves_reference import LIMITS, MOVES, RIG, closed_loop

pytestmark = pytest.mark.filterwarnings("ignore::mpc.PlausibilityWarning")


def test_the_one_call_step_keeps_the_recorded_moves():
    """NMPC + MHE along the recorded loop (target switch, rate limit active, carts sticking):
    every move within 1e-9 V of the one recorded from the implementation before the split."""
    moves = closed_loop(NMPC(RIG, N=20, **LIMITS), MHE(RIG, 0.01, 20))
    assert np.max(np.abs(moves - MOVES)) < 1e-9
    assert np.max(np.abs(np.diff(moves))) > 0.99        # the rate limit acts in the loop


def test_prepared_between_samples_the_loop_stays_with_the_one_call_step():
    """The same loop with prepare() between samples (the MHE's parameters and offset of the
    sample before): a different, real-time timing of the same controller, which keeps its
    limits and settles on the one-call loop's moves (within 10 mV over the last 20 samples)."""
    moves = closed_loop(NMPC(RIG, N=20, **LIMITS), MHE(RIG, 0.01, 20), split=True)
    assert np.max(np.abs(np.diff(moves))) <= 1.0 + 1e-9 and np.all(np.abs(moves) <= RIG.v_max)
    assert np.max(np.abs(moves - MOVES)[-20:]) < 0.01 and np.max(np.abs(moves - MOVES)) > 1e-6


def test_prepare_then_feedback_is_the_step_when_nothing_changed_between():
    """Same parameters and offset at the preparation and at the sample: the same moves, exactly,
    from a cold start (the first feedback prepares itself) through a target switch."""
    one, two = NMPC(RIG, N=20, **LIMITS), NMPC(RIG, N=20, **LIMITS)
    plant, x = Plant(RIG, 0.01), np.zeros(4)
    for k in range(60):
        r = 0.05 if k < 30 else -0.02
        u = one.step(x, r, 0.1)
        assert two.feedback(x, r, 0.1) == u
        two.prepare()
        x = plant.step(x, u)
    assert np.array_equal(one.plan, two.plan)


def test_an_offset_other_than_the_prepared_one_enters_the_qp_linearly():
    """On the exact linear map the offset d acts linearly: prepared at the previous sample's
    offset, the feedback at a new one is the one-call step at it (to rounding), while
    ignoring the change would be off by far more."""
    rig = Parameters.handout()
    sm = SampleModel.linear(rig, 0.01)
    one, two = (NMPC(rig, N=20, sample_model=sm, **LIMITS) for _ in range(2))
    plant, x, gaps, moved = Plant(rig, 0.01), np.zeros(4), [], []
    for k in range(80):
        d = 0.8 * math.sin(0.2 * k)
        u = one.step(x, 0.05, d)
        gaps.append(abs(two.feedback(x, 0.05, d) - u))
        moved.append(abs(d - 0.8 * math.sin(0.2 * (k - 1))))
        two.prepare()
        x = plant.step(x, u + d)
    assert max(gaps) < 1e-9 and max(moved[1:]) > 0.1


def test_a_cold_or_failed_controller_prepares_at_the_sample():
    """Before the first step (and after reset) there is no trajectory: prepare() leaves the
    work to the feedback, which is then the step."""
    one, two = NMPC(RIG, N=20, **LIMITS), NMPC(RIG, N=20, **LIMITS)
    two.prepare()
    x = np.array([0.01, 0.0, 0.0, 0.0])
    assert two.feedback(x, 0.05) == one.step(x, 0.05)
    two.reset()
    two.prepare()
    one.reset()
    assert two.feedback(x, -0.05) == one.step(x, -0.05)
