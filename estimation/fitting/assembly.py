"""A fit's problem from its logs and settings: the graph's layout, the data it takes, the start.

:func:`build_structure` lays out the segments or prediction windows of every log and the free
entries (:class:`estimation.fitting.problem.Structure`); :func:`problem_data` gives the scaled
start, its bounds and the graph's fixed inputs (the rig's parameter vector, scales, the logs'
inputs and outputs, noise levels, measured window starts and window weights).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from estimation.errors import EstimationError
from estimation.fitting.prediction import applied_input, touching, window_layout, window_steps
from estimation.fitting.problem import LOG_OFFSET_SCALE, Layout, Structure, segment_starts
from estimation.fitting.settings import check_size
from estimation.oscillation.peaks import REST_FRACTION
from estimation.preprocessing.noise import noise_level, quantisation_floor
from estimation.preprocessing.states import measured_states
from lfjc_opt.checks import require_positive
from lfjc_opt.io.log import Log
from lfjc_opt.model.eom import MODEL_PARAMETERS, STATE_NAMES, parameter_vector
from lfjc_opt.model.integrate import COULOMB_NAMES, StepTerms, substeps_for
from lfjc_opt.rig.parameters import EXTENDED_FIELDS, MIN_MASS, RANGES, RESIDUAL_FIELDS, Parameters

#: Largest RK4 substep (s) when a Coulomb friction term is free (its stiff rate, Fcoul / (M
#: v_coulomb), is unknown), for a Coulomb sign smoothed over 1 mm/s; it scales with v_coulomb.
#: The stick-slip law's implicit step has no such rate.
FREE_COULOMB_SUBSTEP = 1e-4
#: Scale of a parameter whose start value is 0 or negative (SI units).
DEFAULT_SCALE = {"Mc": 1.0, "Mc2": 0.5, "Ks": 100.0, "Beq1": 5.0, "Beq2": 1.0, "Fcoul1": 0.5, "Fcoul2": 0.05,
                 "dFstatic1": 0.3, "dFstatic2": 0.3, "v_stribeck1": 0.01, "v_stribeck2": 0.01,
                 "x2_offset": 1e-3, "u_offset": 0.1, "u_sat": 5.0,
                 "dFcoul1": 0.05, "dFcoul2": 0.01, "Ks3": 1e5, "Ktrack1": 1.0, "Ktrack2": 1.0,
                 # the residual force's weights: each cart's typical Coulomb level (also their prior's sd)
                 **{n: 0.5 if n.startswith("Fres1") else 0.05 for n in RESIDUAL_FIELDS}}
#: Default bounds ``(lower, upper)`` (SI) of the parameters that are not simply non-negative:
#: a spring zero within ±10 mm, an input offset within ±1 V, a Stribeck velocity of 0.1-200 mm/s.
DEFAULT_BOUNDS = {"x2_offset": (-0.01, 0.01), "u_offset": (-1.0, 1.0), "v_stribeck1": (1e-4, 0.2),
                  "v_stribeck2": (1e-4, 0.2),
                  # the extended model's terms take either sign, within the rig's ranges
                  **{n: RANGES[n][:2] for n in EXTENDED_FIELDS + RESIDUAL_FIELDS}}
#: Ks is kept above this fraction of its scale, the masses above MIN_MASS; the rest above 0.
_POSITIVE = {"Mc", "Mc2", "Ks"}
_MIN_FRACTION = 1e-3
#: Typical state sizes: positions 1 cm, velocities 0.1 m/s (the shooting nodes' scale).
STATE_SCALE = np.array([0.01, 0.01, 0.1, 0.1])
_OFFSETS = ("x2_offset", "u_offset")
#: A free saturation ``u_sat`` lies within [SATURATION_LOWEST, 1] of the largest command fitted
#: on (:func:`command_peak`): above it the data cannot tell one from none, so the upper bound
#: is an estimate ("above every command", one-sided), not a failure.
SATURATION_LOWEST = 0.05


def command_peak(logs: Sequence[Log], params: Parameters, input: str, input_limit: float | None) -> float:
    """The largest magnitude of the command the model receives over `logs` (V: each log's
    ``vm`` after the known limit of the rig `params` and `input` kind, `input_limit` for a
    force; :func:`estimation.fitting.prediction.applied_input`)."""
    return max(float(np.max(np.abs(applied_input(log.vm, params, input, input_limit)))) for log in logs)


def motion_level(signal: np.ndarray, spans: np.ndarray) -> float:
    """RMS (the signal's unit) of the displacements ``y[k] - y[k0]`` of `signal` (n,) over the
    windows `spans` (W, 2) of samples ``k0 .. k1 - 1``: the scale of its prediction fit % (0 when
    it does not move)."""
    moves = [signal[k0 + 1:k1] - signal[k0] for k0, k1 in spans]
    return math.sqrt(float(np.mean(np.concatenate(moves) ** 2))) if moves else 0.0


def _noise(signal: np.ndarray, name: str, params: Parameters, Ts: float) -> float:
    """The noise level that weighs output `name` of a log (its unit): estimated from `signal`,
    at least its quantisation (:func:`quantisation_floor`, with the encoder of the rig `params`:
    a position's resolution, a velocity's resolution per sample time `Ts`)."""
    resolution = params.enc_res_c if name in ("xc", "dxc") else params.enc_res_2
    return max(noise_level(signal), quantisation_floor(signal, resolution / Ts if name.startswith("d") else resolution))


def _level(signal: np.ndarray, name: str, params: Parameters, Ts: float, weighting: str, spans: np.ndarray) -> float:
    """What divides the residuals of output `name` (see :func:`problem_data`): its noise level
    (:func:`_noise`), or with the ``"motion"`` weighting its window displacements' RMS
    (:func:`motion_level`), the noise level where it does not move (a still cart's residuals
    stay finite)."""
    level = motion_level(signal, spans) if weighting == "motion" else 0.0
    return level if level > 0.0 else _noise(signal, name, params, Ts)


def fit_substeps(logs: tuple[Log, ...], free: tuple[str, ...], start_params: Parameters, substeps: int | None) -> int:
    """Steps of the one-sample map per sample for `logs`: `substeps` when given, else from the
    rates of the rig `start_params` (and, for the smooth law, at most 0.1 ms × v_coulomb / 1
    mm/s substeps when a Coulomb term is in `free`: its stiff rate may grow from its start)."""
    if substeps is not None:
        if int(substeps) != substeps or substeps < 1:
            raise EstimationError(f"substeps must be a positive integer, got {substeps!r}")
        return int(substeps)
    Ts_min = min(log.Ts for log in logs)
    largest = FREE_COULOMB_SUBSTEP * start_params.v_coulomb / 1e-3
    smooth = start_params.friction_law == "smooth-coulomb"
    floor = math.ceil(Ts_min / largest - 1e-9) if smooth and set(COULOMB_NAMES) & set(free) else 1
    return max(substeps_for(Ts_min, start_params), floor)


def build_structure(logs: tuple[Log, ...], chosen: list[tuple[str, ...]], free: tuple[str, ...], clamped: bool,
                    start_params: Parameters, shooting: str, segment: float, continuity: bool, input: str,
                    substeps: int | None, jit: bool, windows: tuple[float, float, str] | None,
                    rebuilt: tuple[bool, ...], weighted: bool = False) -> Structure:
    """The graph's layout, checked to be determined: the segments (`shooting`, `segment` s,
    joined by `continuity`) or the prediction `windows` ``(horizon, spacing, velocities)`` of
    each of `logs`, measuring its `chosen` outputs; the `free` parameters and state entries
    (`clamped`: the IP02 cart held; `rebuilt`: per log, positions rebuilt from velocities);
    the step of the rig `start_params` for the `input` kind, `substeps` per sample, `jit`.
    `weighted` asks for a weight per segment (masked samples), which needs segments that
    start afresh."""
    state_free = _state_free(logs, clamped, windows, rebuilt)
    if windows is None:
        seg_len = None if shooting == "single" else max(int(round(require_positive("segment", segment) / logs[0].Ts)), 2)
        layouts = tuple(Layout(log.n, log.Ts, segment_starts(log.n, seg_len),
                               tuple(STATE_NAMES.index(n) for n in names)) for log, names in zip(logs, chosen))
    else:
        horizon, spacing, _ = windows
        layouts = tuple(_windows(log, tuple(STATE_NAMES.index(n) for n in names), horizon, spacing)
                        for log, names in zip(logs, chosen))
    joined = windows is None and (bool(continuity) or shooting == "single")
    if weighted and joined:
        raise EstimationError("samples can be left out of a fit (a mask, stops) only where every segment starts "
                              "afresh: use objective='prediction', or unjoined multiple shooting")
    offsets = bool(set(_OFFSETS) & set(free)) or any(getattr(start_params, n) != 0.0 for n in _OFFSETS)
    structure = Structure(layouts, tuple(MODEL_PARAMETERS.index(n) for n in free), state_free,
                          fit_substeps(logs, free, start_params, substeps), input, clamped,
                          StepTerms.of(start_params, free), bool(jit), continuity=joined, offsets=offsets,
                          node_data=windows is not None, log_offsets=tuple(rebuilt) if windows is not None else (),
                          weighted=weighted)
    check_size(structure.n_w, sum(len(lay.starts) for lay in layouts),
               "shooting segments" if windows is None else "prediction windows")
    unknowns = structure.n_w - len(state_free) * (sum(len(lay.starts) for lay in layouts) - len(layouts)) \
        if structure.continuity else structure.n_w
    n_res = sum(log.n * len(names) for log, names in zip(logs, chosen))
    if n_res <= unknowns:
        raise EstimationError(f"{n_res} measured values cannot determine {unknowns} unknowns")
    return structure


def _state_free(logs: tuple[Log, ...], clamped: bool, windows: tuple[float, float, str] | None,
                rebuilt: tuple[bool, ...]) -> tuple[int, ...]:
    """The state entries a segment's (or window's) initial state frees: all (the IP02 cart's
    velocity held at 0 when clamped); prediction windows free none, or their velocities.

    Positions rebuilt from velocities (:func:`positions_from_velocities`) are known up to their
    initial values: a simulation frees those anyway; in prediction windows only the initial
    spring deflection matters, a spring zero of the log's own (``Structure.log_offsets``), so
    velocity-only logs and logs with positions enter one fit.
    """
    free_velocities = (3,) if clamped else (2, 3)
    if windows is None:
        return (0, 1, 3) if clamped else (0, 1, 2, 3)
    if any(rebuilt) and windows[2] == "free":
        raise EstimationError("velocity-only logs measure the windows' initial velocities: use "
                              "velocities='estimated' (--window-velocities estimated: the logged ones)")
    return free_velocities if windows[2] == "free" else ()


def _windows(log: Log, rows: tuple[int, ...], horizon: float, spacing: float) -> Layout:
    """The layout of `log`'s prediction windows (see :func:`window_layout`), measuring `rows`."""
    starts, stops, tiles = window_layout(log.n, *window_steps(log, horizon, spacing))
    return Layout(log.n, log.Ts, starts, rows, stops, tiles)


