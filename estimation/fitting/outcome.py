"""A solved fit as a :class:`estimation.results.fit_result.FitResult`: estimates, covariances,
fit quality, and the checks of :mod:`estimation.results.integrity`."""

from __future__ import annotations

import functools
import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from estimation.errors import FitWarning
from estimation.fitting.problem import Bound, Compiled, Structure, exact_influence
from estimation.fitting.solver import SolverResult, kkt_covariance, sum_squares
from estimation.results.fit_result import FitResult, fit_percent
from estimation.results.integrity import Note, assess, bound_hits, overall_status
from estimation.results.record import Z95
from estimation.results.uncertainty import robust_covariance
from lfjc_opt.io.log import Log
from lfjc_opt.model.eom import STATE_NAMES
from lfjc_opt.rig.parameters import Parameters

#: Residual variance (in units of the noise levels) above which model error dominates: the fit's
#: identifiability check then uses the autocorrelation-robust standard errors.
MODEL_ERROR_SIGMA2 = 10.0


@dataclass(frozen=True)
class Outcome:
    """What a fit solved, for :func:`build_result`.

    Attributes
    ----------
    sol : the last stage's solver result (its iterations the total over the stages).
    funcs, fixed : the last stage's Functions and their fixed inputs (the covariance's problem).
    exact : fixed inputs at which the fitted model is simulated (the stick-slip step sharp).
    structure : the layout; weights: per log, each segment's weight (0 = left out).
    masks : per log, the samples left out (None for none): not in the fit % either.
    free, theta_scale : the free parameters' names and scales (p,).
    theta_start, theta_lower, theta_upper : their start values and bounds (p,), SI units.
    logs, chosen, levels : the logs fitted, their fitted outputs and noise levels.
    params, input, clamped, shooting : the rig the fit started from and its settings.
    input_limit : the saturation applied to a force input (None: none).
    rebuilt : per log, whether its positions were rebuilt from velocities.
    settings : the fit's recipe (JSON-ready options).
    t_start : ``time.perf_counter()`` when the fit began.
    prior : per parameter with a prior, its ``(mean, sd)`` (SI; {} for none).
    prior_meat : (p,) the variance of the prior rows' scores in ``w``'s units (zeros without a
        prior): what the robust covariance's middle takes besides the data's.
    """

    sol: SolverResult
    funcs: Compiled
    fixed: list[np.ndarray]
    exact: list[np.ndarray]
    structure: Structure
    weights: list[np.ndarray]
    masks: list[np.ndarray | None]
    free: tuple[str, ...]
    theta_scale: np.ndarray
    theta_start: np.ndarray
    theta_lower: np.ndarray
    theta_upper: np.ndarray
    logs: tuple[Log, ...]
    chosen: list[tuple[str, ...]]
    levels: dict[str, list[float]]
    params: Parameters
    input: str
    clamped: bool
    shooting: str
    input_limit: float | None
    rebuilt: tuple[bool, ...]
    settings: dict[str, Any]
    t_start: float
    prior: dict[str, tuple[float, float]] = field(default_factory=dict)
    prior_meat: np.ndarray | None = None


def residual_rows(structure: Structure) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per log of `structure`, ``(sample, output, segment)`` indices of each of its residual
    rows, in the graph's order (what :func:`estimation.results.uncertainty.robust_covariance` takes)."""
    return [(np.concatenate([np.repeat(np.arange(k0, k1), len(lay.rows)) for k0, k1 in lay.spans]),
             np.concatenate([np.tile(np.arange(len(lay.rows)), k1 - k0) for k0, k1 in lay.spans]),
             np.concatenate([np.full((k1 - k0) * len(lay.rows), i) for i, (k0, k1) in enumerate(lay.spans)]))
            for lay in structure.layouts]


def _dof(o: Outcome) -> int:
    """Residuals that count less the unknowns they determine (segments left out count neither)."""
    s, n_free = o.structure, len(o.structure.state_free)
    used, left_nodes = 0, 0
    for lay, weight in zip(s.layouts, o.weights):
        spans = np.array(lay.spans)
        used += int(np.sum((spans[:, 1] - spans[:, 0]) * (weight > 0))) * len(lay.rows)
        left_nodes += int(np.sum(weight == 0)) * n_free
    return used - (o.sol.w.size - left_nodes - o.sol.g.size)


