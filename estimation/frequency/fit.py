"""Parameters fitted to measured frequency-response points, alone or jointly with a time-domain fit.

Solves, over the free parameters theta (a subset of ``Mc, Mc2, Ks, Beq1, Beq2``),

    min  ½ Σ_points [ ((ln|G_θ(jω)| - ln|H|) |H| / σ_g)² + (arg(G_θ(jω) / H) / σ_φ)² ]
         + ½ |L⁻¹ (θ - θ_t)|²        (joint fit only; Σ_t = L Lᵀ),

where ``G_θ`` is :func:`lfjc_opt.analysis.frequency.response_function`, the frequency response of the
same CasADi EOM the time-domain fit simulates, and ``H ± (σ_g, σ_φ)`` are the measured points.
The joint fit adds the time-domain fit's information about θ in its Gauss-Newton (quadratic)
form: its estimates θ_t with covariance Σ_t (the robust one where the fit has it: coloured
residuals would otherwise overstate what the time data know), the initial states profiled out. That is the joint
least-squares problem of both data sets to first order about θ_t, at the cost of a fit of a
few dozen residuals. The residuals and their exact Jacobian come from one CasADi graph, solved by
:func:`estimation.fitting.solver.gauss_newton`.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from estimation.errors import FitWarning, FrequencyError, UnusableFitError
from estimation.fitting.problem import Bound
from estimation.fitting.settings import check_names
from estimation.fitting.solver import gauss_newton
from estimation.frequency.compare import STD_FLOOR
from estimation.frequency.options import FREQUENCY_FREE
from estimation.frequency.sine import MeasuredResponse
from estimation.results.fit_result import FitResult, to_parameters
from estimation.results.integrity import Problem, assess, overall_status
from estimation.results.record import Z95
from lfjc_opt.analysis.frequency import FREQUENCY_OUTPUTS, response_function
from lfjc_opt.lazy import lazy_import
from lfjc_opt.model.eom import MODEL_PARAMETERS, check_input_kind, parameter_units, parameter_vector
from lfjc_opt.rig.parameters import Parameters

ca = lazy_import("casadi")

__all__ = ["FrequencyFit", "frequency_fit", "joint_fit"]


#: Free parameters are kept above this fraction of their start value.
MIN_FRACTION = 1e-6
#: A solved fit whose reduced chi-square exceeds this misses the points by more than about three
#: standard errors RMS: its status is "poor_fit", not "converged".
POOR_FIT_CHI2 = 10.0


@dataclass(frozen=True)
class FrequencyFit:
    """A fit of the linear model to frequency-response points.

    Attributes
    ----------
    free : names of the fitted parameters, in order.
    estimates, stderr : value and standard error of each (SI units, volt units for a force input:
        ``lfjc_opt.model.eom.parameter_units``).
    ci95 : ``estimate ± 1.96 stderr``.
    correlation : (p, p) correlation of the estimates.
    sigma2 : reduced chi-square of the weighted residuals (≈ 1 when the model explains the points
        within their uncertainty; the covariance is scaled by it).
    n_residuals : residuals fitted (two per point, plus one per prior parameter in a joint fit).
    iterations : solver iterations.
    status, problems, notes : the status and failed checks of
        ``estimation.results.integrity.assess``, as for a time-domain fit (not moved, on a
        bound, non-physical, unidentifiable; ``"poor_fit"`` when `sigma2` exceeds
        ``POOR_FIT_CHI2``: the model does not explain the points).
    converged : whether the status is ``"converged"`` (the fit is usable).
    params : the rig the fit started from.
    input : its input kind.
    joint : whether a time-domain fit's information was included.
    """

    free: tuple[str, ...]
    estimates: dict[str, float]
    stderr: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    correlation: np.ndarray
    sigma2: float
    n_residuals: int
    iterations: int
    status: str
    converged: bool
    params: Parameters = field(repr=False)
    input: str = "voltage"
    joint: bool = False
    problems: tuple[Problem, ...] = ()
    notes: tuple[str, ...] = ()

    def to_parameters(self, accept_poor_fit: bool = False) -> Parameters:
        """The fitted rig: `params` with the estimates applied.

        `accept_poor_fit` also returns the rig of a ``"poor_fit"`` (the best the model can do on
        points it cannot explain: to compare, not to trust).

        Parameters
        ----------
        accept_poor_fit : bool
            Whether to return the rig of a ``"poor_fit"`` too.

        Returns
        -------
        Parameters
            `params` with the estimates applied.

        Raises
        ------
        UnusableFitError
            When the fit did not converge (or is a poor fit, unless accepted).
        """
        if not (self.converged or (accept_poor_fit and self.status == "poor_fit")):
            raise UnusableFitError(f"the frequency-domain fit is not usable (status {self.status!r}); "
                                   "refusing to return fitted parameters")
        return to_parameters(self.params, self.estimates)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: estimates, stderr, ci95, sigma2, status, converged, iterations, units.

        Returns
        -------
        dict
            Plain JSON types (SI units, or volts for a force input).
        """
        return {"estimates": dict(self.estimates), "stderr": dict(self.stderr),
                "ci95": {k: list(v) for k, v in self.ci95.items()}, "sigma2": self.sigma2,
                "n_residuals": self.n_residuals, "status": self.status, "converged": self.converged,
                "problems": [{"code": p.code, "message": p.message} for p in self.problems],
                "notes": list(self.notes),
                "iterations": self.iterations, "joint": self.joint,
                "correlation": self.correlation.tolist(), "units": parameter_units(self.free, self.input),
                "input": self.input}


