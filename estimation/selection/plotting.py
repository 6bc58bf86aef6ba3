"""Figure of a cross-validation: every candidate's prediction fit on each held-out run and test
run, the references beside them, the chosen candidate marked."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lfjc_opt.plotting import figure_axes, require_drawable


def _run_mean(scores: dict[str, float]) -> float:
    """Mean fit (%) over the outputs of one run's `scores`; nan where the fold failed."""
    return float(np.mean(list(scores.values()))) if scores else math.nan


def plot_cross_validation(cv: Any, axes: Any = None) -> Any:
    """Grouped bars: per held-out run (then per test run, apart), each candidate's and each
    reference's prediction fit (%, the mean over the outputs), its mean over the held-out runs
    in the legend, the chosen candidate's bars edged in black; a failed fold is marked by a
    cross at 0.

    Parameters
    ----------
    cv
        The :class:`estimation.selection.scores.CrossValidation` (:func:`estimation.selection.crossval.cross_validate`).
    axes
        A matplotlib Axes to draw into; a new figure when None.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    EmptyResultError
        When `cv` has no candidate or no held-out run.
    """
    require_drawable(len(cv.candidates), "the cross-validation's list of candidates")
    require_drawable(len(cv.runs), "the cross-validation's list of held-out runs")
    fig, grid = figure_axes(axes, 1, 1, figsize=(max(7.0, 1.6 * (len(cv.runs) + len(cv.test_runs)) + 3.0), 4.8))
    ax = grid[0, 0]
    rows = [(name, cv.scores[name], cv.test_scores[name], False) for name in cv.candidates]
    rows += [(name, folds, cv.reference_test[name], True) for name, folds in cv.references.items()]
    runs = list(cv.runs) + [f"test {r}" for r in cv.test_runs]
    width = 0.8 / len(rows)
    x = np.arange(len(runs), dtype=float)
    for k, (name, folds, tests, reference) in enumerate(rows):
        values = np.array([_run_mean(d) for d in list(folds) + list(tests or [{}] * len(cv.test_runs))])
        mean = cv.mean.get(name, float(np.nanmean(values[:len(cv.runs)])) if np.isfinite(values).any() else -math.inf)
        what = "reference" if reference else ("chosen" if name == cv.best else "candidate")
        label = f"{name} ({what}): mean {mean:.1f} %" if math.isfinite(mean) else f"{name} ({what}): a fold failed"
        where = x - 0.4 + width * (k + 0.5)
        ok = np.isfinite(values)
        ax.bar(where[ok], values[ok], width=width * 0.92, color=f"C{k}", label=label,
               hatch="//" if reference else None, edgecolor="k" if name == cv.best and not reference else f"C{k}",
               linewidth=1.6 if name == cv.best and not reference else 0.5)
        if (~ok).any():
            ax.plot(where[~ok], np.zeros(int((~ok).sum())), "x", color=f"C{k}", ms=9, mew=2,
                    label=f"{name}: fit failed on that run")
    if cv.test_runs:
        ax.axvline(len(cv.runs) - 0.5, color="0.4", lw=0.9, ls=":")
    ax.axhline(0.0, color="0.3", lw=0.6)
    ax.set_xticks(x, runs)
    ax.set_xlabel("held-out run" + (" | test runs (never used to choose)" if cv.test_runs else ""))
    ax.set_ylabel("prediction fit (%), mean over the outputs")
    ax.set_title(f"Cross-validation: {cv.horizon:g} s-ahead prediction fit every {cv.spacing:g} s "
                 f"on each held-out run", fontsize=10)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
    fig.tight_layout()
    return fig
