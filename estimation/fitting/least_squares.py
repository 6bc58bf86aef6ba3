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
import itertools
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

from estimation.errors import EstimationError, FitWarning, NoOscillationError
from estimation.fitting.assembly import DEFAULT_SCALE, build_structure, command_peak, problem_data
from estimation.fitting.linear_rollout import linear_compiled, linear_eligible
from estimation.fitting.options import (
    EXCESSES,
    MAX_STARTS,
    PREDICTION_HORIZON,
    STICK_SOFTNESS,
    STOP_HANDLING,
    WEIGHTINGS,
    WINDOW_SPACING,
)
from estimation.fitting.outcome import Outcome, build_result, residual_rows
from estimation.fitting.prediction import check_mask
from estimation.fitting.prior import DEFAULT_PRIOR_SD, PriorRows, prior_rig, prior_rows
from estimation.fitting.problem import Bound, Compiled, Structure, compiled, exact_influence
from estimation.fitting.recipe import RECIPE_FIELDS, Recipe
from estimation.fitting.settings import (
    apply_bounds,
    check_free,
    check_motion,
    check_noise,
    check_objective,
    check_position_scale,
    check_settings,
    check_softness,
    check_solver,
    fitted_outputs,
)
from estimation.fitting.solver import Plateau, SolverResult, gauss_newton, kkt_covariance, sum_squares
from estimation.fitting.starts import bounded_start, closed_form_start, is_decoupled, load_cart_rates
from estimation.oscillation.peaks import free_oscillation
from estimation.preprocessing.states import positions_from_velocities
from estimation.preprocessing.stops import Stop, detect_stops, pushed_holds, stop_mask
from estimation.results.fit_result import FitResult, to_parameters
from estimation.results.uncertainty import robust_covariance
from lfjc_opt.checks import require_positive
from lfjc_opt.io.log import Log
from lfjc_opt.model.eom import MODEL_PARAMETERS, STATE_NAMES, parameter_vector
from lfjc_opt.rig.parameters import RESIDUAL_FIELDS, Parameters
from lfjc_opt.rig.sampling import with_values
from lfjc_opt.threads import one_thread

__all__ = ["fit"]

#: Most iterations of a sharper stage, which ends when the cost and estimates settle
#: (:class:`estimation.fitting.solver.Plateau`: over 3 iterations, 1e-5 of the cost and half a
#: robust standard error of the stage before).
SHARP_ITERATIONS = 12
PLATEAU_ITERATIONS, PLATEAU_COST, PLATEAU_STDERR = 3, 1e-5, 0.5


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


@one_thread()  # its sums (numpy's products, the solves) then give the same bits in any shell
def fit(logs: Log | Sequence[Log], params: Parameters | None = None, free: Sequence[str] = ("Ks", "Beq1", "Beq2"),
        recipe: Recipe | None = None, *, start: Parameters | FitResult | None = None, mask: Any = None,
        callback: Callable[[int, float, float], None] | None = None, **options: Any) -> FitResult:
    """Fit the two-mass model to one or more logs by least squares, made as `recipe` says.

    Parameters
    ----------
    logs, params, free, start, mask, callback
        As below (the data, the rig, the parameters to estimate and their start, the
        samples left out, a progress callback).
    recipe
        How (:class:`estimation.fitting.recipe.Recipe`: objective, friction law, solver, ...);
        the defaults when None.
    options
        Fields of the recipe to change for this fit (``objective="prediction"``, ...): each
        overrides the recipe's. Every field is described below, under ``_fit_with``'s
        parameters of the same name.

    Returns
    -------
    FitResult
        Marked not `converged` (with a :class:`FitWarning`) when unusable; its ``settings`` hold the recipe.

    Raises
    ------
    EstimationError
        An option that is not a field of the recipe (the message lists them); unknown or
        unidentifiable names in `free`, unknown settings, a driven log whose input is zero
        everywhere, outputs a log lacks, or fewer samples than unknowns.

    Examples
    --------
    >>> from lfjc_opt import Parameters, synthesize
    >>> from estimation import fit
    >>> log = synthesize("prbs", duration=3.0, amplitude=1.0, seed=1)  # the handout's rig: Ks = 160 N/m
    >>> result = fit(log, Parameters(Ks=140.0), free=("Ks", "Beq2"))
    >>> result.status, round(result.estimates["Ks"], 1), round(result.estimates["Beq2"], 2)
    ('converged', 160.0, 1.1)
    """
    recipe = (recipe or Recipe()).replace(**options)
    return _fit_with(logs, params, free, start=start, mask=mask, callback=callback,
                    **{name: getattr(recipe, name) for name in RECIPE_FIELDS})


