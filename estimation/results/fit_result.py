"""The result of a least-squares fit: estimates, their uncertainty, fit quality, and the rig."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from estimation.errors import EstimationError, UnusableFitError
from estimation.fitting.prediction import (
    PREDICTION_HORIZON,
    WINDOW_SPACING,
    applied_input,
    predict_windows,
    prediction_fit,
)
from estimation.fitting.solver import sum_squares
from estimation.preprocessing.states import measured_states
from estimation.preprocessing.stops import Stop, detect_stops, stop_mask
from estimation.results.fitted import FittedModel
from estimation.results.record import FitRecord
from estimation.results.report import format_html, format_report, report_dict
from estimation.results.residuals import ResidualAnalysis, plot_fit, residual_analysis
from lfjc_opt.io.log import Log
from lfjc_opt.model.integrate import substeps_for
from lfjc_opt.rig.fit_info import FitInfo
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.rig_model import RigModel
from lfjc_opt.rig.sampling import sample_parameters, with_values
from lfjc_opt.simulation.plant import simulate_states as simulate_rig

__all__ = ["FitResult", "fit_percent", "to_parameters"]



def fit_percent(y: np.ndarray, y_hat: np.ndarray) -> float:
    """The fit ``100 (1 - |y - ŷ| / |y - mean y|)`` of `y_hat` to `y`; 100 is perfect.

    Parameters
    ----------
    y : numpy.ndarray
        (N,) the measured signal.
    y_hat : numpy.ndarray
        (N,) the model's, in the unit of `y`.

    Returns
    -------
    float
        The fit (%); a constant `y` gives 100 when matched exactly and -inf otherwise.
    """
    denominator = math.sqrt(sum_squares(y - np.mean(y)))
    error = math.sqrt(sum_squares(y - y_hat))
    if denominator == 0.0:
        return 100.0 if error == 0.0 else float("-inf")
    return 100.0 * (1.0 - error / denominator)


def to_parameters(base: Parameters, estimates: dict[str, float]) -> Parameters:
    """`base` with the `estimates` applied: Ks, Beq1, Beq2, Fcoul1, Fcoul2 as fields, Mc and
    Mc2 through ``Mc_offset`` / ``Mc2_offset`` (so ``result.Mc == estimates["Mc"]``).

    Parameters
    ----------
    base : Parameters
        The rig the fit started from.
    estimates : dict
        Parameter name -> value (SI units).

    Returns
    -------
    Parameters
        The fitted rig.
    """
    return with_values(base, estimates)


@dataclass(frozen=True, repr=False)
class FitResult(FitRecord):
    """A least-squares fit of the two-mass model to one or more logs: its record and the fitted model.

    Its attributes are those of :class:`FitRecord` (the estimates, their uncertainty, the fit
    per output, the status, the logs and the settings). ``print(result)`` gives the fit report
    (a table of the estimates, then the fit per output, cost, iterations and stop reason, and
    what makes the fit unusable when it is).
    """

    def to_parameters(self) -> Parameters:
        """The fitted rig: `params` with the estimates applied (what the MPC takes).

        Returns
        -------
        Parameters
            The fitted rig (SI units).

        Raises
        ------
        UnusableFitError
            When the fit is not `usable`: its status and the failed checks are named, and
            nothing is returned as fitted.
        """
        if not self.usable:
            raise UnusableFitError(f"the fit is not usable (status {self.status!r}): {self.why_unusable()}; "
                                   "refusing to return fitted parameters")
        return to_parameters(self.params, self.estimates)

    def to_model(self, name: str = "", logs: Sequence[str] | None = None) -> RigModel:
        """The fitted model with what it means and came from: the fitted rig (its friction law
        among its fields), the input kind and limit, and a :class:`lfjc_opt.rig.fit_info.FitInfo`
        (estimates, units, the robust covariance (the white one where it is not finite), fit %
        per output, objective and recipe, stops, toolkit version); ``to_model().save(path)``
        writes the fitted-model file every ``--params`` reads.

        Parameters
        ----------
        name
            The model's name (a file it is written to).
        logs
            What the logs were (file paths); their names when None.

        Returns
        -------
        RigModel
            The fitted rig, its input kind and limit, and its fit.

        Raises
        ------
        UnusableFitError
            When the fit is not `usable`.
        """
        fitted = self.to_parameters()
        cov, kind = self.robust_covariance, "robust"
        if not np.all(np.isfinite(cov)):
            cov, kind = self.white_covariance, "white"
        info = FitInfo(free=self.free, estimates=dict(self.estimates), units=self.units, covariance=cov,
                       covariance_kind=kind, fit_percent=dict(self.fit_percent),
                       logs=tuple(logs) if logs is not None else tuple(log.name for log in self.logs),
                       objective=str(self.settings.get("objective", "")), recipe=dict(self.settings),
                       status=self.status, stops=tuple(s.to_dict() for s in self.stops),
                       command_peak=max(float(np.max(np.abs(log.vm))) for log in self.logs) or None)
        return RigModel(fitted, self.input, name, self.input_limit if self.input == "force" else None, info)

    def sample(self, n: int, seed: int) -> list[Parameters]:
        """`n` rigs drawn from the fit's robust covariance around the estimates, truncated to
        physical values (:func:`lfjc_opt.rig.sampling.sample_parameters`); the same `seed` gives the
        same rigs.

        Parameters
        ----------
        n : int
            How many rigs.
        seed : int
            Seeds the draws.

        Returns
        -------
        list of Parameters
            The `n` rigs.

        Raises
        ------
        UnusableFitError
            When the fit is not `usable`.
        """
        fitted = self.to_parameters()
        mean = [self.estimates[k] for k in self.free]
        return sample_parameters(fitted, self.free, mean, self.robust_covariance, n, seed)

    def model(self) -> FittedModel:
        """The fitted rig as a model that simulates and predicts: a
        :class:`estimation.results.fitted.FittedModel` (a `Plant` at the logs' sample time and a CasADi
        Function ``f(x, u) -> dx/dt``). Raises `UnusableFitError` when the fit is not usable.

        Returns
        -------
        FittedModel
            The fitted rig, ready to simulate and predict.

        Raises
        ------
        UnusableFitError
            When the fit is not usable.
        """
        fitted = self.to_parameters()
        if not self.logs:
            raise EstimationError("the fit holds no logs, so no sample time for the model's Plant")
        return FittedModel(fitted, self.logs[0].Ts, input=self.input, clamped=self.clamped, substeps=self.substeps,
                           input_limit=self.input_limit)

    def simulate(self, log: Log, x0: Any = None) -> np.ndarray:
        """States (N, 4) of the fitted rig driven by the input of `log` from `x0` (4,) (the
        log's measured first state when None). Raises `UnusableFitError` when not usable.

        Parameters
        ----------
        log : Log
            Its input drives the rig.
        x0 : array_like or None
            (4,) initial state (m, m, m/s, m/s); the log's measured first state when None.

        Returns
        -------
        numpy.ndarray
            (N, 4) the states at the log's samples.

        Raises
        ------
        UnusableFitError
            When the fit is not usable.
        """
        x0 = measured_states(log)[0] if x0 is None else x0
        fitted = self.to_parameters()
        return simulate_rig(fitted, log.t, applied_input(log.vm, fitted, self.input, self.input_limit), x0,
                            input=self.input, clamp_cart=self.clamped, substeps=self._substeps_at(log.Ts))

    def predict(self, log: Log, horizon: float = PREDICTION_HORIZON,
                spacing: float = WINDOW_SPACING) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`horizon`-ahead predictions (s) of the fitted rig on `log`, from windows `spacing` s
        apart each started at the measured state (``estimation.fitting.prediction.predict_windows``):
        ``(starts (W,), measured (W, H+1, 4), predicted (W, H+1, 4))``.

        Parameters
        ----------
        log : Log
            The run predicted.
        horizon : float
            Each prediction's length (s).
        spacing : float
            The windows' spacing (s).

        Returns
        -------
        starts, measured, predicted : numpy.ndarray
            (W,) the windows' first samples, and (W, H+1, 4) the measured and predicted states.

        Raises
        ------
        UnusableFitError
            When the fit is not usable.
        """
        fitted = self.to_parameters()
        return predict_windows(fitted, log, horizon=horizon, spacing=spacing, input=self.input,
                               clamped=self.clamped, substeps=self._substeps_at(log.Ts) or substeps_for(log.Ts, fitted),
                               input_limit=self.input_limit)

    def stops_in(self, log: Log) -> tuple[Stop, ...]:
        """The stops in `log` (a held-out run) by the fitted rig, when the fit looked for stops
        (``stops="detect"``, ``estimation.preprocessing.stops.detect_stops``); none otherwise.
        Raises `UnusableFitError` when not usable.

        Parameters
        ----------
        log : Log
            A held-out run.

        Returns
        -------
        tuple of Stop
            The stops found (none when the fit did not look for stops).

        Raises
        ------
        UnusableFitError
            When the fit is not usable.
        """
        fitted = self.to_parameters()
        if self.settings.get("stops") != "detect" or log.xc is None or log.x2 is None:
            return ()
        return detect_stops(log, fitted, self.input, self.input_limit)

    def score(self, log: Log, horizon: float = PREDICTION_HORIZON, spacing: float = WINDOW_SPACING,
              substeps: int | None = None) -> dict[str, float]:
        """The `horizon`-ahead prediction fit (%) per position output of the fitted rig on `log`
        (a held-out run: the cross-validation score), windows `spacing` s apart, those touching
        its stops (:meth:`stops_in`) left out; `substeps` per sample (the fit's, or the rig's
        rates', when None). Raises `UnusableFitError` when not usable.

        Parameters
        ----------
        log : Log
            A held-out run.
        horizon, spacing : float
            The prediction windows' length and spacing (s).
        substeps : int or None
            RK4 substeps per sample.

        Returns
        -------
        dict
            Position output -> its prediction fit (%).

        Raises
        ------
        UnusableFitError
            When the fit is not usable.
        """
        fitted = self.to_parameters()
        stops = self.stops_in(log)
        substeps = substeps or self._substeps_at(log.Ts) or substeps_for(log.Ts, fitted)
        return prediction_fit(fitted, log, horizon=horizon, spacing=spacing, input=self.input, clamped=self.clamped,
                              substeps=substeps, input_limit=self.input_limit,
                              mask=stop_mask(log, stops) if stops else None)

    def _substeps_at(self, Ts: float) -> int | None:
        """The fit's substeps for a log at its sample time; None (the rig's default) otherwise."""
        return self.substeps if self.logs and math.isclose(Ts, self.logs[0].Ts, rel_tol=1e-9) else None

    def residuals(self, index: int = 0, max_lag: int | None = None) -> ResidualAnalysis:
        """Residual analysis of log `index` (MATLAB's ``resid``): auto-correlation of each output's
        residual and its cross-correlation with the input, up to `max_lag` samples, with 99 %
        bands (:class:`estimation.results.residuals.ResidualAnalysis`).

        Parameters
        ----------
        index : int
            Which log of the fit.
        max_lag : int or None
            The largest lag (samples); a default from the log's length when None.

        Returns
        -------
        ResidualAnalysis
            The correlations and their bands.

        Raises
        ------
        EstimationError
            When `index` is not the index of one of the fit's logs.
        """
        if not 0 <= index < len(self.logs):
            raise EstimationError(f"log index {index} out of range: the fit has {len(self.logs)} log(s)")
        return residual_analysis(self.logs[index], self.simulated[index], tuple(self.fit_percent), max_lag)

    def to_dict(self, cli: bool = False) -> dict[str, Any]:
        """The JSON form: the report's fields (see ``estimation.results.report.report_dict``;
        `cli`: notes naming the command-line options).

        Parameters
        ----------
        cli : bool
            Notes name the command-line options (else the Python names).

        Returns
        -------
        dict
            JSON-ready.
        """
        return report_dict(self, cli)

    def plot(self, index: int | None = None, axes: Any = None) -> Any:
        """The fit figure (``estimation.results.residuals.plot_fit``): per output, measured
        against the model (mm or mm/s), the residual against time, its auto-correlation from
        lag 1 with the 99 % band, and its histogram.

        Parameters
        ----------
        index : int or None
            Which log of the fit to draw; every log when None.
        axes : numpy.ndarray of matplotlib.axes.Axes, shape (4, n_outputs), or None
            The Axes to draw into; a new figure when None.

        Returns
        -------
        matplotlib.figure.Figure
            The figure drawn into.
        """
        return plot_fit(self, index, axes)

    def __str__(self) -> str:
        return format_report(self)

    def __repr__(self) -> str:
        values = ", ".join(f"{n}={self.estimates[n]:.6g}±{self.stderr[n]:.2g}" for n in self.free)
        fits = ", ".join(f"{k} {v:.1f} %" for k, v in self.fit_percent.items())
        return f"<FitResult status={self.status!r} {values or 'nothing free'}; fit {fits}>"

    def _repr_html_(self) -> str:
        return format_html(self)

    def __getstate__(self) -> dict[str, Any]:
        # the robust estimator holds CasADi buffers: pickle its value instead
        state = dict(self.__dict__)
        state["_robust"], state["robust_estimator"] = self._robust, None
        return state
