"""Least-squares fit of the CasADi two-mass model to whole logged trajectories.

Solves, over the free parameters theta and the initial state s of every shooting segment,

    min  ½ Σ_logs Σ_outputs Σ_k ((y_k - C x_k(theta, s)) / sigma_output)²
    s.t. x_end(segment j) = s_{j+1}   (multiple shooting),   theta within positive bounds,

where ``x_k`` follows the RK4 discretisation of :func:`lfjc_opt.model.eom.dynamics` at the log's
sample time with the input held between samples, and sigma is each output's noise level
(estimated from the log unless given). The prediction objective sums the same residuals over
overlapping windows, each started at the measured state (:mod:`estimation.fitting.prediction`). The
residuals and their exact Jacobian come from one CasADi graph (:mod:`estimation.fitting.problem`), or,
for a single-shooting fit without Coulomb terms, from the exact linear rollout
(:mod:`estimation.fitting.linear_rollout`: the same values to RK4's accuracy, several times faster);
:func:`estimation.fitting.solver.gauss_newton` solves it (``benchmarks/fit.py`` measures it against
``scipy.optimize.least_squares`` on the same residuals and Jacobian).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
import warnings
from collections.abc import Callable, Sequence

import numpy as np

from estimation.errors import EstimationError, FitWarning, NoOscillationError
from estimation.fitting.linear_rollout import linear_compiled, linear_eligible
from estimation.fitting.prediction import PREDICTION_HORIZON, WINDOW_SPACING, applied_input, window_layout, window_steps
from estimation.fitting.problem import COULOMB_PARAMETERS, Bound, Compiled, Layout, Structure, compiled, segment_starts
from estimation.fitting.settings import (
    CLAMPED_PARAMETERS,
    EXPERIMENT_KINDS,
    FREE_PARAMETERS,
    OBJECTIVES,
    SHOOTING_METHODS,
    WINDOW_VELOCITIES,
    apply_bounds,
    check_free,
    check_noise,
    check_objective,
    check_settings,
    check_size,
    check_solver,
    fitted_outputs,
)
from estimation.fitting.solver import SolverResult, gauss_newton, kkt_covariance, sum_squares
from estimation.oscillation.peaks import REST_FRACTION, free_oscillation
from estimation.preprocessing.noise import noise_level
from estimation.preprocessing.states import measured_states, positions_from_velocities
from estimation.results.fit_result import FitResult, fit_percent, to_parameters
from estimation.results.integrity import Note, assess, bound_hits, overall_status
from estimation.results.record import Z95
from estimation.results.uncertainty import robust_covariance
from lfjc_opt.io.log import Log
from lfjc_opt.model.eom import MODEL_PARAMETERS, STATE_NAMES, parameter_vector
from lfjc_opt.model.integrate import substeps_for
from lfjc_opt.rig.parameters import MIN_MASS, Parameters
from lfjc_opt.validation import require_positive

__all__ = ["fit", "FREE_PARAMETERS", "CLAMPED_PARAMETERS", "EXPERIMENT_KINDS", "SHOOTING_METHODS", "OBJECTIVES",
           "WINDOW_VELOCITIES"]

#: Largest RK4 substep (s) when a Coulomb friction term is free (its stiff rate, Fcoul / (M
#: v_coulomb), is unknown), for a Coulomb sign smoothed over 1 mm/s; it scales with v_coulomb.
FREE_COULOMB_SUBSTEP = 1e-4

#: Residual variance (in units of the noise levels) above which model error dominates: the fit's
#: identifiability check then uses the autocorrelation-robust standard errors.
MODEL_ERROR_SIGMA2 = 10.0

#: Scale of a parameter whose start value is 0 (SI units).
DEFAULT_SCALE = {"Mc": 1.0, "Mc2": 0.5, "Ks": 100.0, "Beq1": 5.0, "Beq2": 1.0, "Fcoul1": 0.5, "Fcoul2": 0.05}
#: Strictly positive parameters are kept above this fraction of their scale; the rest above 0.
_POSITIVE = {"Mc", "Mc2", "Ks"}
_MIN_FRACTION = 1e-3
#: Typical state sizes: positions 1 cm, velocities 0.1 m/s (the shooting nodes' scale).
STATE_SCALE = np.array([0.01, 0.01, 0.1, 0.1])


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
        noise: dict[str, float] | None = None, objective: str = "simulation", shooting: str = "single",
        segment: float = 0.1, continuity: bool = True, horizon: float = PREDICTION_HORIZON,
        spacing: float = WINDOW_SPACING, velocities: str = "estimated", start: Parameters | None = None,
        input: str = "voltage", input_limit: float | None = None, substeps: int | None = None,
        v_coulomb: float | None = None, bounds: dict[str, tuple[float, float]] | None = None, max_iter: int = 100, tol: float = 1e-8,
        gap_tol: float = 1e-8, jit: bool = True,
        callback: Callable[[int, float, float], None] | None = None) -> FitResult:
    """Fit the two-mass model to one or more logs by least squares.

    Parameters
    ----------
    logs
        One log or several (experiments sharing the parameters, each with its own initial state).
        A log with velocities but no positions is fitted on the positions rebuilt from them
        (:func:`estimation.preprocessing.states.positions_from_velocities`: exact for an encoder's backward
        difference), their unknown initial values free.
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
        Noise standard deviation per fitted output (m or m/s, finite and > 0) that weights its
        residuals; estimated from each log (:func:`estimation.preprocessing.noise.noise_level`)
        for the outputs it does not name.
    objective
        ``"simulation"``: the simulated outputs against the log (single or multiple shooting).
        ``"prediction"``: the prediction-error fit for closed-loop and real logs: from every
        window start, `spacing` s apart, the model starts at the measured positions and
        velocities (see `velocities`), is driven by the logged input for `horizon` s, and its
        predicted outputs are compared with the log's (the metric of
        :func:`estimation.fitting.prediction.prediction_fit`).
    horizon, spacing
        Prediction objective only: window length and time between window starts (s).
    velocities
        Prediction objective only: ``"estimated"`` starts every window at the velocities
        measured or differentiated from the positions (as the prediction metric does);
        ``"free"`` fits each window's initial velocities too.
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
    input_limit
        The logged command saturates at ±`input_limit` (its units) before it acts: an amplifier
        that clips below the largest command. With ``input="voltage"`` it replaces
        ``params.v_max`` (the fitted rig keeps it); with ``input="force"`` the result keeps it
        (``FitResult.input_limit``) for its predictions. None: the rig's v_max (voltage), no
        limit (force).
    substeps
        RK4 substeps per sample; 1 when no Coulomb term is active (enough at 1 kHz: the error
        is below 1e-9 m), otherwise steps of at most 0.1 ms per mm/s of `v_coulomb` for the
        stiff smooth sign (2 at 1 kHz with 5 mm/s).
    v_coulomb
        Velocity scale of the smooth Coulomb sign (m/s), in place of ``params.v_coulomb``; the
        fitted rig keeps it.
    bounds
        ``{name: (lower, upper)}`` for free parameters (SI units; ±inf for none); by default
        Mc and Mc2 above MIN_MASS (1 g), Ks above 0.1 % of a typical size and the friction terms above 0.
    max_iter, tol, gap_tol
        Gauss-Newton iteration limit, and the convergence tolerance: stop when a Gauss-Newton step
        would lower the cost by less than `tol` times itself (1e-8 moves the estimates by well
        under 1 % of a standard error) and the continuity gaps are below `gap_tol` (scaled).
    jit
        Compile the model's per-sample step (with its sensitivities) to C, 4–8 times faster than
        CasADi's virtual machine with the same numbers (:mod:`lfjc_opt.model.codegen`: cached
        on disk, about a second of compiling the first time; without a C compiler it runs
        interpreted, with a :class:`lfjc_opt.errors.CompilationWarning`). False: interpreted.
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
    check_settings(logs, experiment, shooting, input)
    check_objective(objective, shooting, velocities)
    check_solver(max_iter, tol, gap_tol)
    if v_coulomb is not None:
        params = dataclasses.replace(params, v_coulomb=require_positive("v_coulomb", v_coulomb, EstimationError))
        start = None if start is None else dataclasses.replace(start, v_coulomb=params.v_coulomb)
    if input_limit is not None:
        input_limit = require_positive("input_limit", input_limit, EstimationError)
        if input == "voltage":
            params = dataclasses.replace(params, v_max=input_limit)
            start = None if start is None else dataclasses.replace(start, v_max=input_limit)
    clamped = experiment == "free-oscillation" if clamped is None else bool(clamped)
    free = check_free(free, clamped)
    # velocity-only logs: the positions rebuilt from the velocities are fitted (see _state_free);
    # the raw backward differences are dropped unless asked for (the windows then start at
    # velocities smoothed from the positions, as for any position log)
    rebuilt = tuple(log.xc is None and log.x2 is None for log in logs)
    keep = outputs is not None and bool({"dxc", "dx2"} & set((outputs,) if isinstance(outputs, str) else outputs))
    logs = tuple((positions_from_velocities(log) if keep else dataclasses.replace(
        positions_from_velocities(log), dxc=None, dx2=None)) if r else log for log, r in zip(logs, rebuilt))
    chosen = [fitted_outputs(log, outputs, clamped) for log in logs]
    noise = check_noise(noise, sorted({n for names in chosen for n in names}, key=STATE_NAMES.index))
    start_params = _start(params, start, free, clamped, logs[0])
    windows = (horizon, spacing, velocities) if objective == "prediction" else None
    structure = _structure(logs, chosen, free, clamped, start_params, params, shooting, segment, continuity,
                           input, substeps, jit, windows, rebuilt)
    w, lower, upper, fixed, theta_scale, levels = _problem_data(logs, chosen, structure, free, params,
                                                                start_params, noise, input_limit)
    apply_bounds(bounds, free, theta_scale, w, lower, upper)
    stages = [dataclasses.replace(structure, continuity=False), structure] \
        if shooting == "multiple" and structure.continuity else [structure]
    iterations = 0
    for stage in stages:
        funcs = linear_compiled(stage) if linear_eligible(stage) else compiled(stage)
        sol = gauss_newton(Bound(funcs.jacobians, fixed), Bound(funcs.residuals, fixed), w, lower, upper,
                           max_iter=max_iter, tol=tol, gap_tol=gap_tol, callback=callback)
        iterations += sol.iterations
        w = sol.w
    sol = dataclasses.replace(sol, iterations=iterations)
    return _result(sol, funcs, fixed, structure, free, theta_scale, logs, chosen, levels, params, input,
                   clamped, shooting, t_start, input_limit=input_limit, rebuilt=rebuilt, windows=windows,
                   theta_start=parameter_vector(start_params)[list(structure.free)],
                   theta_lower=lower[:len(free)] * theta_scale, theta_upper=upper[:len(free)] * theta_scale)


