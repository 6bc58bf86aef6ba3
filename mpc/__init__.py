"""Model predictive control of the IP02 + LFJC-E rig: a QP-based MPC with voltage limits
solved by DAQP or OSQP within a deadline, the LQR baseline, a steady-state Kalman filter,
and closed-loop simulation with saturation."""

from mpc.backends import OSQP_SETTINGS, available_solvers
from mpc.closedloop import ClosedLoopResult, Controller, simulate_closed_loop
from mpc.controller import DEFAULT_SOLVER, MPC
from mpc.errors import (ModelError, MPCError, PlausibilityWarning, SolverChoiceError, StepInputError,
                        WeightError)
from mpc.estimator import KalmanFilter
from mpc.lqr import LQRController, LQRGain, lqr
from mpc.metrics import ClosedLoopMetrics, step_metrics
from mpc.plotting import plot_closed_loop
from mpc.qp import CondensedQP, Limits, build_qp
from mpc.robustness import RobustnessSettings, Scenario, run_robustness
from mpc.robustness_plot import plot_robustness
from mpc.robustness_summary import RobustnessResult
from mpc.executors import DaskCluster, InProcess, ProcessPool
from mpc.stats import MPCStats
from mpc.weights import DEFAULT_Q, DEFAULT_R

__all__ = [
    "MPC", "MPCStats", "lqr", "LQRGain", "LQRController", "KalmanFilter", "simulate_closed_loop",
    "ClosedLoopResult", "ClosedLoopMetrics", "Controller", "step_metrics", "plot_closed_loop",
    "CondensedQP", "Limits", "build_qp", "OSQP_SETTINGS", "available_solvers", "DEFAULT_Q",
    "DEFAULT_R", "DEFAULT_SOLVER", "MPCError", "WeightError", "ModelError", "StepInputError",
    "SolverChoiceError", "PlausibilityWarning", "run_robustness", "Scenario", "RobustnessSettings",
    "RobustnessResult", "plot_robustness", "InProcess", "ProcessPool", "DaskCluster",
]
