"""Property tests: step never raises for valid input, never NaN, never outside the limits."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lfjc_opt import Parameters
from mpc import MPC

P = Parameters.handout()
CONTROLLERS = {u_max: MPC(P, N=20, u_max=u_max) for u_max in (0.5, 3.0, 10.0, 24.0)}
RATE_LIMITED = MPC(P, N=20, du_max=0.3)

positions = st.floats(-0.4, 0.4, allow_nan=False)
speeds = st.floats(-3.0, 3.0, allow_nan=False)
states = st.tuples(positions, positions, speeds, speeds)


@settings(derandomize=True, max_examples=150, deadline=None)
@given(x=states, r=st.floats(-0.3, 0.3), u_max=st.sampled_from(sorted(CONTROLLERS)))
def test_step_is_finite_and_within_limits(x, r, u_max):
    u = CONTROLLERS[u_max].step(np.array(x), r)
    assert np.isfinite(u) and abs(u) <= u_max


@settings(derandomize=True, max_examples=60, deadline=None)
@given(x=states, r=st.floats(-0.3, 0.3), u_max=st.floats(0.1, 30.0))
def test_fresh_controller_any_limit(x, r, u_max):
    u = MPC(P, N=10, u_max=u_max).step(np.array(x), r)
    assert np.isfinite(u) and abs(u) <= u_max


@settings(derandomize=True, max_examples=80, deadline=None)
@given(xs=st.lists(states, min_size=2, max_size=6), r=st.floats(-0.3, 0.3))
def test_rate_limit_never_exceeded(xs, r):
    RATE_LIMITED.reset()
    prev = 0.0
    for x in xs:
        u = RATE_LIMITED.step(np.array(x), r)
        assert abs(u) <= RATE_LIMITED.u_max and abs(u - prev) <= 0.3 + 1e-9
        prev = u


SOFT = MPC(P, N=10, x_max=0.3, deflection_max=0.03, du_max=2.0)
OFFSET = MPC(P, N=20)


@settings(derandomize=True, max_examples=40, deadline=None)
@given(x=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), speeds, speeds), r=st.floats(-0.3, 0.3))
def test_soft_limited_step_is_safe_even_outside_the_limits(x, r):
    u = SOFT.step(np.array(x), r)
    assert np.isfinite(u) and abs(u) <= SOFT.u_max


@settings(derandomize=True, max_examples=60, deadline=None)
@given(x=states, r=st.lists(st.floats(-0.3, 0.3), min_size=1, max_size=21), d=st.floats(-5.0, 5.0))
def test_trajectory_and_disturbance_keep_the_limits(x, r, d):
    u = OFFSET.step(np.array(x), np.array(r), d)
    assert np.isfinite(u) and abs(u) <= OFFSET.u_max
