"""Parameter estimation for the IP02 + LFJC-E rig: closed-form free-oscillation identification
and least-squares fits of the CasADi model to whole trajectories."""

from estimation.errors import (
    DesignConvergenceError,
    DesignError,
    EstimationError,
    FitWarning,
    FrequencyError,
    NoOscillationError,
    UnusableFitError,
)
from estimation.experiment_design.excitation import STANDARD_INPUTS, scaled_input
from estimation.experiment_design.fisher import Information, information
from estimation.experiment_design.optimal import design
from estimation.experiment_design.result import Design, box_rigs
from estimation.fitting.least_squares import (
    CLAMPED_PARAMETERS,
    EXPERIMENT_KINDS,
    FREE_PARAMETERS,
    OBJECTIVES,
    SHOOTING_METHODS,
    fit,
)
from estimation.fitting.prediction import WINDOW_SPACING, prediction_fit
from estimation.fitting.recipe import Recipe
from estimation.frequency.bode import bode_figure
from estimation.frequency.compare import compare, simulated_measurement
from estimation.frequency.fit import FrequencyFit, frequency_fit, joint_fit
from estimation.frequency.measure import Measurement, measure
from estimation.frequency.sine import SineResponse, sine_response
from estimation.frequency.welch import welch_response
from estimation.oscillation.closed_form import Oscillation, identify, oscillation_from_peaks
from estimation.oscillation.peaks import REFINEMENTS, FreeOscillation, free_oscillation
from estimation.preprocessing.noise import noise_level
from estimation.preprocessing.states import measured_states
from estimation.results.fit_result import FitResult, fit_percent, to_parameters
from estimation.results.fitted import FittedModel
from estimation.results.residuals import ResidualAnalysis
from estimation.selection.candidates import RECIPES, peak_input, recipe_candidates, select_candidates
from estimation.selection.comparison import ModelComparison, compare_models
from estimation.selection.crossval import cross_validate
from estimation.selection.scores import CrossValidation
from estimation.selection.validation import PREDICTION_HORIZON, Validation, validate
from lfjc_opt.errors import PlausibilityWarning
from lfjc_opt.rig.limits import Limits

__all__ = [
    "identify", "oscillation_from_peaks", "Oscillation", "free_oscillation", "FreeOscillation",
    "REFINEMENTS", "fit", "FitResult", "FREE_PARAMETERS", "CLAMPED_PARAMETERS", "EXPERIMENT_KINDS",
    "SHOOTING_METHODS", "fit_percent", "to_parameters", "validate", "Validation",
    "PREDICTION_HORIZON", "noise_level", "measured_states", "EstimationError", "NoOscillationError",
    "UnusableFitError", "FitWarning", "PlausibilityWarning", "Recipe", "FittedModel", "ResidualAnalysis", "OBJECTIVES", "cross_validate", "recipe_candidates", "peak_input", "CrossValidation", "prediction_fit",
    "RECIPES", "select_candidates",
    "WINDOW_SPACING",
    "sine_response", "SineResponse", "welch_response", "measure", "Measurement", "compare", "bode_figure",
    "simulated_measurement", "frequency_fit", "joint_fit", "FrequencyFit", "FrequencyError",
    "design", "Design", "DesignError", "DesignConvergenceError", "box_rigs", "Limits",
    "scaled_input", "STANDARD_INPUTS", "information", "Information", "compare_models", "ModelComparison",
]
