"""Closed-loop simulation: the continuous plant, a sampled controller, amplifier and encoders."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Protocol

import numpy as np

from lfjc_opt.checks import require_positive
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.rig_model import RigModel
from lfjc_opt.simulation.plant import Plant, Sensor
from mpc.closedloop.metrics import ClosedLoopMetrics, step_metrics
from mpc.control.model import plant_model
from mpc.control.weights import validated_state
from mpc.errors import MPCError
from mpc.estimators.kalman import KalmanFilter

__all__ = ["Controller", "Estimator", "ClosedLoopResult", "simulate_closed_loop"]

#: Most samples one closed-loop run may have (duration / Ts), checked before anything is allocated.
MAX_SAMPLES = 1_000_000


class Controller(Protocol):
    """What `simulate_closed_loop` needs: :class:`mpc.MPC` and :class:`mpc.LQRController` fit."""

    Ts: float
    u_max: float
    model: Any

    def step(self, x: Any, r: Any = 0.0, d: float = 0.0) -> float:
        """The voltage (V) for state `x` (4,), target `r` (m), input disturbance `d` (V).

        Parameters
        ----------
        x : array_like, shape (4,)
            State ``[xc, x2, dxc, dx2]`` (m, m, m/s, m/s), measured or estimated.
        r : float or array_like
            Target of the referenced quantity (m): a scalar, or a trajectory over the horizon.
        d : float
            Estimated input disturbance (V); 0 = none.

        Returns
        -------
        float
            The voltage to apply now (V).
        """

    def reset(self) -> None:
        """Forget run-time memory."""


class Estimator(Protocol):
    """What `simulate_closed_loop` needs of an estimator: :class:`mpc.KalmanFilter` and
    :class:`mpc.MHE` fit. An estimator with a ``parameters`` attribute (the MHE's model
    parameters) hands them to a controller with ``set_parameters`` (:class:`mpc.NMPC`)
    before each step; one with a sample time ``Ts`` (s) must share the controller's."""

    def reset(self, x0: Any = None) -> None:
        """Restart from state `x0` (4,).

        Parameters
        ----------
        x0 : array_like, shape (4,), or None
            State ``[xc, x2, dxc, dx2]`` (m, m, m/s, m/s); zeros when None.
        """

    def correct(self, y: Any) -> tuple[np.ndarray, float]:
        """Fuse the measured positions `y` (2,).

        Parameters
        ----------
        y : array_like, shape (2,)
            Measured ``[xc, x2]`` (m).

        Returns
        -------
        x_hat : numpy.ndarray, shape (4,)
            The state estimate (m, m, m/s, m/s).
        d : float
            The input disturbance estimate (V).
        """

    def predict(self, u: float) -> None:
        """Propagate over one sample with voltage `u` (V) applied.

        Parameters
        ----------
        u : float
            The input applied over the sample (V).
        """


@dataclass(frozen=True)
class ClosedLoopResult:
    """One run. n samples at the controller's Ts.

    Attributes
    ----------
    t : (n,) sample times (s).
    x : (n, 4) true plant states at the sample times (m, m, m/s, m/s).
    x_hat : (n, 4) the state the controller saw (estimate, or the true state).
    d_hat : (n,) estimated input disturbance (V; 0 without one).
    y : (n, 2) measured positions (m).
    u : (n,) the command over each sample as the amplifier passes it (V): what the estimator
        is told was applied (the plant gets it with the `disturbance` added, clipped again).
    r : (n,) target of the referenced quantity (m; the load cart's position by default).
    step_time : (n,) controller time per sample (s): the controller's own measurement where it
        has one (``last_step_time``: :class:`mpc.MPC` and :class:`mpc.NMPC`, by their clock, the
        value their late steps are counted from), else the wall time of its `step` call.
    step_cpu : (n,) controller CPU time per sample (s, this thread's): what the step costs
        without the preemptions a loaded machine adds to its wall time.
    u_max : the voltage limit (V).
    metrics : the report's figures.
    disturbance : (n,) the input disturbance added to the command at the amplifier (V); None
        for a result built without one.
    reference_row : (4,) the row over ``[xc, x2, dxc, dx2]`` of the quantity `r` sets (the
        controller's ``reference_row``); None: the load cart's position x2.
    """

    t: np.ndarray
    x: np.ndarray
    x_hat: np.ndarray
    d_hat: np.ndarray
    y: np.ndarray
    u: np.ndarray
    r: np.ndarray
    step_time: np.ndarray
    step_cpu: np.ndarray
    u_max: float
    metrics: ClosedLoopMetrics
    disturbance: np.ndarray | None = None
    reference_row: np.ndarray | None = None

    def plot(self, axes: Any = None, **options: Any) -> Any:
        """Positions, deflection and voltage of this run against time
        (:func:`mpc.closedloop.plotting.plot_closed_loop`).

        Parameters
        ----------
        axes : sequence of matplotlib.axes.Axes or None
            One Axes per panel to draw into; a new figure when None.
        **options
            ``title``, ``window`` and ``limits``, as for
            :func:`mpc.closedloop.plotting.plot_closed_loop`.

        Returns
        -------
        matplotlib.figure.Figure
            The figure drawn into.

        Raises
        ------
        EmptyResultError
            When the run holds no sample.
        """
        from mpc.closedloop.plotting import plot_closed_loop  # noqa: PLC0415  (it imports this module)

        return plot_closed_loop(self, axes, **options)