def _fit_with(logs: Log | Sequence[Log], params: Parameters | None = None,
             free: Sequence[str] = ("Ks", "Beq1", "Beq2"), *, experiment: str = "driven",
        clamped: bool | None = None, outputs: Sequence[str] | None = None,
        noise: dict[str, float] | None = None, objective: str = "simulation", shooting: str = "single",
        segment: float = 0.1, continuity: bool = True, horizon: float = PREDICTION_HORIZON,
        spacing: float = WINDOW_SPACING, velocities: str = "estimated", start: Parameters | FitResult | None = None,
        input: str = "voltage", input_limit: float | None = None, substeps: int | None = None,
        v_coulomb: float | None = None, v_stribeck: float | None = None, friction_law: str | None = None,
        also_free: Sequence[str] = (), stick_softness: Sequence[float] | float | None = None, mask: Any = None, stops: str = "keep",
        bounds: dict[str, tuple[float, float]] | None = None, weighting: str = "noise",
        prior: str | None = None, prior_sd: float | dict[str, float] = DEFAULT_PRIOR_SD, starts: int = 1,
        max_iter: int = 100, tol: float = 1e-8,
        gap_tol: float = 1e-8, jit: bool = True,
        callback: Callable[[int, float, float], None] | None = None) -> FitResult:
    """:func:`fit` with every field of its recipe as a keyword.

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
        N·s/m; Fcoul1, Fcoul2 and the breakaway excesses dFstatic1, dFstatic2 in N; the Stribeck
        velocities v_stribeck1, v_stribeck2 in m/s; the spring zero x2_offset in m; the input
        offset u_offset in V; the actuator's saturation u_sat in V, within 5-100 % of the largest
        command: at 100 % the data show none up to that command); the residual force's weights
        Fres1_1 ... in N (see `prior`). In a force-input model the forces are in the input's units.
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
        (a clamped free oscillation) when None. Or a usable earlier fit of the same logs with
        the same recipe (a :class:`FitResult`): its solution (estimates, velocity-only logs'
        own spring zeros) starts this one, scaled as from `params`; when that fit is this one
        without a free ``u_sat``, it is the saturation scan's fit without a saturation, which
        is then not made again; when it is this one without the breakaway excesses
        ``dFstatic1``, ``dFstatic2`` free (or this one), this fit resumes from the softness
        schedule's second stage.
    input
        ``"voltage"`` (vm in V through the motor model, saturated at ±v_max) or ``"force"``.
    input_limit
        The logged command saturates at ±`input_limit` (its units) before it acts: an amplifier
        that clips below the largest command. With ``input="voltage"`` it replaces
        ``params.v_max`` (the fitted rig keeps it); with ``input="force"`` the result keeps it
        (``FitResult.input_limit``) for its predictions. None: the rig's v_max (voltage), no
        limit (force).
    substeps
        Steps of the one-sample map per sample; for RK4 1 when no Coulomb term is active
        (enough at 1 kHz: the error is below 1e-9 m), otherwise steps of at most 0.1 ms per
        mm/s of `v_coulomb` for the stiff smooth sign (2 at 1 kHz with 5 mm/s); for the
        stick-slip step 1 at 1 kHz (it takes friction implicitly).
    v_coulomb
        Velocity scale of the smooth Coulomb sign (m/s), in place of ``params.v_coulomb``; the
        fitted rig keeps it.
    v_stribeck
        Both carts' Stribeck velocity (m/s: the speed over which the breakaway excess
        ``dFstatic`` decays), in place of ``params.v_stribeck1`` and ``v_stribeck2``; the fitted
        rig keeps it. A fit that frees the excesses at a fixed decay speed (the ``"stribeck"``
        candidate) sets it here.
    friction_law
        The rig's friction law (:data:`lfjc_opt.rig.parameters.FRICTION_LAWS`) in place of
        ``params.friction_law``; the fitted rig keeps it.
    also_free
        Names freed besides `free` (a cross-validation candidate's way to add, e.g., the spring
        zero ``x2_offset`` or the breakaway excesses to the parameters a user frees).
    stick_softness
        The stick-slip law only: the softness δ of its step through the fit, a continuation
        from smooth to sharp (default :data:`STICK_SOFTNESS`); each stage starts from the last,
        the first to `max_iter` iterations and the convergence test, the later ones to
        :data:`SHARP_ITERATIONS` and a plateau of the cost and estimates. The result (its
        trajectories and fit %) is the exact step's (δ = 0); its covariance is the last stage's.
    mask
        Per log a boolean array (n,) of samples to leave out (or one array for one log, None
        for none): every prediction window (or unjoined segment) that touches one is left out.
    stops
        ``"keep"`` fits every sample; ``"detect"`` finds the stops first
        (:mod:`estimation.preprocessing.stops`): a fit that leaves out the holds under a command
        of half the largest or more, the stops its rig shows (holds pushed at 3 times the
        breakaway force or more), and the fit without them (with the mask), which the result's
        `stops` and notes name.
    bounds
        ``{name: (lower, upper)}`` for free parameters (SI units; ±inf for none); by default
        Mc and Mc2 above MIN_MASS (1 g), Ks above 0.1 % of a typical size, the friction terms
        above 0, the spring zero within ±10 mm, the input offset within ±1 V and the Stribeck
        velocities within 0.1-200 mm/s.
    weighting
        How each log's outputs weigh: ``"noise"`` (their residuals divided by the output's noise
        level: the maximum-likelihood weighting under white noise) or, for the prediction
        objective, ``"motion"`` (divided by the RMS of that log's measured window displacements:
        every run and cart weighs as its prediction fit % does, a run of small motion as much as
        one of large motion).
    prior, prior_sd
        A nominal model as a Gaussian prior on the free parameters (a MAP estimate): a preset's
        name (``"lab"``, ``"handout"``) or a model file, None for none; and its standard
        deviation relative to each prior value (one for all, or ``{name: fraction}`` with the
        others at 0.3). Its rows (:mod:`estimation.fitting.prior`) are added after a first fit
        without them (which gives the data's residual scale), and the covariance includes them;
        the result's `prior` holds each ``(mean, sd)``. A free residual-force weight
        (``Fres1_1`` ..., ``lfjc_opt.rig.parameters.RESIDUAL_FIELDS``) has such a prior with or
        without `prior`: at the prior's value (0 without one), its sd the cart's typical Coulomb
        level (``estimation.fitting.prior.RESIDUAL_PRIOR_SD`` of it, or the fraction
        `prior_sd` gives its name); the first fit holds the weights at their start.
    starts
        Up to this many starts: the first from `start` (or `params`), then `params` (when
        `start` is another rig), then the closed form of the load cart's spring and damping
        (from the sine runs among the logs, else from their motion:
        :mod:`estimation.fitting.starts`), then by turns the first's values with every positive
        parameter scaled by a factor drawn log-uniformly in [1/3, 3] and points drawn within the
        bounds (seeded by the start's number: the same starts every time), tried while no start
        has given a usable, coupled fit (a decoupled minimum, Ks at its lower bound or a
        vanishing load mass, does not stop the starts and is kept only when no coupled fit is
        usable). The usable coupled fit of least cost is kept (else the usable one, else the
        least cost), with a note of the starts tried, their kinds and costs, and how many
        reached the kept cost. A free ``u_sat`` is not drawn: every start without one (inf)
        has it placed by the saturation scan (``SATURATION_GRID``) before its fit.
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
    options = {k: v for k, v in locals().items() if k not in ("logs", "t_start", "callback")}
    logs = (logs,) if isinstance(logs, Log) else tuple(logs)
    params = Parameters.handout() if params is None else params
    earlier = start if isinstance(start, FitResult) else None
    if earlier is not None:  # scaled as from params; its solution placed below
        start = None
        if not earlier.usable:
            raise EstimationError(f"start: an earlier fit starts this one only when usable, it is not "
                                  f"({earlier.why_unusable()})")
    if not isinstance(params, Parameters):
        raise EstimationError(f"params must be a Parameters (the rig to start from), got {type(params).__name__} "
                              f"{params!r:.60}; for a preset or a model file use lfjc_opt.load_model(name).params "
                              "and its input kind")
    check_settings(logs, experiment, shooting, input)
    check_objective(objective, shooting, velocities)
    check_solver(max_iter, tol, gap_tol)
    if weighting not in WEIGHTINGS or (weighting == "motion" and objective != "prediction"):
        raise EstimationError(f"weighting {weighting!r}: valid {', '.join(WEIGHTINGS)} ('motion' with the prediction "
                              "objective only)")
    if stops not in STOP_HANDLING:
        raise EstimationError(f"unknown stops {stops!r}; valid: {', '.join(STOP_HANDLING)}")
    changes: dict[str, Any] = {}
    if v_coulomb is not None:
        changes["v_coulomb"] = require_positive("v_coulomb", v_coulomb, EstimationError)
    if v_stribeck is not None:
        changes["v_stribeck1"] = changes["v_stribeck2"] = require_positive("v_stribeck", v_stribeck, EstimationError)
    if friction_law is not None:
        changes["friction_law"] = friction_law
    if input_limit is not None:
        input_limit = require_positive("input_limit", input_limit, EstimationError)
        if input == "voltage":
            changes["v_max"] = input_limit
    try:
        params = dataclasses.replace(params, **changes)
        start = None if start is None else dataclasses.replace(start, **changes)
    except ValueError as exc:
        raise EstimationError(f"the rig with {changes}: {exc}") from exc
    softness = check_softness(stick_softness, params.friction_law, STICK_SOFTNESS)
    masks = _masks(mask, logs)
    if isinstance(starts, bool) or not isinstance(starts, (int, np.integer)) or not 1 <= starts <= MAX_STARTS:
        raise EstimationError(f"starts must be an integer within [1, {MAX_STARTS}], got {starts!r}")
    if starts > 1:
        return _multi_start(logs, options, callback)
    if stops == "detect":
        return _without_stops(logs, masks, options, callback)
    clamped = experiment == "free-oscillation" if clamped is None else bool(clamped)
    stated_prior = prior is not None
    free = check_free((free,) if isinstance(free, str) else tuple(free), clamped, stated_prior)
    free = check_free(free + tuple(n for n in check_free(also_free, clamped, stated_prior) if n not in free),
                      clamped, stated_prior)
    # velocity-only logs: the positions rebuilt from the velocities are fitted (see _state_free);
    # the raw backward differences are dropped unless asked for (the windows then start at
    # velocities smoothed from the positions, as for any position log)
    rebuilt = tuple(log.xc is None and log.x2 is None for log in logs)
    check_motion(logs, rebuilt, params)
    keep = outputs is not None and bool({"dxc", "dx2"} & set((outputs,) if isinstance(outputs, str) else outputs))
    logs = tuple((positions_from_velocities(log) if keep else dataclasses.replace(
        positions_from_velocities(log), dxc=None, dx2=None)) if r else log for log, r in zip(logs, rebuilt))
    check_position_scale(logs, params)
    chosen = [fitted_outputs(log, outputs, clamped) for log in logs]
    noise = check_noise(noise, sorted({n for names in chosen for n in names}, key=STATE_NAMES.index))
    start_params = _start(params, start, free, clamped, logs[0])
    # no start given: looked for (_scanned)
    scan = "u_sat" in free and not np.isfinite(start_params.u_sat) and (earlier is None or "u_sat" not in earlier.free)
    if "u_sat" in free:  # a free saturation starts within the commands, where the data can place it
        peak = command_peak(logs, params, input, input_limit)
        start_params = dataclasses.replace(start_params, u_sat=min(start_params.u_sat, peak))
    windows = (horizon, spacing, velocities) if objective == "prediction" else None
    structure = build_structure(logs, chosen, free, clamped, start_params, shooting, segment, continuity, input,
                                substeps, jit, windows, rebuilt, weighted=any(m is not None and m.any() for m in masks))
    w, lower, upper, fixed, theta_scale, levels, weights = problem_data(logs, chosen, structure, free, params,
                                                                        start_params, noise, input_limit, masks,
                                                                        weighting)
    apply_bounds(bounds, free, theta_scale, w, lower, upper)
    solver = dict(max_iter=max_iter, tol=tol, gap_tol=gap_tol, callback=callback)
    settings = {k: options[k] for k in ("objective", "shooting", "segment", "continuity", "horizon", "spacing",
                                        "velocities", "experiment", "stops", "weighting", "prior")}
    settings.update(free=list(free), friction_law=params.friction_law, v_coulomb=params.v_coulomb,
                    input=input, input_limit=input_limit, stick_softness=list(softness), substeps=structure.substeps)
    if prior is not None:
        settings["prior_sd"] = dict(prior_sd) if isinstance(prior_sd, dict) else prior_sd
    unsaturated = resumed = False
    if earlier is not None:
        w = _placed(earlier, w, free, theta_scale)
        unsaturated = scan and _same_recipe(earlier.settings, settings, ("u_sat",))
        resumed = not scan and _same_recipe(earlier.settings, settings, EXCESSES)
    if scan:
        w = _scanned(structure, shooting, softness, fixed, w, lower, upper, theta_scale, solver, free.index("u_sat"),
                     unsaturated)
    # a residual force's weights are held at their start until the prior's rows can be scaled
    residual = [i for i, n in enumerate(free) if n in RESIDUAL_FIELDS]
    held_lower, held_upper = lower.copy(), upper.copy()
    held_lower[residual] = held_upper[residual] = w[residual]
    # from a fit through the whole schedule (the scan's first fit; an earlier fit without the
    # breakaway excesses, which start at 0): from the schedule's second stage on
    sol, funcs, fixed = _solve(structure, shooting, softness[1:] if (scan or resumed) and len(softness) > 2 else softness,
                               fixed, w, held_lower, held_upper, theta_scale, solver)
    stated: dict[str, tuple[float, float]] = {}
    prior_meat = np.zeros(len(free))
    if prior is not None or residual:  # again from there, with the prior's rows scaled by the data's residuals
        scale = float(np.sqrt(sum_squares(sol.r) / max(sol.r.size - sol.w.size, 1)))
        rows, stated = prior_rows(None if prior is None else prior_rig(prior), free, theta_scale, scale, prior_sd,
                                  DEFAULT_SCALE)
        sol, funcs, fixed = _solve(structure, shooting, softness, fixed, sol.w, lower, upper, theta_scale, solver, rows)
        prior_meat[rows.index] = (scale * rows.weight) ** 2  # the prior rows' score variance (s² each)
    return build_result(Outcome(
        sol=sol, funcs=funcs, fixed=fixed, exact=_at_softness(fixed, 0.0), structure=structure, weights=weights, masks=masks,
        free=free, theta_scale=theta_scale, theta_start=parameter_vector(start_params)[list(structure.free)],
        theta_lower=lower[:len(free)] * theta_scale, theta_upper=upper[:len(free)] * theta_scale, logs=logs,
        chosen=chosen, levels=levels, params=params, input=input, clamped=clamped, shooting=shooting,
        input_limit=input_limit, rebuilt=rebuilt, settings=settings, t_start=t_start, prior=stated,
        prior_meat=prior_meat))


_SOFTNESS = MODEL_PARAMETERS.index("stick_softness")


def _at_softness(fixed: list[np.ndarray], delta: float) -> list[np.ndarray]:
    """The graph's fixed inputs `fixed` with the stick softness of its parameter vector at `delta`."""
    p_base = np.array(fixed[0], dtype=float)
    p_base[_SOFTNESS] = delta
    return [p_base] + list(fixed[1:])


