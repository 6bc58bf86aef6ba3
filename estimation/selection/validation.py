"""Validation of a model on a held-out log: free-run fit and h-ahead prediction fit."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from estimation.errors import EstimationError
from estimation.fitting.least_squares import fit
from estimation.fitting.prediction import PREDICTION_HORIZON, WINDOW_SPACING, prediction_fit, window_steps
from estimation.results.fit_result import FitResult, fit_percent
from lfjc_opt.io.log import Log
from lfjc_opt.model.eom import STATE_NAMES, check_input_kind
from lfjc_opt.model.integrate import substeps_for
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.rig_model import RigModel

__all__ = ["Validation", "validate"]


@dataclass(frozen=True)
class Validation:
    """A model against a log it was not fitted to.

    Attributes
    ----------
    free_run_fit : per output, the fit (%) of a simulation over the whole log from its initial
        state, itself fitted by least squares with the model's parameters held.
    prediction_fit : per output, the `horizon`-ahead prediction fit (%) of
        :func:`estimation.fitting.prediction.prediction_fit`: from the measured state at every window
        start, `spacing` s apart, the predicted displacement over `horizon` s against the log's
        (empty for a log without positions: the windows start at the measured ones).
    horizon : prediction horizon (s).
    spacing : time between prediction windows (s).
    free_run : (N, 4) the simulated states.
    """

    free_run_fit: dict[str, float]
    prediction_fit: dict[str, float]
    horizon: float
    free_run: np.ndarray = field(repr=False)
    spacing: float = WINDOW_SPACING

    def to_dict(self) -> dict[str, Any]:
        """The JSON form.

        Returns
        -------
        dict
            ``{"free_run_fit": {...}, "prediction_fit": {...}, "horizon": s, "spacing": s}``: the fit
            (%) per output, the horizon and spacing (s).
        """
        return {"free_run_fit": dict(self.free_run_fit), "prediction_fit": dict(self.prediction_fit),
                "horizon": self.horizon, "spacing": self.spacing}


def model_settings(model: FitResult | RigModel | Parameters, input: str | None = None, clamped: bool | None = None,
                   input_limit: float | None = None) -> tuple[Parameters, str, bool, float | None]:
    """The rig, input kind, clamping and input limit a model is run with: a `FitResult`'s own
    (its limit kept only for its own input kind), a `RigModel`'s input kind (a rig file's), a
    `Parameters`' with a voltage input; unclamped and no limit unless the fit says otherwise.
    `input`, `clamped` and `input_limit` override them when given.

    Raises
    ------
    UnusableFitError, InputKindError, EstimationError
        An unusable fit (it has no fitted rig); an unknown input kind; an `input` other than a
        `RigModel`'s own (its numbers are in that kind's units).
    """
    if isinstance(model, FitResult):
        params = model.to_parameters()
        limit = model.input_limit if input in (None, model.input) else None
        input = model.input if input is None else input
        clamped = model.clamped if clamped is None else clamped
    elif isinstance(model, RigModel):
        if input is not None and input != model.input:
            raise EstimationError(f"input {input!r}, but {model.description}: its values are in that input's units")
        params, limit, input = model.params, None, model.input
    else:
        params, limit = model, None
    limit = limit if input_limit is None else float(input_limit)
    return params, check_input_kind("voltage" if input is None else input), bool(clamped), limit


def validate(model: FitResult | RigModel | Parameters, log: Log, *, horizon: float = PREDICTION_HORIZON,
             spacing: float = WINDOW_SPACING, outputs: tuple[str, ...] | None = None, input: str | None = None,
             clamped: bool | None = None, substeps: int | None = None,
             input_limit: float | None = None) -> Validation:
    """How well `model` predicts `log`: free-run fit and `horizon`-ahead prediction fit (%).

    Parameters
    ----------
    model
        A usable `FitResult` (its rig, input kind and clamping are used), a `RigModel` (a rig
        file's values with its input kind) or a `Parameters` (a voltage input by default).
    log
        A held-out log, with at least one of ``xc, x2, dxc, dx2``.
    horizon
        Prediction horizon (s).
    spacing
        Time between the starts of the prediction windows (s).
    outputs
        Signals to score; all the log has when None.
    input, clamped
        Override the input kind (``"voltage"`` when `model` is a Parameters) and clamping.
    substeps
        RK4 substeps per sample (see `lfjc_opt.model.integrate.substeps_for`, the default).
    input_limit
        Force input: the command's saturation (±, its units) before it acts, overriding a
        fit's; none for a Parameters when None (see ``model_settings``).

    Returns
    -------
    Validation

    Raises
    ------
    EstimationError
        An unusable fit, a horizon longer than the log, or outputs the log lacks.

    Examples
    --------
    >>> from lfjc_opt import Parameters, synthesize
    >>> from estimation import validate
    >>> check = validate(Parameters(Ks=140.0), synthesize("chirp", duration=3.0, amplitude=1.0))
    >>> {name: round(value) for name, value in check.prediction_fit.items()}
    {'xc': ..., 'x2': ...}
    """
    params, input, clamped, limit = model_settings(model, input, clamped, input_limit)
    names = log.signals if outputs is None else tuple(outputs)
    missing = [n for n in names if getattr(log, n, None) is None]
    if missing:
        raise EstimationError(f"log {log.name!r} has no {', '.join(missing)}; it has {', '.join(log.signals)}")
    steps, _ = window_steps(log, horizon, spacing)
    rows = [STATE_NAMES.index(n) for n in names]
    substeps = substeps_for(log.Ts, params) if substeps is None else substeps
    # Only the initial state is fitted: its simulated trajectory is the free run from it.
    free_run = fit(log, params, (), experiment="driven" if np.any(log.vm != 0.0) else "free-oscillation",
                   clamped=clamped, outputs=names, input=input, substeps=substeps,
                   input_limit=limit).simulated[0]
    return Validation(
        free_run_fit={n: fit_percent(getattr(log, n), free_run[:, r]) for n, r in zip(names, rows)},
        prediction_fit={} if log.xc is None and log.x2 is None else prediction_fit(
            params, log, horizon=horizon, spacing=spacing, input=input, clamped=clamped, substeps=substeps,
            outputs=names, input_limit=limit),
        horizon=steps * log.Ts, free_run=free_run, spacing=spacing)
