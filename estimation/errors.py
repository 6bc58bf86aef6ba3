"""The estimation package's exceptions and warnings, under the project's :class:`LfjcError`."""

from __future__ import annotations

from lfjc_opt.errors import LfjcError

__all__ = ["EstimationError", "NoOscillationError", "UnusableFitError", "FitWarning"]


class EstimationError(LfjcError):
    """Bad input to an estimator (a log, a setting, a name), or a result that cannot be used."""


class NoOscillationError(EstimationError):
    """A free-oscillation log without a usable decaying oscillation (too few peaks, overdamped)."""


class UnusableFitError(EstimationError):
    """A fit that did not converge was asked for its fitted parameters."""


class FitWarning(UserWarning):
    """The least-squares solver stopped without meeting its convergence test."""
