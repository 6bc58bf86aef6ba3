"""Validation of a model on a held-out log: free-run fit and k-step-ahead prediction fit."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from lfjc_opt.integrate import rk4_sample, substeps_for
from lfjc_opt.log import Log
from lfjc_opt.model import STATE_NAMES, check_input_kind, parameter_vector
from lfjc_opt.parameters import Parameters
from lfjc_opt.simulate import saturate
from lfjc_opt.validation import require_positive

from estimation.errors import EstimationError, FitWarning
from estimation.fit import fit
from estimation.result import FitResult, fit_percent
from estimation.states import measured_states

__all__ = ["Validation", "validate", "PREDICTION_HORIZON"]

#: Prediction horizon of the "0.2 s-ahead prediction fit" (s).
PREDICTION_HORIZON = 0.2


@dataclass(frozen=True)
class Validation:
    """A model against a log it was not fitted to.

    Attributes
    ----------
    free_run_fit : per output, the fit (%) of a simulation over the whole log from its initial
        state, itself fitted by least squares with the model's parameters held.
    prediction_fit : per output, the fit (%) of `horizon`-ahead predictions: from the state
        estimated at every `stride`-th sample, simulate `horizon` s with the logged input and
        compare with the log.
    horizon : prediction horizon (s).
    free_run : (N, 4) the simulated states.
    """

    free_run_fit: dict[str, float]
    prediction_fit: dict[str, float]
    horizon: float
    free_run: np.ndarray = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        """``{"free_run_fit": {...}, "prediction_fit": {...}, "horizon": s}``."""
        return {"free_run_fit": dict(self.free_run_fit), "prediction_fit": dict(self.prediction_fit),
                "horizon": self.horizon}


@lru_cache(maxsize=16)
def _predictor(Ts: float, substeps: int, steps: int, count: int, input: str, clamp: bool, v_coulomb: float) -> ca.Function:
    """``P(x0s[4, count], U[1, steps*count], p) -> x(t0 + steps Ts)[4, count]`` for `count` starts."""
    F = rk4_sample(Ts, substeps, input, clamp_cart=clamp, v_coulomb=v_coulomb)
    x0 = ca.MX.sym("x0", 4)
    u = ca.MX.sym("u", 1, steps)
    p = ca.MX.sym("p", 9)
    X = F.mapaccum(steps)(x0, u, p)
    return ca.Function("last", [x0, u, p], [X[:, -1]]).map(count, "serial")


def validate(model: FitResult | Parameters, log: Log, *, horizon: float = PREDICTION_HORIZON,
             stride: int = 10, outputs: tuple[str, ...] | None = None, input: str | None = None,
             clamped: bool | None = None, substeps: int | None = None) -> Validation:
    """How well `model` predicts `log`: free-run fit and `horizon`-ahead prediction fit (%).

    Parameters
    ----------
    model
        A usable `FitResult` (its rig, input kind and clamping are used) or a `Parameters`.
    log
        A held-out log, with at least one of ``xc, x2, dxc, dx2``.
    horizon
        Prediction horizon (s).
    stride
        Start a prediction every `stride` samples.
    outputs
        Signals to score; all the log has when None.
    input, clamped
        Override the input kind (``"voltage"`` when `model` is a Parameters) and clamping.
    substeps
        RK4 substeps per sample (see `lfjc_opt.integrate.substeps_for`, the default).

    Returns
    -------
    Validation

    Raises
    ------
    EstimationError
        An unusable fit, a horizon longer than the log, or outputs the log lacks.
    """
    if isinstance(model, FitResult):
        params = model.to_parameters()
        input = model.input if input is None else input
        clamped = model.clamped if clamped is None else clamped
    else:
        params = model
    input = check_input_kind("voltage" if input is None else input)
    clamped = bool(clamped)
    names = log.signals if outputs is None else tuple(outputs)
    missing = [n for n in names if getattr(log, n, None) is None]
    if missing:
        raise EstimationError(f"log {log.name!r} has no {', '.join(missing)}; it has {', '.join(log.signals)}")
    steps = int(round(require_positive("horizon", horizon) / log.Ts))
    if int(stride) != stride or stride < 1:
        raise EstimationError(f"stride must be a positive integer, got {stride!r}")
    if steps < 1 or steps >= log.n:
        raise EstimationError(f"horizon {horizon} s is {steps} samples; the log has {log.n}")
    rows = [STATE_NAMES.index(n) for n in names]
    X = measured_states(log)
    u = saturate(log.vm, params.v_max) if input == "voltage" else log.vm
    substeps = substeps_for(log.Ts, params) if substeps is None else substeps
    with warnings.catch_warnings():
        # Only the initial state is fitted, from the measured one, by a monotone descent: even
        # when it stops at its iteration limit (stick-slip) the state is no worse than measured.
        warnings.simplefilter("ignore", FitWarning)
        # its simulated trajectory is the free run from the fitted initial state
        free_run = fit(log, params, (), experiment="driven" if np.any(log.vm != 0.0) else "free-oscillation",
                       clamped=clamped, outputs=names, input=input, substeps=substeps).simulated[0]
    starts = np.arange(0, log.n - steps, stride)
    predictor = _predictor(log.Ts, substeps, steps, starts.size, input, clamped, params.v_coulomb)
    U = u[starts[:, None] + np.arange(steps)[None, :]].reshape(1, -1)
    predicted = np.asarray(predictor(X[starts].T, U, parameter_vector(params)).full()).T
    measured = X[starts + steps]
    return Validation(
        free_run_fit={n: fit_percent(getattr(log, n), free_run[:, r]) for n, r in zip(names, rows)},
        prediction_fit={n: fit_percent(measured[:, r], predicted[:, r]) for n, r in zip(names, rows)},
        horizon=steps * log.Ts, free_run=free_run)
