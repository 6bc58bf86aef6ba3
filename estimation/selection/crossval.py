"""Choosing a fit's configuration by leave-one-run-out cross-validation on the prediction metric.

Each candidate is a set of :func:`estimation.fitting.least_squares.fit` options. For every run in turn, the
candidate is fitted on the other runs (and on any `extra` logs that are never scored) and
scored on the held-out run by the `horizon`-ahead prediction fit of
:func:`estimation.fitting.prediction.prediction_fit`. The candidate with the best mean score over all
held-out run-outputs wins and is refitted on every run; candidates within `tie` points of the
best count as equal, and the first of them in the given order wins (list the simpler, more
physical configurations first). Nothing is chosen by one run's score.
"""

from __future__ import annotations

import inspect
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from estimation.errors import EstimationError, FitWarning
from estimation.fitting.least_squares import fit
from estimation.fitting.prediction import PREDICTION_HORIZON, WINDOW_SPACING, prediction_fit
from estimation.results.fit_result import FitResult
from lfjc_opt.io.log import Log
from lfjc_opt.model.integrate import substeps_for
from lfjc_opt.validation import require_nonnegative, require_positive

__all__ = ["CrossValidation", "cross_validate", "fold_score", "recipe_candidates", "peak_input", "TIE",
           "INPUT_LIMIT_FRACTIONS"]

#: Mean scores (%) closer than this to the best are a tie, settled by the candidates' order:
#: the spread of a mean over a few runs is larger than this.
TIE = 0.25
#: The input limits :func:`recipe_candidates` tries, as fractions of the largest logged command.
INPUT_LIMIT_FRACTIONS = (0.5, 0.75)


def recipe_candidates(peak_input: float | None = None) -> dict[str, dict[str, Any]]:
    """The configurations ``lfjc-opt fit --cv`` compares, preferred first: the stick-slip law
    (a cart at rest holds until its breakaway force) with the spring zero ``x2_offset`` free,
    alone, with the breakaway excess above Coulomb free, or with stops detected and left out;
    the prediction-error objective with the Coulomb sign smoothed over 5, 2 or 10 mm/s (with and
    without the spring zero; a real rig's encoders resolve a few mm/s), windows of 0.2 s or
    0.1 s, initial velocities estimated or fitted, and the earlier recipe (unjoined 0.2 s
    multiple shooting of the simulated outputs).

    Given `peak_input`, the largest logged command (its units: V, or N for a force input), the
    stick-slip and spring-zero candidates saturate the command at the first of
    :data:`INPUT_LIMIT_FRACTIONS` of it (an amplifier that clips below the largest command: a
    lab rig's "force in volts" input commonly does), and two more smooth candidates at each.
    """
    limits: list[float] = []
    if peak_input is not None:
        require_positive("peak_input", peak_input, EstimationError)
        limits = [float(f"{fraction * peak_input:.3g}") for fraction in INPUT_LIMIT_FRACTIONS]
    first = {"input_limit": limits[0]} if limits else {}
    at = f", input limit {limits[0]:g}" if limits else ""
    stick = {"objective": "prediction", "horizon": 0.2, "friction_law": "stick-slip", "also_free": ("x2_offset",),
             **first}
    candidates: dict[str, dict[str, Any]] = {
        f"stick-slip, spring zero{at}": stick,
        f"stick-slip, spring zero, breakaway{at}": {**stick, "also_free": ("x2_offset", "dFstatic1", "dFstatic2")},
        f"stick-slip, spring zero, stops left out{at}": {**stick, "stops": "detect"},
        f"prediction 0.2 s, vc 5 mm/s, spring zero{at}": {"objective": "prediction", "horizon": 0.2, "v_coulomb": 5e-3,
                                                          "also_free": ("x2_offset",), **first},
        "prediction 0.2 s, vc 5 mm/s": {"objective": "prediction", "horizon": 0.2, "v_coulomb": 5e-3},
    }
    for limit in limits:
        candidates[f"prediction 0.2 s, vc 5 mm/s, input limit {limit:g}"] = {
            "objective": "prediction", "horizon": 0.2, "v_coulomb": 5e-3, "input_limit": limit}
    candidates.update({
        "prediction 0.2 s, vc 2 mm/s": {"objective": "prediction", "horizon": 0.2, "v_coulomb": 2e-3},
        "prediction 0.2 s, vc 10 mm/s": {"objective": "prediction", "horizon": 0.2, "v_coulomb": 1e-2},
        "prediction 0.1 s, vc 5 mm/s": {"objective": "prediction", "horizon": 0.1, "v_coulomb": 5e-3},
        "prediction 0.2 s, free velocities": {"objective": "prediction", "horizon": 0.2, "v_coulomb": 5e-3,
                                              "velocities": "free"},
        "unjoined shooting 0.2 s, vc 5 mm/s": {"objective": "simulation", "shooting": "multiple", "segment": 0.2,
                                               "continuity": False, "v_coulomb": 5e-3},
    })
    return candidates


