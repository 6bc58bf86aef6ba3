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
  error over half its value (else ``unidentifiable``, naming the undetermined direction and
  how to fix it); a damping or friction whose 95 % interval is wider than its estimate is
  consistent with its bound 0, said in a note with the upper limit the data give;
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

__all__ = ["Problem"]

#: Lowest fit (%) of every output for a usable result.
FIT_FLOOR = 50.0
#: Codes of the checks, in the order they are reported.
PROBLEM_CODES = ("no_free_parameters", "not_moved", "on_bound", "non_physical", "unidentifiable", "poor_fit")
#: Parameters that must be strictly positive; a standard error over this fraction of one of
#: them means the data do not determine it.
_STRICTLY_POSITIVE = ("Mc", "Mc2", "Ks")
RELATIVE_STDERR_LIMIT = 0.5
#: Dampings and frictions (>= 0 by nature) whose 95 % interval is wider than the estimate itself
#: (relative half-width above 100 %): the data do not tell them from their physical bound 0, said
#: in a note with the upper limit the data give, and the status is :data:`POORLY_DETERMINED`: a
#: usable fit (a frictionless cart is an answer, not a failure) that promises less than "converged".
_POSITIVE_BY_NATURE = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2", "dFstatic1", "dFstatic2")
RELATIVE_INTERVAL_LIMIT = 1.0
#: The status of a usable fit with a poorly determined damping or friction.
POORLY_DETERMINED = "poorly_determined"
_POORLY = "poorly determined: "
_Z95 = 1.959963984540054
#: How to act on a direction the data do not determine.
_REMEDY = ("hold one of them at a known value, give a prior, or add a run that excites it (a sine run near "
           "the resonance, a larger or slower input)")
#: Largest condition number of the estimates' correlation matrix (|ρ| ≈ 1 - 1e-10 beyond it).
CONDITION_LIMIT = 1e10
#: Parameters whose lower bound 0 is a boundary of the model, not a failure: what an estimate there means.
BOUNDARIES = {"dFstatic1": "the IP02 cart's breakaway force equals its Coulomb level (no static friction above it)",
              "dFstatic2": "the load cart's breakaway force equals its Coulomb level (no static friction above it)",
              "Fcoul1": "the IP02 cart shows no Coulomb friction", "Fcoul2": "the load cart shows no Coulomb friction",
              "Beq1": "the IP02 cart shows no viscous damping", "Beq2": "the load cart shows no viscous damping"}
#: Parameters whose upper bound is a boundary of what the data can tell, not a failure: a
#: saturation at the largest command fitted on (its bound) means none below it.
UPPER_BOUNDARIES = {"u_sat": "the response grows with the command up to the largest one fitted on, so a saturation, "
                             "if any, lies above it (one-sided: at least that command)"}
#: Relative distance (of the parameter's scale) under which a value is "at its start" or "on a bound".
_TOUCH = 1e-9


@dataclass(frozen=True)
class Problem:
    """One failed check of a fit.

    Attributes
    ----------
    code : str
        One of ``"no_free_parameters"``, ``"not_moved"``, ``"on_bound"``, ``"non_physical"``,
        ``"unidentifiable"``, ``"poor_fit"``.
    message : str
        What failed, for the user.
    """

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


#: The one-sided 95 % quantile of the standard normal.
_Z95_ONE_SIDED = 1.6448536269514722


def one_sided(value: float, stderr: float, lower: float, upper: float) -> tuple[float, float]:
    """The one-sided 95 % interval of an estimate `value` that ended on its `lower` or `upper`
    bound (its standard error `stderr`, SI units): ``[lower, value + 1.645 se]`` at the lower
    bound (at bound 0: at most that), ``[max(lower, value - 1.645 se), inf)`` at the upper one
    (a saturation above every command: at least that); the two-sided one's ends otherwise."""
    if value <= lower:
        return float(lower), float(value + _Z95_ONE_SIDED * stderr)
    if value >= upper:
        return float(max(lower, value - _Z95_ONE_SIDED * stderr)), math.inf
    return float(value - _Z95 * stderr), float(value + _Z95 * stderr)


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
    with np.errstate(over="ignore", invalid="ignore"):
        corr = information_cov / np.sqrt(np.outer(d, d))
    lost = [n for n, row in zip(free, corr) if not np.all(np.isfinite(row))]
    if lost:  # a covariance beyond floating point: no direction to name
        return [f"the data do not determine {', '.join(lost)} (their covariance is not finite): {_REMEDY}"]
    reasons = []
    if len(free) > 1:
        eig = np.linalg.eigvalsh(0.5 * (corr + corr.T))
        condition = eig[-1] / eig[0] if eig[0] > 0 else math.inf
        if condition > CONDITION_LIMIT:
            reasons.append(f"the data do not determine the direction {undetermined_direction(free, information_cov)} "
                           f"(condition number {condition:.3g} of the correlation matrix): {_REMEDY}")
    loose = [f"{n} = {v:.4g} ± {100 * s / abs(v):.0f} %" for n, v, s in zip(free, theta, stderr)
             if n in _STRICTLY_POSITIVE and (v == 0 or not math.isfinite(s) or s > RELATIVE_STDERR_LIMIT * abs(v))]
    if loose:
        direction = f" (the least determined direction: {undetermined_direction(free, information_cov)})" \
            if len(free) > 1 else ""
        reasons.append(f"not determined by the data: {', '.join(loose)}{direction}; {_REMEDY}")
    return reasons


