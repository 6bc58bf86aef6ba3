"""NMPC + MHE against the linear MPC + Kalman filter on a rig whose carts stick: the
steady-state error, the limit cycle, and the figures the comparison reports."""

import dataclasses

import numpy as np
import pytest

from lfjc_opt import Parameters
from mpc import MPCError, steady_state
from mpc.simulation.comparison import CONTENDERS, FIGURES, compare_on_friction

RIG = dataclasses.replace(Parameters.handout(), Fcoul1=0.8, Fcoul2=1.0, v_coulomb=1e-3)


@pytest.fixture(scope="module")
def runs():
    return {r.label: r for r in compare_on_friction(RIG, contenders=("NMPC + MHE", "MPC + KF", "MPC + KF(d)"))}


def test_nmpc_with_mhe_ends_where_the_linear_controllers_stop_short(runs):
    """50 mm step, 4 s: the linear MPC stops about 5 mm short whether or not its filter
    estimates an input disturbance (the load cart's friction is not one); NMPC + MHE ends
    within 0.1 mm without hunting, at least 20× closer."""
    nl = runs["NMPC + MHE"].figures
    for label in ("MPC + KF", "MPC + KF(d)"):
        linear = runs[label].figures
        assert linear["steady_state_error"] > 2e-3
        assert abs(nl["steady_state_error"]) * 20 < linear["steady_state_error"]
    assert abs(nl["steady_state_error"]) < 1e-4 and nl["limit_cycle_amplitude"] < 5e-5
    assert nl["overshoot"] < 15.0 and nl["iae"] < runs["MPC + KF"].figures["iae"]
    run = runs["NMPC + MHE"].run
    assert np.all(np.abs(run.u) <= RIG.v_max) and np.max(np.abs(np.diff(run.u))) <= 1.0 + 1e-9


def test_the_figures_are_those_of_the_run(runs):
    r = runs["MPC + KF"]
    assert set(r.figures) == set(FIGURES)
    ends = steady_state(r.run, 0.5)
    tail = r.run.x[-50:, 1]
    assert ends.error == pytest.approx(0.05 - tail.mean()) and ends.amplitude == pytest.approx(np.ptp(tail) / 2)
    assert r.figures["time_saturated"] == pytest.approx(r.run.metrics.fraction_saturated * 4.0)
    with pytest.raises(MPCError, match="window"):
        steady_state(r.run, 10.0)
    with pytest.raises(MPCError, match="unknown contender"):
        compare_on_friction(RIG, contenders=("MPC + EKF",))
    assert "NMPC + KF" in CONTENDERS and "LQR + KF" in CONTENDERS