def _substeps(logs: tuple[Log, ...], free: tuple[str, ...], start_params: Parameters, substeps: int | None,
              v_coulomb: float) -> int:
    """The RK4 substeps per sample: the given ones, else from the rig's rates (and at most
    0.1 ms × v_coulomb / 1 mm/s substeps when a Coulomb term is free: it may grow from its start)."""
    if substeps is not None:
        if int(substeps) != substeps or substeps < 1:
            raise EstimationError(f"substeps must be a positive integer, got {substeps!r}")
        return int(substeps)
    Ts_min = min(log.Ts for log in logs)
    largest = FREE_COULOMB_SUBSTEP * v_coulomb / 1e-3
    floor = math.ceil(Ts_min / largest - 1e-9) if set(COULOMB_PARAMETERS) & set(free) else 1
    return max(substeps_for(Ts_min, start_params), floor)


def _structure(logs: tuple[Log, ...], chosen: list[tuple[str, ...]], free: tuple[str, ...], clamped: bool,
               start_params: Parameters, params: Parameters, shooting: str, segment: float, continuity: bool,
               input: str, substeps: int | None, jit: bool,
               windows: tuple[float, float, str] | None, rebuilt: tuple[bool, ...]) -> Structure:
    """The graph's layout (segments or prediction windows, measured rows, free entries),
    checked to be determined."""
    state_free = _state_free(logs, clamped, windows, rebuilt)
    if windows is None:
        seg_len = None if shooting == "single" else max(int(round(require_positive("segment", segment) / logs[0].Ts)), 2)
        layouts = tuple(Layout(log.n, log.Ts, segment_starts(log.n, seg_len),
                               tuple(STATE_NAMES.index(n) for n in names)) for log, names in zip(logs, chosen))
    else:
        horizon, spacing, _ = windows
        layouts = tuple(_windows(log, tuple(STATE_NAMES.index(n) for n in names), horizon, spacing)
                        for log, names in zip(logs, chosen))
    structure = Structure(layouts, tuple(MODEL_PARAMETERS.index(n) for n in free), state_free,
                          _substeps(logs, free, start_params, substeps, params.v_coulomb), input, clamped,
                          params.v_coulomb,
                          bool(jit), continuity=windows is None and (bool(continuity) or shooting == "single"),
                          coulomb=bool(set(COULOMB_PARAMETERS) & set(free)) or params.Fcoul1 != 0 or params.Fcoul2 != 0,
                          node_data=windows is not None, shared_nodes=windows is not None and any(rebuilt))
    check_size(structure.n_w, sum(len(lay.starts) for lay in layouts),
               "shooting segments" if windows is None else "prediction windows")
    unknowns = structure.n_w - len(state_free) * (sum(len(lay.starts) for lay in layouts) - len(layouts)) \
        if structure.continuity else structure.n_w
    n_res = sum(log.n * len(names) for log, names in zip(logs, chosen))
    if n_res <= unknowns:
        raise EstimationError(f"{n_res} measured values cannot determine {unknowns} unknowns")
    return structure


