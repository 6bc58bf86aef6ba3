"""The estimation package's exceptions and warnings, under the project's :class:`LfjcError`."""

from __future__ import annotations

from lfjc_opt.errors import LfjcError, LfjcWarning

__all__ = ["EstimationError", "NoOscillationError", "UnusableFitError", "FitWarning", "DesignError", "DesignConvergenceError",
           "FrequencyError"]


class EstimationError(LfjcError):
    """Bad input to an estimator (a log, a setting, a name), or a result that cannot be used."""


class NoOscillationError(EstimationError):
    """A free-oscillation log without a usable decaying oscillation (too few peaks, overdamped)."""


class UnusableFitError(EstimationError):
    """A fit that is not usable (did not converge, did not move, sits on a bound, is not
    identifiable or fits poorly) was asked for its fitted parameters or model."""


class FitWarning(LfjcWarning):
    """A fit is not usable: the solver stopped without converging, or a check failed."""

class DesignError(EstimationError):
    """Bad input to an experiment design, or a design the optimiser could not find."""

class DesignConvergenceError(DesignError):
    """IPOPT stopped without finding a design (its status and iterations in the message)."""

class FrequencyError(EstimationError):
    """A log cannot give a frequency response as asked (no input, too short, above Nyquist…)."""
