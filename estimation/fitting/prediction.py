"""The h-ahead prediction metric: how well a model predicts each window of a log's motion.

From every window start, `spacing` s apart, the model is started at the measured state
(positions as logged, velocities logged or differentiated from the positions,
:func:`estimation.preprocessing.states.measured_states`), driven with the recorded input for `horizon` s,
and its predicted displacement ``dŷ_j = ŷ(t0 + j Ts) - y(t0)``, ``j = 1 .. H``, is compared
with the measured one, ``dy_j = y(t0 + j Ts) - y(t0)``, over all windows together:

    fit = 100 (1 - ‖dy - dŷ‖ / ‖dy‖)   (%, per output; 100 is perfect, 0 predicts no motion).

This is the score a closed-loop real-rig model is judged by (a model error cannot accumulate
past one window), and what :func:`estimation.selection.crossval.cross_validate` compares candidates by.
A `mask` of samples (a cart held by a stop, :mod:`estimation.preprocessing.stops`) leaves every
window that touches one out of the score.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from estimation.errors import EstimationError
from estimation.fitting.options import PREDICTION_HORIZON, WINDOW_SPACING
from estimation.fitting.solver import sum_squares
from estimation.preprocessing.states import measured_states
from lfjc_opt.checks import require_positive
from lfjc_opt.io.log import Log
from lfjc_opt.lazy import lazy_import
from lfjc_opt.model.eom import MODEL_PARAMETERS, STATE_NAMES, check_input_kind, parameter_vector
from lfjc_opt.model.integrate import StepTerms, sample_step
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.simulation.plant import saturate

ca = lazy_import("casadi")

__all__ = ["prediction_fit"]


def applied_input(vm: np.ndarray, params: Parameters, input: str, input_limit: float | None = None) -> np.ndarray:
    """The input (N,) that acts on the model for the logged command `vm` (N,) of kind `input`:
    a voltage clipped at the rig `params`' ±v_max (V), a force clipped at ±`input_limit` (the
    command's units; an amplifier that saturates below the largest logged command) or, when
    None, as logged."""
    if input == "voltage":
        return saturate(vm, params.v_max)
    return vm if input_limit is None else saturate(vm, input_limit)


def window_steps(log: Log, horizon: float, spacing: float) -> tuple[int, int]:
    """`horizon` and `spacing` in samples of `log`: ``(H >= 1, stride >= 1)``.

    Raises
    ------
    EstimationError
        A horizon of no sample or not shorter than the log.
    """
    steps = int(round(require_positive("horizon", horizon, EstimationError) / log.Ts))
    stride = max(int(round(require_positive("spacing", spacing, EstimationError) / log.Ts)), 1)
    if steps < 1 or steps >= log.n:
        raise EstimationError(f"horizon {horizon} s is {steps} samples; log {log.name!r} has {log.n}")
    return steps, stride


def window_starts(n: int, steps: int, stride: int) -> np.ndarray:
    """Start samples (W,) of the windows of `steps` samples every `stride` that fit in `n` samples."""
    return np.arange(0, n - steps, stride)


def check_mask(mask: np.ndarray | None, log: Log) -> np.ndarray | None:
    """`mask` as a boolean array (n,) of `log`'s samples (None stays None).

    Raises
    ------
    EstimationError
        A mask of another length than the log, or not of booleans.
    """
    if mask is None:
        return None
    m = np.asarray(mask)
    if m.dtype != bool or m.shape != (log.n,):
        raise EstimationError(f"a mask of log {log.name!r} must be booleans of shape ({log.n},), got "
                              f"{m.dtype} of shape {m.shape}")
    return m


def touching(mask: np.ndarray | None, starts: np.ndarray, length: int | np.ndarray) -> np.ndarray:
    """Which windows of `length` samples (one for all, or (W,)) starting at `starts` (W,) touch
    a True sample of `mask` (n,); none when `mask` is None."""
    starts = np.asarray(starts, dtype=int)
    if mask is None:
        return np.zeros(starts.size, dtype=bool)
    counts = np.concatenate([[0], np.cumsum(mask, dtype=int)])
    ends = np.minimum(starts + length, mask.size)
    return counts[ends] - counts[starts] > 0


@lru_cache(maxsize=32)
def _window_predictor(Ts: float, substeps: int, steps: int, count: int, input: str, clamp: bool,
                      terms: StepTerms) -> ca.Function:
    """``P(x0[4, count], U[steps, count], p[30]) -> X[4 * steps, count]``: each column's window
    of `steps` samples from its own initial state, the states after samples 1 .. steps."""
    F = sample_step(Ts, substeps, input, terms, clamp_cart=clamp)
    x0, u, p = ca.MX.sym("x0", 4), ca.MX.sym("u", 1, steps), ca.MX.sym("p", len(MODEL_PARAMETERS))
    X = F.mapaccum(steps)(x0, u, p)
    one = ca.Function("window", [x0, u.T, p], [ca.vec(X)])
    return one.map(count) if count > 1 else one


def predict_windows(params: Parameters, log: Log, *, horizon: float = PREDICTION_HORIZON,
                    spacing: float = WINDOW_SPACING, input: str = "voltage", clamped: bool = False,
                    substeps: int = 1, input_limit: float | None = None,
                    mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The model's prediction over every window of `log`.

    Parameters
    ----------
    params
        The rig (its friction law and terms, stops and offsets are used; ``v_max`` saturates a
        voltage); simulated exactly (a stick-slip step without softness).
    log
        The log: its input drives the model, its measured states start each window.
    horizon, spacing
        Window length and time between window starts (s).
    input, clamped
        The model's input kind and whether the IP02 cart is held.
    substeps
        Steps of the one-sample map per sample.
    input_limit
        Force input only: the command's saturation (±, its units; see :func:`applied_input`).
    mask
        (n,) booleans: windows that touch a True sample are left out.

    Returns
    -------
    starts : (W,) the windows' start samples.
    measured : (W, H + 1, 4) the measured states over each window (sample 0 is the start).
    predicted : (W, H + 1, 4) the predicted states (sample 0 is the measured start).
    """
    check_input_kind(input)
    steps, stride = window_steps(log, horizon, spacing)
    starts = window_starts(log.n, steps, stride)
    starts = starts[~touching(check_mask(mask, log), starts, steps + 1)]
    if starts.size == 0:
        raise EstimationError(f"every prediction window of log {log.name!r} touches a masked sample")
    X = measured_states(log)
    u = applied_input(log.vm, params, input, input_limit)
    P = _window_predictor(log.Ts, int(substeps), steps, starts.size, input, bool(clamped), StepTerms.of(params))
    U = u[starts[None, :] + np.arange(steps)[:, None]]
    out = np.asarray(P(X[starts].T, U, parameter_vector(params)).full())  # (4 * steps, W)
    index = starts[:, None] + np.arange(steps + 1)[None, :]
    predicted = np.empty((starts.size, steps + 1, 4))
    predicted[:, 0] = X[starts]
    predicted[:, 1:] = out.T.reshape(starts.size, steps, 4)
    return starts, X[index], predicted


