"""Least-squares fit of the CasADi two-mass model to whole logged trajectories.

Solves, over the free parameters theta and the initial state s of every shooting segment,

    min  ½ Σ_logs Σ_outputs Σ_k ((y_k - C x_k(theta, s)) / sigma_output)²
    s.t. x_end(segment j) = s_{j+1}   (multiple shooting),   theta within positive bounds,

where ``x_k`` follows the RK4 discretisation of :func:`lfjc_opt.model.dynamics` at the log's
sample time with the input held between samples, and sigma is each output's noise level
(estimated from the log unless given). The residuals and their exact Jacobian come from one
CasADi graph (:mod:`estimation.problem`); :func:`estimation.solver.gauss_newton` solves it.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import time
import warnings
from collections.abc import Callable, Sequence

import numpy as np

from lfjc_opt.integrate import substeps_for
from lfjc_opt.log import SIGNAL_COLUMNS, Log
from lfjc_opt.model import MODEL_PARAMETERS, STATE_NAMES, check_input_kind, parameter_vector
from lfjc_opt.parameters import Parameters
from lfjc_opt.simulate import saturate
from lfjc_opt.validation import require_positive

from estimation.errors import EstimationError, FitWarning, NoOscillationError
from estimation.noise import noise_level
from estimation.oscillation import REST_FRACTION, free_oscillation
from estimation.problem import COULOMB_PARAMETERS, Bound, Compiled, Layout, Structure, compiled, segment_starts
from estimation.result import FitResult, fit_percent, to_parameters
from estimation.solver import SolverResult, gauss_newton, kkt_covariance, sum_squares
from estimation.states import measured_states

__all__ = ["fit", "FREE_PARAMETERS", "CLAMPED_PARAMETERS", "EXPERIMENT_KINDS", "SHOOTING_METHODS"]

#: Largest RK4 substep (s) when a Coulomb friction term is free (its stiff rate is unknown).
FREE_COULOMB_SUBSTEP = 1e-4

#: Parameters a fit may free (force_gain and emf_damping stay fixed: with the masses free the
#: equations are invariant to the input's scale, so freeing both would leave a direction unset).
FREE_PARAMETERS = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2")
#: With the IP02 cart clamped only the load cart moves; Mc2 trades off against Ks and Beq2.
CLAMPED_PARAMETERS = ("Ks", "Beq2", "Fcoul2")
EXPERIMENT_KINDS = ("driven", "free-oscillation")
SHOOTING_METHODS = ("single", "multiple")
#: Scale of a parameter whose start value is 0 (SI units).
DEFAULT_SCALE = {"Mc": 1.0, "Mc2": 0.5, "Ks": 100.0, "Beq1": 5.0, "Beq2": 1.0, "Fcoul1": 0.5, "Fcoul2": 0.05}
#: Strictly positive parameters are kept above this fraction of their scale; the rest above 0.
_POSITIVE = {"Mc", "Mc2", "Ks"}
_MIN_FRACTION = 1e-3
#: Typical state sizes: positions 1 cm, velocities 0.1 m/s (the shooting nodes' scale).
STATE_SCALE = np.array([0.01, 0.01, 0.1, 0.1])
Z95 = 1.959963984540054


def _check_free(free: Sequence[str], clamped: bool) -> tuple[str, ...]:
    free = (free,) if isinstance(free, str) else tuple(free)
    unknown = [n for n in free if n not in FREE_PARAMETERS]
    if unknown:
        raise EstimationError(f"unknown parameter(s) in free: {unknown}; valid: {', '.join(FREE_PARAMETERS)}")
    if len(set(free)) != len(free):
        raise EstimationError(f"free lists a parameter twice: {list(free)}")
    if clamped:
        bad = [n for n in free if n not in CLAMPED_PARAMETERS]
        if bad:
            raise EstimationError(f"with the IP02 cart clamped {bad} cannot be identified; free any of "
                                  f"{', '.join(CLAMPED_PARAMETERS)}")
    return free


def _outputs(log: Log, outputs: Sequence[str] | None, clamped: bool) -> tuple[str, ...]:
    allowed = ("x2", "dx2") if clamped else SIGNAL_COLUMNS
    if outputs is None:
        chosen = tuple(n for n in log.signals if n in allowed)
    else:
        chosen = (outputs,) if isinstance(outputs, str) else tuple(outputs)
        bad = [n for n in chosen if n not in allowed]
        if bad:
            raise EstimationError(f"unknown or unusable output(s) {bad}; valid here: {', '.join(allowed)}")
        missing = [n for n in chosen if getattr(log, n) is None]
        if missing:
            raise EstimationError(f"log {log.name!r} has no {', '.join(missing)}; it has {', '.join(log.signals)}")
    if not chosen:
        raise EstimationError(f"log {log.name!r} has none of the outputs {', '.join(allowed)}")
    return chosen


def _start(params: Parameters, start: Parameters | None, free: tuple[str, ...], clamped: bool, log: Log) -> Parameters:
    if start is not None:
        return start
    if clamped and {"Ks", "Beq2"} & set(free):
        try:  # the closed form is a good start for the free oscillation
            osc = free_oscillation(log, m_c2=params.Mc2)
            return to_parameters(params, {"Ks": osc.Ks, "Beq2": osc.Beq2})
        except NoOscillationError:
            return params
    return params


def fit(logs: Log | Sequence[Log], params: Parameters | None = None,
        free: Sequence[str] = ("Ks", "Beq1", "Beq2"), *, experiment: str = "driven",
        clamped: bool | None = None, outputs: Sequence[str] | None = None,
        noise: dict[str, float] | None = None, shooting: str = "single", segment: float = 0.1,
        continuity: bool = True, start: Parameters | None = None, input: str = "voltage",
        substeps: int | None = None,
        max_iter: int = 50, tol: float = 1e-8, jit: bool = False,
        callback: Callable[[int, float, float], None] | None = None) -> FitResult:
    """Fit the two-mass model to one or more logs by least squares.

    Parameters
    ----------
    logs
        One log or several (experiments sharing the parameters, each with its own initial state).
    params
        The rig: fixed parameters come from it, and the result maps back onto it. The handout's
        when None.
    free
        Names from :data:`FREE_PARAMETERS` to estimate (Mc, Mc2 in kg; Ks in N/m; Beq1, Beq2 in
        N·s/m; Fcoul1, Fcoul2 in N).
    experiment
        ``"driven"`` (the input must excite the plant) or ``"free-oscillation"`` (a release
        from a displacement with vm ≡ 0).
    clamped
        Hold the IP02 cart still (its position becomes the rest position of the load cart);
        by default True for a free oscillation, False for a driven run.
    outputs
        Measured signals to fit, any of ``xc, x2, dxc, dx2`` present in every log; all present
        ones when None (only x2, dx2 when clamped).
    noise
        Noise standard deviation per output (m or m/s) that weights its residuals; estimated
        from each log (:func:`estimation.noise.noise_level`) when not given.
    shooting, segment
        ``"single"`` (one simulation per log) or ``"multiple"`` (segments of `segment` s, each
        with a free initial state, joined by continuity constraints: for long or real logs).
    continuity
        Multiple shooting only. True: first fit the segments unjoined (each node settles on the
        data, so the gaps become small), then impose continuity from there. False: keep them
        unjoined, a short-horizon prediction-error fit that a model error cannot make drift.
    start
        Starting values of the free parameters; `params` (a driven run) or the closed form
        (a clamped free oscillation) when None.
    input
        ``"voltage"`` (vm in V through the motor model, saturated at ±v_max) or ``"force"``.
    substeps
        RK4 substeps per sample; 1 when no Coulomb term is active (enough at 1 kHz: the error
        is below 1e-9 m), otherwise steps of at most 0.1 ms for the stiff smooth sign.
    max_iter, tol
        Gauss-Newton iteration limit, and the convergence tolerance: stop when a Gauss-Newton step
        would lower the cost by less than `tol` times itself (1e-8 moves the estimates by well
        under 1 % of a standard error).
    jit
        Compile the CasADi graph to C first (needs a C compiler; seconds to build, faster solve).
    callback
        ``callback(iteration, cost, max_gap)`` after each accepted iteration (progress).

    Returns
    -------
    FitResult
        Marked not `converged` (with a :class:`FitWarning`) when the solver failed;
        its `to_parameters` then raises.

    Raises
    ------
    EstimationError
        Unknown or unidentifiable names in `free`, unknown settings, a driven log whose input is
        zero everywhere, outputs a log lacks, or fewer samples than unknowns.
    """
    t_start = time.perf_counter()
    logs = (logs,) if isinstance(logs, Log) else tuple(logs)
    params = Parameters.handout() if params is None else params
    _check_settings(logs, experiment, shooting, input, jit)
    clamped = experiment == "free-oscillation" if clamped is None else bool(clamped)
    free = _check_free(free, clamped)
    chosen = [_outputs(log, outputs, clamped) for log in logs]
    start_params = _start(params, start, free, clamped, logs[0])
    structure = _structure(logs, chosen, free, clamped, start_params, params, shooting, segment, continuity,
                           input, substeps, jit)
    w, lower, upper, fixed, theta_scale, levels = _problem_data(logs, chosen, structure, free, params,
                                                                start_params, noise)
    stages = [dataclasses.replace(structure, continuity=False), structure] \
        if shooting == "multiple" and structure.continuity else [structure]
    iterations = 0
    for stage in stages:
        funcs = compiled(stage)
        sol = gauss_newton(Bound(funcs.jacobians, fixed), Bound(funcs.residuals, fixed), w, lower, upper,
                           max_iter=max_iter, tol=tol, callback=callback)
        iterations += sol.iterations
        w = sol.w
    sol = dataclasses.replace(sol, iterations=iterations)
    return _result(sol, funcs, fixed, structure, free, theta_scale, logs, chosen, levels, params, input,
                   clamped, shooting, t_start)


def _check_settings(logs: tuple[Log, ...], experiment: str, shooting: str, input: str, jit: bool) -> None:
    """Reject an empty or non-Log `logs`, unknown settings, a missing compiler, a zero driven input."""
    if not logs or not all(isinstance(log, Log) for log in logs):
        raise EstimationError("fit needs one Log or a non-empty sequence of Logs")
    for name, value, valid in (("experiment", experiment, EXPERIMENT_KINDS), ("shooting", shooting, SHOOTING_METHODS)):
        if value not in valid:
            raise EstimationError(f"unknown {name} {value!r}; valid: {', '.join(valid)}")
    check_input_kind(input)
    if jit and not (shutil.which("gcc") or shutil.which("cc")):
        raise EstimationError("jit=True needs a C compiler (gcc or cc) on the PATH; use jit=False")
    if experiment == "driven":
        for log in logs:
            if not np.any(log.vm != 0.0):
                raise EstimationError(f"log {log.name!r}: the input vm is zero everywhere, so a driven fit has "
                                      "nothing to identify from (for a release from rest use "
                                      "experiment='free-oscillation')")


def _substeps(logs: tuple[Log, ...], free: tuple[str, ...], start_params: Parameters, substeps: int | None) -> int:
    """The RK4 substeps per sample: the given ones, else from the rig's rates (and at most 0.1 ms
    substeps when a Coulomb term is free: it may grow from its start)."""
    if substeps is not None:
        if int(substeps) != substeps or substeps < 1:
            raise EstimationError(f"substeps must be a positive integer, got {substeps!r}")
        return int(substeps)
    Ts_min = min(log.Ts for log in logs)
    floor = math.ceil(Ts_min / FREE_COULOMB_SUBSTEP - 1e-9) if set(COULOMB_PARAMETERS) & set(free) else 1
    return max(substeps_for(Ts_min, start_params), floor)


def _structure(logs: tuple[Log, ...], chosen: list[tuple[str, ...]], free: tuple[str, ...], clamped: bool,
               start_params: Parameters, params: Parameters, shooting: str, segment: float, continuity: bool,
               input: str, substeps: int | None, jit: bool) -> Structure:
    """The graph's layout (segments, measured rows, free entries), checked to be determined."""
    seg_len = None if shooting == "single" else max(int(round(require_positive("segment", segment) / logs[0].Ts)), 2)
    state_free = (0, 1, 3) if clamped else (0, 1, 2, 3)
    layouts = tuple(Layout(log.n, log.Ts, segment_starts(log.n, seg_len),
                           tuple(STATE_NAMES.index(n) for n in names)) for log, names in zip(logs, chosen))
    structure = Structure(layouts, tuple(MODEL_PARAMETERS.index(n) for n in free), state_free,
                          _substeps(logs, free, start_params, substeps), input, clamped, params.v_coulomb,
                          bool(jit), continuity=bool(continuity) or shooting == "single",
                          coulomb=bool(set(COULOMB_PARAMETERS) & set(free)) or params.Fcoul1 != 0 or params.Fcoul2 != 0)
    unknowns = structure.n_w - len(state_free) * (sum(len(lay.starts) for lay in layouts) - len(layouts)) \
        if structure.continuity else structure.n_w
    n_res = sum(log.n * len(names) for log, names in zip(logs, chosen))
    if n_res <= unknowns:
        raise EstimationError(f"{n_res} measured values cannot determine {unknowns} unknowns")
    return structure