def _placed(earlier: FitResult, w: np.ndarray, free: tuple[str, ...], theta_scale: np.ndarray) -> np.ndarray:
    """The start `w` with the earlier fit's solution in it: its estimates of the `free`
    parameters it has (scaled by `theta_scale`), and its entries after the parameters (states,
    the logs' own spring zeros) where it has as many as `w`."""
    w = w.copy()
    for k, name in enumerate(free):
        if name in earlier.estimates:
            w[k] = earlier.estimates[name] / theta_scale[k]
    rest = earlier.solution[len(earlier.free):]
    if rest.size == w.size - len(free):
        w[len(free):] = rest
    return w


def _same_recipe(a: dict[str, Any], b: dict[str, Any], besides: tuple[str, ...]) -> bool:
    """Whether the settings `a` and `b` of two fits are the same recipe but for the free
    parameters `besides` (and the starts a multi-start fit records)."""
    def key(settings: dict[str, Any]) -> dict[str, Any]:
        return {k: ([n for n in v if n not in besides] if k == "free" else v) for k, v in settings.items()
                if k != "starts"}
    return key(a) == key(b)


def _solve(structure: Structure, shooting: str, softness: tuple[float, ...], fixed: list[np.ndarray], w: np.ndarray,
           lower: np.ndarray, upper: np.ndarray, theta_scale: np.ndarray, solver: dict[str, Any],
           prior: PriorRows | None = None) -> tuple[SolverResult, Compiled, list[np.ndarray]]:
    """Gauss-Newton through the stages: joined multiple shooting first unjoined; the stick-slip
    law through its softness schedule (the first stage until it converges or its cost settles,
    the later ones to a plateau of the cost and the estimates). The last stage's solution,
    Functions and fixed inputs, with the iterations of all stages; a stage that does not
    converge ends the fit there. With `prior` its rows join every stage's residuals; the
    solution's residuals are the data's alone, its Gauss-Newton matrix holds both."""
    stages = [(dataclasses.replace(structure, continuity=False), softness[0], None)] \
        if shooting == "multiple" and structure.continuity else []
    # a first stage that sharper ones follow is their start: it ends when its cost settles too
    stages += [(structure, delta, "settle" if len(softness) > 1 else None) for delta in softness[:1]]
    stages += [(structure, delta, "plateau") for delta in softness[1:]]
    iterations, n_theta, step = 0, structure.n_theta, np.full(w.size, np.inf)
    for k, (stage, delta, rule) in enumerate(stages):
        stage_fixed = _at_softness(fixed, delta)
        linear = linear_eligible(stage) and not stage.terms.saturation
        funcs = linear_compiled(stage) if linear else compiled(stage)
        options = dict(solver)
        if rule == "plateau":
            options.update(max_iter=min(solver["max_iter"], SHARP_ITERATIONS),
                           plateau=Plateau(step, PLATEAU_ITERATIONS, PLATEAU_COST))
        elif rule == "settle":
            options.update(plateau=Plateau(np.full(w.size, np.inf), PLATEAU_ITERATIONS, PLATEAU_COST))
        jacobians, residuals = Bound(funcs.jacobians, stage_fixed), Bound(funcs.residuals, stage_fixed)
        if prior is not None:
            jacobians, residuals = prior.jacobians(jacobians), prior.residuals(residuals)
        sol = gauss_newton(jacobians, residuals, w, lower, upper, **options)
        if prior is not None:
            sol = dataclasses.replace(sol, r=sol.r[:sol.r.size - prior.index.size])
        iterations += sol.iterations
        w = sol.w
        last = k + 1 == len(stages)
        if sol.status != "converged" and not last and stage.continuity == structure.continuity:
            break
        if not last and stages[k + 1][2] == "plateau" and n_theta:  # half a robust standard error of these estimates
            P = kkt_covariance(sol.H, sol.G)
            cov, _ = robust_covariance(Bound(funcs.residuals, stage_fixed), sol.w, P[:, :n_theta].copy(), sol.r,
                                       residual_rows(stage), np.ones(n_theta), exact_influence(funcs, stage_fixed, sol.w))
            step[:n_theta] = PLATEAU_STDERR * np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return dataclasses.replace(sol, iterations=iterations), funcs, stage_fixed