def peak_input(logs: Sequence[Log]) -> float:
    """The largest magnitude (V or N) of the logged command over `logs` (what
    :func:`recipe_candidates` sets its input limits from)."""
    return max(float(np.max(np.abs(log.vm))) for log in logs)


@dataclass(frozen=True)
class CrossValidation:
    """Leave-one-run-out scores of fit configurations.

    Attributes
    ----------
    candidates : name -> the fit options of each candidate.
    scores : name -> one dict per held-out run (in `runs` order): output -> prediction fit (%);
        an empty dict where the fold's fit was not usable.
    mean : name -> mean score over every held-out run and output (-inf if any fold failed).
    per_output : name -> output -> mean over the held-out runs (%).
    best : the first candidate (in the given order) whose `mean` is within `tie` of the highest.
    refit : the best candidate fitted on every run (and the extra logs).
    runs : names of the held-out runs, in order.
    horizon, spacing : the prediction metric's window length and spacing (s).
    tie : the margin (points of %) within which means count as equal.
    """

    candidates: dict[str, dict[str, Any]]
    scores: dict[str, list[dict[str, float]]]
    mean: dict[str, float]
    per_output: dict[str, dict[str, float]]
    best: str
    refit: FitResult = field(repr=False)
    runs: tuple[str, ...]
    horizon: float
    spacing: float
    tie: float = TIE

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: every candidate's options and scores, the best one and its refit."""
        return {"runs": list(self.runs), "horizon": self.horizon, "spacing": self.spacing, "tie": self.tie,
                "best": self.best,
                "candidates": {name: {"options": _jsonable(opts), "scores": self.scores[name],
                                      "mean": self.mean[name], "per_output": self.per_output[name]}
                               for name, opts in self.candidates.items()},
                "refit": self.refit.to_dict()}

    def table(self) -> str:
        """One line per candidate, best first: its mean, per-output means and per-run scores (%)."""
        lines, width = [], max(len(n) for n in self.mean)
        for name in sorted(self.mean, key=lambda n: -self.mean[n] if math.isfinite(self.mean[n]) else math.inf):
            outs = ", ".join(f"{k} {v:.1f}" for k, v in self.per_output[name].items())
            folds = "; ".join(f"{run}: " + (" ".join(f"{v:.1f}" for v in s.values()) if s else "failed")
                              for run, s in zip(self.runs, self.scores[name]))
            mark = "*" if name == self.best else " "
            lines.append(f"{mark} {name:{width}s}  mean {self.mean[name]:6.2f} %  ({outs})  [{folds}]")
        return "\n".join(lines)


def _jsonable(options: dict[str, Any]) -> dict[str, Any]:
    """`options` with values JSON cannot hold (a rig, a log) as their repr."""
    return {k: (v if isinstance(v, (int, float, str, bool, type(None), list, tuple, dict)) else repr(v))
            for k, v in options.items()}


def fold_score(result: FitResult, log: Log, *, horizon: float = PREDICTION_HORIZON,
               spacing: float = WINDOW_SPACING, substeps: int | None = None) -> dict[str, float]:
    """The prediction fit (%) per position output of a fit on a held-out log.

    Parameters
    ----------
    result
        The fit; its rig, input kind, input limit and clamping are used.
    log
        The held-out log.
    horizon, spacing
        The prediction metric's window length and spacing (s).
    substeps
        RK4 substeps per sample (from the fitted rig's rates when None).

    Returns
    -------
    dict
        Output name -> fit (%); empty when `result` is not usable.
    """
    if not result.usable:
        return {}
    fitted = result.to_parameters()
    substeps = substeps_for(log.Ts, fitted) if substeps is None else substeps
    return prediction_fit(fitted, log, horizon=horizon, spacing=spacing, input=result.input,
                          clamped=result.clamped, substeps=substeps, input_limit=result.input_limit)


