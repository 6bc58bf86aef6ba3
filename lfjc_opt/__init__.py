"""lfjc_opt — the plant: the Quanser IP02 cart + LFJC-E load cart on a linear track.

Parameters, the CasADi model of the two-mass EOM, linear analysis, discretisation,
simulation with saturation and sensors, logs, and the command line.
"""

from lfjc_opt.analysis.frequency import (
    FrequencyResponse,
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
    InputKindError,
    InputKindWarning,
    LfjcError,
    LfjcWarning,
    LogError,
    OutputError,
    ParameterError,
    PlausibilityWarning,
    ShapeError,
)
from lfjc_opt.io.log import Log
from lfjc_opt.io.matlog import load_mat, save_mat
from lfjc_opt.io.operations import Logs, merge
from lfjc_opt.io.readers import read_log, write_log
from lfjc_opt.model.discretise import c2d_zoh
from lfjc_opt.model.eom import MODEL_PARAMETERS, STATE_NAMES, dynamics, parameter_vector
from lfjc_opt.model.linear import StateSpace, state_space
from lfjc_opt.rig.fit_info import FitInfo
from lfjc_opt.rig.model_files import load_model
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.presets import preset
from lfjc_opt.rig.rig_model import RigModel
from lfjc_opt.rig.sampling import box_parameters, sample_parameters, with_values
from lfjc_opt.simulation.experiments import EXPERIMENTS, synthesize
from lfjc_opt.simulation.plant import Plant, Sensor, saturate, simulate

__all__ = [
    "Parameters", "RigModel", "FitInfo", "preset", "load_model", "state_space", "StateSpace", "c2d_zoh", "dynamics", "parameter_vector",
    "MODEL_PARAMETERS", "STATE_NAMES", "poles", "stability", "Stability", "system_type", "obsv",
    "ctrb", "observability_rank", "controllability_rank", "oscillation_from_physical",
    "physical_from_oscillation", "simulate", "Plant", "Sensor", "saturate", "synthesize",
    "EXPERIMENTS", "Log", "read_log", "write_log", "load_mat", "save_mat", "model_report", "LfjcError", "ParameterError", "ShapeError", "LogError",
    "InputKindError", "OutputError", "LfjcWarning", "PlausibilityWarning", "EmptyResultError", "InputKindWarning", "sample_parameters", "box_parameters", "with_values",
    "transfer_function", "TransferFunction", "frequency_response", "FrequencyResponse", "modes",
    "Logs", "merge", "step_response", "StepResponse", "step_info", "StepInfo", "damp", "PoleInfo", "pole_zero",
    "PoleZero",
]

__version__ = "0.1.0"