@lru_cache(maxsize=None)
def _point_residual(input: str, row: int) -> ca.Function:
    """``(p, w, h_re, h_im, i_g, i_p, d1, d2) -> r[2]``: the weighted log-gain and phase errors of
    one measured point ``h`` at ω = `w` rad/s for state row `row`; `i_g` = |h|/σ_g, `i_p` = 1/σ_φ
    (1/rad); `d1`, `d2` viscous damping added to Beq1, Beq2 at this point (a describing function)."""
    p, w = ca.SX.sym("p", len(MODEL_PARAMETERS)), ca.SX.sym("w")
    h_re, h_im, i_g, i_p, d1, d2 = (ca.SX.sym(n) for n in ("h_re", "h_im", "i_g", "i_p", "d1", "d2"))
    added = [d1 if n == "Beq1" else d2 if n == "Beq2" else 0 for n in MODEL_PARAMETERS]
    re, im = response_function(input)(p + ca.vertcat(*added), w)
    g_re, g_im = re[row], im[row]
    cross_re = g_re * h_re + g_im * h_im  # G conj(h)
    cross_im = g_im * h_re - g_re * h_im
    gain = 0.5 * ca.log(g_re**2 + g_im**2) - 0.5 * ca.log(h_re**2 + h_im**2)
    return ca.Function("point", [p, w, h_re, h_im, i_g, i_p, d1, d2],
                       [ca.vertcat(i_g * gain, i_p * ca.atan2(cross_im, cross_re))])


def _measured_rows(measured: Mapping[str, MeasuredResponse],
                   damping: Mapping[str, np.ndarray] | None = None) -> list[tuple[Any, ...]]:
    if not measured:
        raise FrequencyError("a frequency-domain fit needs measured points")
    damping = dict(damping or {})
    unknown = sorted(set(damping) - set(measured))
    if unknown:
        raise FrequencyError(f"damping given for output(s) {unknown} without measured points")
    rows = []
    for name, pts in measured.items():
        if name not in FREQUENCY_OUTPUTS:
            raise FrequencyError(f"unknown output {name!r}; valid: {', '.join(FREQUENCY_OUTPUTS)}")
        added = np.asarray(damping.get(name, np.zeros((pts.frequency.size, 2))), dtype=float)
        if added.shape != (pts.frequency.size, 2) or not np.all(np.isfinite(added)) or np.any(added < 0):
            raise FrequencyError(f"damping[{name!r}] must be ({pts.frequency.size}, 2) finite values >= 0 "
                                 f"(cart 1 and 2, per point), got shape {added.shape}")
        rows.append((FREQUENCY_OUTPUTS.index(name), 2 * np.pi * pts.frequency, pts.response.real, pts.response.imag,
                     1.0 / np.maximum(pts.gain_std / pts.gain, STD_FLOOR),
                     1.0 / np.maximum(np.radians(pts.phase_std), STD_FLOOR), added[:, 0], added[:, 1]))
    return rows