def moved(measured: np.ndarray) -> bool:
    """Whether an output moved measurably over its windows `measured` (W, H + 1): the RMS of its
    displacements from each window's start exceeds its sensor's step (the smallest change between
    its samples: an encoder count; 0 for a signal that never changes). A cart held by its
    friction throughout a run has no motion to predict: its score would measure the sensor."""
    dy = measured[:, 1:] - measured[:, :1]
    steps = np.abs(np.diff(measured, axis=1))
    steps = steps[steps > 0.0]
    resolution = float(steps.min()) if steps.size else 0.0
    return math.sqrt(sum_squares(dy) / dy.size) > resolution


def displacement_fit(measured: np.ndarray, predicted: np.ndarray) -> float:
    """``100 (1 - ‖dy - dŷ‖ / ‖dy‖)`` (%) of windows `measured`, `predicted` (W, H + 1) of one
    output, displacements taken from each window's first sample; -inf when nothing moved."""
    dy = measured[:, 1:] - measured[:, :1]
    dy_hat = predicted[:, 1:] - predicted[:, :1]
    scale = math.sqrt(sum_squares(dy))
    error = math.sqrt(sum_squares(dy - dy_hat))
    if scale == 0.0:
        return 100.0 if error == 0.0 else float("-inf")
    return 100.0 * (1.0 - error / scale)