def _problem_data(logs: tuple[Log, ...], chosen: list[tuple[str, ...]], structure: Structure,
                  free: tuple[str, ...], params: Parameters, start_params: Parameters,
                  noise: dict[str, float] | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[np.ndarray],
                                                           np.ndarray, dict[str, list[float]]]:
    """Scaled start ``w`` and its bounds, the graph's fixed inputs (rig, scales, data), the
    parameter scales and the noise level of every output of every log."""
    p_start = parameter_vector(start_params)
    free_idx, state_free = list(structure.free), list(structure.state_free)
    theta_scale = np.array([p_start[i] if p_start[i] > 0 else DEFAULT_SCALE[n] for i, n in zip(free_idx, free)])
    state_scale = STATE_SCALE[state_free]
    data: list[np.ndarray] = []
    levels: dict[str, list[float]] = {}
    nodes = [p_start[free_idx] / theta_scale]
    for log, names, lay in zip(logs, chosen, structure.layouts):
        u = saturate(log.vm, params.v_max) if structure.input == "voltage" else log.vm
        y = np.vstack([getattr(log, n) for n in names])
        sig = np.array([noise[n] if noise and n in noise else noise_level(getattr(log, n)) for n in names])
        for n, s in zip(names, sig):
            levels.setdefault(n, []).append(float(s))
        data += [u.reshape(1, -1), y, 1.0 / sig]
        X0 = measured_states(log)
        if structure.clamp:
            X0[:, 0] = np.median(log.x2[-max(int(REST_FRACTION * log.n), 1):]) if log.x2 is not None else 0.0
        nodes += [X0[k, state_free] / state_scale for k in lay.starts]
    w = np.concatenate(nodes)
    lower = np.full(w.size, -np.inf)
    lower[:len(free)] = [(_MIN_FRACTION if n in _POSITIVE else 0.0) * DEFAULT_SCALE[n] / s
                         for n, s in zip(free, theta_scale)]
    upper = np.full(w.size, np.inf)
    return w, lower, upper, [parameter_vector(params), theta_scale, state_scale] + data, theta_scale, levels