def build_result(o: Outcome) -> FitResult:
    """The result of the solved fit `o`: estimates, white-noise and autocorrelation-robust
    covariances, fit quality, and the checks."""
    sol, free, theta_scale, structure = o.sol, o.free, o.theta_scale, o.structure
    n_theta = len(free)
    sigma2 = sum_squares(sol.r) / _dof(o)
    P = kkt_covariance(sol.H, sol.G)
    cov = sigma2 * P[:n_theta, :n_theta] * np.outer(theta_scale, theta_scale)
    theta = sol.w[:n_theta] * theta_scale
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    robust = functools.partial(robust_covariance, Bound(o.funcs.residuals, o.fixed), sol.w, P[:, :n_theta].copy(),
                               sol.r, residual_rows(structure), theta_scale, exact_influence(o.funcs, o.fixed, sol.w)) \
        if n_theta and np.all(np.isfinite(sol.r)) else None
    if robust is not None and o.prior_meat is not None and np.any(o.prior_meat):
        robust = functools.partial(_with_prior, robust, P[:n_theta, :n_theta], o.prior_meat, theta_scale)
    trajectories = tuple(X.T for X in Bound(o.funcs.trajectories, o.exact)(sol.w))
    per_output: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {}
    for log, names, X, mask in zip(o.logs, o.chosen, trajectories, o.masks):
        keep = slice(None) if mask is None else ~mask
        for n in names:
            ys, yh = per_output.setdefault(n, ([], []))
            ys.append(getattr(log, n)[keep])
            yh.append(X[keep, STATE_NAMES.index(n)])
    fits = {n: fit_percent(np.concatenate(ys), np.concatenate(yh)) for n, (ys, yh) in per_output.items()}
    rms = {n: float(np.sqrt(np.mean((np.concatenate(ys) - np.concatenate(yh)) ** 2))) for n, (ys, yh) in per_output.items()}
    converged = sol.status == "converged" and bool(np.all(np.isfinite(theta)))
    checked_se = se
    if robust is not None and converged and sigma2 > MODEL_ERROR_SIGMA2:
        # model error dominates the residuals: the white-noise errors understate, so the
        # identifiability check takes the larger, autocorrelation-robust ones (computed once here)
        robust_value = robust()
        robust = functools.partial(lambda value: value, robust_value)
        checked_se = np.maximum(se, np.sqrt(np.clip(np.diag(robust_value[0]), 0.0, None)))
    problems, notes = assess(free, theta, o.theta_start, o.theta_lower, o.theta_upper, theta_scale, checked_se,
                             P[:n_theta, :n_theta], fits, converged)
    notes += _notes(o, problems)
    status = overall_status(sol.status if converged else ("non_finite" if sol.status == "converged" else sol.status),
                            problems, notes)
    result = FitResult(
        free=free, estimates={n: float(v) for n, v in zip(free, theta)},
        stderr={n: float(v) for n, v in zip(free, se)},
        ci95={n: (float(v - Z95 * s), float(v + Z95 * s)) for n, v, s in zip(free, theta, se)},
        correlation=corr, fit_percent=fits, rms=rms,
        noise={n: float(np.mean(v)) for n, v in o.levels.items()}, sigma2=sigma2 if math.isfinite(sigma2) else float("inf"),
        iterations=sol.iterations, status=status, converged=converged,
        seconds=time.perf_counter() - o.t_start, shooting=o.shooting,
        segments=sum(len(lay.starts) for lay in structure.layouts),
        initial_states=tuple(X[0].copy() for X in trajectories), simulated=trajectories, params=o.params,
        input=o.input, clamped=o.clamped, logs=tuple(o.logs), solver_status=sol.status, problems=problems, notes=notes,
        cost=float(sol.cost), start={n: float(v) for n, v in zip(free, o.theta_start)},
        bounds={n: (float(lo), float(hi)) for n, lo, hi in zip(free, o.theta_lower, o.theta_upper)},
        bound_hits=tuple(bound_hits(free, theta, o.theta_lower, o.theta_upper, theta_scale)),
        white_covariance=cov, robust_estimator=robust, substeps=structure.substeps,
        input_limit=o.input_limit if o.input == "force" else None, settings=o.settings,
        objective=o.settings["objective"], horizon=o.settings["horizon"] if o.structure.node_data else None,
        spacing=o.settings["spacing"] if o.structure.node_data else None,
        left_out=sum(int(np.sum(w == 0)) for w in o.weights), prior=dict(o.prior), solution=sol.w.copy())
    if not result.usable and free:
        warnings.warn(f"the fit is not usable (status {status!r}): {result.why_unusable()}", FitWarning, stacklevel=4)
    return result


def _with_prior(robust: Any, P: np.ndarray, meat: np.ndarray, scale: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
    """The robust covariance of `robust` (a callable) with the prior rows' part of its middle:
    ``P diag(meat) P`` (`P` (p, p) the parameters' block of the inverse, w units) in θ units."""
    cov, bandwidths = robust()
    return cov + (P.T * meat) @ P * np.outer(scale, scale), bandwidths


def _notes(o: Outcome, problems: tuple[Any, ...]) -> tuple[str, ...]:
    """The remarks on how the fit was made: masses for velocity-only logs, estimated window
    velocities, samples left out."""
    notes: tuple[str, ...] = ()
    structure = o.structure
    if any(o.rebuilt) and any(p.code == "unidentifiable" for p in problems) and {"Mc", "Mc2"} & set(o.free):
        hold = "velocity-only logs: fix the masses from a fit of position runs of the same rig "
        notes += (Note(hold + "(params=that fit's rig, free without Mc, Mc2)",
                       hold + "(--params that fit's JSON, --free without Mc, Mc2)"),)
    if structure.node_data and any(o.rebuilt):
        notes += ("the prediction windows start at the logged velocities (encoder differences), whose noise biases "
                  "the estimates (errors in variables): the intervals do not hold; compare with a fit of position "
                  "runs",)
    elif structure.node_data and not {2, 3} <= set(structure.state_free):
        biased = ("the prediction windows start at estimated velocities, whose noise biases the estimates "
                  "(errors in variables): the intervals do not hold (their coverage is too low, however they "
                  "are widened); for intervals that do, refit at these estimates with the window velocities free ")
        notes += (Note(biased + "(velocities='free', start=the fitted rig)",
                       biased + "(--window-velocities free, --params the fitted JSON)"),)
    left = sum(int(np.sum(w == 0)) for w in o.weights)
    if left:
        what = "prediction windows" if structure.node_data else "segments"
        notes += (f"{left} {what} that touch held or stopped samples were left out of the fit",)
    return notes
