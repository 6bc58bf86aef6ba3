"""What the fit report and the fit figure read of a fit: a protocol that `FitResult` meets.

The report (:mod:`estimation.results.report`) and the residual analysis and its figure
(:mod:`estimation.results.residuals`) are typed against it, so they need nothing of the
result's module and the result can build on them.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from estimation.results.integrity import Problem
from lfjc_opt.io.log import Log
from lfjc_opt.rig.parameters import Parameters

__all__ = ["ReportedFit"]


class ReportedFit(Protocol):
    """A fit as the report reads it; the attributes are those of :class:`FitResult` (SI units)."""

    free: tuple[str, ...]
    estimates: dict[str, float]
    stderr: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    correlation: np.ndarray
    fit_percent: dict[str, float]
    rms: dict[str, float]
    sigma2: float
    iterations: int
    status: str
    converged: bool
    seconds: float
    shooting: str
    simulated: tuple[np.ndarray, ...]
    params: Parameters
    input: str
    clamped: bool
    logs: tuple[Log, ...]
    solver_status: str
    problems: tuple[Problem, ...]
    notes: tuple[str, ...]
    cost: float
    start: dict[str, float]
    bound_hits: tuple[str, ...]
    white_covariance: np.ndarray
    input_limit: float | None
    fit_floor: float

    @property
    def robust_covariance(self) -> np.ndarray:
        """(p, p) autocorrelation-robust covariance of the estimates."""

    @property
    def robust_stderr(self) -> dict[str, float]:
        """Robust standard error of each estimate."""

    @property
    def robust_ci95(self) -> dict[str, tuple[float, float]]:
        """Robust 95 % interval of each estimate."""

    @property
    def bandwidths(self) -> tuple[int, ...]:
        """Per log, the lag window (samples) of the robust covariance."""

    @property
    def usable(self) -> bool:
        """Whether the fit passed every check."""

    @property
    def units(self) -> dict[str, str]:
        """Unit of each free parameter."""

    def why_unusable(self) -> str:
        """What makes the fit unusable (empty when usable)."""