def closed_loop_samples(duration: float, Ts: float) -> int:
    """The number of samples, ``round(duration / Ts)``, of a run of `duration` s at `Ts` s.

    Raises
    ------
    MPCError
        A duration or `Ts` that is not a finite number > 0, fewer than 2 samples or more than
        ``MAX_SAMPLES``.
    """
    duration = require_positive("duration", duration, MPCError)
    Ts = require_positive("Ts (sample time, s)", Ts, MPCError)
    ratio = duration / Ts
    if ratio > MAX_SAMPLES:
        raise MPCError(f"duration {duration:g} s at Ts = {Ts:g} s is {ratio:.3g} samples; at most {MAX_SAMPLES} "
                       "per run")
    n = int(round(ratio))
    if n < 2:
        raise MPCError(f"duration must cover at least 2 samples of Ts = {Ts} s, got {duration!r}")
    return n


def _sample_values(values: Any, t: np.ndarray, what: str) -> np.ndarray:
    """`values` (a constant, one per sample, or a function of t in s) on the samples `t`."""
    if callable(values):
        out = np.array([float(values(tk)) for tk in t])
    elif np.ndim(values) == 0:
        out = np.full(t.size, float(values))
    else:
        out = np.asarray(values, dtype=float).reshape(-1)
        if out.size != t.size:
            raise MPCError(f"{what} must have one value per sample ({t.size}), got {out.size}")
    if not np.all(np.isfinite(out)):
        raise MPCError(f"{what} must be finite")
    return out