#: The saturations a free ``u_sat`` is first tried at, as fractions of the largest command
#: (largest first: of equal costs the least saturation wins).
SATURATION_GRID = tuple(np.linspace(1.0, 0.1, 19))


def _scanned(structure: Structure, shooting: str, softness: tuple[float, ...], fixed: list[np.ndarray],
             w: np.ndarray, lower: np.ndarray, upper: np.ndarray, theta_scale: np.ndarray, solver: dict[str, Any],
             i: int, unsaturated: bool = False) -> np.ndarray:
    """The start of a fit with the saturation (entry `i` of `w`) free and no start for it: the
    fit without a saturation (``u_sat`` held at the largest command, its upper bound), then the
    cost along :data:`SATURATION_GRID` with the other estimates held, from its least. A fit
    started inside the commands can end in a basin worse than no saturation at all (measured
    on the shared real runs: cost 6.79e10 against 3.68e10 without it); this one starts no worse.
    That first fit went through the whole softness schedule: the joint fit from its result
    starts at the schedule's second stage (on the shared real runs the same held-out scores
    within 0.1 point in two thirds of the time). With `unsaturated`, `w` is that first fit
    already (an earlier fit without ``u_sat``: the same optimum, the clip at the largest command
    rounding only that command's samples by under 7 mV), which is not made again."""
    held = lower.copy()
    held[i] = upper[i]
    start = w.copy()
    start[i] = upper[i]
    if unsaturated:
        fitted, residuals = start, Bound(compiled(structure).residuals, _at_softness(fixed, softness[-1]))
    else:
        sol, funcs, stage_fixed = _solve(structure, shooting, softness, fixed, start, held, upper, theta_scale, solver)
        fitted, residuals = sol.w, Bound(funcs.residuals, stage_fixed)
    best, best_cost = fitted, np.inf
    for fraction in SATURATION_GRID:
        trial = fitted.copy()
        trial[i] = max(fraction * upper[i], lower[i])
        r, _ = residuals(trial)
        cost = sum_squares(r)
        if cost < best_cost:
            best, best_cost = trial, cost
    return best


