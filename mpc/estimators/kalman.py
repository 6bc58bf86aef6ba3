"""Steady-state Kalman filter: velocities (and an input disturbance) from the two encoders."""

from __future__ import annotations

from typing import Any

import numpy as np

from lfjc_opt.checks import require_nonnegative, require_positive
from lfjc_opt.lazy import lazy_import
from lfjc_opt.model.linear import POSITION_OUTPUTS
from mpc.control.model import NX, discretise
from mpc.errors import WeightError
from mpc.estimators.interface import SampledEstimator

linalg = lazy_import("scipy.linalg")

__all__ = ["KalmanFilter"]


class KalmanFilter(SampledEstimator):
    """Steady-state discrete Kalman filter on the exact ZOH model, measuring ``y = [xc, x2]``.

    With ``disturbance=True`` the state is augmented with a constant input disturbance d (V),
    ``x[k+1] = Ad x[k] + Bd (u[k] + d[k])``, ``d[k+1] = d[k]``: fed to :meth:`mpc.MPC.step`
    it removes the steady-state error left by unmodelled forces such as Coulomb friction.

    Parameters
    ----------
    model
        As :class:`mpc.MPC` takes it: a Parameters, a RigModel of either input kind, a
        StateSpace, or an object with ``to_model()`` or ``to_parameters()``.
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

    Raises
    ------
    WeightError
        Noise levels for which the filter's Riccati equation has no solution.

    Examples
    --------
    >>> import numpy as np
    >>> from lfjc_opt import Parameters
    >>> from mpc import KalmanFilter
    >>> kf = KalmanFilter(Parameters(), 0.01)
    >>> x_hat, d_hat = kf.correct(np.array([0.001, 0.0]))  # xc, x2 measured (m)
    >>> kf.predict(1.0)  # 1 V over the next sample
    >>> x_hat.shape, d_hat
    ((4,), 0.0)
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
        C[:, :NX] = POSITION_OUTPUTS
        W = np.zeros((nz, nz))
        W[:NX, :NX] = su**2 * disc.Bd @ disc.Bd.T
        if self.disturbance:
            W[NX, NX] = max(sd, 1e-6) ** 2
        W += 1e-12 * np.eye(nz)                       # strictly positive: a unique DARE solution
        V = sv**2 * np.eye(2)
        Pp = linalg.solve_discrete_are(A.T, C.T, W, V)       # prior covariance (nz, nz)
        #: Steady-state covariance (nz, nz) of the prior ``z_prior`` (m², m²/s², V²).
        self.P_prior = Pp
        #: Filter gain (nz, 2): ``z_post = z_prior + L (y - C z_prior)``.
        self.L = Pp @ C.T @ np.linalg.inv(C @ Pp @ C.T + V)
        self.A, self.B, self.C = A, B, C
        self._z = np.zeros(nz)

    def _restart(self, x0: np.ndarray) -> None:
        """Restart from the state `x0` (4,) and zero disturbance."""
        self._z[:] = 0.0
        self._z[:NX] = x0

    def _fuse(self, y: np.ndarray) -> tuple[np.ndarray, float]:
        """The measurement update with the positions `y` (2,)."""
        self._z += self.L @ (y - self.C @ self._z)
        return self._z[:NX].copy(), float(self._z[NX]) if self.disturbance else 0.0

    def _advance(self, u: float) -> None:
        """The time update with the command `u` (V)."""
        self._z = self.A @ self._z + self.B[:, 0] * u
