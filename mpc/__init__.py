"""Model predictive control of the IP02 + LFJC-E rig: a QP-based MPC with voltage limits
solved exactly by DAQP or OSQP (its deadline counted, or enforced in real-time mode), a
nonlinear MPC on the friction model by real-time iteration (the same deadline semantics), the
LQR baseline, a steady-state Kalman filter and a moving-horizon estimator of the state and
friction, closed-loop simulation with saturation, and the controller exported as C
(`export_c`)."""

from lfjc_opt.lazy import attach

# Each module with the names taken from it, imported on first use (lfjc_opt.lazy).
_EXPORTS = {
    "lfjc_opt.errors": ("CompilationWarning", "PlausibilityWarning"),
    "lfjc_opt.parallel.executors": ("DaskCluster", "InProcess", "ProcessPool"),
    "lfjc_opt.rig.limits": ("Limits",),
    "mpc.closedloop.loop": ("ClosedLoopResult", "Controller", "simulate_closed_loop"),
    "mpc.closedloop.metrics": ("ClosedLoopMetrics", "SteadyState", "steady_state", "step_metrics"),
    "mpc.closedloop.plotting": ("plot_closed_loop",),
    "mpc.closedloop.records": ("run_columns", "write_runs"),
    "mpc.control.baseline": ("LQRController", "LQRGain", "lqr"),
    "mpc.control.controller": ("DEFAULT_SOLVER", "MPC"),
    "mpc.control.stats": ("MPCStats",),
    "mpc.control.weights": ("DEFAULT_Q", "DEFAULT_R"),
    "mpc.errors": (
        "ExportError", "ModelError", "MPCError", "SolverChoiceError", "SolverFailureWarning", "StepInputError",
        "WeightError",
    ),
    "mpc.estimators.kalman": ("KalmanFilter",),
    "mpc.estimators.mhe": ("MHE",),
    "mpc.export.generate": ("export_c",),
    "mpc.nonlinear.reference": ("ReferenceNLP",),
    "mpc.nonlinear.rti": ("NMPC",),
    "mpc.nonlinear.sample_model": ("SampleModel",),
    "mpc.qp.condensed": ("CondensedQP", "build_qp"),
    "mpc.robustness.plotting": ("plot_robustness",),
    "mpc.robustness.study": ("RobustnessSettings", "Scenario", "run_robustness"),
    "mpc.robustness.summary": ("RobustnessResult",),
    "mpc.solvers.osqp": ("OSQP_SETTINGS",),
    "mpc.solvers.registry": ("available_solvers",),
}

__getattr__, __dir__ = attach(__name__, _EXPORTS)

__all__ = [
    "MPC", "NMPC", "MHE", "SampleModel", "ReferenceNLP", "MPCStats", "lqr", "LQRGain", "LQRController",
    "KalmanFilter", "simulate_closed_loop", "SteadyState", "steady_state",
    "ClosedLoopResult", "ClosedLoopMetrics", "Controller", "step_metrics", "plot_closed_loop",
    "CondensedQP", "Limits", "build_qp", "OSQP_SETTINGS", "available_solvers", "DEFAULT_Q",
    "DEFAULT_R", "DEFAULT_SOLVER", "MPCError", "WeightError", "ModelError", "StepInputError",
    "SolverChoiceError", "PlausibilityWarning", "CompilationWarning",
    "SolverFailureWarning", "run_robustness", "Scenario",
    "RobustnessSettings", "RobustnessResult", "plot_robustness", "InProcess", "ProcessPool", "DaskCluster",
    "export_c", "ExportError", "run_columns", "write_runs",
]
