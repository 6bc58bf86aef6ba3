"""Model predictive control of the IP02 + LFJC-E rig: a QP-based MPC with voltage limits
solved by OSQP, the LQR baseline, a steady-state Kalman filter, and closed-loop simulation
with saturation."""

from mpc.controller import MPC
from mpc.errors import ModelError, MPCError, SolverChoiceError, StepInputError, WeightError
from mpc.lqr import LQRController, LQRGain, lqr
from mpc.stats import MPCStats

__all__ = ["MPC", "MPCStats", "lqr", "LQRGain", "LQRController", "MPCError", "WeightError",
           "ModelError", "StepInputError", "SolverChoiceError"]
