"""Choosing a fit's configuration by leave-one-run-out cross-validation on the prediction metric.

Each candidate is a set of :func:`estimation.fitting.least_squares.fit` options. For every run in turn, the
candidate is fitted on the other runs (and on any `extra` logs that are never scored) and
scored on the held-out run by the `horizon`-ahead prediction fit of
:func:`estimation.fitting.prediction.prediction_fit`. The candidate with the best mean score over all
held-out run-outputs wins and is refitted on every run; candidates within `tie` points of the
best count as equal, and the first of them in the given order wins (list the simpler, more
physical configurations first). Nothing is chosen by one run's score.

Frequency-response `points` (a lab set's sine runs) refine every fold's fit
(:func:`estimation.frequency.refine.with_frequency_points`); they are never scored.

`test` runs are scored apart by each candidate fitted on all runs, and never used to choose:
what a new recording of the rig would score. `references` are models scored the same way
without being fitted (a yardstick, e.g. a hand-identified model).

The fits run on an executor of ``lfjc_opt.parallel.executors`` (a process pool by default);
the scores do not depend on which, nor on the worker count. A candidate that is another with
only the saturation ``u_sat`` or the breakaway excesses ``dFstatic1``, ``dFstatic2`` freed
besides (:func:`follows`) starts, on every fold, from that one's fit on the same runs (for the
saturation, the fit without one its scan begins with; :func:`estimation.fitting.least_squares.fit`'s
``start``), in the same process after it (:func:`chained`); the fit of the first candidate on
all runs, which is the refit when it wins, runs beside the folds. `fallback` candidates are fitted only when no candidate gives a usable fit on every fold.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from estimation.errors import EstimationError, FitWarning
from estimation.fitting.least_squares import fit
from estimation.fitting.options import EXCESSES
from estimation.fitting.prediction import PREDICTION_HORIZON, WINDOW_SPACING, moving_outputs, prediction_fit
from estimation.fitting.recipe import RECIPE_FIELDS, Recipe
from estimation.frequency.measure import Measurement
from estimation.frequency.refine import with_frequency_points
from estimation.results.fit_result import FitResult
from estimation.selection.options import WORKERS_PER_CORE
from estimation.selection.scores import CrossValidation, mean_score
from lfjc_opt.checks import require_nonnegative
from lfjc_opt.errors import CompilationWarning, ExecutorError, LfjcError
from lfjc_opt.io.log import Log
from lfjc_opt.model.integrate import substeps_for
from lfjc_opt.parallel.executors import Executor, ProcessPool, WorkerLost, default_workers
from lfjc_opt.rig.rig_model import RigModel

__all__ = ["cross_validate", "fold_score"]

#: Mean scores (%) closer than this to the best are a tie, settled by the candidates' order:
#: the spread of a mean over a few runs is larger than this.
TIE = 0.25
#: What the fit on every run is called in a candidate's failures.
ALL_RUNS = "fit on all runs"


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


@dataclass(frozen=True)
class Fold:
    """One fit of a cross-validation: `options` fitted on `train`, scored on `scored`.

    `held` holds the indices of the held-out runs (one run, or a whole group of them); None for
    the fit on all runs, scored on the test runs, whose whole result travels back (it may become
    the refit); otherwise only its scores. `points`, when given, refine the fit
    (:func:`estimation.frequency.refine.with_frequency_points`).
    """

    candidate: str
    options: dict[str, Any]
    train: tuple[Log, ...]
    scored: tuple[Log, ...]
    horizon: float
    spacing: float
    held: tuple[int, ...] | None
    points: Measurement | None = None


@dataclass(frozen=True)
class FoldOutcome:
    """What a :class:`Fold` gave: one score dict per scored log (empty ones when the fit failed),
    why it failed ("" when usable), its CPU seconds, the compiler warnings it met, and the fit
    itself when the fold asked to keep it."""

    scores: tuple[dict[str, float], ...]
    failure: str
    seconds: float
    warnings: tuple[str, ...] = ()
    result: FitResult | None = None


def fit_with_points(train: Sequence[Log], options: Mapping[str, Any],
                    points: Measurement | None, start: FitResult | None = None) -> FitResult:
    """`options` fitted on `train` (from the earlier fit `start` of the same runs when given),
    refined by the frequency-response `points` when the fit is usable and there are any."""
    result = fit(list(train), **options) if start is None else fit(list(train), **options, start=start)
    return with_frequency_points(result, points) if points is not None and result.usable else result


def run_fold(fold: Fold, start: FitResult | None = None) -> FoldOutcome:
    """Fit and score `fold` (what an executor's worker runs), from the earlier fit `start` of
    the same runs when given. A fit that is not usable, or that refuses its input (an
    :class:`lfjc_opt.errors.LfjcError`), scores nothing and says why. The outcome holds the fit
    when the fold holds nothing out."""
    return _fold(fold, start)[0]


def run_chain(folds: Sequence[Fold]) -> tuple[FoldOutcome, ...]:
    """:func:`run_fold` of each of `folds` (a chain of :func:`chained`: the same runs), in
    order, each after the first started from the first's fit when that is usable (else as
    it is); their outcomes, in order."""
    outcome, result = _fold(folds[0], None)
    start = result if result is not None and result.usable else None
    return (outcome,) + tuple(_fold(fold, start)[0] for fold in folds[1:])


def _fold(fold: Fold, start: FitResult | None) -> tuple[FoldOutcome, FitResult | None]:
    """:func:`run_fold`'s outcome and the fit itself (None when it refused its input)."""
    cpu = time.process_time()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("ignore", FitWarning)  # the reason is recorded below
        warnings.simplefilter("always", CompilationWarning)
        try:
            result = fit_with_points(fold.train, fold.options, fold.points, start)
        except LfjcError as exc:
            return FoldOutcome(tuple({} for _ in fold.scored), str(exc), time.process_time() - cpu), None
    scores = tuple(fold_score(result, log, horizon=fold.horizon, spacing=fold.spacing,
                              substeps=fold.options.get("substeps")) for log in fold.scored)
    found = tuple(dict.fromkeys(str(w.message) for w in caught if issubclass(w.category, CompilationWarning)))
    return FoldOutcome(scores, result.why_unusable(), time.process_time() - cpu, found,
                       result if fold.held is None else None), result


