"""The estimation package's exceptions and warnings, under the project's :class:`LfjcError`."""

from __future__ import annotations

from lfjc_opt.errors import LfjcError

__all__ = ["EstimationError", "NoOscillationError", "UnusableFitError", "FitWarning", "PlausibilityWarning"]


class EstimationError(LfjcError):
    """Bad input to an estimator (a log, a setting, a name), or a result that cannot be used."""


class NoOscillationError(EstimationError):
    """A free-oscillation log without a usable decaying oscillation (too few peaks, overdamped)."""


class UnusableFitError(EstimationError):
    """A fit that is not usable (did not converge, did not move, sits on a bound, is not
    identifiable or fits poorly) was asked for its fitted parameters or model."""


class FitWarning(UserWarning):
    """A fit is not usable: the solver stopped without converging, or a check failed."""


class PlausibilityWarning(UserWarning):
    """Inputs or results outside what this rig can produce: most likely a wrong unit."""
