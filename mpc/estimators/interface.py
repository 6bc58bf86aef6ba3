"""What the state estimators share: the interface :func:`mpc.simulate_closed_loop` drives
(``reset``, ``correct(y) -> (x_hat, d_hat)``, ``predict(u)``), its arguments checked once for
the Kalman filter and the moving-horizon estimator alike."""

from __future__ import annotations

from typing import Any

import numpy as np

from lfjc_opt.checks import require_finite
from mpc.control.model import NX
from mpc.errors import StepInputError
from mpc.estimators.window import NY


class SampledEstimator:
    """Base of the estimators: a sample time `Ts` (s) and the checked interface; a subclass
    implements ``_restart(x0)``, ``_fuse(y)`` and ``_advance(u)`` on checked values."""

    Ts: float

    def reset(self, x0: Any = None) -> None:
        """Restart at the state `x0` (4,) in m, m, m/s, m/s (zeros when None).

        Parameters
        ----------
        x0 : array_like, shape (4,), or None
            The state ``[xc, x2, dxc, dx2]`` (m, m, m/s, m/s); zeros when None.

        Raises
        ------
        StepInputError
            `x0` not a finite (4,) state.
        """
        if x0 is None:
            self._restart(np.zeros(NX))
            return
        try:
            x = np.asarray(x0, dtype=float)
        except (TypeError, ValueError):
            x = None
        if x is None or x.shape != (NX,) or not np.all(np.isfinite(x)):
            raise StepInputError(f"x0 must be a finite (4,) state [xc, x2, dxc, dx2], got {x0!r}")
        self._restart(x)

    def correct(self, y: Any) -> tuple[np.ndarray, float]:
        """Fuse the measured positions `y` = [xc, x2] (2,) in m: (x_hat (4,), the input
        disturbance or offset estimate in V, 0 when it is not estimated).

        Parameters
        ----------
        y : array_like, shape (2,)
            Measured ``[xc, x2]`` (m).

        Returns
        -------
        x_hat : numpy.ndarray, shape (4,)
            The state estimate (m, m, m/s, m/s).
        d : float
            The input disturbance or offset estimate (V); 0 when it is not estimated.

        Raises
        ------
        StepInputError
            `y` not two finite numbers of shape (2,) (the estimate is left as it was).
        """
        try:
            ya = np.asarray(y, dtype=float)
        except (TypeError, ValueError):
            ya = None
        if ya is None or ya.shape != (NY,) or not np.isfinite(ya[0] + ya[1]):
            raise StepInputError(f"y must be the measured positions [xc, x2] (m): two finite numbers of shape "
                                 f"(2,), got {y!r}")
        return self._fuse(ya)

    def predict(self, u: float) -> None:
        """Propagate the estimate over one sample with the command `u` (V: the motor voltage, or
        a force model's command in volt units) applied.

        Parameters
        ----------
        u : float
            The command applied over the sample (V).

        Raises
        ------
        StepInputError
            `u` not a finite number (the estimate is left as it was).
        """
        self._advance(require_finite("u", u, StepInputError))

    def _restart(self, x0: np.ndarray) -> None:
        raise NotImplementedError

    def _fuse(self, y: np.ndarray) -> tuple[np.ndarray, float]:
        raise NotImplementedError

    def _advance(self, u: float) -> None:
        raise NotImplementedError
