"""Step-response figures a lab report needs, computed from a closed-loop record."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mpc.errors import MPCError

__all__ = ["ClosedLoopMetrics", "step_metrics", "SteadyState", "steady_state"]

#: Settling band, as a fraction of the step size.
SETTLING_BAND = 0.02


@dataclass(frozen=True)
class ClosedLoopMetrics:
    """Figures of one closed-loop run.

    Attributes
    ----------
    overshoot : peak excursion of the referenced quantity (the load cart's position x2 by
        default, see ``tracked``) beyond the final target, % of the step (0 if none).
    settling_time : time after which it stays within 2 % of the step around the target (s);
        inf when it has not settled by the end.
    iae : integral of its ``|x2 - r|`` over the run (m·s).
    peak_deflection : max ``|xc - x2|`` (m).
    peak_voltage : max applied ``|Vm|`` (V).
    fraction_saturated : fraction of samples with ``|Vm|`` at the limit.
    step_time_p50, step_time_p99, step_time_max : controller time per sample (s).
    """

    overshoot: float
    settling_time: float
    iae: float
    peak_deflection: float
    peak_voltage: float
    fraction_saturated: float
    step_time_p50: float
    step_time_p99: float
    step_time_max: float

    def as_dict(self) -> dict[str, float]:
        """The figures as a plain dict (JSON-ready).

        Returns
        -------
        dict of str to float
            Each figure by its field name (SI units).
        """
        return {k: float(v) for k, v in self.__dict__.items()}


def tracked(x: np.ndarray, row: np.ndarray | None = None) -> np.ndarray:
    """The quantity a target sets along the states `x` (n, 4): ``x @ row`` (`row` (4,), a
    controller's ``reference_row``), the load cart's position x2 when `row` is None."""
    return x[:, 1] if row is None else x @ np.asarray(row, dtype=float)


def step_metrics(t: np.ndarray, x: np.ndarray, u: np.ndarray, r: np.ndarray, u_max: float,
                 step_time: np.ndarray, row: np.ndarray | None = None) -> ClosedLoopMetrics:
    """Metrics of a run; the step is measured from the referenced quantity (x2 by default) at
    the start to the final target.

    Parameters
    ----------
    t : (n,) sample times (s), uniform.
    x : (n, 4) states (m, m, m/s, m/s).
    u : (n,) applied voltage (V).
    r : (n,) target of the referenced quantity (m); ``r[-1]`` is the final target.
    u_max : voltage limit (V): a sample at it counts as saturated.
    step_time : (n,) controller time per sample (s).
    row : (4,) the referenced quantity's row over ``[xc, x2, dxc, dx2]`` (see ``tracked``);
        None: the load cart's position.

    Returns
    -------
    ClosedLoopMetrics
    """
    x2 = tracked(x, row)                      # the referenced quantity, x2 by default
    target = float(r[-1])
    step = target - float(x2[0])
    Ts = float(t[1] - t[0]) if t.size > 1 else 0.0
    if abs(step) > 0.0:
        beyond = (x2 - target) * np.sign(step)
        overshoot = max(0.0, float(beyond.max())) / abs(step) * 100.0
        outside = np.nonzero(np.abs(x2 - target) > SETTLING_BAND * abs(step))[0]
        if outside.size == 0:
            settling = 0.0
        elif outside[-1] == x2.size - 1:
            settling = float("inf")
        else:
            settling = float(t[outside[-1] + 1] - t[0])
    else:
        overshoot, settling = 0.0, 0.0
    return ClosedLoopMetrics(
        overshoot=overshoot, settling_time=settling,
        iae=float(np.sum(np.abs(x2 - r)) * Ts),
        peak_deflection=float(np.max(np.abs(x[:, 0] - x[:, 1]))),
        peak_voltage=float(np.max(np.abs(u))),
        fraction_saturated=float(np.mean(np.abs(u) >= u_max * (1.0 - 1e-9))),
        step_time_p50=float(np.percentile(step_time, 50)),
        step_time_p99=float(np.percentile(step_time, 99)),
        step_time_max=float(np.max(step_time)))


@dataclass(frozen=True)
class SteadyState:
    """How a run ends, over its final `window` seconds: what a stuck cart or a limit cycle
    leaves that the step figures do not show.

    Attributes
    ----------
    error : mean of ``r - x2`` (m, x2 or the quantity the run's ``reference_row`` names): the steady-state error (signed: > 0 short of
        a positive target).
    amplitude : half the peak-to-peak of that quantity (m): the amplitude of a limit cycle (hunting).
    window : the length it is measured over (s).
    """

    error: float
    amplitude: float
    window: float

    def as_dict(self) -> dict[str, float]:
        """The figures as a plain dict.

        Returns
        -------
        dict of str to float
            ``steady_state_error`` and ``limit_cycle_amplitude`` (m).
        """
        return {"steady_state_error": self.error, "limit_cycle_amplitude": self.amplitude}


def steady_state(run: Any, window: float = 0.5) -> SteadyState:
    """The :class:`SteadyState` of a closed-loop `run` (a :class:`mpc.ClosedLoopResult`, or
    anything with its ``t``, ``x``, ``r``) over its last `window` seconds.

    Parameters
    ----------
    run : ClosedLoopResult
        The run, or anything with its ``t`` (n,) s, ``x`` (n, 4) and ``r`` (n,) m.
    window : float
        The final part of the run that is measured (s).

    Returns
    -------
    SteadyState
        The load cart's error, its spread and whether it is stuck or cycling.

    Raises
    ------
    MPCError
        A window that is not positive or longer than the run.
    """
    t, r = np.asarray(run.t), np.asarray(run.r)
    x2 = tracked(np.asarray(run.x), getattr(run, "reference_row", None))
    Ts = float(t[1] - t[0]) if t.size > 1 else 0.0
    n = int(round(window / Ts)) if Ts > 0.0 and np.isfinite(window) and window > 0.0 else 0
    if not 1 <= n <= t.size:
        raise MPCError(f"window must be positive and at most the run's {t.size * Ts:g} s, got {window!r}")
    tail, target = x2[-n:], r[-n:]
    return SteadyState(float(np.mean(target - tail)), 0.5 * float(np.ptp(tail)), n * Ts)
