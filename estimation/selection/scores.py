"""What a cross-validation found: every candidate's scores per held-out run, the test runs'
scores apart, the reference models', why a candidate failed, the choice and its refit."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from estimation.results.fit_result import FitResult

__all__ = ["CrossValidation"]


def mean_score(folds: Sequence[dict[str, float]]) -> float:
    """Mean (%) over every run and output of `folds` (one dict per run: output -> score);
    -inf when a run has no score (its fit failed) or there is none."""
    if not folds or not all(folds):
        return float("-inf")
    return float(np.mean([v for d in folds for v in d.values()]))


def _per_output(folds: Sequence[dict[str, float]]) -> dict[str, float]:
    """Output -> mean (%) over the runs that score it (a cart that did not move in a run has none)."""
    names = dict.fromkeys(n for d in folds for n in d)
    return {n: float(np.mean([d[n] for d in folds if n in d])) for n in names}


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


@dataclass(frozen=True)
class CrossValidation:
    """Leave-one-run-out scores of fit configurations, with runs scored apart.

    Attributes
    ----------
    candidates : name -> the fit options of each candidate (in the tie order).
    scores : name -> one dict per held-out run (in `runs` order): output -> prediction fit (%);
        an empty dict where the fold's fit failed.
    failures : name -> {what failed (``"held out RUN"`` or ``"fit on all runs"``): why}; empty for
        a candidate whose every fit was usable.
    test_runs : names of the test runs: scored by each candidate fitted on all `runs` (and the
        extra logs), never used to choose.
    test_scores : name -> one dict per test run (output -> %); empty dicts when that fit failed.
    references : name -> one dict per held-out run: a given model's scores (not fitted, not a
        candidate: a yardstick such as the lab group's hand model).
    reference_test : name -> the reference's scores on the test runs.
    seconds : name -> CPU seconds of the candidate's fits (all of them, in whichever process ran them).
    best : the first candidate (in the given order) whose `mean` is within `tie` of the highest.
    refit : the best candidate fitted on every run (and the extra logs).
    runs : names of the held-out runs, in order.
    horizon, spacing : the prediction metric's window length and spacing (s).
    tie : the margin (points of %) within which means count as equal.
    groups : per run, the group its fold held out with it (None: leave-one-run-out).
    recipe : the best candidate's own options (without those common to all): the recipe.
    extra : names of the logs in every fit and never scored (velocity-only runs, and the `still` ones).
    still : names of the runs in which no cart moved measurably (in every fit, never scored).
    fallback : the fallback candidates fitted because none of the others gave a usable fit on
        every fold (in `candidates` too); empty when they were not needed.
    """

    candidates: dict[str, dict[str, Any]]
    scores: dict[str, list[dict[str, float]]]
    failures: dict[str, dict[str, str]]
    test_runs: tuple[str, ...]
    test_scores: dict[str, list[dict[str, float]]]
    references: dict[str, list[dict[str, float]]]
    reference_test: dict[str, list[dict[str, float]]]
    seconds: dict[str, float]
    best: str
    refit: FitResult = field(repr=False)
    runs: tuple[str, ...]
    horizon: float
    spacing: float
    tie: float
    groups: tuple[str, ...] | None = None
    extra: tuple[str, ...] = ()
    recipe: dict[str, Any] = field(default_factory=dict)
    still: tuple[str, ...] = ()
    fallback: tuple[str, ...] = ()

    @property
    def mean(self) -> dict[str, float]:
        """Name -> mean score (%) over every held-out run and output (-inf if a fold failed)."""
        return {name: mean_score(s) for name, s in self.scores.items()}

    @property
    def per_output(self) -> dict[str, dict[str, float]]:
        """Name -> output -> mean over the held-out runs (%)."""
        return {name: _per_output(s) for name, s in self.scores.items()}

    @property
    def test_mean(self) -> dict[str, float]:
        """Name -> mean score (%) over the test runs and outputs (-inf if that fit failed; nan
        without test runs)."""
        return {name: mean_score(s) if s else math.nan for name, s in self.test_scores.items()}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: every candidate's options, scores, failures and time, the references,
        the best one and its refit (a mean that does not exist is null).

        Returns
        -------
        dict
            Plain JSON types.
        """
        def entry(folds: list[dict[str, float]], tests: list[dict[str, float]]) -> dict[str, Any]:
            return {"scores": folds, "mean": _finite(mean_score(folds)), "per_output": _per_output(folds),
                    "test_scores": tests, "test_mean": _finite(mean_score(tests)) if tests else None}

        return {"runs": list(self.runs), "groups": None if self.groups is None else list(self.groups),
                "extra": list(self.extra), "still": list(self.still), "fallback": list(self.fallback),
                "test_runs": list(self.test_runs), "horizon": self.horizon,
                "spacing": self.spacing, "tie": self.tie, "best": self.best,
                "candidates": {name: {"options": _jsonable(opts), **entry(self.scores[name], self.test_scores[name]),
                                      "failures": self.failures[name], "cpu_seconds": self.seconds[name]}
                               for name, opts in self.candidates.items()},
                "references": {name: entry(folds, self.reference_test[name]) for name, folds in self.references.items()},
                "refit": self.refit.to_dict()}

    def plot(self, axes: Any = None) -> Any:
        """Each candidate's and reference's prediction fit (%) per held-out run and test run as
        grouped bars, the chosen one edged (``estimation.selection.plotting.plot_cross_validation``).

        Parameters
        ----------
        axes : matplotlib.axes.Axes or None
            The Axes to draw into; a new figure when None.

        Returns
        -------
        matplotlib.figure.Figure
            The figure drawn into.
        """
        from estimation.selection.plotting import plot_cross_validation  # noqa: PLC0415  (it imports this module)

        return plot_cross_validation(self, axes)

    def recipe_text(self) -> str:
        """The picked recipe as the fit options that make it, one ``name=value`` each (what a
        script passes to :func:`estimation.fitting.least_squares.fit` to reproduce the refit).

        Returns
        -------
        str
            ``name=value`` pairs, ``", "``-joined (the rig and the free parameters left out).
        """
        shown = {k: v for k, v in _jsonable(self.recipe).items() if k not in ("params", "free")}
        return ", ".join(f"{k}={v!r}" for k, v in shown.items())

    def table(self) -> str:
        """The comparison, one line per candidate, best first, then the references: the mean
        over the held-out runs and outputs, per output, per run, the test runs apart and the
        fits' CPU time (%, s); a failed candidate's line says what failed and why.

        Returns
        -------
        str
            The table, a header line then one line per candidate and reference (the best marked ``*``).
        """
        outputs = list(dict.fromkeys(k for folds in self.scores.values() for d in folds for k in d))
        rows = [(name, self.scores[name], self.test_scores[name], self.seconds[name]) for name in self.candidates]
        rows.sort(key=lambda row: -mean_score(row[1]) if math.isfinite(mean_score(row[1])) else math.inf)
        rows += [(f"{name} (reference)", folds, self.reference_test[name], None)
                 for name, folds in self.references.items()]
        width = max(len(row[0]) for row in rows) + 2
        cells = " ".join(f"{o:>6s}" for o in outputs)
        header = f"{'':{width}s}{'mean':>8s}   {cells}  | " + " | ".join(f"{r:^{7 * len(outputs) - 1}s}" for r in self.runs)
        if self.test_runs:
            header += " | " + " | ".join(f"{'test ' + r:^{7 * len(outputs) - 1}s}" for r in self.test_runs)
        lines = [header + " | CPU s"]
        for name, folds, tests, seconds in rows:
            mark = "*" if name == self.best else " "
            head = f"{mark} {name:{width - 2}s}"
            mean = mean_score(folds)
            if not math.isfinite(mean):
                why = "; ".join(f"{what}: {reason}" for what, reason in self.failures.get(name, {}).items())
                lines.append(f"{head}  failed: {why or 'no score'}")
                continue
            per = _per_output(folds)
            text = f"{head}{mean:6.1f} %   " + " ".join(f"{per.get(o, math.nan):6.1f}" for o in outputs)
            text += "  | " + " | ".join(_scores(d, outputs) for d in folds)
            if self.test_runs:
                text += " | " + " | ".join(_scores(d, outputs) if d else f"{'failed':^{7 * len(outputs) - 1}s}"
                                           for d in tests)
            lines.append(text + (f" | {seconds:5.1f}" if seconds is not None else " |"))
        lines += [f"  {name}: {what} failed: {why}" for name in self.candidates if math.isfinite(mean_score(self.scores[name]))
                  for what, why in self.failures[name].items()]
        return "\n".join(lines)


def _scores(scores: dict[str, float], outputs: list[str]) -> str:
    return " ".join(f"{scores.get(o, math.nan):6.1f}" for o in outputs)


def _jsonable(options: dict[str, Any]) -> dict[str, Any]:
    """`options` with values JSON cannot hold (a rig, a log) as their repr."""
    return {k: (v if isinstance(v, (int, float, str, bool, type(None), list, tuple, dict)) else repr(v))
            for k, v in options.items()}
