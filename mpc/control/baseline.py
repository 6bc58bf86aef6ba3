"""The discrete LQR baseline with the MPC's weights, and its clipped state-feedback controller."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from lfjc_opt.checks import require_finite, require_positive
from lfjc_opt.errors import PlausibilityWarning
from mpc.control.model import Discrete, check_weights, dare, discretise, plausibility_warnings
from mpc.control.weights import DEFAULT_Q, DEFAULT_R, reference_state, validated_state
from mpc.errors import StepInputError, WeightError

__all__ = ["LQRGain", "lqr", "LQRController"]


@dataclass(frozen=True)
class LQRGain:
    """A discrete LQR: ``u = -K (x - x_ref)``.

    Attributes
    ----------
    K : (1, 4) gain (V/m, V/m, V·s/m, V·s/m).
    P : (4, 4) stabilising DARE solution (the MPC's terminal weight).
    poles : (4,) closed-loop eigenvalues of ``Ad - Bd K`` (inside the unit circle).
    """

    K: np.ndarray
    P: np.ndarray
    poles: np.ndarray


def lqr(model: Any, Ts: float = 0.01, Q: Any = DEFAULT_Q, R: float = DEFAULT_R) -> LQRGain:
    """Discrete LQR of the exact ZOH model at `Ts` (s), the same weights as :class:`mpc.MPC`.

    Minimises ``sum_k (x_k - x_ref)' Q (x_k - x_ref) + R u_k²`` over an infinite horizon.

    Parameters
    ----------
    model
        A Parameters, a voltage-input StateSpace, or any object with ``to_parameters()``.
    Ts
        Sample time (s), > 0.
    Q
        State weight (4, 4) symmetric PSD, or its diagonal (4,).
    R
        Input weight (1/V²), > 0.

    Returns
    -------
    LQRGain
        K (1, 4), P (4, 4) and the closed-loop poles (4,).

    Raises
    ------
    WeightError, ModelError

    Examples
    --------
    >>> from lfjc_opt import Parameters
    >>> from mpc import lqr
    >>> gain = lqr(Parameters(), Ts=0.01)
    >>> gain.K.shape, bool(abs(gain.poles).max() < 1.0)  # a stable closed loop
    ((1, 4), True)
    """
    disc = discretise(model, Ts)
    Qm, Rv = check_weights(Q, R)
    return lqr_gain(disc, Qm, Rv)


def lqr_gain(disc: Discrete, Q: np.ndarray, R: float) -> LQRGain:
    """The LQR gain of the discrete model `disc` for the checked weights `Q` (4, 4) and `R` (1/V²):
    K (1, 4), the DARE solution P and the closed-loop poles."""
    P, K = dare(disc.Ad, disc.Bd, Q, R)
    return LQRGain(K, P, np.linalg.eigvals(disc.Ad - disc.Bd @ K))


class LQRController:
    """The clipped LQR ``u = clip(-K (x - x_ref) - d, ±u_max)``: the baseline the MPC is judged by.

    Same interface as :class:`mpc.MPC` (``step(x, r, d)``, ``Ts``, ``u_max``, ``model``,
    ``reset()``), so :func:`mpc.simulate_closed_loop` runs either.

    Parameters
    ----------
    model
        A Parameters, a voltage-input StateSpace, or any object with ``to_parameters()``.
    Ts
        Sample time (s).
    Q, R
        Weights as in :func:`lqr`.
    u_max
        Voltage limit (V); the model's ``v_max`` when None (10 V without parameters).

    Warns
    -----
    PlausibilityWarning
        As :class:`mpc.MPC`: `u_max` above the rig's ``v_max``, or `Ts` too slow for the
        model's fastest mode.

    Examples
    --------
    >>> import numpy as np
    >>> from lfjc_opt import Parameters
    >>> from mpc import LQRController
    >>> controller = LQRController(Parameters(), Ts=0.01, u_max=5.0)
    >>> controller.step(np.zeros(4), 0.05)  # clipped at u_max (V)
    5.0
    """

    def __init__(self, model: Any, Ts: float = 0.01, Q: Any = DEFAULT_Q, R: float = DEFAULT_R,
                 u_max: float | None = None) -> None:
        disc = discretise(model, Ts)
        self.model = disc.model
        self.Ts = disc.Ts
        self.u_max = voltage_limit(u_max, disc)
        for message in plausibility_warnings(disc, self.u_max):
            warnings.warn(message, PlausibilityWarning, stacklevel=2)
        self.gain = lqr_gain(disc, *check_weights(Q, R))
        self._K = self.gain.K.reshape(-1)

    def step(self, x: Any, r: float = 0.0, d: float = 0.0) -> float:
        """The clipped voltage (V) for state `x` (4,), load-cart target `r` (m) and estimated
        input disturbance `d` (V, cancelled).

        Parameters
        ----------
        x : array_like, shape (4,)
            State ``[xc, x2, dxc, dx2]`` (m, m, m/s, m/s), measured or estimated.
        r : float
            Load-cart target (m).
        d : float
            Estimated input disturbance (V), subtracted from the command; 0 = none.

        Returns
        -------
        float
            ``-K (x - x_r) - d`` clipped to ±u_max (V).

        Raises
        ------
        StepInputError
            `x` not a finite (4,) state, `r` or `d` not a finite number.
        """
        x = validated_state(x)
        r = require_finite("r", r, StepInputError)
        d = require_finite("d", d, StepInputError)
        u = -float(self._K @ (x - reference_state(r))) - d
        return min(max(u, -self.u_max), self.u_max)

    def reset(self) -> None:
        """Nothing to forget (stateless); present for the controller interface."""


def voltage_limit(u_max: float | None, disc: Discrete) -> float:
    """The input limit (V): `u_max` checked, or the discrete model `disc`'s own when None (the
    rig's ``v_max``, a force input's limit; 10 V for a bare StateSpace).

    Raises
    ------
    WeightError
        `u_max` not a positive finite number, or None for a force input without a limit.
    """
    if u_max is None:
        if disc.limit is not None:
            return float(disc.limit)
        if disc.model.input == "force":
            raise WeightError("the model's input is a force without a limit (a force-input rig without an "
                              "input_limit, a fit that saturated no command, or a python-control model): give "
                              "u_max (the command's limit)")
        return 10.0
    try:
        return require_positive("u_max", u_max)
    except ValueError as exc:
        raise WeightError(f"u_max (voltage limit, V) must be positive and finite, got {u_max!r}") from exc