def undetermined_direction(free: tuple[str, ...], information_cov: np.ndarray) -> str:
    """The combination of the parameters `free` the data determine least, from the inverse
    information `information_cov` (p, p): the principal axis of the largest relative variance,
    its loadings over 0.2 written out, e.g. ``"+0.71 Mc2 +0.70 Ks (they move together)"``."""
    d = np.sqrt(np.clip(np.diag(information_cov), 1e-300, None))
    corr = information_cov / np.outer(d, d)
    values, vectors = np.linalg.eigh(0.5 * (corr + corr.T))
    axis = vectors[:, -1] * (1.0 if vectors[np.argmax(np.abs(vectors[:, -1])), -1] > 0 else -1.0)
    terms = [(abs(a), f"{a:+.2f} {n}") for n, a in zip(free, axis) if abs(a) >= 0.2]
    terms.sort(reverse=True)
    signs = {np.sign(a) for n, a in zip(free, axis) if abs(a) >= 0.2}
    how = " (they move together)" if len(signs) == 1 and len(terms) > 1 else \
        " (one grows as the other falls)" if len(terms) > 1 else ""
    return " ".join(text for _, text in terms) + how


def _poorly_determined(free: tuple[str, ...], theta: np.ndarray, stderr: np.ndarray,
                       boundary: list[str]) -> list[str]:
    """The dampings and frictions whose 95 % interval is wider than their estimate (relative
    half-width above :data:`RELATIVE_INTERVAL_LIMIT`), those at the physical bound 0
    (`boundary`) excepted, each with the upper limit the data give."""
    return [f"{n} = {v:.4g} ± {100 * _Z95 * s / abs(v):.0f} % (95 %; at most {v + _Z95 * s:.4g})"
            for n, v, s in zip(free, theta, stderr)
            if n in _POSITIVE_BY_NATURE and n not in _STRICTLY_POSITIVE and n not in boundary
            and (v == 0 or not math.isfinite(s) or _Z95 * s > RELATIVE_INTERVAL_LIMIT * abs(v))]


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
        above = [n for n in hits if n in UPPER_BOUNDARIES and theta[free.index(n)] >= upper[free.index(n)] - _TOUCH
                 * scale[free.index(n)]]
        notes += [f"{hits[n]}: {UPPER_BOUNDARIES[n]}; an estimate at the bound of what the data tell, not a failure"
                  for n in above]
        boundary += above
        bounds = [m for n, m in hits.items() if n not in boundary]
        inner = [i for i, n in enumerate(free) if n not in above]  # a saturation above the commands has no column
        unidentifiable = _identifiability(tuple(free[i] for i in inner), theta[inner], np.asarray(stderr, float)[inner],
                                          np.asarray(information_cov, float)[np.ix_(inner, inner)])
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
        loose = [] if unidentifiable else _poorly_determined(free, theta, np.asarray(stderr, float), boundary)
        if loose:
            direction = (f"; the least determined direction: "
                         f"{undetermined_direction(free, np.asarray(information_cov, float))}" if len(free) > 1 else "")
            notes.append(f"{_POORLY}{', '.join(loose)}: consistent with their physical bound 0{direction}; "
                         f"to determine them, {_REMEDY}")
        if poor:
            problems.append(Problem("poor_fit", "; ".join(poor)))
    return tuple(problems), tuple(notes)


#: Problems that name what is wrong with the estimates themselves: they set the status before
#: the solver's own (a fit that ends on a bound is "on_bound" whether or not it also ran out
#: of iterations on the way).
ESTIMATE_PROBLEMS = ("no_free_parameters", "not_moved", "on_bound", "non_physical", "unidentifiable")
#: The statuses of a usable fit.
USABLE_STATUSES = ("converged", POORLY_DETERMINED)


def overall_status(solver_status: str, problems: tuple[Problem, ...], notes: tuple[str, ...] = ()) -> str:
    """The result's status, by precedence: the first of `problems` about the estimates
    (:data:`ESTIMATE_PROBLEMS`), else `solver_status` when it is not ``"converged"``, else the
    first other problem (``poor_fit``), else :data:`POORLY_DETERMINED` when a note of `notes`
    says some parameter is (a usable fit that promises less), else ``"converged"``."""
    for problem in problems:
        if problem.code in ESTIMATE_PROBLEMS:
            return problem.code
    if solver_status != "converged":
        return solver_status
    if problems:
        return problems[0].code
    return POORLY_DETERMINED if any(str(n).startswith(_POORLY) for n in notes) else "converged"
