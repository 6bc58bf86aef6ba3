"""A time-domain fit refined by frequency-response points: the second stage of a lab set's fit
with sine runs.

The time-domain fit's estimates θ_t with covariance Σ_t (its robust one where finite, as
:func:`estimation.frequency.fit.joint_fit` takes it) are the prior of a joint fit with the
points over the linear parameters S it shares (``Mc, Mc2, Ks, Beq1, Beq2``). The other estimates
R (Coulomb levels, offsets) follow by the Gaussian update of a subset: with the joint estimate
θ_S and covariance C_S,

    θ_R = θ_t,R + Σ_RS Σ_SS⁻¹ (θ_S − θ_t,S),
    Σ   = Σ_t − Σ_·S Σ_SS⁻¹ (Σ_SS − C_S) Σ_SS⁻¹ Σ_S·,

exact when the points inform S alone (the joint fit linearises them about θ_t).

The linear model has no Coulomb friction; a sine run's cart sliding at velocity amplitude V
sees the fitted Coulomb level Fcoul as the viscous damping ``4 Fcoul / (π V)`` (its describing
function: the first harmonic of ``Fcoul sign(v)``). Each point of a :class:`Measurement` is fitted
with that damping added for each cart, V measured in the point's run.
"""

from __future__ import annotations

import dataclasses
import functools
import warnings
from collections.abc import Mapping

import numpy as np

from estimation.errors import FitWarning, FrequencyError
from estimation.frequency.fit import FrequencyFit, joint_fit
from estimation.frequency.measure import Measurement
from estimation.frequency.sine import MeasuredResponse, SineResponse
from estimation.results.fit_result import FitResult
from estimation.results.record import Z95

__all__ = ["with_frequency_points"]

#: The joint fits whose estimates a refined fit takes: solved, and the model within the points'
#: errors or not (a linear model of a rig with friction misses sine points by more than their
#: small errors; the covariance is then scaled by the misfit).
ACCEPTED = ("converged", "poor_fit")


def _fixed(value: np.ndarray, bandwidths: tuple[int, ...]) -> tuple[np.ndarray, tuple[int, ...]]:
    """The robust covariance of a refined fit, computed already (a picklable estimator)."""
    return value, bandwidths


def _prior_covariance(result: FitResult) -> tuple[np.ndarray, tuple[int, ...]]:
    """The covariance :func:`joint_fit` takes as the time fit's (robust where finite, else white)."""
    robust = np.asarray(result.robust_covariance, dtype=float)
    if robust.shape == (len(result.free),) * 2 and np.all(np.isfinite(robust)):
        return robust, result.bandwidths
    se = np.array([result.stderr[n] for n in result.free])
    return np.asarray(result.correlation) * np.outer(se, se), result.bandwidths


def _velocity_amplitude(run: SineResponse, cart: int) -> float:
    """The velocity amplitude (m/s) of `cart` (1 or 2) in the sine run `run`; 0 when neither its
    velocity nor its position is resolved."""
    velocity, position = ("dxc", "xc") if cart == 1 else ("dx2", "x2")
    if velocity in run.outputs:
        return abs(run.outputs[velocity].response) * run.amplitude
    if position in run.outputs:
        return abs(run.outputs[position].response) * run.amplitude * 2.0 * np.pi * run.frequency
    return 0.0


def coulomb_damping(measurement: Measurement, coulomb: tuple[float, float]) -> dict[str, np.ndarray]:
    """Per output of `measurement`, ``(n, 2)``: the describing-function damping ``4 Fcoul / (π V)``
    of each cart at each point, V its velocity amplitude in the point's sine run (none for a
    cart at rest or unmeasured there, and for a point of no sine run).

    Parameters
    ----------
    measurement
        Measured points with their sine runs (:func:`estimation.frequency.measure.measure`).
    coulomb
        The Coulomb levels (Fcoul1, Fcoul2) of the model (N, volt units for a force input).

    Returns
    -------
    dict
        Output name -> the damping (N·s/m, or volt units) of cart 1 and 2 at each of its points.
    """
    runs = {run.name: run for run in measurement.sine_runs}
    out: dict[str, np.ndarray] = {}
    for name, pts in measurement.points.items():
        added = np.zeros((pts.frequency.size, 2))
        for i, source in enumerate(pts.sources):
            run = runs.get(source)
            for cart, level in ((1, coulomb[0]), (2, coulomb[1])):
                v = 0.0 if run is None else _velocity_amplitude(run, cart)
                if v > 0.0 and level > 0.0:
                    added[i, cart - 1] = 4.0 * level / (np.pi * v)
        out[name] = added
    return out


