"""Measured frequency-response points against models: a figure of merit per model.

For a point with measured ``H`` (gain standard error ``σ_g``, phase ``σ_φ``) and a model's
``G`` at the same frequency, the errors are

    e_gain = ln(|H| / |G|)  (reported in dB),   e_phase = arg(H / G)  (degrees, in (-180, 180]),

and their normalised forms ``z_gain = e_gain |H| / σ_g``, ``z_phase = e_phase / σ_φ``. A model
that explains the points within their uncertainty has a reduced chi-square
``chi2 = mean(z_gain² + z_phase²) / 2`` near 1.

``G`` is the model's transfer function, or, for a rig with Coulomb friction (which a transfer
function leaves out), its simulation on the logged inputs estimated as the rig's points were
(:func:`simulated_measurement`: the describing function at the measured amplitude).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from estimation.errors import FrequencyError
from estimation.frequency.measure import Measurement, merge
from estimation.frequency.models import model_state_space
from estimation.frequency.sine import MeasuredResponse, collect, sine_response
from estimation.frequency.welch import welch_response
from estimation.results.fit_result import FitResult
from lfjc_opt.analysis.frequency import frequency_response
from lfjc_opt.io.log import Log
from lfjc_opt.model.eom import STATE_NAMES, check_input_kind
from lfjc_opt.model.linear import StateSpace
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.rig_model import RigModel
from lfjc_opt.simulation.plant import simulate_states

__all__ = ["Merit", "compare", "simulated_measurement"]

#: Welch bins of lower coherence (mostly noise) are left out of a figure of merit.
MIN_COHERENCE = 0.5
#: Smallest standard error used to normalise an error (relative gain, and degrees): a noise-free
#: point would otherwise weigh infinitely.
STD_FLOOR = 1e-9


@dataclass(frozen=True)
class Merit:
    """How well one model explains measured frequency-response points.

    Attributes
    ----------
    n_points : number of (output, frequency) points compared.
    gain_rms_db : RMS of ``20 log10(|H| / |G|)`` (dB).
    phase_rms_deg : RMS phase error (degrees).
    chi2 : reduced chi-square of the normalised errors (≈ 1 within uncertainty).
    per_output : per output, ``{"gain_rms_db", "phase_rms_deg", "chi2", "n_points"}``.
    """

    n_points: int
    gain_rms_db: float
    phase_rms_deg: float
    chi2: float
    per_output: dict[str, dict[str, float]]

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: the attributes as a plain dict.

        Returns
        -------
        dict
            ``n_points``, ``gain_rms_db``, ``phase_rms_deg``, ``chi2`` and ``per_output``.
        """
        return {"n_points": self.n_points, "gain_rms_db": self.gain_rms_db, "phase_rms_deg": self.phase_rms_deg,
                "chi2": self.chi2, "per_output": {k: dict(v) for k, v in self.per_output.items()}}


def _linear(points: MeasuredResponse, model: StateSpace) -> np.ndarray:
    return frequency_response(model, points.frequency, (points.output,)).response[points.output]


def _matched(points: MeasuredResponse, predicted: Mapping[str, MeasuredResponse]) -> tuple[np.ndarray, np.ndarray]:
    """The predicted response at each measured point (same log and frequency) and where it exists."""
    other = predicted.get(points.output)
    table = {} if other is None else {(s, round(float(f), 9)): h for s, f, h in
                                      zip(other.sources, other.frequency, other.response)}
    G = np.array([table.get((s, round(float(f), 9)), 0j) for s, f in zip(points.sources, points.frequency)])
    return G, G != 0