def _masks(mask: Any, logs: tuple[Log, ...]) -> list[np.ndarray | None]:
    """The per-log masks of `mask` (None, one array for one log, or one per log), checked."""
    if mask is None:
        return [None] * len(logs)
    masks = [mask] if len(logs) == 1 and not isinstance(mask, (list, tuple)) else list(mask)
    if len(masks) != len(logs):
        raise EstimationError(f"mask: one per log ({len(logs)}) or None, got {len(masks)}")
    return [check_mask(m, log) for m, log in zip(masks, logs)]


#: Starts whose costs agree within this fraction reached the same minimum.
_SAME_COST = 1e-6
#: Parameters a further start scales (the others, offsets and Stribeck velocities, start as given).
_SCALED = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2", "dFstatic1", "dFstatic2")


def _multi_start(logs: tuple[Log, ...], options: dict[str, Any],
                 callback: Callable[[int, float, float], None] | None) -> FitResult:
    """``starts > 1``: the fit from its own start, then from further starts while none is usable
    and coupled; the usable coupled result of least cost (else the usable one, else the least
    cost), noted with the starts' kinds and costs and how many reached the kept cost."""
    base = dict(options, starts=1)
    given = None if isinstance(base["start"], FitResult) else base["start"]  # an earlier fit: scaled as from params
    first = given or base["params"] or Parameters.handout()
    nominal = base["params"] or Parameters.handout()
    with warnings.catch_warnings():  # an unusable start is said in the note, the kept fit's below
        warnings.simplefilter("ignore", FitWarning)
        results, kinds = _starts(logs, base, first, nominal, options["starts"], callback)
    coupled = [r.usable and not is_decoupled(r.estimates, r.bounds, nominal) for r in results]
    pool = [r for r, c in zip(results, coupled) if c] or [r for r in results if r.usable] or results
    best = min(pool, key=lambda r: r.cost)
    same = sum(abs(r.cost - best.cost) <= _SAME_COST * abs(best.cost) for r in results)
    costs = ", ".join(f"{kind} {r.cost:.6g} ({r.status}{'' if c or not r.usable else ', decoupled'})"
                      for kind, r, c in zip(kinds, results, coupled))
    note = (f"{len(results)} start(s) tried (up to {options['starts']}, until one gave a usable coupled fit); "
            f"{same} reached the kept cost; their costs: {costs}")
    if not best.usable:
        warnings.warn(f"the fit is not usable from any of {len(results)} starts (status {best.status!r}): "
                      f"{best.why_unusable()}", FitWarning, stacklevel=3)
    return dataclasses.replace(best, notes=best.notes + (note,), settings=dict(best.settings, starts=options["starts"]))


