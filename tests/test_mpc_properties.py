"""Property tests: for any valid input the step is the optimum of the MPC problem (against an
independent reference, :mod:`mpc_reference`), finite and within its limits."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mpc_reference import reference_move

from lfjc_opt import Parameters
from mpc import MPC, PlausibilityWarning

P = Parameters.handout()
pytestmark = pytest.mark.filterwarnings("ignore::mpc.PlausibilityWarning")
with warnings.catch_warnings():
    warnings.simplefilter("ignore", PlausibilityWarning)          # 24 V: above the rig's 10 V, on purpose
    CONTROLLERS = {u_max: MPC(P, N=20, u_max=u_max) for u_max in (0.5, 3.0, 10.0, 24.0)}
RATE_LIMITED = MPC(P, N=20, du_max=0.3)

#: Largest first-move error against the reference (V): DAQP's answers are exact to ~1e-12 V on
#: these problems, 1e-8 V with soft limits; OSQP's certified answers likewise, its uncertified
#: ones are within its 1e-7 tolerance, about 1e-6 V.
EXACT, OSQP_TOL = 1e-7, 1e-5

positions = st.floats(-0.4, 0.4, allow_nan=False)
speeds = st.floats(-3.0, 3.0, allow_nan=False)
states = st.tuples(positions, positions, speeds, speeds)


@settings(derandomize=True, max_examples=150, deadline=None)
@given(x=states, r=st.floats(-0.3, 0.3), u_max=st.sampled_from(sorted(CONTROLLERS)))
def test_step_is_the_optimum_within_limits(x, r, u_max):
    m = CONTROLLERS[u_max]
    u = m.step(np.array(x), r)
    assert np.isfinite(u) and abs(u) <= u_max
    assert abs(u - reference_move(m, x, r)) <= EXACT


@settings(derandomize=True, max_examples=60, deadline=None)
@given(x=states, r=st.floats(-0.3, 0.3), u_max=st.floats(0.1, 30.0))
def test_fresh_controller_any_limit(x, r, u_max):
    m = MPC(P, N=10, u_max=u_max)
    u = m.step(np.array(x), r)
    assert np.isfinite(u) and abs(u) <= u_max
    assert abs(u - reference_move(m, x, r)) <= EXACT * max(1.0, u_max)


@settings(derandomize=True, max_examples=80, deadline=None)
@given(xs=st.lists(states, min_size=2, max_size=6), r=st.floats(-0.3, 0.3))
def test_rate_limited_steps_are_the_optimum(xs, r):
    RATE_LIMITED.reset()
    prev = 0.0
    for x in xs:
        u = RATE_LIMITED.step(np.array(x), r)
        assert abs(u) <= RATE_LIMITED.u_max and abs(u - prev) <= 0.3 + 1e-9
        assert abs(u - reference_move(RATE_LIMITED, x, r, u_prev=prev)) <= EXACT
        prev = u


SOFT = MPC(P, N=10, x_max=0.3, deflection_max=0.03, du_max=2.0)
OFFSET = MPC(P, N=20)


@settings(derandomize=True, max_examples=40, deadline=None)
@given(x=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), speeds, speeds), r=st.floats(-0.3, 0.3))
def test_soft_limited_step_is_the_optimum_even_outside_the_limits(x, r):
    SOFT.reset()
    u = SOFT.step(np.array(x), r)
    assert np.isfinite(u) and abs(u) <= SOFT.u_max
    assert abs(u - reference_move(SOFT, x, r)) <= EXACT


@settings(derandomize=True, max_examples=60, deadline=None)
@given(x=states, r=st.lists(st.floats(-0.3, 0.3), min_size=1, max_size=21), d=st.floats(-5.0, 5.0))
def test_trajectory_and_disturbance_give_the_optimum(x, r, d):
    u = OFFSET.step(np.array(x), np.array(r), d)
    assert np.isfinite(u) and abs(u) <= OFFSET.u_max
    assert abs(u - reference_move(OFFSET, x, r, d)) <= EXACT


def _late_clock():
    """A clock that reads a second later each time: in real-time mode every solve is late."""
    now = [0.0]

    def clock():
        now[0] += 1.0
        return now[0]
    return clock


ALWAYS_LATE = MPC(P, N=20, du_max=0.5, realtime=True, clock=_late_clock())   # every solve late: the ladder
OSQP_SOFT = MPC(P, N=10, x_max=0.3, du_max=1.0, solver="osqp")


@settings(derandomize=True, max_examples=40, deadline=None)
@given(xs=st.lists(states, min_size=1, max_size=5), r=st.floats(-0.3, 0.3), d=st.floats(-2.0, 2.0))
def test_fallback_ladder_keeps_the_limits(xs, r, d):
    ALWAYS_LATE.reset()
    before = ALWAYS_LATE.stats
    prev = 0.0
    for x in xs:
        u = ALWAYS_LATE.step(np.array(x), r, d)
        assert np.isfinite(u) and abs(u) <= ALWAYS_LATE.u_max and abs(u - prev) <= 0.5 + 1e-9
        prev = u
    after = ALWAYS_LATE.stats
    # Every step is late; only the unconstrained shortcut (no solver) can still answer.
    assert after.late_steps - before.late_steps == len(xs)
    assert (after.fallbacks - before.fallbacks) + (after.solved - before.solved) == len(xs)
    assert after.backend_errors == before.backend_errors


@settings(derandomize=True, max_examples=30, deadline=None)
@given(x=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), speeds, speeds), r=st.floats(-0.3, 0.3))
def test_osqp_soft_limited_step_is_the_optimum(x, r):
    OSQP_SOFT.reset()
    u = OSQP_SOFT.step(np.array(x), r)
    assert np.isfinite(u) and abs(u) <= OSQP_SOFT.u_max
    assert abs(u - reference_move(OSQP_SOFT, x, r)) <= OSQP_TOL
