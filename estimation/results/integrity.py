"""What makes a least-squares fit usable, checked on every result.

A solver that met its convergence test has found a stationary point, not necessarily a fit.
A result is usable only when, besides converging,

- it has free parameters, and they moved off their start (or the start already passed the
  convergence test with everything below in order, which is said in a note);
- no free parameter sits on a bound (the optimum is then outside what the bounds allow), nor
  outside the physical range of its rig field; a friction or damping term at 0 (a Coulomb
  level, a breakaway excess, a viscous damping) is on the model's own physical boundary, an
  estimate ("at bound 0", with a one-sided interval) said in a note, not a failure;
- the data determine the parameters: the information matrix (``JᵀJ`` with the initial states
  eliminated) is of full rank and well conditioned, and no mass or stiffness has a standard
  error over half its value;
- every fitted output is fitted above :data:`FIT_FLOOR` (the ``100 (1 - |y - ŷ| / |y - ȳ|)`` fit).

Each failure is a :class:`Problem`: a short code and a message naming the parameters or
outputs concerned. The result's `status` follows a fixed precedence (:func:`overall_status`),
so that it names what is wrong with the estimates whatever path the solver took to them: the
checks on the estimates themselves first (not moved, on a bound, non-physical, not
identifiable), then a solver that did not converge, then a poor fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lfjc_opt.rig.parameters import RANGES, UNITS

__all__ = ["Problem", "Note", "PROBLEM_CODES", "ESTIMATE_PROBLEMS", "FIT_FLOOR", "BOUNDARIES", "assess", "overall_status",
           "bound_hits"]

#: Lowest fit (%) of every output for a usable result.
FIT_FLOOR = 50.0
#: Codes of the checks, in the order they are reported.
PROBLEM_CODES = ("no_free_parameters", "not_moved", "on_bound", "non_physical", "unidentifiable", "poor_fit")
#: Parameters that must be strictly positive; a standard error over this fraction of one of
#: them means the data do not determine it.
_STRICTLY_POSITIVE = ("Mc", "Mc2", "Ks")
RELATIVE_STDERR_LIMIT = 0.5
#: Largest condition number of the estimates' correlation matrix (|ρ| ≈ 1 - 1e-10 beyond it).
CONDITION_LIMIT = 1e10
#: Parameters whose lower bound 0 is a boundary of the model, not a failure: what an estimate there means.
BOUNDARIES = {"dFstatic1": "the IP02 cart's breakaway force equals its Coulomb level (no static friction above it)",
              "dFstatic2": "the load cart's breakaway force equals its Coulomb level (no static friction above it)",
              "Fcoul1": "the IP02 cart shows no Coulomb friction", "Fcoul2": "the load cart shows no Coulomb friction",
              "Beq1": "the IP02 cart shows no viscous damping", "Beq2": "the load cart shows no viscous damping"}
#: Relative distance (of the parameter's scale) under which a value is "at its start" or "on a bound".
_TOUCH = 1e-9


@dataclass(frozen=True)
class Problem:
    """One failed check: `code` (one of :data:`PROBLEM_CODES`) and a `message` for the user."""

    code: str
    message: str


class Note(str):
    """A remark on a fit that names how to act on it: as text (``str(note)``) it names the Python
    keywords (``velocities='free'``), and its `cli` form names the command-line options
    (``--window-velocities free``), which the command line prints instead.

    Parameters
    ----------
    text
        The remark in the API's words.
    cli
        The same remark in the command line's words (the same as `text` when None).
    """

    cli: str

    def __new__(cls, text: str, cli: str | None = None) -> "Note":
        note = super().__new__(cls, text)
        note.cli = text if cli is None else cli
        return note

    def __getnewargs__(self) -> tuple[str, str]:  # type: ignore[override]  (pickled with both forms)
        return str(self), self.cli


def bound_hits(free: tuple[str, ...], theta: np.ndarray, lower: np.ndarray, upper: np.ndarray,
               scale: np.ndarray) -> dict[str, str]:
    """The free parameters (names (p,)) whose estimates `theta` (p,) sit on their `lower` or
    `upper` bound (p,), within 1e-9 of their `scale` (p,), each with a message (all SI units)."""
    hits = {}
    for name, v, lo, hi, s in zip(free, theta, lower, upper, scale):
        if math.isfinite(lo) and v <= lo + _TOUCH * s:
            hits[name] = f"{name} = {v:.6g} on its lower bound {lo:.6g}"
        elif math.isfinite(hi) and v >= hi - _TOUCH * s:
            hits[name] = f"{name} = {v:.6g} on its upper bound {hi:.6g}"
    return hits


def _non_physical(free: tuple[str, ...], theta: np.ndarray) -> list[str]:
    """Estimates outside the physical range of their rig field (:data:`lfjc_opt.rig.parameters.RANGES`)."""
    out = []
    for name, v in zip(free, theta):
        if name in RANGES:
            lo, hi, _ = RANGES[name]
            if not lo <= v <= hi:
                out.append(f"{name} = {v:.4g} is outside its physical range [{lo:g}, {hi:g}] {UNITS[name]}")
    return out


def _identifiability(free: tuple[str, ...], theta: np.ndarray, stderr: np.ndarray,
                     information_cov: np.ndarray) -> list[str]:
    """Why the parameters are not determined by the data, from the unit-noise covariance
    `information_cov` (p, p) (the inverse information) and the standard errors (p,)."""
    d = np.diag(information_cov)
    blind = [n for n, v in zip(free, d) if not (np.isfinite(v) and v > 0.0)]
    if blind:
        return [f"the data carry no information on {', '.join(blind)} (JᵀJ is singular there)"]
    corr = information_cov / np.sqrt(np.outer(d, d))
    reasons = []
    if len(free) > 1:
        eig = np.linalg.eigvalsh(0.5 * (corr + corr.T))
        condition = eig[-1] / eig[0] if eig[0] > 0 else math.inf
        if condition > CONDITION_LIMIT:
            i, j = np.unravel_index(np.argmax(np.abs(corr - np.eye(len(free)))), corr.shape)
            reasons.append(f"{free[i]} and {free[j]} cannot be told apart (correlation {corr[i, j]:+.8f}, "
                           f"condition number {condition:.3g} of the correlation matrix)")
    loose = [f"{n} = {v:.4g} ± {100 * s / abs(v):.0f} %" for n, v, s in zip(free, theta, stderr)
             if n in _STRICTLY_POSITIVE and (v == 0 or not math.isfinite(s) or s > RELATIVE_STDERR_LIMIT * abs(v))]
    if loose:
        reasons.append(f"not determined by the data: {', '.join(loose)}")
    return reasons


def assess(free: tuple[str, ...], theta: np.ndarray, start: np.ndarray, lower: np.ndarray, upper: np.ndarray,
           scale: np.ndarray, stderr: np.ndarray, information_cov: np.ndarray, fits: dict[str, float],
           converged: bool, floor: float = FIT_FLOOR, poor: tuple[str, ...] = ()
           ) -> tuple[tuple[Problem, ...], tuple[str, ...]]:
    """The failed checks of a fit, and notes that do not make it unusable.

    Parameters
    ----------
    free
        Names of the p free parameters.
    theta, start, lower, upper, scale
        Their estimates, start values, bounds (±inf where none) and typical sizes (p,), SI units.
    stderr
        White-noise standard errors (p,).
    information_cov
        ``P[θ, θ]`` (p, p): the inverse information with unit noise (any consistent scaling).
    fits
        Fit (%) per fitted output.
    converged
        Whether the solver met its convergence test.
    floor
        Lowest acceptable fit (%).
    poor
        Other reasons the model does not explain the data (e.g. a frequency fit's chi-square),
        reported with the outputs below `floor` as ``poor_fit``.

    Returns
    -------
    problems, notes
        The failed checks in :data:`PROBLEM_CODES` order, and remarks for the report.
    """
    problems: list[Problem] = []
    notes: list[str] = []
    if not free:
        problems.append(Problem("no_free_parameters", "no parameter was free: nothing was fitted"))
    else:
        theta, start, scale = (np.asarray(a, dtype=float) for a in (theta, start, scale))
        still = bool(np.all(np.abs(theta - start) <= _TOUCH * np.maximum(np.abs(start), scale)))
        hits = bound_hits(free, theta, np.asarray(lower, float), np.asarray(upper, float), scale)
        boundary = [n for n in hits if n in BOUNDARIES and lower[free.index(n)] == 0.0]
        notes += [f"{hits[n]}: {BOUNDARIES[n]}; an estimate on the model's physical boundary (at bound 0), not a "
                  "failure" for n in boundary]
        bounds = [m for n, m in hits.items() if n not in boundary]
        unidentifiable = _identifiability(free, theta, np.asarray(stderr, float), np.asarray(information_cov, float))
        below = [f"{n} {v:.1f} %" for n, v in fits.items() if not v >= floor]
        poor = ([f"fit below the {floor:g} % floor: {', '.join(below)}"] if below else []) + list(poor)
        if still and (bounds or unidentifiable or poor or not converged):
            problems.append(Problem("not_moved", "the parameters did not move from their start "
                                    "(the data gave the solver no direction to improve them)"))
        elif still:
            notes.append("the estimates are the start values: the start already passed the convergence test")
        if bounds:
            problems.append(Problem("on_bound", "; ".join(bounds) + " (free it from another start, or fix it)"))
        outside = _non_physical(free, theta)
        if outside:
            problems.append(Problem("non_physical", "; ".join(outside)))
        if unidentifiable:
            problems.append(Problem("unidentifiable", "; ".join(unidentifiable)))
        if poor:
            problems.append(Problem("poor_fit", "; ".join(poor)))
    return tuple(problems), tuple(notes)


#: Problems that name what is wrong with the estimates themselves: they set the status before
#: the solver's own (a fit that ends on a bound is "on_bound" whether or not it also ran out
#: of iterations on the way).
ESTIMATE_PROBLEMS = ("no_free_parameters", "not_moved", "on_bound", "non_physical", "unidentifiable")


def overall_status(solver_status: str, problems: tuple[Problem, ...]) -> str:
    """The result's status, by precedence: the first of `problems` about the estimates
    (:data:`ESTIMATE_PROBLEMS`), else `solver_status` when it is not ``"converged"``, else the
    first other problem (``poor_fit``), else ``"converged"``."""
    for problem in problems:
        if problem.code in ESTIMATE_PROBLEMS:
            return problem.code
    if solver_status != "converged":
        return solver_status
    return problems[0].code if problems else "converged"
