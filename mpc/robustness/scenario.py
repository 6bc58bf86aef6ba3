"""What every rig of a robustness study is asked to do: a named scenario (a step, target
switches, an input disturbance) and its settings."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfjc_opt.checks import require_finite, require_nonnegative, require_positive
from mpc.errors import MPCError
from mpc.robustness.options import SCENARIOS

__all__ = ["Scenario"]


@dataclass(frozen=True)
class Scenario:
    """What every rig is asked to do, from rest at the origin.

    Attributes
    ----------
    name : a label.
    step : load-cart target (m).
    duration : length of the run (s).
    switch_period : when > 0, the target alternates between +step and -step every period (s).
    disturbance : constant input offset (V) added to the amplifier's command from
        `disturbance_time` (s) on (a load the model does not know; the sum saturates at ±v_max).
    disturbance_time : when the offset starts (s).
    """

    name: str = "step"
    step: float = 0.1
    duration: float = 3.0
    switch_period: float = 0.0
    disturbance: float = 0.0
    disturbance_time: float = 0.0

    def __post_init__(self) -> None:
        require_finite("step", self.step, MPCError)
        require_positive("duration", self.duration, MPCError)
        require_nonnegative("switch_period", self.switch_period, MPCError)
        require_finite("disturbance", self.disturbance, MPCError)
        require_nonnegative("disturbance_time", self.disturbance_time, MPCError)

    @classmethod
    def named(cls, name: str, **changes: float) -> "Scenario":
        """The scenario `name` of ``SCENARIOS``, with `changes` (e.g. ``duration=2.0``) applied.

        Parameters
        ----------
        name : str
            A key of ``SCENARIOS``.
        **changes : float
            Fields of the scenario to set (SI units).

        Returns
        -------
        Scenario
            The scenario.

        Raises
        ------
        MPCError
            On an unknown name (the message lists them).
        """
        if name not in SCENARIOS:
            raise MPCError(f"unknown scenario {name!r}; valid: {', '.join(SCENARIOS)}")
        return cls(name=name, **{**SCENARIOS[name], **changes})

    def reference(self, t: np.ndarray) -> np.ndarray:
        """Load-cart target (n,) in m at the sample times `t` (n,) in s.

        Parameters
        ----------
        t : numpy.ndarray, shape (n,)
            Sample times (s).

        Returns
        -------
        numpy.ndarray, shape (n,)
            ``step`` (m), its sign switched every ``switch_period`` s when that is positive.
        """
        if self.switch_period > 0.0:
            return np.where(np.floor(t / self.switch_period + 1e-9) % 2 == 0, self.step, -self.step)
        return np.full(t.shape, float(self.step))