def _starts(logs: tuple[Log, ...], base: dict[str, Any], first: Parameters, nominal: Parameters, count: int,
            callback: Callable[[int, float, float], None] | None) -> tuple[list[FitResult], list[str]]:
    """The fits of :func:`_multi_start` (up to `count`) and what each start was, start by start
    until one is usable and coupled (:func:`estimation.fitting.starts.is_decoupled`): the given
    start, the `nominal` rig (when the start was another), the closed form of the load cart's
    rates (:func:`estimation.fitting.starts.load_cart_rates`: sine runs, else the logged
    motion), then by turns the first start scaled (each parameter by a factor drawn
    log-uniformly in [1/3, 3]) and points drawn within the bounds; seeded by the start's number."""
    free = tuple(base["free"]) + tuple(n for n in base["also_free"] if n not in base["free"])
    results, kinds = [_fit_with(logs, **base, callback=callback)], ["given"]
    further = _further_starts(logs, results[0], first, nominal, free)
    for k in range(1, count):
        if any(r.usable and not is_decoupled(r.estimates, r.bounds, nominal) for r in results):
            break
        kind, start = next(further)
        results.append(_fit_with(logs, **{**base, "start": start}, callback=callback))
        kinds.append(kind)
    return results, kinds


def _further_starts(logs: tuple[Log, ...], result: FitResult, first: Parameters, nominal: Parameters,
                    free: tuple[str, ...]) -> Iterator[tuple[str, Parameters]]:
    """The starts after the first (see :func:`_starts`), each with its kind, computed as asked for."""
    if nominal != first:
        yield "nominal", nominal
    if {"Ks", "Beq2", "Fcoul2"} & set(free):
        rates = load_cart_rates(logs)
        if rates is not None:
            try:
                yield f"closed form ({rates.source}, {rates.resonance:.3g} Hz)", closed_form_start(first, nominal,
                                                                                                     free, rates)
            except ValueError:  # rates that make no physical rig: no closed-form start
                pass
    for k in itertools.count(1):
        rng = np.random.default_rng(k)
        if k % 2:
            yield "scaled", with_values(first, {n: getattr(first, n) * float(np.exp(rng.uniform(-np.log(3.0), np.log(3.0))))
                                                for n in _SCALED if n in free and getattr(first, n) > 0})
        else:
            yield "within bounds", bounded_start(first, free, result.bounds, DEFAULT_SCALE, rng)