def with_frequency_points(result: FitResult, measured: Measurement | Mapping[str, MeasuredResponse],
                          sources: tuple[str, ...] = ()) -> FitResult:
    """`result` refined by the frequency-response points `measured` (see the module).

    Parameters
    ----------
    result
        A usable time-domain fit (any input kind; the points are per unit of its logged input).
    measured
        The measured points (:func:`estimation.frequency.measure.measure`): a Measurement, whose
        sine runs give each point the describing function of the fitted Coulomb friction, or the
        points per output (``xc, x2, dxc, dx2``), fitted by the linear model as they are.
    sources
        What the points came from (run names), for the note; their sources when empty.

    Returns
    -------
    FitResult
        `result` with the refined estimates, standard errors, intervals and covariance, a note
        naming the points and the joint fit's misfit, and ``settings["frequency_points"]``; the
        time-domain fit % are `result`'s. When the joint fit fails (not solved, on a bound, not
        identified), `result` unchanged but for a note saying so (and a :class:`FitWarning`).

    Raises
    ------
    FrequencyError
        A `result` that is not usable, no points, or an unknown output.
    """
    if not isinstance(result, FitResult) or not result.usable:
        raise FrequencyError("frequency-response points refine a usable (converged) time-domain FitResult")
    damping = None
    if isinstance(measured, Measurement):
        rig = result.to_parameters()
        damping = coulomb_damping(measured, (rig.Fcoul1, rig.Fcoul2)) if rig.Fcoul1 > 0 or rig.Fcoul2 > 0 else None
        measured = measured.points
    names = sources or tuple(dict.fromkeys(s for pts in measured.values() for s in pts.sources))
    points = sum(pts.frequency.size for pts in measured.values())
    what = (f"{points} frequency-response point(s) of {', '.join(names)} ({', '.join(measured)}"
            + ("; Coulomb friction as its describing function" if damping else "") + ")")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FitWarning)
        joint = joint_fit(result, measured, damping=damping)
    if joint.status not in ACCEPTED:
        reasons = "; ".join(str(w.message) for w in caught) or joint.status
        note = f"the {what} were not used: their joint fit with the time-domain estimates failed ({reasons})"
        warnings.warn(note, FitWarning, stacklevel=2)
        return dataclasses.replace(result, notes=result.notes + (note,))
    return _refined(result, joint, what)


def _refined(result: FitResult, joint: FrequencyFit, what: str) -> FitResult:
    """`result` with the joint fit `joint`'s estimates of its parameters and the update of the rest."""
    free = result.free
    prior, bandwidths = _prior_covariance(result)
    s = [free.index(n) for n in joint.free]
    theta = np.array([result.estimates[n] for n in free])
    theta_s = np.array([joint.estimates[n] for n in joint.free])
    se_s = np.array([joint.stderr[n] for n in joint.free])
    c_s = np.asarray(joint.correlation) * np.outer(se_s, se_s)
    gain = prior[:, s] @ np.linalg.pinv(prior[np.ix_(s, s)], hermitian=True)  # Σ_·S Σ_SS⁻¹
    theta = theta + gain @ (theta_s - theta[s])
    theta[s] = theta_s
    for i, n in enumerate(free):  # the updated others stay within the time fit's bounds
        lower, upper = result.bounds.get(n, (-np.inf, np.inf))
        theta[i] = min(max(theta[i], lower), upper)
    cov = prior - gain @ (prior[np.ix_(s, s)] - c_s) @ gain.T
    cov = 0.5 * (cov + cov.T)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    misfit = f"{joint.sigma2 ** 0.5:.3g} standard errors RMS" + (" (a poor fit of the linear model)"
                                                                 if joint.status == "poor_fit" else "")
    note = (f"refined by {what} in a joint fit with the time-domain estimates as prior, the points missed by "
            f"{misfit}; the fit % are the time-domain fit's")
    estimates = {n: float(v) for n, v in zip(free, theta)}
    return dataclasses.replace(
        result, estimates=estimates, stderr={n: float(v) for n, v in zip(free, se)},
        ci95={n: (float(v - Z95 * e), float(v + Z95 * e)) for n, v, e in zip(free, theta, se)},
        correlation=corr, white_covariance=cov, robust_estimator=functools.partial(_fixed, cov, bandwidths),
        notes=result.notes + (note,), settings={**result.settings, "frequency_points": what})
