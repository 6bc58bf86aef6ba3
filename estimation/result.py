"""The result of a least-squares fit: estimates, their uncertainty, fit quality, and the rig."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lfjc_opt.log import Log
from lfjc_opt.model import PARAMETER_UNITS, STATE_NAMES
from lfjc_opt.parameters import Parameters

from estimation.errors import UnusableFitError
from estimation.solver import sum_squares

__all__ = ["FitResult", "fit_percent", "to_parameters"]

#: Free parameters that are fields of `Parameters`; Mc and Mc2 go through their offsets.
_FIELDS = ("Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2")


def fit_percent(y: np.ndarray, y_hat: np.ndarray) -> float:
    """The fit ``100 (1 - |y - ŷ| / |y - mean y|)`` (%) of `y_hat` to `y` (N,); 100 is perfect.

    A constant `y` gives 100 when matched exactly and -inf otherwise.
    """
    denominator = math.sqrt(sum_squares(y - np.mean(y)))
    error = math.sqrt(sum_squares(y - y_hat))
    if denominator == 0.0:
        return 100.0 if error == 0.0 else float("-inf")
    return 100.0 * (1.0 - error / denominator)


def to_parameters(base: Parameters, estimates: dict[str, float]) -> Parameters:
    """`base` with the `estimates` applied: Ks, Beq1, Beq2, Fcoul1, Fcoul2 as fields, Mc and
    Mc2 through ``Mc_offset`` / ``Mc2_offset`` (so ``result.Mc == estimates["Mc"]``)."""
    changes: dict[str, float] = {k: float(v) for k, v in estimates.items() if k in _FIELDS}
    if "Mc" in estimates:
        changes["Mc_offset"] = base.Mc_offset + float(estimates["Mc"]) - base.Mc
    if "Mc2" in estimates:
        changes["Mc2_offset"] = base.Mc2_offset + float(estimates["Mc2"]) - base.Mc2
    return dataclasses.replace(base, **changes)


@dataclass(frozen=True)
class FitResult:
    """A least-squares fit of the two-mass model to one or more logs.

    Attributes
    ----------
    free : names of the fitted parameters, in order.
    estimates, stderr : value and standard error of each (SI units, see ``PARAMETER_UNITS``).
    ci95 : 95 % confidence interval ``(lo, hi)`` of each, ``estimate ± 1.96 stderr``.
    correlation : (p, p) correlation matrix of the estimates, ordered as `free`.
    fit_percent : per output name, ``100 (1 - |y - ŷ| / |y - mean y|)`` over all logs (%).
    rms : per output name, the RMS residual (m or m/s).
    noise : per output name, the noise level that weighted it (mean over logs).
    sigma2 : residual variance of the weighted residuals (≈ 1 when the noise levels are right).
    iterations, status, converged, seconds : solver iterations, its status, whether it met its
        convergence test (only then is the result usable), wall time (s) including the build.
    shooting : ``"single"`` or ``"multiple"``; `segments` counts the shooting segments.
    initial_states : per log, the fitted initial state (4,) ``[xc, x2, dxc, dx2]``.
    simulated : per log, the fitted state trajectory (N, 4).
    params : the rig the fit started from (fixed parameters taken from it).
    input, clamped : the model's input kind and whether the IP02 cart was held.
    logs : the logs fitted.
    """

    free: tuple[str, ...]
    estimates: dict[str, float]
    stderr: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    correlation: np.ndarray
    fit_percent: dict[str, float]
    rms: dict[str, float]
    noise: dict[str, float]
    sigma2: float
    iterations: int
    status: str
    converged: bool
    seconds: float
    shooting: str
    segments: int
    initial_states: tuple[np.ndarray, ...] = field(repr=False)
    simulated: tuple[np.ndarray, ...] = field(repr=False)
    params: Parameters = field(repr=False)
    input: str = "voltage"
    clamped: bool = False
    logs: tuple[Log, ...] = field(default=(), repr=False)

    @property
    def usable(self) -> bool:
        """Whether the fit converged to finite estimates with finite standard errors."""
        return self.converged and all(np.isfinite(v) for v in self.estimates.values()) \
            and all(np.isfinite(v) for v in self.stderr.values())

    def to_parameters(self) -> Parameters:
        """The fitted rig: `params` with the estimates applied (what the MPC takes).

        Raises
        ------
        UnusableFitError
            When the fit is not `usable` (it did not converge): nothing is returned as fitted.
        """
        if not self.usable:
            raise UnusableFitError(f"the fit is not usable (solver status {self.status!r} after "
                                   f"{self.iterations} iterations); refusing to return fitted parameters")
        return to_parameters(self.params, self.estimates)

    def to_dict(self) -> dict[str, Any]:
        """The CLI's JSON: estimates, stderr, ci95, fit_percent, status, iterations, seconds, and
        rms, correlation, units, converged."""
        return {"estimates": dict(self.estimates), "stderr": dict(self.stderr),
                "ci95": {k: list(v) for k, v in self.ci95.items()},
                "fit_percent": dict(self.fit_percent), "status": self.status,
                "iterations": self.iterations, "seconds": self.seconds, "converged": self.converged,
                "rms": dict(self.rms), "correlation": self.correlation.tolist(),
                "units": {k: PARAMETER_UNITS[k] for k in self.free}}

    def plot(self, index: int = 0, axes: Any = None) -> Any:
        """Measured vs fitted outputs of log `index` (mm or mm/s) with the residuals, into `axes`
        (a (2, n_outputs) array of matplotlib Axes; a new figure when None); the Figure."""
        import matplotlib.pyplot as plt  # noqa: PLC0415  (keep import time low for the CLI)

        log, X = self.logs[index], self.simulated[index]
        names = [n for n in self.fit_percent if getattr(log, n) is not None]
        if axes is None:
            fig, axes = plt.subplots(2, len(names), sharex=True, squeeze=False, figsize=(5 * len(names), 5))
        else:
            fig = np.ravel(axes)[0].figure
            axes = np.asarray(axes).reshape(2, -1)
        for j, name in enumerate(names):
            unit = "mm" if name in ("xc", "x2") else "mm/s"
            y, y_hat = 1e3 * getattr(log, name), 1e3 * X[:, STATE_NAMES.index(name)]
            top, bottom = axes[0, j], axes[1, j]
            top.plot(log.t, y, lw=0.8, label="measured")
            top.plot(log.t, y_hat, "--", lw=0.8, label=f"fitted ({self.fit_percent[name]:.1f} %)")
            top.set_ylabel(f"{name} ({unit})")
            top.legend(loc="best")
            bottom.plot(log.t, y - y_hat, lw=0.6, color="C3")
            bottom.set_ylabel(f"{name} residual ({unit})")
            bottom.set_xlabel("time (s)")
            for ax in (top, bottom):
                ax.grid(True, alpha=0.3)
        fig.suptitle(f"{log.name or 'log'}: {self.shooting} shooting, status {self.status}")
        fig.tight_layout()
        return fig
