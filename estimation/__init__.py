"""Parameter estimation for the IP02 + LFJC-E rig: closed-form free-oscillation identification
and least-squares fits of the CasADi model to whole trajectories."""

from lfjc_opt.lazy import attach

# Each module with the names taken from it, imported on first use (lfjc_opt.lazy).
_EXPORTS = {
    "estimation.errors": (
        "DesignConvergenceError", "DesignError", "EstimationError", "FitWarning", "FrequencyError",
        "NoOscillationError", "UnusableFitError",
    ),
    "estimation.experiment_design.excitation": ("STANDARD_INPUTS", "scaled_input"),
    "estimation.experiment_design.fisher": ("Information", "information"),
    "estimation.experiment_design.optimal": ("design",),
    "estimation.experiment_design.result": ("Design", "box_rigs"),
    "estimation.fitting.least_squares": (
        "CLAMPED_PARAMETERS", "EXPERIMENT_KINDS", "FREE_PARAMETERS", "OBJECTIVES", "SHOOTING_METHODS", "fit",
    ),
    "estimation.fitting.prediction": ("WINDOW_SPACING", "prediction_fit"),
    "estimation.fitting.recipe": ("Recipe",),
    "estimation.frequency.bode": ("bode_figure",),
    "estimation.frequency.compare": ("compare", "simulated_measurement"),
    "estimation.frequency.fit": ("FrequencyFit", "frequency_fit", "joint_fit"),
    "estimation.frequency.measure": ("Measurement", "measure"),
    "estimation.frequency.sine": ("SineResponse", "sine_response"),
    "estimation.frequency.welch": ("welch_response",),
    "estimation.oscillation.closed_form": ("Oscillation", "identify", "oscillation_from_peaks"),
    "estimation.oscillation.peaks": ("REFINEMENTS", "FreeOscillation", "free_oscillation"),
    "estimation.preprocessing.noise": ("noise_level",),
    "estimation.preprocessing.states": ("measured_states",),
    "estimation.results.fit_result": ("FitResult", "fit_percent", "to_parameters"),
    "estimation.results.fitted": ("FittedModel",),
    "estimation.results.residuals": ("ResidualAnalysis",),
    "estimation.selection.candidates": ("RECIPES", "peak_input", "recipe_candidates", "select_candidates"),
    "estimation.selection.comparison": ("ModelComparison", "compare_models"),
    "estimation.selection.crossval": ("cross_validate",),
    "estimation.selection.scores": ("CrossValidation",),
    "estimation.selection.validation": ("PREDICTION_HORIZON", "Validation", "validate"),
    "lfjc_opt.errors": ("PlausibilityWarning",),
    "lfjc_opt.rig.limits": ("Limits",),
}

__getattr__, __dir__ = attach(__name__, _EXPORTS)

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
