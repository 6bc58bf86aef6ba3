"""The nonlinear controller and estimator against the linear ones, on a rig with friction.

Contenders (``CONTENDERS``), each run by :func:`mpc.simulate_closed_loop` on the same
plant, target and sensor noise: NMPC + MHE (the MHE's parameter estimate handed to the
NMPC each sample), NMPC + Kalman filter, the linear MPC + Kalman filter with and without its
input-disturbance state, and the clipped LQR + Kalman filter. All controllers are built on
the same model with the same weights and limits; offline every step solves exactly (a late
one is only counted), so the figures are the controllers' and not this machine's load.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.simulation.plant import Sensor
from mpc.closedloop.loop import ClosedLoopResult, simulate_closed_loop
from mpc.closedloop.metrics import steady_state
from mpc.control.baseline import LQRController
from mpc.control.controller import MPC
from mpc.errors import MPCError
from mpc.estimators.kalman import KalmanFilter
from mpc.estimators.mhe import MHE
from mpc.nonlinear.rti import NMPC
from mpc.nonlinear.sample_model import rig_model

__all__ = ["FrictionRun", "compare_on_friction"]

#: The controller + estimator pairs compared, by label.
CONTENDERS: tuple[str, ...] = ("NMPC + MHE", "NMPC + KF", "MPC + KF", "MPC + KF(d)", "LQR + KF")
#: The figures of each run, name -> unit.
FIGURES: dict[str, str] = {"steady_state_error": "m", "limit_cycle_amplitude": "m", "iae": "m·s",
                           "overshoot": "%", "time_saturated": "s"}


@dataclass(frozen=True)
class FrictionRun:
    """One contender's run of :func:`compare_on_friction`.

    Attributes
    ----------
    label : str
        The contender (``"NMPC + MHE"``, ...).
    run : ClosedLoopResult
        The closed loop.
    figures : dict
        Its figures (SI units): steady-state error, limit cycle, peak deflection, ...
    """

    label: str
    run: ClosedLoopResult
    figures: dict[str, float]


def compare_on_friction(model: Any, plant: Parameters | None = None, *, target: float = 0.05,
                        duration: float = 4.0, Ts: float = 0.01, N: int = 50, M: int = 50,
                        du_max: float | None = 1.0, x_max: float | None = 0.3,
                        deflection_max: float | None = 0.05, rti_iterations: int = 1,
                        contenders: Sequence[str] = CONTENDERS, sensor: Sensor | None = Sensor(),
                        window: float = 0.5, seed: int = 0, compile: bool | None = None) -> list[FrictionRun]:
    """Run each of `contenders` (labels of ``CONTENDERS``) on `plant` from rest to a
    load-cart `target` (m) for `duration` (s).

    Parameters
    ----------
    model
        The rig the controllers and estimators are built on (Parameters or ``to_parameters()``).
    plant
        The true rig (default: `model`'s), e.g. with other friction.
    target, duration
        The load cart's target (m) and the run's length (s).
    contenders
        Labels among ``"NMPC + MHE"``, ``"NMPC + KF"``, ``"MPC + KF"``, ``"MPC + KF(d)"``,
        ``"LQR + KF"``.
    Ts, N, M
        Sample time (s), the controllers' horizon and the MHE's window (samples).
    du_max, x_max, deflection_max
        The limits of every MPC (V per sample, m, m; None for none); the LQR has its voltage
        limit only.
    rti_iterations
        RTI iterations per sample of the NMPC.
    sensor, seed
        The encoders and their noise's seed, the same for every contender.
    window
        The final part of the run over which the steady-state error and the limit cycle are
        measured (s).
    compile
        As :class:`mpc.NMPC`.

    Returns
    -------
    list of FrictionRun, in the order of `contenders`.

    Raises
    ------
    MPCError
        An unknown contender.
    """
    unknown = [c for c in contenders if c not in CONTENDERS]
    if unknown:
        raise MPCError(f"unknown contender(s) {unknown}; valid: {', '.join(CONTENDERS)}")
    rig = rig_model(model)
    true = rig if plant is None else plant
    limits = {"du_max": du_max, "x_max": x_max, "deflection_max": deflection_max}
    runs = []
    for label in contenders:
        controller_name, estimator_name = label.split(" + ")
        if controller_name == "NMPC":
            controller = NMPC(rig, Ts, N, iterations=rti_iterations, compile=compile, **limits)
        elif controller_name == "MPC":
            controller = MPC(rig, Ts, N, **limits)
        else:
            controller = LQRController(rig, Ts)
        if estimator_name == "MHE":
            estimator = MHE(rig, Ts, M, compile=compile)
        else:
            estimator = KalmanFilter(controller.model, Ts, disturbance=estimator_name == "KF(d)")
        run = simulate_closed_loop(controller, true, np.zeros(4), target, duration, sensor=sensor,
                                   estimator=estimator, seed=seed)
        ends = steady_state(run, window)
        figures = ends.as_dict() | {"iae": run.metrics.iae, "overshoot": run.metrics.overshoot,
                                    "time_saturated": run.metrics.fraction_saturated * run.t.size * Ts}
        runs.append(FrictionRun(label, run, figures))
    return runs