def prediction_fit(params: Parameters, log: Log, *, horizon: float = PREDICTION_HORIZON,
                   spacing: float = WINDOW_SPACING, input: str = "voltage", clamped: bool = False,
                   substeps: int = 1, outputs: tuple[str, ...] | None = None,
                   input_limit: float | None = None, mask: np.ndarray | None = None) -> dict[str, float]:
    """The `horizon`-ahead prediction fit (%) of `params` on `log`, per output (see the module).

    Parameters
    ----------
    params, log, horizon, spacing, input, clamped, substeps, input_limit, mask
        As ``predict_windows`` (windows touching a masked sample are not scored).
    outputs
        Signals to score (any of ``xc, x2, dxc, dx2`` the log has); its positions when None.

    Returns
    -------
    dict
        Output name -> fit (%); an output that did not move measurably (its displacements within
        its sensor's step, see ``moved``: a cart its friction held throughout) has no entry.

    Raises
    ------
    EstimationError
        A log without positions, outputs the log lacks, or a horizon not shorter than the log.
    """
    if log.xc is None and log.x2 is None:
        raise EstimationError(f"log {log.name!r} has no positions: the prediction windows start at the measured "
                              "positions (the spring's deflection); score a velocity-only log by its free run "
                              "(validate)")
    if outputs is None:
        outputs = tuple(n for n in ("xc", "x2") if getattr(log, n) is not None)
    missing = [n for n in outputs if n not in STATE_NAMES or getattr(log, n) is None]
    if missing or not outputs:
        raise EstimationError(f"log {log.name!r} has no {', '.join(missing) or 'outputs'}; "
                              f"it has {', '.join(log.signals)}")
    _, measured, predicted = predict_windows(params, log, horizon=horizon, spacing=spacing, input=input,
                                             clamped=clamped, substeps=substeps, input_limit=input_limit, mask=mask)
    columns = {n: STATE_NAMES.index(n) for n in outputs}
    return {n: displacement_fit(measured[:, :, j], predicted[:, :, j]) for n, j in columns.items()
            if moved(measured[:, :, j])}


def moving_outputs(log: Log, horizon: float = PREDICTION_HORIZON, spacing: float = WINDOW_SPACING) -> tuple[str, ...]:
    """The positions of `log` that move measurably over its prediction windows (``moved``): the
    outputs :func:`prediction_fit` scores."""
    steps, stride = window_steps(log, horizon, spacing)
    index = window_starts(log.n, steps, stride)[:, None] + np.arange(steps + 1)[None, :]
    return tuple(n for n in ("xc", "x2") if getattr(log, n) is not None and moved(getattr(log, n)[index]))


def window_layout(n: int, steps: int, stride: int) -> tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]:
    """Windows of `steps` samples every `stride` over `n` samples, as a fit's segments.

    Returns
    -------
    starts, stops : each window covers samples ``starts[j] .. stops[j] - 1`` (its start and
        the `steps` predicted samples).
    tiles : the windows whose predictions, each up to the next one's start, cover the log
        (every window about `steps` apart), for the reported trajectory. Windows further apart
        than `steps` (`stride` > `steps`) are each a tile, predicting up to the next one.
    """
    starts = tuple(int(k) for k in window_starts(n, steps, stride))
    tiles = [0]
    for j, k in enumerate(starts):
        if k - starts[tiles[-1]] > steps:
            tiles.append(j - 1 if j - 1 > tiles[-1] else j)
    if starts[tiles[-1]] != starts[-1] and n - starts[tiles[-1]] > steps + 1:
        tiles.append(len(starts) - 1)
    return starts, tuple(k + steps + 1 for k in starts), tuple(tiles)