def _errors(points: MeasuredResponse, G: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    ratio = points.response / G
    e_gain, e_phase = np.log(np.abs(ratio)), np.degrees(np.angle(ratio))
    z_gain = e_gain / np.maximum(points.gain_std / points.gain, STD_FLOOR)
    z_phase = e_phase / np.maximum(points.phase_std, STD_FLOOR)
    return e_gain, e_phase, z_gain, z_phase


def check_mapping(points: MeasuredResponse, model: StateSpace) -> None:
    """Raise if `points` look like the wrong kind of signal for their output against `model`.

    A velocity logged as a position has a gain that grows as f¹ against the model's and leads
    it by 90°; a position logged as a velocity the reverse. With at least three points spanning
    a factor of two in frequency (Welch bins of coherence ``MIN_COHERENCE`` or more), a fitted slope of
    ``ln |H/G|`` against ``ln f`` within 0.35 of ±1 and a median phase error within 30° of ±90°
    is that signature.

    Raises
    ------
    FrequencyError
        Naming the output and the likely mix-up.
    """
    keep = np.ones(points.frequency.size, dtype=bool) if points.coherence is None else \
        points.coherence >= MIN_COHERENCE
    f = points.frequency[keep]
    if f.size < 3 or f.max() < 2.0 * f.min():
        return
    e_gain, e_phase, _, _ = (v[keep] for v in _errors(points, _linear(points, model)))
    slope = float(np.polyfit(np.log(f), e_gain, 1)[0])
    lead = float(np.median(e_phase))
    for sign, wrong, right in ((1.0, "a velocity", "dxc, dx2 (units mm/s or m/s)"),
                               (-1.0, "a position", "xc, x2 (units mm or m)")):
        if abs(slope - sign) < 0.35 and abs(lead - 90.0 * sign) < 30.0:
            raise FrequencyError(
                f"output {points.output!r}: against the model its gain changes as f^{slope:.2f} and its phase "
                f"is {lead:+.0f}° off, the signature of {wrong} logged as {points.output}; map that signal "
                f"to {right} (--columns/--units, or columns=/units= of the log reader)")


def compare(measured: Mapping[str, MeasuredResponse], models: Mapping[str, Parameters | StateSpace | FitResult],
            input: str = "voltage",
            simulated: Mapping[str, Mapping[str, MeasuredResponse]] | None = None) -> dict[str, Merit]:
    """A figure of merit per model on the measured points.

    Parameters
    ----------
    measured
        Per output, its points (:func:`estimation.frequency.measure.measure`, ``collect``, ``welch_response``).
    models
        Per label, a rig, a `StateSpace` or a `FitResult` (see ``model_state_space``).
    input
        Input kind of the rigs given as `Parameters` (``"voltage"`` or ``"force"``).
    simulated
        Per label, the model's points estimated as the rig's were
        (:func:`simulated_measurement`: Coulomb friction included); those labels are judged on
        them, the others on their linear transfer functions. A measured point the simulation
        does not resolve (a cart that never moves) is left out of that model's count, and so
        are Welch bins of coherence below ``MIN_COHERENCE``.

    Returns
    -------
    dict
        Per label, its :class:`Merit`.

    Raises
    ------
    FrequencyError
        No points or no models, or points whose output looks mapped from the wrong signal
        (``check_mapping``).
    """
    if not measured or not any(p.frequency.size for p in measured.values()):
        raise FrequencyError("compare needs measured points")
    if not models:
        raise FrequencyError("compare needs at least one model")
    if all(p.coherence is not None and not np.any(p.coherence >= MIN_COHERENCE) for p in measured.values()):
        raise FrequencyError(f"no measured point is usable: every Welch bin has a coherence below {MIN_COHERENCE:g}, so "
                             "the outputs do not follow the input (a log too short or too quiet for a broadband "
                             "estimate; a sine run cut below two periods is read as broadband)")
    out = {}
    for label, model in models.items():
        ss = model_state_space(model, input)
        per_output, all_gain, all_phase, all_z = {}, [], [], []
        for name, points in measured.items():
            check_mapping(points, ss)
            if simulated is not None and label in simulated:
                G, found = _matched(points, simulated[label])
            else:
                G, found = _linear(points, ss), np.ones(points.frequency.size, dtype=bool)
            if points.coherence is not None:
                found &= points.coherence >= MIN_COHERENCE
            if not np.any(found):
                continue
            e_gain, e_phase, z_gain, z_phase = (v[found] for v in _errors(points, np.where(found, G, 1.0)))
            db = 20.0 / math.log(10.0) * e_gain
            per_output[name] = {"gain_rms_db": float(np.sqrt(np.mean(db**2))),
                                "phase_rms_deg": float(np.sqrt(np.mean(e_phase**2))),
                                "chi2": float(np.mean(z_gain**2 + z_phase**2) / 2.0), "n_points": int(db.size)}
            all_gain.append(db)
            all_phase.append(e_phase)
            all_z.append(np.concatenate([z_gain, z_phase]))
        if not all_gain:
            raise FrequencyError(f"model {label!r}: its simulation resolves none of the measured points")
        g, p, z = (np.concatenate(v) for v in (all_gain, all_phase, all_z))
        out[label] = Merit(int(g.size), float(np.sqrt(np.mean(g**2))), float(np.sqrt(np.mean(p**2))),
                           float(np.mean(z**2)), per_output)
    return out


def simulated_measurement(model: Parameters | FitResult | RigModel, logs: Sequence[Log], measurement: Measurement,
                          input: str = "voltage", substeps: int | None = None) -> dict[str, MeasuredResponse]:
    """The model's response estimated as the rig's was: every log's input through the model's
    simulation (:func:`lfjc_opt.simulation.plant.simulate`, Coulomb friction and saturation included),
    then the estimator of `measurement` on the simulated outputs (a sine run's frequency and
    transient cut, the Welch segment). For a nonlinear rig this is its describing function at the
    measured amplitude, which a transfer function is not.

    Parameters
    ----------
    model
        A rig (simulated with `input`), a :class:`lfjc_opt.RigModel` (its input kind and limit:
        a fitted model's file) or a usable `FitResult` (its fitted rig, input kind and limit).
    logs
        The measured logs, named as in `measurement`.
    measurement
        What :func:`estimation.frequency.measure.measure` returned for `logs`.
    input
        ``"voltage"`` or ``"force"`` for a rig given as `Parameters`.
    substeps
        RK4 substeps per sample (default: from the rig's rates).

    Returns
    -------
    dict
        Per output, the model's points (noise-free, so their standard errors are tiny).

    Raises
    ------
    FrequencyError
        A model of another type, or logs that do not match `measurement`.
    """
    if isinstance(model, FitResult):
        model = model.to_model()
    elif isinstance(model, Parameters):
        model = RigModel(model, check_input_kind(input))
    elif not isinstance(model, RigModel):
        raise FrequencyError(f"a simulated model must be Parameters, a RigModel or a FitResult, got {type(model).__name__}")
    params, kind = model.params, model.input
    limit = model.input_limit if kind == "force" else None
    runs = {r.name: r for r in measurement.sine_runs}
    outputs = tuple(measurement.points)
    parts, sines = [], []
    for log in logs:
        x = simulate_states(params, log.t, log.vm, input=kind, substeps=substeps, input_limit=limit)
        names = tuple(n for n in outputs if getattr(log, n) is not None)
        sim = Log(t=log.t, vm=log.vm, name=log.name, **{n: x[:, STATE_NAMES.index(n)] for n in names})
        if log.name in runs:
            run = runs[log.name]
            sines.append(sine_response(sim, names, frequency=run.frequency, transient=run.transient))
        else:
            parts.append(welch_response(sim, names, segment=measurement.segment))
    if any(r.outputs for r in sines):
        parts.append(collect(sines))
    return merge(parts)