def _state_free(logs: tuple[Log, ...], clamped: bool, windows: tuple[float, float, str] | None,
                rebuilt: tuple[bool, ...]) -> tuple[int, ...]:
    """The state entries a segment's (or window's) initial state frees: all (the IP02 cart's
    velocity held at 0 when clamped); prediction windows free none, or their velocities.

    Positions rebuilt from velocities (:func:`positions_from_velocities`) are known up to their
    initial values: a simulation frees those anyway; prediction windows share one unknown
    offset per log, the initial spring deflection (the position of the IP02 cart, or the load
    cart's rest position when clamped), added to every window's rebuilt start.
    """
    free_velocities = (3,) if clamped else (2, 3)
    if windows is None:
        return (0, 1, 3) if clamped else (0, 1, 2, 3)
    if any(rebuilt):
        if not all(rebuilt):
            raise EstimationError("prediction windows over velocity-only logs share an unknown deflection per log: "
                                  "fit them apart from logs with positions (velocity-only: "
                                  f"{', '.join(log.name for log, r in zip(logs, rebuilt) if r)})")
        if windows[2] == "free":
            raise EstimationError("velocity-only logs measure the windows' initial velocities: use "
                                  "velocities='estimated' (--window-velocities estimated: the logged ones)")
        return (0,)
    return free_velocities if windows[2] == "free" else ()


