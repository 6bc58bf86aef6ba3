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
from estimation.experiment_design.fisher import Information, information, sensor_noise
from estimation.experiment_design.optimal import design
from estimation.experiment_design.result import Design, Multisine, box_rigs
from estimation.fitting.least_squares import fit
from estimation.fitting.prediction import prediction_fit
from estimation.fitting.recipe import Recipe
from estimation.fitting.settings import FREE_PARAMETERS
from estimation.frequency.bode import bode_figure
from estimation.frequency.compare import Merit, compare, simulated_measurement
from estimation.frequency.fit import FrequencyFit, frequency_fit, joint_fit
from estimation.frequency.measure import Measurement, measure
from estimation.frequency.sine import MeasuredResponse, OutputPoint, SineResponse, sine_response
from estimation.frequency.welch import welch_response
from estimation.oscillation.closed_form import Oscillation, identify, oscillation_from_peaks
from estimation.oscillation.peaks import FreeOscillation, free_oscillation
from estimation.preprocessing.noise import noise_level
from estimation.preprocessing.states import measured_states
from estimation.preprocessing.stops import Stop
from estimation.results.fit_result import FitResult, fit_percent, to_parameters
from estimation.results.fitted import FittedModel
from estimation.results.integrity import Problem
from estimation.results.record import FitRecord
from estimation.results.residuals import ResidualAnalysis
from estimation.selection.candidates import recipe_candidates
from estimation.selection.comparison import ModelComparison, compare_models
from estimation.selection.crossval import cross_validate, fold_score
from estimation.selection.scores import CrossValidation
from estimation.selection.validation import Validation, validate
from lfjc_opt.errors import PlausibilityWarning
from lfjc_opt.rig.limits import Limits

__all__ = [
    "identify", "oscillation_from_peaks", "Oscillation", "free_oscillation", "FreeOscillation", "fit",
    "Recipe", "FREE_PARAMETERS", "FitResult", "FitRecord", "Problem", "Stop", "FittedModel",
    "ResidualAnalysis", "fit_percent", "to_parameters", "prediction_fit", "validate", "Validation",
    "compare_models", "ModelComparison", "cross_validate", "CrossValidation", "recipe_candidates",
    "fold_score", "noise_level", "measured_states", "sine_response", "SineResponse", "welch_response",
    "measure", "Measurement", "MeasuredResponse", "OutputPoint", "compare", "Merit", "bode_figure",
    "simulated_measurement", "frequency_fit", "joint_fit", "FrequencyFit", "design", "Design", "Multisine",
    "box_rigs", "Limits", "scaled_input", "STANDARD_INPUTS", "information", "Information", "sensor_noise",
    "EstimationError", "NoOscillationError", "UnusableFitError", "FrequencyError", "DesignError",
    "DesignConvergenceError", "FitWarning", "PlausibilityWarning",
]
