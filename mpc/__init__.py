"""Model predictive control of the IP02 + LFJC-E rig (or any two-cart rig, a python-control
model of one among them): a QP-based MPC with voltage limits and hard or soft limits on any
state, a reference on any position or combination, state or output feedback (``step``,
``move``), solved exactly by DAQP or OSQP (its deadline counted, or enforced in real-time mode), a
nonlinear MPC on the friction model by real-time iteration (the same deadline semantics), the
LQR baseline, a steady-state Kalman filter and a moving-horizon estimator of the state and
friction, closed-loop simulation with saturation, and the controller exported as C
(`export_c`)."""

from lfjc_opt.lazy import attach

# Each module with the names taken from it, imported on first use (lfjc_opt.lazy).
_EXPORTS = {
    "lfjc_opt.errors": ("CompilationWarning", "PlausibilityWarning"),
    "lfjc_opt.parallel.executors": ("DaskCluster", "InProcess", "ProcessPool"),
    "lfjc_opt.rig.limits": ("Limits", "StateLimit"),
    "mpc.closedloop.comparison": ("FrictionRun", "compare_on_friction"),
    "mpc.closedloop.loop": ("ClosedLoopResult", "Controller", "Estimator", "simulate_closed_loop"),
    "mpc.closedloop.metrics": ("ClosedLoopMetrics", "SteadyState", "steady_state", "step_metrics"),
    "mpc.closedloop.plotting": ("plot_closed_loop",),
    "mpc.control.baseline": ("LQRController", "LQRGain", "lqr"),
    "mpc.control.controller": ("MPC",),
    "mpc.control.stats": ("MPCStats",),
    "mpc.control.weights": ("DEFAULT_Q", "DEFAULT_R"),
    "mpc.errors": (
        "ExportError", "ModelError", "MPCError", "SolverChoiceError", "SolverFailureWarning",
        "StepInputError", "WeightError"
    ),
    "mpc.estimators.kalman": ("KalmanFilter",),
    "mpc.estimators.mhe": ("MHE",),
    "mpc.export.generate": ("ExportedFiles", "export_c"),
    "mpc.export.nonlinear": ("NonlinearExport",),
    "mpc.nonlinear.reference": ("ReferenceNLP",),
    "mpc.nonlinear.rti": ("NMPC",),
    "mpc.nonlinear.sample_model": ("SampleModel",),
    "mpc.robustness.plotting": ("plot_robustness",),
    "mpc.robustness.study": ("RobustnessSettings", "SampleResult", "Scenario", "run_robustness"),
    "mpc.robustness.summary": ("RobustnessResult",),
    "mpc.solvers.registry": ("available_solvers",),
}

__getattr__, __dir__ = attach(__name__, _EXPORTS)

__all__ = [
    "MPC", "NMPC", "MHE", "SampleModel", "ReferenceNLP", "MPCStats", "available_solvers", "DEFAULT_Q",
    "DEFAULT_R", "Limits", "StateLimit", "lqr", "LQRGain", "LQRController", "KalmanFilter", "simulate_closed_loop",
    "Controller", "Estimator", "ClosedLoopResult", "ClosedLoopMetrics", "step_metrics", "SteadyState",
    "steady_state", "plot_closed_loop", "compare_on_friction", "FrictionRun", "run_robustness", "Scenario",
    "RobustnessSettings", "RobustnessResult", "SampleResult", "plot_robustness", "InProcess", "ProcessPool",
    "DaskCluster", "export_c", "ExportedFiles", "NonlinearExport", "MPCError", "WeightError", "ModelError", "StepInputError",
    "SolverChoiceError", "ExportError", "PlausibilityWarning", "CompilationWarning", "SolverFailureWarning",
]
