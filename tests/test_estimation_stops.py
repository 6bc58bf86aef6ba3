"""Stops found in a log built sample by sample: a hold pushed beyond the breakaway force
throughout and far beyond it twice is one stop over the whole hold; a log whose command is zero
throughout marks no hold as a possible stop, and says so."""

import numpy as np
import pytest

from estimation.preprocessing.stops import detect_stops, pushed_holds
from lfjc_opt import Log, Parameters
from lfjc_opt.errors import LfjcWarning

TS = 1e-3
#: The rig: breakaway forces of 1 (the force input's units) on both carts.
RIG = Parameters(friction_law="smooth-coulomb", Fcoul1=1.0, Fcoul2=1.0)
HOLD = (0.3, 1.3)   # s: the IP02 cart held at 6 mm
STRONG = ((0.6, 0.9), (1.1, 1.2))  # s: pushed at 5 times its breakaway force (1.5 times elsewhere in the hold)


def held_log(command: bool = True) -> Log:
    """Both carts (no spring deflection) moved to 6 mm, held there over HOLD, moved back; the
    force command pushes them only while held."""
    t = np.arange(1601) * TS
    x = 6e-3 * np.clip(np.minimum((t - 0.2) / 0.1, (1.4 - t) / 0.1), 0.0, 1.0)
    held = (t >= HOLD[0]) & (t <= HOLD[1])
    u = np.where(held, 1.5, 0.0)
    for t0, t1 in STRONG:
        u[(t >= t0) & (t <= t1)] = 5.0
    return Log(t=t, vm=u if command else 0.0 * u, xc=x, x2=x.copy(), name="held")


def test_a_hold_pushed_throughout_and_hard_twice_is_one_stop_over_the_whole_hold():
    (stop,) = detect_stops(held_log(), RIG, "force")
    assert stop.cart == 1 and stop.side == 1 and stop.position == pytest.approx(6e-3)
    assert stop.t0 == pytest.approx(HOLD[0], abs=2 * TS) and stop.t1 == pytest.approx(HOLD[1], abs=2 * TS)
    assert 1.5 < stop.push < 5.0


def test_a_command_that_is_zero_throughout_marks_no_hold_and_says_so():
    assert np.all(pushed_holds(held_log())[(held_log().t >= HOLD[0]) & (held_log().t <= HOLD[1])])
    with pytest.warns(LfjcWarning, match=r"log 'held': its command is zero throughout, so no hold .* is pushed"):
        mask = pushed_holds(held_log(command=False))
    assert not mask.any()
