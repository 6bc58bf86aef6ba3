"""Monte-Carlo robustness: the controllers built on the nominal model, run on many true rigs.

Each rig of a list (drawn from a fit's covariance, from a box, or given by hand) is the *true*
plant of :func:`mpc.simulate_closed_loop` (amplifier saturation, encoder noise and
quantisation, the rig's Coulomb friction) while the MPC and the clipped LQR are built once on
the nominal model. Work goes out in chunks of rigs (`chunk_size`): a worker builds the
controllers once per chunk and resets them before each rig (the MPC forgets its plan and its
solver's warm start), and each rig has its own sensor seed, so a rig's result does not depend
on the executor, the worker count or the chunks. A rig that cannot be built, a run
that raises, and a worker that dies are each reported in that rig's result; no rig loses
another's.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from lfjc_opt.checks import require_count, require_positive
from lfjc_opt.errors import LfjcError
from lfjc_opt.model.eom import check_input_kind
from lfjc_opt.parallel.executors import Executor, ProcessPool, WorkerLost
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.rig_model import RigModel
from lfjc_opt.rig.sampling import rig_values, with_values
from lfjc_opt.simulation.plant import Plant, Sensor
from mpc.closedloop.loop import closed_loop_samples, simulate_closed_loop
from mpc.closedloop.metrics import SETTLING_BAND, step_metrics
from mpc.control.baseline import LQRController
from mpc.control.controller import MPC
from mpc.control.weights import DEFAULT_Q, DEFAULT_R
from mpc.errors import MPCError
from mpc.estimators.kalman import KalmanFilter
from mpc.estimators.mhe import MHE
from mpc.nonlinear.rti import NMPC
from mpc.robustness.options import MAX_RIGS
from mpc.robustness.scenario import Scenario
from mpc.robustness.summary import RobustnessResult

__all__ = ["RobustnessSettings", "SampleResult", "run_robustness"]

#: Per-rig figures, name -> unit. `late_steps` alone depends on the machine's timing (see
#: :data:`mpc.robustness.summary.TIMING_METRICS`).
METRICS: dict[str, str] = {
    "overshoot": "%", "settling_time": "s", "iae": "m·s", "peak_deflection": "m", "peak_position": "m",
    "time_saturated": "s", "limit_violations": "samples", "fallbacks": "steps", "late_steps": "steps",
    "unstable": "",
}
#: Growth of the error's peak, per fifth of the run, that marks a run unstable (see `_unstable`).
GROWTH = 0.02
#: Labels of the controllers compared (the first is "NMPC" with ``RobustnessSettings.nonlinear``).
CONTROLLERS = ("MPC", "LQR (clipped)")
#: The estimators a study can give the controllers.
ESTIMATORS = ("kalman", "mhe")


@dataclass(frozen=True)
class RobustnessSettings:
    """The controllers and the loop: the same for every rig.

    Attributes
    ----------
    Ts, N, Q, R, u_max, x_max, deflection_max : as for :class:`mpc.MPC` (s, samples, weights,
        V, m, m); u_max None = the nominal model's input limit (its v_max for a voltage).
    input, input_limit : the rigs' input kind (``"voltage"``, or ``"force"``: the lab's command
        read as a force in volt units) and, for a force, the command's saturation on every true
        rig (V; None for none).
    offset_free : estimate an input disturbance and pass it to both controllers; None = on for
        a scenario with a disturbance, off otherwise.
    sensor : the encoders' model (noise, quantisation); None measures exactly.
    deadline : controller time per sample (s) above which a step counts as late; None = Ts / 2
        (the MPC's own default budget).
    enforce_deadline : run the MPC in real-time mode with that deadline, so that its late
        solves fall back as they would on the rig; the results then depend on this machine's
        speed and load. False (the default): late steps are only counted, and every other
        figure is reproducible.
    trajectories : keep each run's x2 and voltage (for the fan plot), as float32.
    nonlinear : the nonlinear MPC (:class:`mpc.NMPC`, on the nominal rig's friction model,
        labelled ``"NMPC"``) in place of the MPC.
    estimator : ``"kalman"`` (the steady-state Kalman filter) or ``"mhe"`` (moving-horizon
        estimation of the state, friction, Ks and an input offset on the nominal rig), for
        both controllers.
    """

    Ts: float = 0.01
    N: int = 50
    Q: Any = DEFAULT_Q
    R: float = DEFAULT_R
    u_max: float | None = None
    x_max: float | None = None
    deflection_max: float | None = None
    offset_free: bool | None = None
    sensor: Sensor | None = Sensor()
    deadline: float | None = None
    enforce_deadline: bool = False
    trajectories: bool = True
    input: str = "voltage"
    input_limit: float | None = None
    nonlinear: bool = False
    estimator: str = "kalman"

    def __post_init__(self) -> None:
        require_positive("Ts (sample time, s)", self.Ts, MPCError)
        check_input_kind(self.input)
        if self.estimator not in ESTIMATORS:
            raise MPCError(f"unknown estimator {self.estimator!r}; valid: {', '.join(ESTIMATORS)}")

    @property
    def labels(self) -> tuple[str, ...]:
        """The controllers' labels, in the order of :meth:`controllers`."""
        return ("NMPC",) + CONTROLLERS[1:] if self.nonlinear else CONTROLLERS

    @property
    def budget(self) -> float:
        """The deadline (s): `deadline`, or Ts / 2 when None."""
        return float(self.deadline) if self.deadline is not None else 0.5 * self.Ts

    def model(self, rig: Parameters) -> RigModel:
        """`rig` with the settings' input kind and limit.

        Parameters
        ----------
        rig : Parameters
            The rig.

        Returns
        -------
        RigModel
            `rig` under the settings' input (and, for a force, its limit).
        """
        return RigModel(rig, self.input, input_limit=self.input_limit if self.input == "force" else None)

    def controllers(self, nominal: Parameters) -> dict[str, Any]:
        """The MPC (or NMPC) and the clipped LQR built on `nominal` (with the settings' input kind
        and limit), labelled as :attr:`labels`.

        Parameters
        ----------
        nominal : Parameters
            The rig the controllers are designed for.

        Returns
        -------
        dict of str to controller
            Label to controller: the MPC (or NMPC), then the LQR.
        """
        kind = NMPC if self.nonlinear else MPC
        mpc = kind(self.model(nominal), Ts=self.Ts, N=self.N, Q=self.Q, R=self.R, u_max=self.u_max,
                   x_max=self.x_max, deflection_max=self.deflection_max, deadline=self.budget,
                   realtime=self.enforce_deadline)
        return dict(zip(self.labels, (mpc, LQRController(self.model(nominal), Ts=self.Ts, Q=self.Q, R=self.R,
                                                          u_max=mpc.u_max))))

    def state_estimator(self, nominal: Parameters, offset_free: bool) -> Any:
        """The estimator both controllers are fed by, built on `nominal`.

        Parameters
        ----------
        nominal : Parameters
            The rig the estimator is designed for.
        offset_free : bool
            Whether the Kalman filter carries an input-disturbance state (the MHE always
            estimates an offset).

        Returns
        -------
        KalmanFilter or MHE
            The estimator the settings name.
        """
        if self.estimator == "mhe":
            return MHE(self.model(nominal), self.Ts)
        return KalmanFilter(self.model(nominal), self.Ts, disturbance=offset_free)


@dataclass(frozen=True)
class SampleResult:
    """One rig's runs.

    Attributes
    ----------
    index : position of the rig in the list.
    status : ``"ok"``; ``"nonphysical"`` (the rig cannot be built); ``"error"`` (a run raised);
        ``"worker lost"`` (the process running it died, twice).
    message : why, when not ok.
    values : the rig's quantities that differ from the nominal one (SI units; Mc and Mc2 as totals).
    metrics : controller label -> ``METRICS`` name -> value (empty when not ok).
    x2, u : controller label -> load-cart position (n,) in m and applied voltage (n,) in V
        (empty unless kept).
    cpu_seconds : CPU time of the worker's thread on this rig's runs (s): what a rig costs,
        whatever the machine's load (a timing figure, like the late steps).
    """

    index: int
    status: str
    message: str = ""
    values: dict[str, float] = field(default_factory=dict)
    metrics: dict[str, dict[str, float]] = field(default_factory=dict)
    x2: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    u: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    cpu_seconds: float = 0.0


@dataclass(frozen=True)
class _Chunk:
    nominal: Parameters
    scenario: Scenario
    settings: RobustnessSettings
    items: tuple[tuple[int, Parameters | Mapping[str, float], int], ...]  # (index, rig, sensor seed)


class _OffsetPlant(Plant):
    """The rig's plant with the scenario's input offset added from sample `k_on` on."""

    def __init__(self, model: RigModel, Ts: float, offset: float, k_on: int) -> None:
        super().__init__(model.params, Ts, input=model.input, input_limit=model.input_limit)
        self.offset, self.k_on, self.k = offset, k_on, 0

    def step(self, x: Any, u: float) -> np.ndarray:
        """State (4,) after one sample from `x` (4,) with `u` (V), plus the offset once it is on."""
        extra = self.offset if self.k >= self.k_on else 0.0
        self.k += 1
        return super().step(x, u + extra)


@dataclass(frozen=True)
class ChunkResult:
    """What one chunk of rigs gives back: its `samples`, and the distinct warnings raised while
    it ran, as ``(category, message)`` pairs (the caller shows each once, however many workers
    raised it)."""

    samples: list[SampleResult]
    warnings: tuple[tuple[type[Warning], str], ...] = ()


def _caught(records: list[warnings.WarningMessage]) -> tuple[tuple[type[Warning], str], ...]:
    """The distinct ``(category, message)`` of the warning `records`, in the order raised."""
    return tuple(dict.fromkeys((w.category, str(w.message)) for w in records))


def run_chunk(chunk: _Chunk) -> ChunkResult:
    """Run one chunk of rigs (what an executor's worker does); the controllers are built once.
    Warnings are collected, not printed (a worker has no console of the caller's)."""
    settings, scenario = chunk.settings, chunk.scenario
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        controllers = settings.controllers(chunk.nominal)
        offset_free = settings.offset_free if settings.offset_free is not None else scenario.disturbance != 0.0
        estimator = settings.state_estimator(chunk.nominal, offset_free)
        n = int(round(scenario.duration / settings.Ts))
        reference = scenario.reference(np.arange(n) * settings.Ts)
        samples = [_run_rig(index, rig, seed, chunk.nominal, controllers, estimator, reference, settings, scenario)
                   for index, rig, seed in chunk.items]
    return ChunkResult(samples, _caught(records))


def _run_rig(index: int, rig: Parameters | Mapping[str, float], seed: int, nominal: Parameters,
             controllers: dict[str, Any], estimator: Any, reference: np.ndarray,
             settings: RobustnessSettings, scenario: Scenario) -> SampleResult:
    try:
        params = rig if isinstance(rig, Parameters) else with_values(nominal, rig)
        Plant.of(settings.model(params), settings.Ts)      # checks the rig can be simulated
    except (LfjcError, TypeError, ValueError) as exc:
        return SampleResult(index, "nonphysical", str(exc), dict(rig) if isinstance(rig, Mapping) else {})
    cpu = time.thread_time()
    values = _differences(nominal, params)
    k_on = int(math.ceil(scenario.disturbance_time / settings.Ts - 1e-9))
    metrics, x2s, us = {}, {}, {}
    for label, controller in controllers.items():
        plant = _OffsetPlant(settings.model(params), settings.Ts, scenario.disturbance, k_on)
        counted = hasattr(controller, "stats")          # the MPC's and NMPC's fallbacks
        before = controller.stats.fallbacks if counted else 0
        try:
            run = simulate_closed_loop(controller, plant, np.zeros(4), reference, scenario.duration,
                                       sensor=settings.sensor, estimator=estimator, seed=seed)
        except Exception as exc:  # noqa: BLE001  (any failure of one rig is that rig's result)
            return SampleResult(index, "error", f"{label}: {type(exc).__name__}: {exc}", values)
        fallbacks = (controller.stats.fallbacks - before) if counted else 0
        metrics[label] = _metrics(run, params, plant.limit, settings, scenario, fallbacks)
        if settings.trajectories:
            x2s[label], us[label] = run.x[:, 1].astype(np.float32), run.u.astype(np.float32)
    return SampleResult(index, "ok", "", values, metrics, x2s, us, time.thread_time() - cpu)


def _differences(nominal: Parameters, rig: Parameters) -> dict[str, float]:
    """The fields of `rig` that differ from `nominal`, the mass offsets given as the total moving
    masses Mc and Mc2 (kg), which are also named whenever another field changes them."""
    out = {f.name: float(getattr(rig, f.name)) for f in fields(Parameters)
           if f.name not in ("Mc_offset", "Mc2_offset", "friction_law") and getattr(rig, f.name) != getattr(nominal, f.name)}
    out.update({k: float(getattr(rig, k)) for k in ("Mc", "Mc2") if getattr(rig, k) != getattr(nominal, k)})
    return out


def _metrics(run: Any, params: Parameters, limit: float, settings: RobustnessSettings, scenario: Scenario,
             fallbacks: int) -> dict[str, float]:
    """The ``METRICS`` of one run on the rig `params` whose input saturates at `limit`;
    overshoot and settling over the last target segment."""
    t, x, u, r = run.t, run.x, run.u, run.r
    changes = np.flatnonzero(np.diff(r) != 0.0)
    k0 = int(changes[-1] + 1) if changes.size else 0
    segment = step_metrics(t[k0:] - t[k0], x[k0:], u[k0:], r[k0:], run.u_max, run.step_time[k0:])
    x_lim = settings.x_max if settings.x_max is not None else params.x_safe
    outside = (np.abs(x[:, 0]) > x_lim) | (np.abs(x[:, 1]) > x_lim)
    if settings.deflection_max is not None:
        outside |= np.abs(x[:, 0] - x[:, 1]) > settings.deflection_max
    u_lim = min(run.u_max, limit)
    return {
        "overshoot": segment.overshoot, "settling_time": segment.settling_time, "iae": run.metrics.iae,
        "peak_deflection": run.metrics.peak_deflection, "peak_position": float(np.max(np.abs(x[:, :2]))),
        "time_saturated": float(np.count_nonzero(np.abs(u) >= u_lim * (1.0 - 1e-9)) * settings.Ts),
        "limit_violations": float(np.count_nonzero(outside)), "fallbacks": float(fallbacks),
        "late_steps": float(np.count_nonzero(run.step_time > settings.budget)),
        "unstable": float(_unstable(x, r, params, scenario)),
    }


def _unstable(x: np.ndarray, r: np.ndarray, params: Parameters, scenario: Scenario) -> bool:
    """Diverged: a non-finite state, a cart past the track's end, or a growing error: the peak
    of ``max(|x2 - r|, |xc - x2|)`` over each fifth of the run rising by more than
    :data:`GROWTH` in each of the last two fifths, to above the settling band."""
    if not np.all(np.isfinite(x)) or np.max(np.abs(x[:, :2])) > params.travel / 2.0:
        return True
    e = np.maximum(np.abs(x[:, 1] - r), np.abs(x[:, 0] - x[:, 1]))
    fifth = e.size // 5
    if fifth < 1:
        return False
    peaks = [float(e[k * fifth:(k + 1) * fifth].max()) for k in range(2, 5)]
    growing = peaks[1] > (1.0 + GROWTH) * peaks[0] and peaks[2] > (1.0 + GROWTH) * peaks[1]
    return growing and peaks[2] > SETTLING_BAND * max(abs(scenario.step), 1e-3)


def run_robustness(nominal: Parameters | Any, rigs: Sequence[Parameters | Mapping[str, float]],
                   scenario: Scenario | str = "step", settings: RobustnessSettings = RobustnessSettings(), *,
                   executor: Executor | None = None, seed: int = 0, chunk_size: int = 20,
                   progress: Callable[[int, int], None] | None = None) -> RobustnessResult:
    """Run the MPC (or NMPC) and the clipped LQR, built on `nominal`, on every rig of `rigs`.

    Parameters
    ----------
    nominal
        The model the controllers are built on: Parameters (with the input kind of `settings`),
        a :class:`lfjc_opt.RigModel` (its input kind and limit then replace those of
        `settings`), or an object with ``to_model()`` or ``to_parameters()`` such as a fit's
        result (duck-typed; `mpc` does not import it).
    rigs
        The true plants: Parameters, or mappings of quantities (SI units, names of
        ``lfjc_opt.rig.sampling.SAMPLED_NAMES``) applied to `nominal` (``{}`` is the nominal
        rig); a mapping that is not a physical rig is reported as ``"nonphysical"``.
    scenario
        A :class:`Scenario` or the name of one in ``SCENARIOS``.
    settings
        The controllers and the loop.
    executor
        Where the chunks run: :class:`lfjc_opt.parallel.executors.InProcess`, :class:`lfjc_opt.parallel.executors.ProcessPool`
        (the default, one process per core, closed at the end), :class:`lfjc_opt.parallel.executors.DaskCluster`.
    seed
        Seed of the sensor noise: rig i gets its own stream from ``(seed, i)``.
    chunk_size
        Rigs per task (>= 1); the controllers are built once per task. Results do not depend
        on it (nor on the executor or its worker count). The rigs of a task that failed are
        rerun alone, one at a time.
    progress
        Called as ``progress(done, total)`` (rigs) after each chunk.

    Returns
    -------
    RobustnessResult

    Raises
    ------
    MPCError
        Bad settings or scenario (checked here, before any work is sent), no rigs, or a rig
        mapping with an unknown name or a value that is not a number (naming the rig).

    Warns
    -----
    Each distinct warning once, whether raised here or in the workers (e.g. a sample time too
    slow for the spring mode, which every worker's controllers would raise again).

    Examples
    --------
    >>> from lfjc_opt import InProcess, Parameters
    >>> from mpc import run_robustness
    >>> study = run_robustness(Parameters(), [{}, {"Ks": 180.0}], executor=InProcess())
    >>> study.counts()["ok"]
    2
    """
    scenario = Scenario.named(scenario) if isinstance(scenario, str) else scenario
    if not isinstance(nominal, (Parameters, RigModel)) and callable(getattr(nominal, "to_model", None)):
        nominal = nominal.to_model()
    if isinstance(nominal, RigModel):
        limit = nominal.input_limit if nominal.input == "force" else None
        settings, nominal = dataclasses.replace(settings, input=nominal.input, input_limit=limit), nominal.params
    if not isinstance(nominal, Parameters) and callable(getattr(nominal, "to_parameters", None)):
        nominal = nominal.to_parameters()
    if not isinstance(nominal, Parameters):
        raise MPCError(f"nominal must be Parameters or have to_parameters(), got {type(nominal).__name__}")
    if len(rigs) == 0:
        raise MPCError("rigs is empty: give at least one rig")
    if len(rigs) > MAX_RIGS:
        raise MPCError(f"{len(rigs)} rigs: a study runs at most {MAX_RIGS}")
    for i, rig in enumerate(rigs):
        if isinstance(rig, Mapping):                   # names and numbers; physics is the rig's own check
            try:
                rig_values(rig)
            except LfjcError as exc:
                raise MPCError(f"rig {i}: {exc}") from None
    size = require_count("chunk_size", chunk_size, 1, 1_000_000, MPCError)
    base = require_count("seed", seed, 0, 2**63 - 1, MPCError)
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        settings.controllers(nominal)                  # bad settings fail here, not in a worker
    shown = set(_caught(records))
    for category, message in shown:
        warnings.warn(message, category, stacklevel=2)
    closed_loop_samples(scenario.duration, settings.Ts)  # a run's length, checked before any work is sent
    seeds = [int(np.random.SeedSequence([base, i]).generate_state(1)[0]) for i in range(len(rigs))]
    items = [(i, rig, seeds[i]) for i, rig in enumerate(rigs)]
    chunks = [_Chunk(nominal, scenario, settings, tuple(items[k:k + size])) for k in range(0, len(items), size)]
    own = executor is None
    executor = ProcessPool() if own else executor
    start = time.perf_counter()
    results: dict[int, SampleResult] = {}

    def done(chunk: ChunkResult) -> None:
        results.update((s.index, s) for s in chunk.samples)
        for category, message in chunk.warnings:     # each once, however many workers raised it
            if (category, message) not in shown:
                shown.add((category, message))
                warnings.warn(message, category, stacklevel=3)
        if progress is not None:
            progress(len(results), len(rigs))

    try:
        failed = []
        for i, outcome in executor.map_unordered(run_chunk, chunks):
            if isinstance(outcome, BaseException):
                failed.extend(chunks[i].items)
            else:
                done(outcome)
        # Each rig of a failed chunk alone, one at a time: the one that fails again is the culprit,
        # and no other task runs beside it to be lost with its worker.
        for item in failed:
            single = dataclasses.replace(chunks[0], items=(item,))
            ((_, outcome),) = executor.map_unordered(run_chunk, [single])
            if isinstance(outcome, BaseException):
                status = "worker lost" if isinstance(outcome, WorkerLost) else "error"
                outcome = ChunkResult([SampleResult(item[0], status, f"{type(outcome).__name__}: {outcome}")])
            done(outcome)
    finally:
        if own:
            executor.close()
    samples = tuple(results[i] for i in range(len(rigs)))
    return RobustnessResult(samples, nominal, scenario, settings, dict(METRICS), settings.labels,
                            time.perf_counter() - start, executor.workers, type(executor).__name__)
