"""A fit's record: its estimates, their uncertainty, its checks and fit quality.

:class:`FitRecord` holds what a fit found and what it promises; the report and the residual
analysis read it. :class:`estimation.results.fit_result.FitResult` adds what a fitted model
does (simulate, predict, sample, the rig for the MPC).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from estimation.preprocessing.stops import Stop
from estimation.results.integrity import FIT_FLOOR, Problem
from lfjc_opt.io.log import Log
from lfjc_opt.model.eom import parameter_units
from lfjc_opt.rig.parameters import Parameters

__all__ = ["FitRecord"]

#: The two-sided 95 % quantile of the standard normal.
Z95 = 1.959963984540054


@dataclass(frozen=True, repr=False)
class FitRecord:
    """A least-squares fit of the two-mass model to one or more logs.

    ``print(result)`` gives the fit report (a table of the estimates, then the fit per output,
    cost, iterations and stop reason, and what makes the fit unusable when it is).

    Attributes
    ----------
    free : names of the fitted parameters, in order.
    estimates, stderr : value and white-noise standard error of each (SI units, see `units`).
    ci95 : white-noise 95 % confidence interval ``(lo, hi)`` of each, ``estimate ± 1.96 stderr``.
    correlation : (p, p) correlation matrix of the estimates, ordered as `free`.
    fit_percent : per output name, ``100 (1 - |y - ŷ| / |y - mean y|)`` over all logs (%), the
        samples left out (a mask, stops) excepted.
    rms : per output name, the RMS residual (m or m/s).
    noise : per output name, the noise level that weighted it (mean over logs).
    sigma2 : residual variance of the weighted residuals (≈ 1 when the noise levels are right).
    iterations, seconds : solver iterations, wall time (s) including the build.
    status : ``"converged"`` or ``"poorly_determined"`` (a damping or friction the data cannot tell
        from 0, noted) for a usable fit; otherwise the solver's status when it did
        not converge, else the code of the first of `problems`.
    converged : whether the solver met its convergence test (necessary, not sufficient: see `usable`).
    shooting : ``"single"`` or ``"multiple"``.
    segments : how many shooting segments.
    objective : ``"simulation"`` (the outputs simulated over each log, or its shooting segments)
        or ``"prediction"`` (windows of `horizon` s started every `spacing` s at the measured
        state; `simulated` then stitches those predictions).
    horizon, spacing : the prediction windows' length and spacing (s); None for a simulation.
    initial_states : per log, the fitted initial state (4,) ``[xc, x2, dxc, dx2]``.
    simulated : per log, the fitted state trajectory (N, 4).
    params : the rig the fit started from (fixed parameters taken from it).
    input, clamped : the model's input kind and whether the IP02 cart was held.
    logs : the logs fitted.
    solver_status : what the solver reported (see ``estimation.fitting.solver.STATUSES``).
    problems : the failed checks (:class:`Problem`).
    notes : remarks that do not make the fit unusable.
    cost : final cost ``½ Σ r²`` of the weighted residuals.
    start, bounds : start value and ``(lower, upper)`` bounds of each free parameter (SI).
    bound_hits : the free parameters that ended on a bound.
    white_covariance : (p, p) white-noise covariance of the estimates (SI units²).
    robust_estimator : computes, when first asked for, the autocorrelation-robust sandwich
        covariance of ``estimation.results.uncertainty`` (valid with coloured residuals and model
        error) behind `robust_covariance`, `robust_stderr`, `robust_ci95` and `bandwidths`.
    substeps : RK4 substeps per sample of the fitted model.
    input_limit : with ``input="force"``, the saturation (±, the input's units) the fit applied
        to every logged command, which its predictions and simulations apply too; None for none.
    fit_floor : the lowest fit (%) of a usable result.
    settings : the recipe: the fit's options that made it (objective, windows, friction law,
        softness schedule, stops, free parameters, ...), JSON-ready.
    stops : the stops found and left out (``stops="detect"``).
    left_out : how many prediction windows (or segments) were left out (masked samples, stops).
    prior : per parameter with a Gaussian prior (a MAP fit), its ``(mean, sd)`` (SI); {} for none.
    solution : the solver's decision vector (n_w,): the free parameters divided by their
        scales, then the shooting segments' free initial states and the velocity-only logs' own
        spring zeros (what a later fit of the same logs may start from, ``start=``).
    """

    free: tuple[str, ...]
    estimates: dict[str, float]
    stderr: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    correlation: np.ndarray
    fit_percent: dict[str, float]
    rms: dict[str, float]
    noise: dict[str, float]
    sigma2: float
    iterations: int
    status: str
    converged: bool
    seconds: float
    shooting: str
    segments: int
    initial_states: tuple[np.ndarray, ...]
    simulated: tuple[np.ndarray, ...]
    params: Parameters
    input: str = "voltage"
    clamped: bool = False
    logs: tuple[Log, ...] = ()
    solver_status: str = "converged"
    problems: tuple[Problem, ...] = ()
    notes: tuple[str, ...] = ()
    cost: float = float("nan")
    start: dict[str, float] = field(default_factory=dict)
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    bound_hits: tuple[str, ...] = ()
    white_covariance: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    robust_estimator: Callable[[], tuple[np.ndarray, tuple[int, ...]]] | None = field(default=None, repr=False,
                                                                                     compare=False)
    substeps: int = 1
    input_limit: float | None = None
    fit_floor: float = FIT_FLOOR
    settings: dict[str, Any] = field(default_factory=dict)
    stops: tuple[Stop, ...] = ()
    left_out: int = 0
    prior: dict[str, tuple[float, float]] = field(default_factory=dict)
    objective: str = "simulation"
    horizon: float | None = None
    spacing: float | None = None
    solution: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False, compare=False)

    @cached_property
    def _robust(self) -> tuple[np.ndarray, tuple[int, ...]]:
        if self.robust_estimator is None:
            return np.full((len(self.free), len(self.free)), np.nan), ()
        return self.robust_estimator()

    @property
    def robust_covariance(self) -> np.ndarray:
        """(p, p) autocorrelation-robust covariance of the estimates (SI units²), ordered as `free`:
        the honest one when the residuals are correlated (real rigs); NaN when not computable."""
        return self._robust[0]

    @property
    def bandwidths(self) -> tuple[int, ...]:
        """Bartlett bandwidth (samples) of the robust covariance, per log."""
        return self._robust[1]

    @property
    def robust_stderr(self) -> dict[str, float]:
        """Robust standard error of each estimate (SI units)."""
        se = np.sqrt(np.clip(np.diag(self.robust_covariance), 0.0, None))
        return {n: float(v) for n, v in zip(self.free, se)}

    @property
    def robust_ci95(self) -> dict[str, tuple[float, float]]:
        """Robust 95 % confidence interval ``(lo, hi)`` of each estimate, ``estimate ± 1.96 robust_stderr``."""
        return {n: (self.estimates[n] - Z95 * s, self.estimates[n] + Z95 * s) for n, s in self.robust_stderr.items()}

    @property
    def usable(self) -> bool:
        """Whether the fit converged to finite estimates with finite standard errors and passed
        every check of ``estimation.results.integrity`` (moved, off its bounds, identifiable, fit
        above the floor)."""
        return self.converged and not self.problems and bool(self.free) \
            and all(np.isfinite(v) for v in self.estimates.values()) \
            and all(np.isfinite(v) for v in self.stderr.values())

    def why_unusable(self) -> str:
        """One line saying why the fit is not usable ("" when it is).

        Returns
        -------
        str
            The solver's status when it did not converge, then the problems found, ``"; "``-joined.
        """
        if self.usable:
            return ""
        reasons = [p.message for p in self.problems]
        if not self.converged:
            reasons.insert(0, f"the fit did not converge (solver status {self.solver_status!r} after "
                              f"{self.iterations} iterations)")
        return "; ".join(reasons) or "non-finite estimates or standard errors"

    @property
    def units(self) -> dict[str, str]:
        """Unit of each free parameter: SI, or in volts for ``input="force"`` (the log's input
        is then a force in volt units: masses in V·s²/m, Ks in V/m, dampings in V·s/m)."""
        return parameter_units(self.free, self.input)