def cross_validate(logs: Sequence[Log], candidates: Mapping[str, Mapping[str, Any]], *,
                   extra: Sequence[Log] = (), horizon: float = PREDICTION_HORIZON,
                   spacing: float = WINDOW_SPACING, tie: float = TIE,
                   callback: Callable[[str, str, dict[str, float]], None] | None = None,
                   common: Mapping[str, Any] | None = None) -> CrossValidation:
    """Leave-one-run-out cross-validation of fit configurations on the prediction metric.

    Parameters
    ----------
    logs
        At least two runs; each is held out in turn.
    candidates
        Name -> :func:`estimation.fitting.least_squares.fit` keyword options (``params``, ``free``, ``objective``,
        ``v_coulomb``, ``horizon``, ...), applied over `common`.
    extra
        Logs added to every training set and never scored (e.g. a run of another experiment).
    horizon, spacing
        The prediction metric's window length and spacing (s), as
        :func:`estimation.fitting.prediction.prediction_fit`.
    tie
        Means within this many points (%) of the best are equal; the first such candidate wins.
    callback
        ``callback(candidate, held_out_run, scores)`` after each fold (progress).
    common
        Fit options shared by all candidates (each candidate's own take precedence).

    Returns
    -------
    CrossValidation
        Per candidate, the scores of every fold; the best candidate and its refit on all runs.

    Raises
    ------
    EstimationError
        Fewer than two runs, no candidates, an option `fit` does not take, or no candidate
        whose every fold gave a usable fit.
    """
    logs, extra = tuple(logs), tuple(extra)
    others = [f"{type(log).__name__} {log!r}"[:80] for log in logs + extra if not isinstance(log, Log)]
    if others:
        raise EstimationError(f"cross-validation takes Log objects (read files with lfjc_opt.read_log), got {others[0]}")
    if len(logs) < 2:
        raise EstimationError(f"cross-validation needs at least two Logs to hold out in turn, got {len(logs)}")
    if len({id(log) for log in logs + extra}) < len(logs + extra):
        raise EstimationError("a Log is given twice: each run counts once (a fold would score a run on itself)")
    if not candidates:
        raise EstimationError("cross-validation needs at least one candidate configuration")
    require_nonnegative("tie", tie, EstimationError)
    runs = tuple(log.name or f"run {i + 1}" for i, log in enumerate(logs))
    options = {str(name): {**dict(common or {}), **dict(opts)} for name, opts in candidates.items()}
    _check_options(options)
    scores: dict[str, list[dict[str, float]]] = {}
    for name, opts in options.items():
        scores[name] = []
        for i, held in enumerate(logs):
            train = [log for j, log in enumerate(logs) if j != i] + list(extra)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", FitWarning)  # a failed fold scores nothing
                result = fit(train, **opts)
            score = fold_score(result, held, horizon=horizon, spacing=spacing, substeps=opts.get("substeps"))
            scores[name].append(score)
            if callback is not None:
                callback(name, runs[i], score)
    per_output = {name: _per_output(s) for name, s in scores.items()}
    mean = {name: float(np.mean([v for d in s for v in d.values()])) if all(s) else float("-inf")
            for name, s in scores.items()}
    top = max(mean.values())
    if not math.isfinite(top):
        raise EstimationError("no candidate gave a usable fit on every fold; scores: "
                              + "; ".join(f"{n}: {s}" for n, s in scores.items()))
    best = next(n for n in options if mean[n] >= top - tie)
    refit = fit(list(logs) + list(extra), **options[best])
    return CrossValidation(candidates=options, scores=scores, mean=mean, per_output=per_output, best=best,
                           refit=refit, runs=runs, horizon=horizon, spacing=spacing, tie=tie)


def _check_options(options: dict[str, dict[str, Any]]) -> None:
    """Reject an option :func:`fit` does not take (listing those it does)."""
    valid = set(inspect.signature(fit).parameters) - {"logs", "callback"}
    for name, opts in options.items():
        bad = sorted(set(opts) - valid)
        if bad:
            raise EstimationError(f"candidate {name!r}: unknown fit option(s) {bad}; valid: {', '.join(sorted(valid))}")


def _per_output(folds: list[dict[str, float]]) -> dict[str, float]:
    names = [n for n in (folds[0] if folds else {}) if all(n in d for d in folds)]
    return {n: float(np.mean([d[n] for d in folds])) for n in names}
