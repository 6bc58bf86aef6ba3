"""Parameter estimation for the IP02 + LFJC-E rig: closed-form free-oscillation identification
and least-squares fits of the CasADi model to whole trajectories."""

from lfjc_opt.lazy import attach

# Each module with the names taken from it, imported on first use (lfjc_opt.lazy).
_EXPORTS = {
    "estimation.errors": (
        "DesignConvergenceError", "DesignError", "EstimationError", "FitWarning", "FrequencyError",
        "NoOscillationError", "UnusableFitError"
    ),
    "estimation.experiment_design.excitation": ("STANDARD_INPUTS", "scaled_input"),
    "estimation.experiment_design.fisher": ("Information", "information", "sensor_noise"),
    "estimation.experiment_design.optimal": ("design",),
    "estimation.experiment_design.result": ("Design", "Multisine", "box_rigs"),
    "estimation.fitting.least_squares": ("fit",),
    "estimation.fitting.prediction": ("prediction_fit",),
    "estimation.fitting.recipe": ("Recipe",),
    "estimation.fitting.settings": ("FREE_PARAMETERS",),
    "estimation.frequency.bode": ("bode_figure",),
    "estimation.frequency.compare": ("Merit", "compare", "simulated_measurement"),
    "estimation.frequency.fit": ("FrequencyFit", "frequency_fit", "joint_fit"),
    "estimation.frequency.measure": ("Measurement", "measure"),
    "estimation.frequency.refine": ("with_frequency_points",),
    "estimation.frequency.sine": ("MeasuredResponse", "OutputPoint", "SineResponse", "sine_response"),
    "estimation.frequency.welch": ("welch_response",),
    "estimation.oscillation.closed_form": ("Oscillation", "identify", "oscillation_from_peaks"),
    "estimation.oscillation.peaks": ("FreeOscillation", "free_oscillation"),
    "estimation.preprocessing.noise": ("noise_level",),
    "estimation.preprocessing.states": ("measured_states",),
    "estimation.preprocessing.stops": ("Stop",),
    "estimation.results.fit_result": ("FitResult", "fit_percent", "to_parameters"),
    "estimation.results.fitted": ("FittedModel",),
    "estimation.results.integrity": ("Problem",),
    "estimation.results.record": ("FitRecord",),
    "estimation.results.residuals": ("ResidualAnalysis",),
    "estimation.selection.candidates": ("recipe_candidates",),
    "estimation.selection.comparison": ("ModelComparison", "compare_models"),
    "estimation.selection.crossval": ("cross_validate", "fold_score"),
    "estimation.selection.scores": ("CrossValidation",),
    "estimation.selection.validation": ("Validation", "validate"),
    "lfjc_opt.errors": ("PlausibilityWarning",),
    "lfjc_opt.rig.limits": ("Limits",),
}

__getattr__, __dir__ = attach(__name__, _EXPORTS)

__all__ = [
    "identify", "oscillation_from_peaks", "Oscillation", "free_oscillation", "FreeOscillation", "fit",
    "Recipe", "FREE_PARAMETERS", "FitResult", "FitRecord", "Problem", "Stop", "FittedModel",
    "ResidualAnalysis", "fit_percent", "to_parameters", "prediction_fit", "validate", "Validation",
    "compare_models", "ModelComparison", "cross_validate", "CrossValidation", "recipe_candidates",
    "fold_score", "noise_level", "measured_states", "sine_response", "SineResponse", "welch_response",
    "measure", "Measurement", "MeasuredResponse", "OutputPoint", "compare", "Merit", "bode_figure",
    "simulated_measurement", "frequency_fit", "joint_fit", "with_frequency_points", "FrequencyFit", "design", "Design", "Multisine",
    "box_rigs", "Limits", "scaled_input", "STANDARD_INPUTS", "information", "Information", "sensor_noise",
    "EstimationError", "NoOscillationError", "UnusableFitError", "FrequencyError", "DesignError",
    "DesignConvergenceError", "FitWarning", "PlausibilityWarning",
]