def problem_data(logs: tuple[Log, ...], chosen: list[tuple[str, ...]], structure: Structure, free: tuple[str, ...],
                 params: Parameters, start_params: Parameters, noise: dict[str, float] | None,
                 input_limit: float | None, masks: Sequence[np.ndarray | None], weighting: str = "noise"
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[np.ndarray], np.ndarray, dict[str, list[float]],
                            list[np.ndarray]]:
    """The data of the graph of `structure` for `logs` (their `chosen` outputs): the scaled
    start ``w`` (the `free` parameters of `start_params`, the measured nodes) and its bounds,
    the fixed inputs (the rig `params`' vector, scales, the inputs (saturated at `input_limit`
    for a force), outputs and their inverse noise levels (`noise` per output, else estimated),
    window starts, weights), the parameter scales, the noise levels, and per log the weight of
    each segment (1, or 0 where it touches a True sample of its mask in `masks`).

    `weighting` ``"noise"`` divides each output's residuals by its noise level; ``"motion"``
    (prediction windows) by the RMS of that log's measured window displacements of the output
    (:func:`motion_level`), so that every run and cart weighs as its prediction fit % does."""
    p_start = parameter_vector(start_params)
    free_idx, state_free = list(structure.free), list(structure.state_free)
    theta_scale = np.array([p_start[i] if p_start[i] > 0 else DEFAULT_SCALE[n] for i, n in zip(free_idx, free)])
    state_scale = STATE_SCALE[state_free]
    data: list[np.ndarray] = []
    levels: dict[str, list[float]] = {}
    weights: list[np.ndarray] = []
    nodes = [p_start[free_idx] / theta_scale]
    for log, names, lay, mask in zip(logs, chosen, structure.layouts, masks):
        u = applied_input(log.vm, params, structure.input, input_limit)
        y = np.vstack([getattr(log, n) for n in names])
        spans = np.array(lay.spans)
        kept = ~touching(mask, spans[:, 0], spans[:, 1] - spans[:, 0])
        sig = np.array([noise[n] if noise and n in noise else _level(getattr(log, n), n, params, log.Ts, weighting,
                                                                     spans[kept]) for n in names])
        for n, s in zip(names, sig):
            levels.setdefault(n, []).append(float(s))
        data += [u.reshape(1, -1), y, 1.0 / sig]
        X0 = measured_states(log)
        if structure.clamp:
            X0[:, 0] = np.median(log.x2[-max(int(REST_FRACTION * log.n), 1):]) if log.x2 is not None else 0.0
        nodes += [X0[k, state_free] / state_scale for k in lay.starts]
        if structure.node_data:
            data.append(X0[list(lay.starts)].T)
        weights.append(np.where(kept, 1.0, 0.0))
        if structure.weighted:
            data.append(weights[-1])
    n_own = sum(structure.log_offsets)
    w = np.concatenate(nodes + [np.zeros(n_own)])
    lower, upper = np.full(w.size, -np.inf), np.full(w.size, np.inf)
    if n_own:  # a log's own spring zero: within half a metre (any deflection of a bench rig)
        lower[-n_own:], upper[-n_own:] = -0.5 / LOG_OFFSET_SCALE, 0.5 / LOG_OFFSET_SCALE
    peak = command_peak(logs, params, structure.input, input_limit)
    for i, (n, s) in enumerate(zip(free, theta_scale)):
        positive = MIN_MASS if n in ("Mc", "Mc2") else (_MIN_FRACTION if n in _POSITIVE else 0.0) * DEFAULT_SCALE[n]
        lo, hi = (SATURATION_LOWEST * peak, peak) if n == "u_sat" else DEFAULT_BOUNDS.get(n, (positive, math.inf))
        lower[i], upper[i] = lo / s, hi / s
    return (w, lower, upper, [parameter_vector(params), theta_scale, state_scale] + data, theta_scale, levels,
            weights)

