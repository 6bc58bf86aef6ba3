"""Steady-state Kalman filter: velocities (and an input disturbance) from the two encoders."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg import solve_discrete_are

from lfjc_opt.checks import require_finite, require_nonnegative, require_positive
from mpc.control.model import NX, POSITION_ROWS, discretise
from mpc.errors import StepInputError, WeightError

__all__ = ["KalmanFilter"]


class KalmanFilter:
    """Steady-state discrete Kalman filter on the exact ZOH model, measuring ``y = [xc, x2]``.

    With ``disturbance=True`` the state is augmented with a constant input disturbance d (V),
    ``x[k+1] = Ad x[k] + Bd (u[k] + d[k])``, ``d[k+1] = d[k]``: fed to :meth:`mpc.MPC.step`
    it removes the steady-state error left by unmodelled forces such as Coulomb friction.

    Parameters
    ----------
    model
        A Parameters, a voltage-input StateSpace, or any object with ``to_parameters()``.
    Ts
        Sample time (s).
    disturbance
        Estimate the input disturbance (offset-free option).
    measurement_std
        Standard deviation of each position measurement (m): noise and quantisation.
    input_std
        Process noise as an input-referred voltage (V) driving the model.
    disturbance_std
        Random-walk step of the disturbance per sample (V).

    Use: ``x_hat, d_hat = kf.correct(y)`` with the sample's measurement, then
    ``kf.predict(u)`` with the voltage applied over the sample.
    """

    def __init__(self, model: Any, Ts: float = 0.01, *, disturbance: bool = False,
                 measurement_std: float = 3e-5, input_std: float = 0.5,
                 disturbance_std: float = 0.05) -> None:
        disc = discretise(model, Ts)
        try:
            sv = require_positive("measurement_std", measurement_std)
            su = require_positive("input_std", input_std)
            sd = require_nonnegative("disturbance_std", disturbance_std)
        except ValueError as exc:
            raise WeightError(str(exc)) from exc
        self.Ts = disc.Ts
        self.disturbance = bool(disturbance)
        nz = NX + int(self.disturbance)
        A = np.zeros((nz, nz))
        A[:NX, :NX] = disc.Ad
        B = np.zeros((nz, 1))
        B[:NX] = disc.Bd
        if self.disturbance:
            A[:NX, NX:] = disc.Bd
            A[NX, NX] = 1.0
        C = np.zeros((2, nz))
        C[:, :NX] = POSITION_ROWS
        W = np.zeros((nz, nz))
        W[:NX, :NX] = su**2 * disc.Bd @ disc.Bd.T
        if self.disturbance:
            W[NX, NX] = max(sd, 1e-6) ** 2
        W += 1e-12 * np.eye(nz)                       # strictly positive: a unique DARE solution
        V = sv**2 * np.eye(2)
        Pp = solve_discrete_are(A.T, C.T, W, V)       # prior covariance (nz, nz)
        #: Steady-state covariance (nz, nz) of the prior ``z_prior`` (m², m²/s², V²).
        self.P_prior = Pp
        #: Filter gain (nz, 2): ``z_post = z_prior + L (y - C z_prior)``.
        self.L = Pp @ C.T @ np.linalg.inv(C @ Pp @ C.T + V)
        self.A, self.B, self.C = A, B, C
        self._z = np.zeros(nz)

    def reset(self, x0: Any = None) -> None:
        """Restart from state `x0` (4,) (zeros when None) and zero disturbance."""
        self._z[:] = 0.0
        if x0 is not None:
            x0 = np.asarray(x0, dtype=float)
            if x0.shape != (NX,) or not np.all(np.isfinite(x0)):
                raise StepInputError(f"x0 must be a finite (4,) state, got {x0!r}")
            self._z[:NX] = x0

    def correct(self, y: Any) -> tuple[np.ndarray, float]:
        """Fuse measured positions `y` = [xc, x2] (2,) in m; returns (x_hat (4,), d_hat in V)."""
        y = np.asarray(y, dtype=float)
        if y.shape != (2,) or not np.isfinite(y[0] + y[1]):
            raise StepInputError(f"y must be finite positions [xc, x2] of shape (2,), got {y!r}")
        self._z += self.L @ (y - self.C @ self._z)
        return self._z[:NX].copy(), float(self._z[NX]) if self.disturbance else 0.0

    def predict(self, u: float) -> None:
        """Propagate the estimate over one sample with voltage `u` (V) applied.

        Raises
        ------
        StepInputError
            `u` not a finite number (the estimate is left as it was).
        """
        u = require_finite("u", u, StepInputError)
        self._z = self.A @ self._z + self.B[:, 0] * u