def _windows(log: Log, rows: tuple[int, ...], horizon: float, spacing: float) -> Layout:
    """The layout of `log`'s prediction windows (see :func:`window_layout`), measuring `rows`."""
    starts, stops, tiles = window_layout(log.n, *window_steps(log, horizon, spacing))
    return Layout(log.n, log.Ts, starts, rows, stops, tiles)


def _problem_data(logs: tuple[Log, ...], chosen: list[tuple[str, ...]], structure: Structure,
                  free: tuple[str, ...], params: Parameters, start_params: Parameters,
                  noise: dict[str, float] | None,
                  input_limit: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[np.ndarray],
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
        u = applied_input(log.vm, params, structure.input, input_limit)
        y = np.vstack([getattr(log, n) for n in names])
        sig = np.array([noise[n] if noise and n in noise else noise_level(getattr(log, n)) for n in names])
        for n, s in zip(names, sig):
            levels.setdefault(n, []).append(float(s))
        data += [u.reshape(1, -1), y, 1.0 / sig]
        X0 = measured_states(log)
        if structure.clamp:
            X0[:, 0] = np.median(log.x2[-max(int(REST_FRACTION * log.n), 1):]) if log.x2 is not None else 0.0
        nodes += [np.zeros(len(state_free))] if structure.shared_nodes else \
            [X0[k, state_free] / state_scale for k in lay.starts]
        if structure.node_data:
            data.append(X0[list(lay.starts)].T)
    w = np.concatenate(nodes)
    lower = np.full(w.size, -np.inf)
    lower[:len(free)] = [(MIN_MASS if n in ("Mc", "Mc2") else (_MIN_FRACTION if n in _POSITIVE else 0.0)
                          * DEFAULT_SCALE[n]) / s for n, s in zip(free, theta_scale)]
    upper = np.full(w.size, np.inf)
    return w, lower, upper, [parameter_vector(params), theta_scale, state_scale] + data, theta_scale, levels


def _result(sol: SolverResult, funcs: Compiled, fixed: list[np.ndarray], structure: Structure,
            free: tuple[str, ...], theta_scale: np.ndarray, logs: tuple[Log, ...], chosen: list[tuple[str, ...]],
            levels: dict[str, list[float]], params: Parameters, input: str, clamped: bool, shooting: str,
            t_start: float, *, input_limit: float | None, rebuilt: tuple[bool, ...], theta_start: np.ndarray,
            theta_lower: np.ndarray, theta_upper: np.ndarray,
            windows: tuple[float, float, str] | None = None) -> FitResult:
    """Estimates, white-noise and autocorrelation-robust covariances, fit quality, and the checks
    of :mod:`estimation.results.integrity` (`theta_start`, `theta_lower`, `theta_upper`: (p,) SI;
    `windows`: the prediction objective's horizon, spacing and velocities, None for a simulation)."""
    n_theta = len(free)
    dof = sol.r.size - (sol.w.size - sol.g.size)
    sigma2 = sum_squares(sol.r) / dof
    P = kkt_covariance(sol.H, sol.G)
    scale2 = np.outer(theta_scale, theta_scale)
    cov = sigma2 * P[:n_theta, :n_theta] * scale2
    theta = sol.w[:n_theta] * theta_scale
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    rows = [(np.concatenate([np.repeat(np.arange(k0, k1), len(lay.rows)) for k0, k1 in lay.spans]),
             np.concatenate([np.tile(np.arange(len(lay.rows)), k1 - k0) for k0, k1 in lay.spans]),
             np.concatenate([np.full((k1 - k0) * len(lay.rows), i) for i, (k0, k1) in enumerate(lay.spans)]))
            for lay in structure.layouts]
    robust = functools.partial(robust_covariance, Bound(funcs.residuals, fixed), sol.w, P[:, :n_theta].copy(),
                               sol.r, rows, theta_scale) if n_theta and np.all(np.isfinite(sol.r)) else None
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
    checked_se = se
    if robust is not None and converged and sigma2 > MODEL_ERROR_SIGMA2:
        # model error dominates the residuals: the white-noise errors understate, so the
        # identifiability check takes the larger, autocorrelation-robust ones (computed once here)
        robust_value = robust()
        robust = functools.partial(lambda value: value, robust_value)
        checked_se = np.maximum(se, np.sqrt(np.clip(np.diag(robust_value[0]), 0.0, None)))
    problems, notes = assess(free, theta, theta_start, theta_lower, theta_upper, theta_scale, checked_se,
                             P[:n_theta, :n_theta], fits, converged)
    if any(rebuilt) and any(p.code == "unidentifiable" for p in problems) and {"Mc", "Mc2"} & set(free):
        hold = "velocity-only logs: fix the masses from a fit of position runs of the same rig "
        notes += (Note(hold + "(params=that fit's rig, free without Mc, Mc2)",
                       hold + "(--params that fit's JSON, --free without Mc, Mc2)"),)
    if structure.node_data and not {2, 3} <= set(structure.state_free):
        biased = ("the prediction windows start at estimated velocities, whose noise biases the estimates "
                  "(errors in variables): the intervals can be too narrow; fit the window velocities ")
        notes += (Note(biased + "(velocities='free') where calibrated intervals matter",
                       biased + "(--window-velocities free) where calibrated intervals matter"),)
    status = overall_status(sol.status if converged else ("non_finite" if sol.status == "converged" else sol.status),
                            problems)
    result = FitResult(
        free=free, estimates={n: float(v) for n, v in zip(free, theta)},
        stderr={n: float(v) for n, v in zip(free, se)},
        ci95={n: (float(v - Z95 * s), float(v + Z95 * s)) for n, v, s in zip(free, theta, se)},
        correlation=corr, fit_percent=fits, rms=rms,
        noise={n: float(np.mean(v)) for n, v in levels.items()}, sigma2=sigma2 if math.isfinite(sigma2) else float("inf"),
        iterations=sol.iterations, status=status, converged=converged,
        seconds=time.perf_counter() - t_start, shooting=shooting,
        segments=sum(len(lay.starts) for lay in structure.layouts),
        initial_states=tuple(X[0].copy() for X in trajectories), simulated=trajectories, params=params,
        input=input, clamped=clamped, logs=tuple(logs), solver_status=sol.status, problems=problems, notes=notes,
        cost=float(sol.cost), start={n: float(v) for n, v in zip(free, theta_start)},
        bounds={n: (float(lo), float(hi)) for n, lo, hi in zip(free, theta_lower, theta_upper)},
        bound_hits=tuple(bound_hits(free, theta, theta_lower, theta_upper, theta_scale)),
        white_covariance=cov, robust_estimator=robust, substeps=structure.substeps,
        input_limit=input_limit if input == "force" else None,
        objective="simulation" if windows is None else "prediction",
        horizon=None if windows is None else float(windows[0]), spacing=None if windows is None else float(windows[1]))
    if not result.usable and free:
        warnings.warn(f"the fit is not usable (status {status!r}): {result.why_unusable()}", FitWarning, stacklevel=3)
    return result
