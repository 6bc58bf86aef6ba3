"""lfjc_opt — the plant: the Quanser IP02 cart + LFJC-E load cart on a linear track.

Parameters, the CasADi model of the two-mass EOM, linear analysis, discretisation,
simulation with saturation and sensors, logs, and the command line.
"""

from lfjc_opt.analysis.frequency import (
    FrequencyResponse,
    Mode,
    Modes,
    TransferFunction,
    frequency_response,
    modes,
    transfer_function,
)
from lfjc_opt.analysis.properties import (
    Stability,
    controllability_rank,
    ctrb,
    observability_rank,
    obsv,
    oscillation_from_physical,
    physical_from_oscillation,
    poles,
    stability,
    system_type,
)
from lfjc_opt.analysis.report import model_report
from lfjc_opt.analysis.response import (
    PoleInfo,
    PoleZero,
    StepInfo,
    StepResponse,
    damp,
    pole_zero,
    step_info,
    step_response,
)
from lfjc_opt.errors import (
    EmptyResultError,
    ExecutorError,
    FitStatusWarning,
    InputKindError,
    InputKindWarning,
    LfjcError,
    LfjcWarning,
    LogError,
    OptionError,
    OutputError,
    OutputNameError,
    ParameterError,
    PlausibilityWarning,
    ShapeError,
)
from lfjc_opt.io.labset import LabLog, LabSet, LabSetError, read_lab_set
from lfjc_opt.io.log import Log
from lfjc_opt.io.matlog import load_mat, save_mat
from lfjc_opt.io.operations import LogOperations, Logs, merge
from lfjc_opt.io.readers import read_log, write_log
from lfjc_opt.model.discretise import c2d_zoh
from lfjc_opt.model.eom import MODEL_PARAMETERS, STATE_NAMES, dynamics, parameter_vector
from lfjc_opt.model.linear import StateSpace, state_space
from lfjc_opt.parallel.executors import DaskCluster, Executor, InProcess, ProcessPool
from lfjc_opt.rig.fit_info import FitInfo
from lfjc_opt.rig.model_files import load_model
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.presets import PRESETS, preset
from lfjc_opt.rig.rig_model import RigModel
from lfjc_opt.rig.sampling import box_parameters, sample_parameters
from lfjc_opt.simulation.experiments import EXPERIMENTS, synthesize
from lfjc_opt.simulation.plant import Plant, Sensor, simulate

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
    "FitStatusWarning", "EmptyResultError", "InputKindWarning",
]

__version__ = "0.1.0"