#: Parameters a candidate may free besides another's and still start from that one's fit of
#: the same runs, each with the options it may set besides: at their starts the model is the
#: other's (no saturation within the commands; a breakaway excess at its start, by default 0).
FOLLOWERS = {"u_sat": (), **dict.fromkeys(EXCESSES, ("v_stribeck",))}


def follows(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    """Whether the fit options `b` are `a`'s with only :data:`FOLLOWERS` appended to
    ``also_free`` (none of them free in `a`) and the options those allow: a fit of `b`
    starts from a usable fit of `a` on the same runs."""
    base, extra = tuple(a.get("also_free", ())), tuple(b.get("also_free", ()))
    added = extra[len(base):]
    if extra[:len(base)] != base or not added or any(n not in FOLLOWERS for n in added) \
            or set(added) & (set(a.get("free", ())) | set(base)):
        return False
    allowed = {"also_free"} | {k for n in added for k in FOLLOWERS[n]}
    return all(a.get(k) == b.get(k) for k in (set(a) | set(b)) - allowed)


def chained(folds: Sequence[Fold]) -> list[tuple[int, ...]]:
    """`folds` (indices) in chains for :func:`run_chain`: a fold whose options :func:`follows`
    another's (on the same runs, the same held out, no frequency points) follows that one,
    whose fit starts it; every other fold is a chain of its own. In the order of the chains'
    first folds."""
    def same(a: Fold, b: Fold) -> bool:
        return a.points is None and b.points is None and a.held == b.held \
            and [id(log) for log in a.train] == [id(log) for log in b.train] \
            and [id(log) for log in a.scored] == [id(log) for log in b.scored]
    after: dict[int, int] = {}
    for j, b in enumerate(folds):
        head = next((i for i, a in enumerate(folds) if i != j and i not in after and same(a, b)
                     and follows(a.options, b.options)), None)
        if head is not None:
            after[j] = head
    return [(i,) + tuple(j for j, h in after.items() if h == i) for i in range(len(folds)) if i not in after]


def reference_scores(model: RigModel, log: Log, horizon: float, spacing: float) -> dict[str, float]:
    """The prediction fit (%) per position output of the rig `model` (not fitted) on `log`."""
    return prediction_fit(model.params, log, horizon=horizon, spacing=spacing, input=model.input,
                          substeps=substeps_for(log.Ts, model.params))


def cross_validate(logs: Sequence[Log], candidates: Mapping[str, Mapping[str, Any]], *,
                   extra: Sequence[Log] = (), test: Sequence[Log] = (),
                   references: Mapping[str, RigModel] | None = None, horizon: float = PREDICTION_HORIZON,
                   spacing: float = WINDOW_SPACING, tie: float = TIE,
                   callback: Callable[[int, int, str, str, dict[str, float]], None] | None = None,
                   common: Mapping[str, Any] | None = None, executor: Executor | None = None,
                   groups: Sequence[str] | None = None,
                   points: Measurement | None = None,
                   fallback: Mapping[str, Mapping[str, Any]] | None = None) -> CrossValidation:
    """Leave-one-run-out (or leave-one-group-out) cross-validation of fit configurations on the
    prediction metric.

    Parameters
    ----------
    logs
        At least two runs in which a cart moves; each is held out in turn. A run in which no
        cart moves measurably (its friction held them: nothing to predict) is in every fit and
        never scored (named in the result's `still`).
    candidates
        Name -> a :class:`estimation.fitting.recipe.Recipe`, or :func:`estimation.fitting.least_squares.fit`
        keyword options (``params``, ``free``, ``objective``, ``v_coulomb``, ``horizon``, ...),
        applied over `common`; in the tie order.
    extra
        Logs added to every training set and never scored (e.g. a run of another experiment).
    test
        Runs scored apart, by every candidate fitted on all `logs` (and `extra`); never used to
        choose.
    references
        Name -> a rig model (its values and input kind) scored on every run and test run as
        it is, beside the candidates; never chosen.
    horizon, spacing
        The prediction metric's window length and spacing (s), as
        :func:`estimation.fitting.prediction.prediction_fit`.
    tie
        Means within this many points (%) of the best are equal; the first such candidate wins.
    callback
        ``callback(done, total, candidate, what, scores)`` after each fit that scores a run
        (progress; not the fit on all runs without test runs, the refit): `what` it was
        (``"held out RUN"``, or the fit on all runs and its first test run), `scores` on that
        run (empty when the fit failed).
    common
        Fit options shared by all candidates (each candidate's own take precedence).
    executor
        Where the fits run (``lfjc_opt.parallel.executors``); None: a process pool of one
        worker per chain of fits (a fold's fit and those that start from it), at most
        ``estimation.selection.options.WORKERS_PER_CORE`` per core, closed at the end.
        The scores are the same on any.
    groups
        One label per run of `logs` (a controller, an amplitude): each fold then holds out a
        whole group, fitted on the others, so the choice rewards extrapolating to a regime the
        fit has not seen; None: every run is its own group (leave-one-run-out). At least two
        groups.
    points
        The frequency response of sine runs (:func:`estimation.frequency.measure.measure`)
        that refines every fit, the folds' and the refit
        (:func:`estimation.frequency.refine.with_frequency_points`); never scored.
    fallback
        Candidates as `candidates`, fitted only when none of those gives a usable fit on every
        fold (another model class for a rig the preferred ones cannot fit; named in the
        result's `fallback`), then compared with them, after them in the tie order.

    Returns
    -------
    CrossValidation
        Per candidate, the scores of every fold and test run; the best candidate and its refit
        on all runs.

    Raises
    ------
    EstimationError
        Fewer than two runs, no candidates, an option `fit` does not take, a fallback named as
        a candidate, a reference whose input kind is not the fits', or no candidate (nor
        fallback) whose every fold gave a usable fit.

    Examples
    --------
    >>> from dataclasses import replace
    >>> from lfjc_opt import InProcess, Parameters, synthesize
    >>> from estimation import cross_validate
    >>> runs = [replace(synthesize("prbs", duration=2.0, amplitude=1.0, seed=s), name=f"run {s}") for s in (1, 2)]
    >>> scores = cross_validate(runs, {"Ks": {"free": ("Ks",), "params": Parameters(Ks=140.0)}}, executor=InProcess())
    >>> scores.best
    'Ks'
    """
    logs, extra, test = tuple(logs), tuple(extra), tuple(test)
    others = [f"{type(log).__name__} {log!r}"[:80] for log in logs + extra + test if not isinstance(log, Log)]
    if others:
        raise EstimationError(f"cross-validation takes Log objects (read files with lfjc_opt.read_log), got {others[0]}")
    if len(logs) < 2:
        raise EstimationError(f"cross-validation needs at least two Logs to hold out in turn, got {len(logs)}")
    if len({id(log) for log in logs + extra + test}) < len(logs + extra + test):
        raise EstimationError("a Log is given twice: each run counts once (a fold would score a run on itself, "
                              "a test run would be fitted)")
    if not candidates:
        raise EstimationError("cross-validation needs at least one candidate configuration")
    require_nonnegative("tie", tie, EstimationError)
    still = tuple(i for i, log in enumerate(logs) if not moving_outputs(log, horizon, spacing))
    still_runs = tuple(_names(logs, "run")[i] for i in still)
    if still:  # nothing to predict: in every fit (its friction held the carts), never scored
        groups = None if groups is None else [g for i, g in enumerate(groups) if i not in still]
        extra += tuple(logs[i] for i in still)
        logs = tuple(log for i, log in enumerate(logs) if i not in still)
        if len(logs) < 2:
            raise EstimationError(f"cross-validation needs at least two runs in which a cart moves measurably; "
                                  f"{len(still)} of {len(logs) + len(still)} held their carts throughout")
    runs = _names(logs, "run")
    test_runs = _names(test, "test run")
    options, spare = _with_common(candidates, common), _with_common(fallback or {}, common)
    if set(options) & set(spare):
        raise EstimationError(f"{', '.join(map(repr, sorted(set(options) & set(spare))))} is both a candidate and a "
                              "fallback: name each once")
    _check_options({**options, **spare})
    references = dict(references or {})
    _check_references(references, {**options, **spare})
    held_out = _held_out(logs, groups)
    folds, outcomes = _fit_candidates(options, logs, extra, test, held_out, horizon, spacing, points, executor,
                                      callback, runs)
    scores, failures = _scores_and_failures(options, folds, outcomes, runs, len(logs))
    mean = {name: mean_score(s) for name, s in scores.items()}
    tried: tuple[str, ...] = ()
    if spare and not any(math.isfinite(m) for m in mean.values()):  # the preferred ones cannot fit this rig
        more = _fit_candidates(spare, logs, extra, test, held_out, horizon, spacing, points, executor, callback, runs)
        folds, outcomes, options, tried = folds + more[0], outcomes + more[1], {**options, **spare}, tuple(spare)
        scores, failures = _scores_and_failures(options, folds, outcomes, runs, len(logs))
        mean = {name: mean_score(s) for name, s in scores.items()}
    said = [m for o in outcomes for m in o.warnings]
    top = max(mean.values())
    if not math.isfinite(top):
        raise EstimationError("no candidate gave a usable fit on every fold: "
                              + "; ".join(f"{n}: " + "; ".join(f"{w}: {r}" for w, r in failures[n].items())
                                          for n in options))
    best = next(n for n in options if mean[n] >= top - tie)
    whole = {f.candidate: o.result for f, o in zip(folds, outcomes) if f.held is None}
    kept = whole.get(best)
    if kept is None:  # a candidate that follows another starts from that one's fit on all runs
        head = next((n for n, o in options.items() if points is None and follows(o, options[best])), None)
        start = whole.get(head) if head is not None else None
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", CompilationWarning)
            kept = fit_with_points(logs + extra, options[best], points,
                                   start if start is not None and start.usable else None)
        for w in caught:  # the compiler's said once below, with the workers'; the others as they were
            if issubclass(w.category, CompilationWarning):
                said.append(str(w.message))
            else:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    for message in dict.fromkeys(said):  # once each, however many processes met it
        warnings.warn(message, CompilationWarning, stacklevel=2)
    return CrossValidation(
        candidates=options, scores=scores, failures=failures, test_runs=test_runs,
        test_scores={name: [dict(d) for f, o in zip(folds, outcomes) if f.held is None and f.candidate == name
                            for d in o.scores] for name in options},
        references={name: [reference_scores(m, log, horizon, spacing) for log in logs] for name, m in references.items()},
        reference_test={name: [reference_scores(m, log, horizon, spacing) for log in test]
                        for name, m in references.items()},
        seconds={name: sum(o.seconds for f, o in zip(folds, outcomes) if f.candidate == name and f.scored)
                 for name in options},
        best=best, refit=kept, runs=runs, horizon=horizon, spacing=spacing, tie=tie,
        groups=None if groups is None else tuple(str(g) for g in groups), extra=_names(extra, "extra log"),
        still=still_runs, fallback=tried,
        recipe=dict({**candidates, **(fallback or {})}[best]))


def _with_common(candidates: Mapping[str, Mapping[str, Any]], common: Mapping[str, Any] | None) -> dict[str, dict[str, Any]]:
    """Each candidate's fit options over the `common` ones (its own take precedence)."""
    return {str(name): {**dict(common or {}), **(opts.changed() if isinstance(opts, Recipe) else dict(opts))}
            for name, opts in candidates.items()}


def _fit_candidates(options: dict[str, dict[str, Any]], logs: tuple[Log, ...], extra: tuple[Log, ...],
                    test: tuple[Log, ...], held_out: list[tuple[int, ...]], horizon: float, spacing: float,
                    points: Measurement | None, executor: Executor | None,
                    callback: Callable[[int, int, str, str, dict[str, float]], None] | None,
                    runs: tuple[str, ...]) -> tuple[list[Fold], list[FoldOutcome]]:
    """The folds of the candidates `options` and their outcomes, in order: the fits on all runs
    first (the longest): every candidate's with test runs to score, else the first
    candidate's alone (the refit when it wins, as it does on a tie), scored on none; then each
    candidate's fold of each of `held_out`."""
    folds = [Fold(name, opts, logs + extra, test, horizon, spacing, None, points)
             for name, opts in (options.items() if test else list(options.items())[:1])]
    folds += [Fold(name, opts, tuple(log for i, log in enumerate(logs) if i not in held) + extra,
                   tuple(logs[i] for i in held), horizon, spacing, held, points)
              for name, opts in options.items() for held in held_out]
    return folds, _run(folds, executor, callback, runs)


def _scores_and_failures(options: dict[str, dict[str, Any]], folds: list[Fold], outcomes: list[FoldOutcome],
                         runs: tuple[str, ...], n_runs: int) -> tuple[dict[str, list[dict[str, float]]],
                                                                       dict[str, dict[str, str]]]:
    """Per candidate of `options`, its score dict on each of the `n_runs` held-out runs, and what
    failed (``"held out RUN"`` or the fit on all runs scored on test runs) and why."""
    by_run: dict[tuple[str, int], dict[str, float]] = {
        (f.candidate, i): s for f, o in zip(folds, outcomes) if f.held is not None for i, s in zip(f.held, o.scores)}
    scores = {name: [by_run[name, i] for i in range(n_runs)] for name in options}
    failures: dict[str, dict[str, str]] = {name: {} for name in options}
    for f, o in zip(folds, outcomes):
        if o.failure and (f.held is not None or f.scored):  # the refit's own is said with it
            failures[f.candidate][ALL_RUNS if f.held is None else _held_label(runs, f.held)] = o.failure
    return scores, failures


def _held_out(logs: tuple[Log, ...], groups: Sequence[str] | None) -> list[tuple[int, ...]]:
    """The runs each fold holds out: one run each, or each group's runs (`groups`: a label per log)."""
    if groups is None:
        return [(i,) for i in range(len(logs))]
    labels = [str(g) for g in groups]
    if len(labels) != len(logs):
        raise EstimationError(f"groups: one label per run ({len(logs)}), got {len(labels)}")
    distinct = list(dict.fromkeys(labels))
    if len(distinct) < 2:
        raise EstimationError(f"groups: at least two groups to hold out in turn, got {distinct}")
    return [tuple(i for i, g in enumerate(labels) if g == label) for label in distinct]


def _held_label(runs: tuple[str, ...], held: tuple[int, ...]) -> str:
    """How a fold is named in progress lines and failures: ``held out RUN[, RUN]``."""
    return "held out " + ", ".join(runs[i] for i in held)


def _names(logs: tuple[Log, ...], kind: str) -> tuple[str, ...]:
    return tuple(log.name or f"{kind} {i + 1}" for i, log in enumerate(logs))


def _run(folds: list[Fold], executor: Executor | None,
         callback: Callable[[int, int, str, str, dict[str, float]], None] | None,
         runs: tuple[str, ...]) -> list[FoldOutcome]:
    """Every fold's outcome, in order, from `executor` (a pool of its own when None, closed
    here), the folds in their chains (:func:`chained`)."""
    own = executor is None
    chains = chained(folds)
    chains.sort(key=len, reverse=True)  # the longest first (stable: in order otherwise)
    # one worker per chain (at most WORKERS_PER_CORE per core): no chain waits for another to end
    executor = ProcessPool(min(len(chains), WORKERS_PER_CORE * default_workers())) if own else executor
    outcomes: list[FoldOutcome | None] = [None] * len(folds)
    done, total = 0, sum(1 for fold in folds if fold.scored)  # a fit scored on no run is the refit: not counted
    try:
        for c, outcome in executor.map_unordered(run_chain, [tuple(folds[i] for i in chain) for chain in chains]):
            if isinstance(outcome, WorkerLost):
                outcome = tuple(FoldOutcome(tuple({} for _ in folds[i].scored), f"the worker process died ({outcome})",
                                            0.0) for i in chains[c])
            elif isinstance(outcome, BaseException):
                raise outcome
            for i, one in zip(chains[c], outcome):
                outcomes[i] = one
                if callback is not None and folds[i].scored:
                    done, held = done + 1, folds[i].held
                    what = f"{ALL_RUNS}, test {folds[i].scored[0].name}" if held is None else _held_label(runs, held)
                    callback(done, total, folds[i].candidate, what, one.scores[0])
    finally:
        if own:
            executor.close()
    finished = [o for o in outcomes if o is not None]
    if len(finished) != len(folds):
        raise ExecutorError(f"the executor returned {len(finished)} of {len(folds)} fits")
    return finished


def _check_options(options: dict[str, dict[str, Any]]) -> None:
    """Reject an option :func:`fit` does not take (listing those it does)."""
    valid = set(RECIPE_FIELDS) | {"params", "free", "start", "mask"}
    for name, opts in options.items():
        bad = sorted(set(opts) - valid)
        if bad:
            raise EstimationError(f"candidate {name!r}: unknown fit option(s) {bad}; valid: {', '.join(sorted(valid))}")


def _check_references(references: dict[str, RigModel], options: dict[str, dict[str, Any]]) -> None:
    """Reject a reference that is not a RigModel, or whose input kind is not the candidates'."""
    kinds = {opts.get("input", "voltage") for opts in options.values()}
    for name, model in references.items():
        if not isinstance(model, RigModel):
            raise EstimationError(f"reference {name!r} must be a RigModel (a rig and its input kind), "
                                  f"got {type(model).__name__}")
        if kinds != {model.input}:
            raise EstimationError(f"reference {name!r} is a {model.input}-input model, the candidates fit a "
                                  f"{' and '.join(sorted(kinds))} input: its scores would mean nothing beside theirs")