def simulate_closed_loop(controller: Controller, plant: Plant | Parameters | RigModel | Any, x0: Any,
                         reference: float | np.ndarray | Callable[[float], float], duration: float, *,
                         sensor: Sensor | None = Sensor(), estimator: Estimator | None = None,
                         offset_free: bool = False, full_state: bool = False,
                         seed: int = 0, disturbance: float | np.ndarray | Callable[[float], float] = 0.0,
                         preview: bool = False) -> ClosedLoopResult:
    """Run `controller` on the continuous plant for `duration` seconds.

    Each sample: the encoders measure the positions (noise, then quantisation), the estimator
    corrects its state, the controller returns a voltage, the amplifier saturates it at the
    plant's ±v_max, and the plant integrates over Ts with it held.

    Parameters
    ----------
    controller
        An :class:`mpc.MPC`, an :class:`mpc.LQRController`, or anything with their interface.
    plant
        The true plant: an :class:`lfjc_opt.Plant` at the controller's Ts, or its Parameters
        (then ``Plant(params, Ts)``, a voltage input, the rig's step and substeps), or a
        :class:`lfjc_opt.RigModel` (then its input kind and limit), a rig file's path or a
        preset's name, or a linear model of a two-cart rig (a :class:`lfjc_opt.StateSpace`, a
        python-control ``StateSpace`` or ``TransferFunction``, as :class:`mpc.MPC` takes them:
        simulated as the rig of its lumped values, a force input without a limit). It may
        differ from the controller's model (fitted vs true values, Coulomb or stick-slip
        friction, stops).
    x0
        Initial true state (4,) in m, m, m/s, m/s.
    reference
        Load-cart target (m): a constant, one value per sample (n,), or a function of t (s).
    duration
        Length of the run (s); n = round(duration / Ts) samples, 2 to ``MAX_SAMPLES``.
    sensor
        Encoder model; None measures the positions exactly.
    estimator
        A :class:`mpc.KalmanFilter` or :class:`mpc.MHE` (anything with their interface); by
        default a Kalman filter on the controller's model (with an input-disturbance state
        when `offset_free`), at the controller's sample time (MPCError when its ``Ts`` is
        another). Started at the measured x0, zero speeds. When it has
        ``parameters`` and the controller ``set_parameters`` (the MHE and :class:`mpc.NMPC`),
        the estimate is handed over before each step.
    offset_free
        Estimate an input disturbance and pass it to the controller (default estimator only).
    full_state
        Feed the controller the true state instead (no sensor, no estimator).
    seed
        Seed of the sensor noise.
    disturbance
        Input disturbance (V): a constant, one value per sample (n,), or a function of t (s).
        It is added to the command at the amplifier's input (the amplifier clips the sum at
        ±v_max, so the plant's voltage never leaves its limits); the controller does not see
        it (an offset-free estimator estimates it).
    preview
        Give the controller the targets of its whole horizon each sample, ``reference[k : k + N + 1]``
        (the MPC's N; the last target held beyond the run): it then acts ahead of a change of
        the target. Off: the current target only.

    Returns
    -------
    ClosedLoopResult
        The n samples of the run: times, true states, measurements, estimates, voltages.

    Raises
    ------
    MPCError
        A plant or estimator at another sample time, or `preview` without a horizon;
        ModelError (one) for a plant that is none of these, or a linear model that is not a
        two-cart rig.

    Examples
    --------
    >>> import numpy as np
    >>> from lfjc_opt import Parameters
    >>> from mpc import MPC, simulate_closed_loop
    >>> rig = Parameters()
    >>> run = simulate_closed_loop(MPC(rig, Ts=0.01, u_max=5.0), rig, np.zeros(4), 0.05, 2.0)
    >>> run.x.shape, round(float(run.x[-1, 1]), 3)  # 200 samples; x2 at its 50 mm target (m)
    ((200, 4), 0.05)
    """
    Ts = controller.Ts
    if isinstance(plant, Parameters):
        plant = Plant(plant, Ts)
    elif not isinstance(plant, Plant):
        plant = Plant.of(plant if isinstance(plant, RigModel) else plant_model(plant), Ts)
    if abs(plant.Ts - Ts) > 1e-12 * Ts:
        raise MPCError(f"plant.Ts must equal the controller's Ts = {Ts} s, got {plant.Ts} s")
    x = validated_state(x0, "x0")
    n = closed_loop_samples(duration, Ts)
    t = np.arange(n) * Ts
    r = _sample_values(reference, t, "reference")
    dist = _sample_values(disturbance, t, "disturbance")
    ahead = getattr(controller, "N", None) if preview else 0
    if ahead is None:
        raise MPCError(f"preview needs a controller with a horizon N (the MPC); {type(controller).__name__} has none")
    rng = np.random.default_rng(seed)
    params = plant.params
    if not full_state and estimator is None:
        estimator = KalmanFilter(controller.model, Ts, disturbance=offset_free)
    estimator_Ts = getattr(estimator, "Ts", None) if not full_state else None
    if estimator_Ts is not None and abs(estimator_Ts - Ts) > 1e-12 * Ts:
        raise MPCError(f"the estimator ({type(estimator).__name__}) is built for Ts = {estimator_Ts:g} s, the "
                       f"controller ({type(controller).__name__}) for Ts = {Ts:g} s: build both at the same sample time")
    controller.reset()
    timed = hasattr(controller, "last_step_time")
    hand_over = not full_state and hasattr(estimator, "parameters") and \
        callable(getattr(controller, "set_parameters", None))
    xs, xh, dh, ys = np.empty((n, 4)), np.empty((n, 4)), np.zeros(n), np.empty((n, 2))
    us, times, cpu = np.empty(n), np.empty(n), np.empty(n)
    if sensor is not None:
        noise, quantise = sensor.noise((n, 2), rng), sensor.quantiser(params)
    for k in range(n):
        xs[k] = x
        ys[k] = quantise(x[:2] + noise[k]) if sensor is not None else x[:2]
        if full_state:
            x_seen, d = x, 0.0
        else:
            if k == 0:
                estimator.reset(np.array([ys[0, 0], ys[0, 1], 0.0, 0.0]))
            x_seen, d = estimator.correct(ys[k])
            if hand_over:
                controller.set_parameters(estimator.parameters)
        target = r[k:k + ahead + 1] if ahead else r[k]
        start, start_cpu = time.perf_counter(), time.thread_time()
        cmd = controller.step(x_seen, target, d)
        times[k], cpu[k] = time.perf_counter() - start, time.thread_time() - start_cpu
        if timed:                                     # the controller's own measurement, as its stats count it
            times[k] = controller.last_step_time
        u = float(plant.applied(cmd))
        if not full_state:
            estimator.predict(u)
        xh[k], dh[k], us[k] = x_seen, d, u
        x = plant.step(x, u + dist[k])
    row = getattr(controller, "reference_row", None)
    metrics = step_metrics(t, xs, us, r, min(controller.u_max, plant.limit), times, row)
    return ClosedLoopResult(t, xs, xh, dh, ys, us, r, times, cpu, controller.u_max, metrics, dist, row)
