"""Several models against one log (MATLAB's ``compare``): the fit % of each per output, and a
figure of the measured outputs with each model's simulation or h-ahead predictions.

The scores are :func:`estimation.selection.validation.validate`'s: the free-run fit (the model
simulated over the whole log from an initial state fitted by least squares, as ``compare``
estimates it) and the `horizon`-ahead prediction fit (from the measured state at every window
start, the predicted displacement over `horizon` s against the measured one).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from estimation.errors import EstimationError
from estimation.fitting.prediction import PREDICTION_HORIZON, WINDOW_SPACING, predict_windows, window_steps
from estimation.results.fit_result import FitResult
from estimation.selection.validation import Validation, model_settings, validate
from lfjc_opt.io.log import Log, warn_input_kind
from lfjc_opt.model.eom import STATE_NAMES
from lfjc_opt.model.integrate import substeps_for
from lfjc_opt.plotting import figure_axes, log_title
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.rig_model import RigModel

__all__ = ["ModelComparison", "compare_models"]

_LABELS = {"xc": "xc (IP02 cart)", "x2": "x2 (load cart)", "dxc": "dxc (IP02 cart)", "dx2": "dx2 (load cart)"}


@dataclass(frozen=True)
class ModelComparison:
    """Models scored on one log.

    Attributes
    ----------
    log : the log.
    validations : per model name, its :class:`estimation.selection.validation.Validation`
        (both fits, the free run's states).
    horizon : the prediction horizon (s) when the comparison is by h-ahead prediction, None
        when by free-run simulation.
    spacing : time between prediction windows (s).
    predictions : with a `horizon`, per model, ``(starts (W,), predicted (W, H + 1, 4))``: the
        windows' start samples and predicted states (``estimation.fitting.prediction.predict_windows``).
    """

    log: Log
    validations: dict[str, Validation]
    horizon: float | None
    spacing: float = WINDOW_SPACING
    predictions: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, repr=False)

    @property
    def fit(self) -> dict[str, dict[str, float]]:
        """Per model, per output: the fit (%) by the comparison's measure (free run, or the
        `horizon`-ahead prediction)."""
        return {name: dict(v.free_run_fit if self.horizon is None else v.prediction_fit)
                for name, v in self.validations.items()}

    @property
    def measure(self) -> str:
        """What the fit % measures, in words."""
        if self.horizon is None:
            return "free-run simulation from a fitted initial state, fit = 100 (1 - |y - ŷ| / |y - mean y|)"
        return (f"{self.horizon:g} s-ahead prediction from the measured state every {self.spacing:g} s, "
                f"fit = 100 (1 - |dy - dŷ| / |dy|) of the displacement")

    def table(self) -> str:
        """The fit % per model (rows) and output (columns).

        Returns
        -------
        str
            The table, a header line then one line per model.
        """
        fits = self.fit
        outputs = [n for n in STATE_NAMES if any(n in f for f in fits.values())]
        width = max([5] + [len(n) for n in fits]) + 2
        lines = [f"{'model':<{width}}" + "".join(f"{o:>10}" for o in outputs)]
        for name, f in fits.items():
            lines.append(f"{name:<{width}}" + "".join(f"{f[o]:>8.2f} %" if o in f else f"{'-':>10}" for o in outputs))
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """``{"log", "horizon", "spacing", "measure", "fit": {model: {output: %}}, "models": {model:
        validation dict}}`` (JSON-ready).

        Returns
        -------
        dict
            Plain JSON types.
        """
        return {"log": self.log.name, "horizon": self.horizon, "spacing": self.spacing, "measure": self.measure,
                "fit": self.fit, "models": {n: v.to_dict() for n, v in self.validations.items()}}

    def plot(self, axes: Any = None) -> Any:
        """Each output measured (grey) and as each model simulates it (or, with a `horizon`,
        predicts it from the measured state: one window per `horizon` drawn), in mm or mm/s,
        the fit % in the legend, over the error (measured - model), then the input (V).

        Parameters
        ----------
        axes : sequence of matplotlib.axes.Axes or None
            Two Axes per output plus one for a driven log's input; a new figure when None.

        Returns
        -------
        matplotlib.figure.Figure
            The figure drawn into.
        """
        return _plot(self, axes)


def compare_models(log: Log, models: Mapping[str, FitResult | RigModel | Parameters], *, horizon: float | None = None,
                   spacing: float = WINDOW_SPACING, outputs: tuple[str, ...] | None = None,
                   input: str | None = None, clamped: bool | None = None, input_limit: float | None = None,
                   substeps: int | None = None) -> ModelComparison:
    """Score each of `models` on `log` (MATLAB's ``compare``).

    Parameters
    ----------
    log
        The log, with at least one of ``xc, x2, dxc, dx2``.
    models
        Name -> a usable `FitResult` (its input kind, clamping and input limit are used), a
        `RigModel` (a rig file with its input kind, :func:`lfjc_opt.rig.model_files.load_model`) or a
        `Parameters` (a voltage input unless `input` says otherwise), e.g. ``{"fitted": result,
        "handout": Parameters.handout()}``.
    horizon
        None: compare free-run simulations; a horizon (s): compare the `horizon`-ahead
        predictions (the cross-validation metric).
    spacing
        Time between prediction windows (s).
    outputs
        Signals to score; all the log has when None.
    input, clamped, input_limit
        Override each model's input kind, clamping and force-input limit (see
        ``estimation.selection.validation.model_settings``).
    substeps
        RK4 substeps per sample; from each rig's rates when None.

    Returns
    -------
    ModelComparison

    Raises
    ------
    EstimationError
        No models, an unusable fit, a horizon not shorter than the log, a prediction
        comparison of a log without positions, or outputs the log lacks.

    Warns
    -----
    InputKindWarning
        For a model whose input kind is not the one `log` states (:attr:`lfjc_opt.io.log.Log.input`).

    Examples
    --------
    >>> from lfjc_opt import Parameters, synthesize
    >>> from estimation import compare_models
    >>> log = synthesize("chirp", duration=3.0, amplitude=1.0)
    >>> scores = compare_models(log, {"true": Parameters(), "stiffer": Parameters(Ks=200.0)}, horizon=0.2)
    >>> sorted(scores.validations)
    ['stiffer', 'true']
    """
    if not models:
        raise EstimationError("compare_models needs at least one model (name -> FitResult or Parameters)")
    if horizon is not None and log.xc is None and log.x2 is None:
        raise EstimationError(f"log {log.name!r} has no positions, where the prediction windows start; compare "
                              "it by free-run simulation (no horizon)")
    validations, predictions = {}, {}
    for name, model in models.items():
        if not isinstance(model, (FitResult, RigModel, Parameters)):
            raise EstimationError(f"model {name!r} is a {type(model).__name__}, not a FitResult, RigModel or "
                                  "Parameters")
        try:
            params, kind, held, limit = model_settings(model, input, clamped, input_limit)
            warn_input_kind(log.input, kind, name, f"log {log.name!r}")
            validations[name] = validate(model, log, horizon=PREDICTION_HORIZON if horizon is None else horizon,
                                         spacing=spacing, outputs=outputs, input=input, clamped=clamped,
                                         substeps=substeps, input_limit=input_limit)
        except EstimationError as exc:
            raise EstimationError(f"model {name!r}: {exc}") from exc
        if horizon is not None:
            starts, _, predicted = predict_windows(params, log, horizon=horizon, spacing=spacing, input=kind,
                                                   clamped=held, input_limit=limit,
                                                   substeps=substeps or substeps_for(log.Ts, params))
            predictions[name] = (starts, predicted)
    return ModelComparison(log, validations, None if horizon is None else validations[name].horizon, spacing,
                           predictions)


def _plot(comparison: ModelComparison, axes: Any) -> Any:
    log = comparison.log
    fits = comparison.fit
    outputs = [n for n in STATE_NAMES if any(n in f for f in fits.values())]
    driven = bool(np.any(log.vm != 0.0))
    rows = 2 * len(outputs) + int(driven)
    fig, grid = figure_axes(axes, rows, 1, sharex=True, figsize=(9, 1.5 + 1.7 * rows),
                            gridspec_kw={"height_ratios": [3, 1.4] * len(outputs) + [1.6] * int(driven)})
    panels = list(grid[:, 0])
    every = 1
    if comparison.horizon is not None:
        steps, stride = window_steps(log, comparison.horizon, comparison.spacing)
        every = max(1, math.ceil(steps / stride))
    for j, name in enumerate(outputs):
        ax, ax_err = panels[2 * j], panels[2 * j + 1]
        row, unit = STATE_NAMES.index(name), "mm" if name in ("xc", "x2") else "mm/s"
        y = 1e3 * getattr(log, name)
        ax.plot(log.t, y, color="0.55", lw=2.4, label="measured")
        for i, (model, v) in enumerate(comparison.validations.items()):
            label = f"{model}: fit {fits[model][name]:.1f} %" if name in fits[model] else f"{model}: not scored"
            if comparison.horizon is None:
                pieces = [(np.arange(log.n), 1e3 * v.free_run[:, row])]
            else:
                starts, predicted = comparison.predictions[model]
                pieces = [(np.arange(k, k + predicted.shape[1]), 1e3 * predicted[w, :, row])
                          for w, k in list(enumerate(starts))[::every]]
            for n, (index, y_hat) in enumerate(pieces):
                ax.plot(log.t[index], y_hat, color=f"C{i}", lw=1.0, label=label if n == 0 else None)
                ax_err.plot(log.t[index], y[index] - y_hat, color=f"C{i}", lw=0.9)
        ax.set_ylabel(f"{_LABELS[name]} ({unit})")
        ax_err.set_ylabel(f"measured - model\n({unit})")
        ax_err.axhline(0.0, color="0.3", lw=0.6)
        ax.legend(loc="best", fontsize="small")
    if driven:
        panels[-1].plot(log.t, log.vm, color="0.3", lw=0.8)
        panels[-1].set_ylabel("input vm (V)")
    panels[-1].set_xlabel("time (s)")
    for ax in panels:
        ax.grid(True, alpha=0.3)
    how = ("free-run simulations from a fitted initial state" if comparison.horizon is None else
           f"{comparison.horizon:g} s-ahead predictions from the measured state, one window per "
           f"{comparison.horizon:g} s shown")
    panels[0].set_title(f"{log_title(log)}\nmeasured vs {how}", fontsize=10)
    fig.tight_layout()
    return fig
