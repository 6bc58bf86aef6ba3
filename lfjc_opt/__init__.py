"""lfjc_opt — the plant: the Quanser IP02 cart + LFJC-E load cart on a linear track.

Parameters, the CasADi model of the two-mass EOM, linear analysis, discretisation,
simulation with saturation and sensors, logs, and the command line.
"""

from lfjc_opt.lazy import attach

# Each module with the names taken from it, imported on first use (lfjc_opt.lazy).
_EXPORTS = {
    "lfjc_opt.analysis.frequency": (
        "FrequencyResponse", "Mode", "Modes", "TransferFunction", "frequency_response", "modes",
        "transfer_function"
    ),
    "lfjc_opt.analysis.properties": (
        "Stability", "controllability_rank", "ctrb", "observability_rank", "obsv",
        "oscillation_from_physical", "physical_from_oscillation", "poles", "stability", "system_type"
    ),
    "lfjc_opt.analysis.report": ("model_report",),
    "lfjc_opt.analysis.response": (
        "PoleInfo", "PoleZero", "StepInfo", "StepResponse", "damp", "pole_zero", "step_info", "step_response"
    ),
    "lfjc_opt.errors": (
        "EmptyResultError", "ExecutorError", "FitStatusWarning", "InputKindError", "InputKindWarning",
        "LfjcError", "LfjcWarning", "LinearModelError", "LogError", "OptionError", "OutputError", "OutputNameError",
        "ParameterError", "PlausibilityWarning", "ShapeError"
    ),
    "lfjc_opt.io.labset": ("LabLog", "LabSet", "LabSetError", "read_lab_set"),
    "lfjc_opt.io.log": ("Log",),
    "lfjc_opt.io.matlog": ("load_mat", "save_mat"),
    "lfjc_opt.io.operations": ("LogOperations", "Logs", "merge"),
    "lfjc_opt.io.readers": ("read_log", "write_log"),
    "lfjc_opt.model.discretise": ("c2d_zoh",),
    "lfjc_opt.model.eom": ("MODEL_PARAMETERS", "STATE_NAMES", "dynamics", "parameter_vector"),
    "lfjc_opt.model.linear": ("StateSpace", "state_space"),
    "lfjc_opt.parallel.executors": ("DaskCluster", "Executor", "InProcess", "ProcessPool"),
    "lfjc_opt.rig.fit_info": ("FitInfo",),
    "lfjc_opt.rig.model_files": ("load_model",),
    "lfjc_opt.rig.parameters": ("Parameters",),
    "lfjc_opt.rig.presets": ("PRESETS", "preset"),
    "lfjc_opt.rig.rig_model": ("RigModel",),
    "lfjc_opt.rig.sampling": ("box_parameters", "sample_parameters"),
    "lfjc_opt.simulation.experiments": ("EXPERIMENTS", "synthesize"),
    "lfjc_opt.simulation.plant": ("Plant", "Sensor", "simulate"),
}

__getattr__, __dir__ = attach(__name__, _EXPORTS)

__all__ = [
    "Parameters", "RigModel", "FitInfo", "preset", "PRESETS", "load_model", "state_space", "StateSpace",
    "c2d_zoh", "dynamics", "parameter_vector", "MODEL_PARAMETERS", "STATE_NAMES", "poles", "stability",
    "Stability", "system_type", "obsv", "ctrb", "observability_rank", "controllability_rank",
    "oscillation_from_physical", "physical_from_oscillation", "transfer_function", "TransferFunction",
    "frequency_response", "FrequencyResponse", "modes", "Modes", "Mode", "step_response", "StepResponse",
    "step_info", "StepInfo", "damp", "PoleInfo", "pole_zero", "PoleZero", "model_report", "simulate", "Plant",
    "Sensor", "synthesize", "EXPERIMENTS", "Log", "LogOperations", "Logs", "merge", "read_log", "write_log",
    "load_mat", "save_mat", "read_lab_set", "LabSet", "LabLog", "sample_parameters", "box_parameters",
    "Executor", "InProcess", "ProcessPool", "DaskCluster", "LfjcError", "ParameterError", "ShapeError", "LogError",
    "LabSetError", "InputKindError",
    "OutputNameError", "OutputError", "OptionError", "ExecutorError", "LfjcWarning", "PlausibilityWarning",
    "FitStatusWarning", "EmptyResultError", "InputKindWarning", "LinearModelError",
]

__version__ = "0.1.0"