def _result(sol: SolverResult, funcs: Compiled, fixed: list[np.ndarray], structure: Structure,
            free: tuple[str, ...], theta_scale: np.ndarray, logs: tuple[Log, ...], chosen: list[tuple[str, ...]],
            levels: dict[str, list[float]], params: Parameters, input: str, clamped: bool, shooting: str,
            t_start: float) -> FitResult:
    """Estimates, Gauss-Newton covariance (noise variance from the residuals) and fit quality."""
    n_theta = len(free)
    dof = sol.r.size - (sol.w.size - sol.g.size)
    sigma2 = sum_squares(sol.r) / dof
    cov = sigma2 * kkt_covariance(sol.H, sol.G)[:n_theta, :n_theta] * np.outer(theta_scale, theta_scale)
    theta = sol.w[:n_theta] * theta_scale
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    trajectories = tuple(X.T for X in Bound(funcs.trajectories, fixed)(sol.w))
    per_output: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {}
    for log, names, X in zip(logs, chosen, trajectories):
        for n in names:
            ys, yh = per_output.setdefault(n, ([], []))
            ys.append(getattr(log, n))
            yh.append(X[:, STATE_NAMES.index(n)])
    fits = {n: fit_percent(np.concatenate(ys), np.concatenate(yh)) for n, (ys, yh) in per_output.items()}
    rms = {n: float(np.sqrt(np.mean((np.concatenate(ys) - np.concatenate(yh)) ** 2))) for n, (ys, yh) in per_output.items()}
    converged = sol.status == "converged" and bool(np.all(np.isfinite(theta)))
    if not converged:
        warnings.warn(f"fit did not converge: solver status {sol.status!r} after {sol.iterations} iterations; "
                      "the result is marked unusable", FitWarning, stacklevel=3)
    return FitResult(
        free=free, estimates={n: float(v) for n, v in zip(free, theta)},
        stderr={n: float(v) for n, v in zip(free, se)},
        ci95={n: (float(v - Z95 * s), float(v + Z95 * s)) for n, v, s in zip(free, theta, se)},
        correlation=corr, fit_percent=fits, rms=rms,
        noise={n: float(np.mean(v)) for n, v in levels.items()}, sigma2=sigma2 if math.isfinite(sigma2) else float("inf"),
        iterations=sol.iterations, status=sol.status, converged=converged,
        seconds=time.perf_counter() - t_start, shooting=shooting,
        segments=sum(len(lay.starts) for lay in structure.layouts),
        initial_states=tuple(X[0].copy() for X in trajectories), simulated=trajectories, params=params,
        input=input, clamped=clamped, logs=tuple(logs))
