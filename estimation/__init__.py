"""Parameter estimation for the IP02 + LFJC-E rig: closed-form free-oscillation identification
and least-squares fits of the CasADi model to whole trajectories."""

from estimation.closed_form import Oscillation, identify, oscillation_from_peaks
from estimation.crossval import CrossValidation, cross_validate, peak_input, recipe_candidates
from estimation.design import DesignConvergenceError, design
from estimation.design_result import Design, box_rigs, sampled_rigs
from estimation.excitation import STANDARD_INPUTS, Limits, scaled_input
from estimation.fisher import DesignError, Information, information
from estimation.errors import EstimationError, FitWarning, NoOscillationError, PlausibilityWarning, UnusableFitError
from estimation.fitted import FittedModel
from estimation.frequency import FrequencyError, SineResponse, sine_response
from estimation.frequency_compare import bode_figure, compare, simulated_measurement
from estimation.frequency_fit import FrequencyFit, frequency_fit, joint_fit
from estimation.frequency_measure import Measurement, measure
from estimation.frequency_welch import welch_response
from estimation.fit import CLAMPED_PARAMETERS, EXPERIMENT_KINDS, FREE_PARAMETERS, OBJECTIVES, SHOOTING_METHODS, fit
from estimation.noise import noise_level
from estimation.oscillation import REFINEMENTS, FreeOscillation, free_oscillation
from estimation.residuals import ResidualAnalysis
from estimation.result import FitResult, fit_percent, to_parameters
from estimation.states import measured_states
from estimation.prediction import WINDOW_SPACING, prediction_fit
from estimation.validate import PREDICTION_HORIZON, Validation, validate

__all__ = [
    "identify", "oscillation_from_peaks", "Oscillation", "free_oscillation", "FreeOscillation",
    "REFINEMENTS", "fit", "FitResult", "FREE_PARAMETERS", "CLAMPED_PARAMETERS", "EXPERIMENT_KINDS",
    "SHOOTING_METHODS", "fit_percent", "to_parameters", "validate", "Validation",
    "PREDICTION_HORIZON", "noise_level", "measured_states", "EstimationError", "NoOscillationError",
    "UnusableFitError", "FitWarning", "PlausibilityWarning", "FittedModel", "ResidualAnalysis", "OBJECTIVES", "cross_validate", "recipe_candidates", "peak_input", "CrossValidation", "prediction_fit",
    "WINDOW_SPACING",
    "sine_response", "SineResponse", "welch_response", "measure", "Measurement", "compare", "bode_figure",
    "simulated_measurement", "frequency_fit", "joint_fit", "FrequencyFit", "FrequencyError",
    "design", "Design", "DesignError", "DesignConvergenceError", "box_rigs", "sampled_rigs", "Limits",
    "scaled_input", "STANDARD_INPUTS", "information", "Information",
]