def frequency_fit(measured: Mapping[str, MeasuredResponse], params: Parameters | None = None,
                  free: Sequence[str] = ("Ks", "Beq1", "Beq2"), *, input: str = "voltage",
                  start: Parameters | None = None, prior: FitResult | None = None,
                  damping: Mapping[str, np.ndarray] | None = None,
                  max_iter: int = 50, tol: float = 1e-8) -> FrequencyFit:
    """Fit the linear model's transfer functions to measured frequency-response points.

    Parameters
    ----------
    measured
        Per output (``xc, x2, dxc, dx2``), its points with their standard errors.
    params
        The rig: fixed parameters come from it (the handout's when None).
    free
        Names from ``FREQUENCY_FREE`` (kg, N/m, N·s/m).
    input
        ``"voltage"`` or ``"force"`` (the points are per V of the logged input either way).
    start
        Starting values of the free parameters (`params` when None).
    prior
        A time-domain :class:`FitResult` whose estimates and covariance of the free parameters
        it shares are added as residuals (see :func:`joint_fit`).
    damping
        Per output, ``(n, 2)``: viscous damping added to Beq1 and Beq2 at each of its points
        (N·s/m, volt units for a force input), e.g. the describing function ``4 Fcoul / (π V)``
        of Coulomb friction at the run's velocity amplitude V; none when None.
    max_iter, tol
        Gauss-Newton iteration limit and relative cost-decrease tolerance.

    Returns
    -------
    FrequencyFit
        Not `converged` (with a :class:`FitWarning`) when the solver failed, the points do not
        identify the free parameters, an estimate ends on its bound, or the model does not
        explain the points (``"poor_fit"``).

    Raises
    ------
    FrequencyError
        Unknown names, no points, fewer residuals than parameters, a prior with no usable
        covariance for the shared parameters.

    Examples
    --------
    >>> from dataclasses import replace
    >>> from lfjc_opt import Parameters, synthesize
    >>> from estimation import frequency_fit, measure
    >>> runs = [replace(synthesize("sine", duration=4.0, amplitude=1.0, signal_options={"frequency": f}),
    ...                 name=f"sine {f:g} Hz") for f in (2.0, 3.0, 5.0)]
    >>> result = frequency_fit(measure(runs).points, Parameters(Ks=140.0), free=("Ks",))
    >>> result.status, round(result.estimates["Ks"])
    ('converged', 160)
    """
    params = Parameters.handout() if params is None else params
    check_input_kind(input)
    free = check_names("free", free, FREQUENCY_FREE, FrequencyError, empty=False)
    rows = _measured_rows(measured, damping)
    start_vector = parameter_vector(start if start is not None else params, coulomb=False)
    free_idx = [MODEL_PARAMETERS.index(n) for n in free]
    scale = np.where(start_vector[free_idx] > 0, start_vector[free_idx], 1.0)  # a zero start (Beq = 0): unit scale
    w = ca.MX.sym("w", len(free))
    base = parameter_vector(params, coulomb=False)
    p = ca.vertcat(*[w[free_idx.index(i)] * scale[free_idx.index(i)] if i in free_idx else base[i]
                     for i in range(len(MODEL_PARAMETERS))])
    residuals = []
    for row, omega, *point in rows:
        R = _point_residual(input, row).map(omega.size)(p, omega.reshape(1, -1), *(v.reshape(1, -1) for v in point))
        residuals.append(ca.vec(R))
    shared = _prior_residual(prior, free, w, scale, residuals)
    r = ca.vertcat(*residuals)
    if r.numel() <= len(free):
        raise FrequencyError(f"{r.numel()} residuals cannot determine {len(free)} parameters")
    J = ca.jacobian(r, w)
    n, no_gaps = len(free), np.zeros(0)
    normal = Bound(ca.Function("normal_equations", [w], [ca.densify(v) for v in (r, J.T @ J, J.T @ r)]), [])
    plain = Bound(ca.Function("residuals", [w], [r]), [])

    def jacobians(x: np.ndarray) -> tuple[np.ndarray, ...]:
        r_x, H, grad = normal(x)
        return r_x, H.reshape(n, n), grad.reshape(n), no_gaps, np.zeros((0, n))

    def residual(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return plain(x)[0], no_gaps

    lower, upper = np.full(len(free), MIN_FRACTION), np.full(len(free), np.inf)
    sol = gauss_newton(jacobians, residual, start_vector[free_idx] / scale, lower, upper, max_iter=max_iter, tol=tol)
    theta = sol.w * scale
    sigma2 = 2.0 * sol.cost / max(sol.r.size - len(free), 1)
    cov = sigma2 * np.linalg.pinv(sol.H, hermitian=True) * np.outer(scale, scale)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    finite = bool(np.all(np.isfinite(theta)) and np.all(np.isfinite(se)))
    misfit = (f"the model misses the points by sqrt(chi2) = {sigma2 ** 0.5:.3g} standard errors RMS (over "
              f"{POOR_FIT_CHI2 ** 0.5:.3g}: a linear model of a rig with friction or unmodelled dynamics?)",)
    problems, notes = assess(free, theta, start_vector[free_idx], lower * scale, upper * scale, scale, se,
                             np.linalg.pinv(sol.H, hermitian=True) * np.outer(scale, scale), {},
                             sol.status == "converged", poor=misfit if sigma2 > POOR_FIT_CHI2 else ())
    status = overall_status(sol.status if finite or sol.status != "converged" else "non_finite", problems)
    if status != "converged":
        reasons = "; ".join(p.message for p in problems) or f"the solver stopped: {sol.status}"
        warnings.warn(f"frequency-domain fit not usable (status {status!r} after {sol.iterations} iterations): "
                      f"{reasons}", FitWarning, stacklevel=2)
    return FrequencyFit(free, {n: float(v) for n, v in zip(free, theta)}, {n: float(v) for n, v in zip(free, se)},
                        {n: (float(v - Z95 * s), float(v + Z95 * s)) for n, v, s in zip(free, theta, se)},
                        corr, float(sigma2), int(sol.r.size), sol.iterations, status, status == "converged",
                        params, input, joint=bool(shared), problems=problems, notes=notes)


def _prior_residual(prior: FitResult | None, free: tuple[str, ...], w: ca.MX, scale: np.ndarray,
                    residuals: list[ca.MX]) -> tuple[str, ...]:
    """Append ``L⁻¹ (θ - θ_t)`` over the free parameters `prior` also estimated to `residuals`
    (``L Lᵀ`` the prior's autocorrelation-robust covariance of them where it has one, else its
    white-noise one); return their names."""
    if prior is None:
        return ()
    if not isinstance(prior, FitResult) or not prior.usable:
        raise FrequencyError("prior must be a usable (converged) time-domain FitResult")
    shared = tuple(n for n in free if n in prior.free)
    if not shared:
        raise FrequencyError(f"the prior fit estimated none of {list(free)} (it freed {list(prior.free)})")
    idx = [prior.free.index(n) for n in shared]
    full = np.asarray(prior.robust_covariance, dtype=float)
    if full.shape != (len(prior.free), len(prior.free)) or not np.all(np.isfinite(full)):
        se = np.array([prior.stderr[n] for n in prior.free])
        full = np.asarray(prior.correlation) * np.outer(se, se)
    cov = full[np.ix_(idx, idx)]
    try:
        L = np.linalg.cholesky(cov)
    except np.linalg.LinAlgError as exc:
        raise FrequencyError(f"the prior fit's covariance of {list(shared)} is not positive definite") from exc
    L_inv = np.linalg.inv(L)
    theta = ca.vertcat(*[w[free.index(n)] * scale[free.index(n)] for n in shared])
    residuals.append(ca.mtimes(ca.DM(L_inv), theta - ca.DM([prior.estimates[n] for n in shared])))
    return shared


def joint_fit(time_result: FitResult, measured: Mapping[str, MeasuredResponse],
              free: Sequence[str] | None = None, *, damping: Mapping[str, np.ndarray] | None = None,
              max_iter: int = 50, tol: float = 1e-8) -> FrequencyFit:
    """Fit time- and frequency-domain data together: the frequency points plus the time-domain
    fit `time_result`'s information (its estimates and covariance, see the module docstring).

    Parameters
    ----------
    time_result
        A usable time-domain fit: its fitted rig is the base (Coulomb terms included) and its
        input kind the model's.
    measured
        Per output, the measured points.
    free
        Names from ``FREQUENCY_FREE``; those of ``time_result.free`` that are in it when None.
    damping, max_iter, tol
        As for :func:`frequency_fit`.

    Returns
    -------
    FrequencyFit
        With ``joint=True``.

    Raises
    ------
    FrequencyError
        A time-domain fit that is not usable, or no parameter shared with it.
    """
    if not isinstance(time_result, FitResult) or not time_result.usable:
        raise FrequencyError("joint_fit needs a usable (converged) time-domain FitResult")
    free = tuple(n for n in time_result.free if n in FREQUENCY_FREE) if free is None else free
    rig = time_result.to_parameters()
    return frequency_fit(measured, rig, free, input=time_result.input, prior=time_result, damping=damping,
                         max_iter=max_iter, tol=tol)
