"""Parameter estimation for the IP02 + LFJC-E rig: closed-form free-oscillation identification
and least-squares fits of the CasADi model to whole trajectories."""

from estimation.closed_form import Oscillation, identify, oscillation_from_peaks
from estimation.errors import EstimationError, FitWarning, NoOscillationError, UnusableFitError
from estimation.fit import CLAMPED_PARAMETERS, EXPERIMENT_KINDS, FREE_PARAMETERS, SHOOTING_METHODS, fit
from estimation.noise import noise_level
from estimation.oscillation import REFINEMENTS, FreeOscillation, free_oscillation
from estimation.result import FitResult, fit_percent, to_parameters
from estimation.states import measured_states
from estimation.validate import PREDICTION_HORIZON, Validation, validate

__all__ = [
    "identify", "oscillation_from_peaks", "Oscillation", "free_oscillation", "FreeOscillation",
    "REFINEMENTS", "fit", "FitResult", "FREE_PARAMETERS", "CLAMPED_PARAMETERS", "EXPERIMENT_KINDS",
    "SHOOTING_METHODS", "fit_percent", "to_parameters", "validate", "Validation",
    "PREDICTION_HORIZON", "noise_level", "measured_states", "EstimationError", "NoOscillationError",
    "UnusableFitError", "FitWarning",
]
