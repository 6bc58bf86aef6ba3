"""Model predictive control of the IP02 + LFJC-E rig (or any two-cart rig, a python-control
model of one among them): a QP-based MPC with voltage limits and hard or soft limits on any
state, a reference on any position or combination, state or output feedback (``step``,
``move``), solved exactly by DAQP or OSQP (its deadline counted, or enforced in real-time mode), a
nonlinear MPC on the friction model by real-time iteration (the same deadline semantics), the
LQR baseline, a steady-state Kalman filter and a moving-horizon estimator of the state and
friction, closed-loop simulation with saturation, and the controller exported as C
(`export_c`)."""

from lfjc_opt.errors import CompilationWarning, PlausibilityWarning
from lfjc_opt.parallel.executors import DaskCluster, InProcess, ProcessPool
from lfjc_opt.rig.limits import Limits, StateLimit
from mpc.closedloop.loop import ClosedLoopResult, Controller, simulate_closed_loop
from mpc.closedloop.metrics import ClosedLoopMetrics, SteadyState, steady_state, step_metrics
from mpc.closedloop.plotting import plot_closed_loop
from mpc.closedloop.records import run_columns, write_runs
from mpc.control.baseline import LQRController, LQRGain, lqr
from mpc.control.controller import DEFAULT_SOLVER, MPC
from mpc.control.stats import MPCStats
from mpc.control.weights import DEFAULT_Q, DEFAULT_R
from mpc.errors import (
    ExportError,
    ModelError,
    MPCError,
    SolverChoiceError,
    SolverFailureWarning,
    StepInputError,
    WeightError,
)
from mpc.estimators.kalman import KalmanFilter
from mpc.estimators.mhe import MHE
from mpc.export.generate import export_c
from mpc.nonlinear.reference import ReferenceNLP
from mpc.nonlinear.rti import NMPC
from mpc.nonlinear.sample_model import SampleModel
from mpc.qp.condensed import CondensedQP, build_qp
from mpc.robustness.plotting import plot_robustness
from mpc.robustness.study import RobustnessSettings, Scenario, run_robustness
from mpc.robustness.summary import RobustnessResult
from mpc.solvers.osqp import OSQP_SETTINGS
from mpc.solvers.registry import available_solvers

__all__ = [
    "MPC", "NMPC", "MHE", "SampleModel", "ReferenceNLP", "MPCStats", "lqr", "LQRGain", "LQRController",
    "KalmanFilter", "simulate_closed_loop", "SteadyState", "steady_state",
    "ClosedLoopResult", "ClosedLoopMetrics", "Controller", "step_metrics", "plot_closed_loop",
    "CondensedQP", "Limits", "StateLimit", "build_qp", "OSQP_SETTINGS", "available_solvers", "DEFAULT_Q",
    "DEFAULT_R", "DEFAULT_SOLVER", "MPCError", "WeightError", "ModelError", "StepInputError",
    "SolverChoiceError", "PlausibilityWarning", "CompilationWarning",
    "SolverFailureWarning", "run_robustness", "Scenario",
    "RobustnessSettings", "RobustnessResult", "plot_robustness", "InProcess", "ProcessPool", "DaskCluster",
    "export_c", "ExportError", "run_columns", "write_runs",
]