def _without_stops(logs: tuple[Log, ...], masks: list[np.ndarray | None], options: dict[str, Any],
                   callback: Callable[[int, float, float], None] | None) -> FitResult:
    """The two-pass fit of ``stops="detect"``: without the holds under strong commands (what a
    stop may hold), find the stops with that rig, then fit without them. Returns the first fit
    when it is not usable (its rig could not be trusted to find stops), noted so."""
    base = dict(options, stops="keep")
    limit = options["input_limit"] if options["input"] == "force" else None
    held = [pushed_holds(log, limit) | (m if m is not None else False) for log, m in zip(logs, masks)]
    first = _fit_with(logs, **{**base, "mask": held}, callback=callback)
    if not first.usable:
        return dataclasses.replace(first, notes=first.notes + (
            "stops not looked for: the fit without the held samples (whose rig finds them) is not usable",))
    rig, limit = first.to_parameters(), first.input_limit
    found: list[Stop] = []
    second = []
    for log, m in zip(logs, masks):
        stops = detect_stops(log, rig, first.input, limit) if log.xc is not None and log.x2 is not None else ()
        found += stops
        second.append(stop_mask(log, stops) | (m if m is not None else False))
    result = _fit_with(logs, **{**base, "mask": second}, callback=callback)
    settings = dict(result.settings, stops="detect")
    return dataclasses.replace(result, stops=tuple(found), settings=settings,
                               notes=result.notes + tuple(f"stop left out: {s.describe()}" for s in found))
