"""The linear model's step response with its figures (MATLAB's ``step`` and ``stepinfo``), its
damping table (``damp``) and its poles and zeros (``pzmap``).

The step response is exact at the samples: a step is held, so the ZOH discretisation
``x[k+1] = Ad x[k] + Bd u`` (:func:`lfjc_opt.model.discretise.c2d_zoh`) reproduces the
continuous response without integration error. The cart positions integrate their velocity
(the pole at s = 0), so their step response ramps and has no final value: it is described by
its steady slope, the velocities' final value. The velocities settle, to ``G(0)`` times the
step, ``G`` the velocity's transfer function (with the voltage input, both carts drift at
``force_gain / (Beq1 + emf_damping + Beq2)`` m/s per V).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lfjc_opt.analysis.frequency import FREQUENCY_OUTPUTS, as_model, transfer_function
from lfjc_opt.analysis.properties import ORIGIN_TOL, poles
from lfjc_opt.checks import require_count, require_finite, require_positive
from lfjc_opt.errors import OutputNameError, ParameterError, ShapeError
from lfjc_opt.model.discretise import c2d_zoh
from lfjc_opt.model.eom import STATE_UNITS
from lfjc_opt.model.linear import StateSpace
from lfjc_opt.rig.parameters import Parameters

__all__ = ["StepInfo", "StepResponse", "step_info", "step_response", "PoleInfo", "damp", "PoleZero", "pole_zero"]

#: Settling band, as a fraction of the final value (MATLAB's and python-control's default).
SETTLING_THRESHOLD = 0.02
#: Rise time from this fraction of the final value to that one.
RISE_LIMITS = (0.1, 0.9)
#: Samples of a step response on its default grid.
STEP_SAMPLES = 4000


@dataclass(frozen=True)
class StepInfo:
    """Figures of one output's step response (MATLAB's ``stepinfo``).

    Attributes
    ----------
    final : the steady-state value ``G(0) × amplitude`` (the output's unit); inf for an output
        that integrates (a position), whose response ramps.
    slope : for an integrating output, its steady rate (unit/s: m/s for a position); 0 otherwise.
    rise_time : from 10 % to 90 % of `final` (s); nan for a ramp.
    settling_time : after which the response stays within 2 % of `final` (s); nan for a ramp,
        inf when it has not settled by the end of the response.
    overshoot : peak excursion beyond `final`, % of it (0 when none); nan for a ramp.
    peak, peak_time : the largest excursion (the output's unit, signed like `final`) and when (s).
    """

    final: float
    slope: float
    rise_time: float
    settling_time: float
    overshoot: float
    peak: float
    peak_time: float

    def to_dict(self) -> dict[str, float]:
        """The figures as a plain dict (non-finite values stay floats).

        Returns
        -------
        dict of str to float
            Each figure by its field name.
        """
        return dict(self.__dict__)


def _crossing(t: np.ndarray, e: np.ndarray, k: int) -> float:
    """Time at which `e` passes zero between samples k and k + 1 (linear interpolation)."""
    if k + 1 >= t.size or e[k] == e[k + 1]:
        return float(t[min(k, t.size - 1)])
    return float(t[k] + (t[k + 1] - t[k]) * e[k] / (e[k] - e[k + 1]))


def step_info(t: np.ndarray, y: np.ndarray, final: float, *, settling: float = SETTLING_THRESHOLD,
              rise: tuple[float, float] = RISE_LIMITS) -> StepInfo:
    """Rise time, settling time, overshoot and peak of a step response `y` (n,) on `t` (n,) s
    from 0 towards `final` (finite, non-zero); crossing times interpolated between samples.

    Parameters
    ----------
    t, y
        The response's times (s, increasing, from the step at ``t[0]``) and values.
    final
        Its steady-state value.
    settling
        Settling band, a fraction of ``|final|``.
    rise
        The rise time's lower and upper fractions of `final`.

    Returns
    -------
    StepInfo
        Rise and settling times (s), overshoot (%) and the peak with its time (s).

    Raises
    ------
    ShapeError, ParameterError
        Mismatched or too short arrays; `final` zero or not finite.
    """
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if t.ndim != 1 or t.shape != y.shape or t.size < 2:
        raise ShapeError(f"t and y must be (n,) arrays of the same length >= 2, got {t.shape} and {y.shape}")
    final = require_finite("final", final)
    if final == 0.0:
        raise ParameterError("final must be non-zero: a step response that ends where it started has no rise time")
    z = y / final                      # normalised: rises from 0 to 1
    lo, hi = rise
    k_lo, k_hi = int(np.argmax(z >= lo)), int(np.argmax(z >= hi))
    rise_time = (_crossing(t, z - hi, k_hi - 1) - _crossing(t, z - lo, k_lo - 1)
                 if z[k_hi] >= hi and k_lo > 0 and k_hi > 0 else math.nan)
    outside = np.flatnonzero(np.abs(z - 1.0) > settling)
    if outside.size == 0:
        settling_time = 0.0
    elif outside[-1] == z.size - 1:
        settling_time = math.inf
    else:
        k = int(outside[-1])
        settling_time = _crossing(t, np.abs(z - 1.0) - settling, k) - float(t[0])
    k_peak = int(np.argmax(z))
    return StepInfo(final=final, slope=0.0, rise_time=rise_time, settling_time=settling_time,
                    overshoot=max(0.0, float(z[k_peak]) - 1.0) * 100.0, peak=float(y[k_peak]),
                    peak_time=float(t[k_peak] - t[0]))


@dataclass(frozen=True)
class StepResponse:
    """The response of the linear model, from rest, to a step of the input at t = 0.

    Attributes
    ----------
    t : (n,) times (s).
    response : per output, (n,) values (m or m/s).
    info : per output, its :class:`StepInfo`.
    input : ``"voltage"`` (a step of the motor voltage) or ``"force"`` (of the cart force, in the
        rig's force unit: volt units for the lab's models).
    amplitude : the step's size (V).
    """

    t: np.ndarray
    response: dict[str, np.ndarray]
    info: dict[str, StepInfo]
    input: str
    amplitude: float

    def unit(self, output: str) -> str:
        """Unit of `output`'s response: m or m/s.

        Parameters
        ----------
        output : str
            A state name (``"xc"``, ``"x2"``, ``"dxc"``, ``"dx2"``).

        Returns
        -------
        str
            ``"m"`` for a position, ``"m/s"`` for a velocity.
        """
        return STATE_UNITS[FREQUENCY_OUTPUTS.index(output)]

    def plot(self) -> Any:
        """The step response drawn (``lfjc_opt.analysis.figures.model_figure``): positions
        (mm) over velocities (mm/s) against time (s), each with its figures in the legend.

        Returns
        -------
        matplotlib.figure.Figure
            The figure.

        Raises
        ------
        EmptyResultError
            When the response holds no output.
        """
        from lfjc_opt.analysis.figures import model_figure  # noqa: PLC0415  (figures import this module)

        return model_figure(step=self)


def _default_duration(model: StateSpace) -> float:
    """Ten times the slowest time constant of the model's poles off the origin (s)."""
    decay = [-p.real for p in poles(model) if abs(p) >= ORIGIN_TOL and p.real < 0.0]
    if not decay:
        raise ParameterError("the model has no decaying pole to size the step response by; give duration")
    return 10.0 / min(decay)


def step_response(model: Parameters | StateSpace | None = None, *, input: str = "voltage",
                  outputs: tuple[str, ...] = FREQUENCY_OUTPUTS, amplitude: float = 1.0,
                  duration: float | None = None, samples: int = STEP_SAMPLES) -> StepResponse:
    """The linear model's response to a step of `amplitude` at t = 0, from rest, exact at the samples.

    Parameters
    ----------
    model
        A rig (linearised for `input`), a `StateSpace` (its own input kind), or None (the handout's).
    input
        ``"voltage"`` (the motor voltage) or ``"force"`` (the cart force, in volt units for the
        lab's models); ignored for a StateSpace.
    outputs
        Names among ``xc, x2`` (m) and ``dxc, dx2`` (m/s).
    amplitude
        The step (V: the voltage, or the force in volt units), non-zero.
    duration
        Length (s); by default ten times the slowest time constant off the origin (4.3 s on
        the handout's rig).
    samples
        Samples of the response (100 to 10⁶).

    Returns
    -------
    StepResponse
        With each output's :class:`StepInfo`: a settling output (a velocity) by
        :func:`step_info` against its final value ``G(0) amplitude``; an integrating one (a
        position) by its steady slope.

    Raises
    ------
    OutputNameError, ParameterError
        An unknown output; a zero or non-finite amplitude, a bad duration or sample count.

    Examples
    --------
    >>> from lfjc_opt import Parameters, step_response
    >>> response = step_response(Parameters(), outputs=("x2",))
    >>> round(response.info["x2"].slope, 3)  # m/s per V, once the carts move together
    0.121
    """
    ss = as_model(model, input)
    unknown = [n for n in outputs if n not in FREQUENCY_OUTPUTS]
    if unknown or not outputs:
        raise OutputNameError(f"unknown output(s) {unknown or '(none given)'}; valid: {', '.join(FREQUENCY_OUTPUTS)}")
    amplitude = require_finite("amplitude", amplitude)
    if amplitude == 0.0:
        raise ParameterError("amplitude (the step, V) must be non-zero")
    duration = _default_duration(ss) if duration is None else require_positive("duration (s)", duration)
    samples = require_count("samples", samples, 100, 1_000_000)
    t = np.linspace(0.0, duration, samples)
    Ad, Bd = c2d_zoh(ss.A, ss.B, float(t[1] - t[0]))
    x = np.zeros((samples, ss.A.shape[0]))
    for k in range(samples - 1):
        x[k + 1] = Ad @ x[k] + Bd[:, 0] * amplitude
    response, info = {}, {}
    for name in outputs:
        y = x[:, FREQUENCY_OUTPUTS.index(name)]
        G = transfer_function(ss, name)
        if G.den[-1] == 0.0:                  # an integrator: the response ramps at the velocity's final value
            velocity = transfer_function(ss, "d" + name)
            slope = amplitude * velocity.num[-1] / velocity.den[-1]
            info[name] = StepInfo(final=math.inf, slope=float(slope), rise_time=math.nan, settling_time=math.nan,
                                  overshoot=math.nan, peak=float(y[np.argmax(np.abs(y))]),
                                  peak_time=float(t[np.argmax(np.abs(y))]))
        else:
            info[name] = step_info(t, y, amplitude * G.num[-1] / G.den[-1])
        response[name] = y
    return StepResponse(t, response, info, ss.input, amplitude)


@dataclass(frozen=True)
class PoleInfo:
    """One pole of the damping table (MATLAB's ``damp``).

    Attributes
    ----------
    pole : the pole (1/s), complex.
    wn : natural frequency ``|pole|`` (rad/s).
    zeta : damping ratio ``-Re(pole) / |pole|``; nan at the origin.
    time_constant : ``1 / |Re(pole)|`` (s); inf on the imaginary axis (an integrator at the origin).
    """

    pole: complex
    wn: float
    zeta: float
    time_constant: float

    @property
    def hz(self) -> float:
        """Natural frequency in Hz, ``wn / 2π``."""
        return self.wn / (2.0 * math.pi)


def damp(model: Parameters | StateSpace | None = None, input: str = "voltage") -> tuple[PoleInfo, ...]:
    """The damping table of `model` (MATLAB's ``damp``): one :class:`PoleInfo` per pole.

    Parameters
    ----------
    model : Parameters, StateSpace or None
        A rig, a `StateSpace`, or None (the handout's); see :func:`step_response`.
    input : str
        ``"voltage"`` or ``"force"``; the poles do not depend on it.

    Returns
    -------
    tuple of PoleInfo
        In the order of :func:`poles` (descending real part).
    """
    rows = []
    for p in poles(as_model(model, input)):
        wn = float(abs(p))
        rows.append(PoleInfo(complex(p), wn, float(-p.real / wn) if wn > 0.0 else math.nan,
                             float(1.0 / abs(p.real)) if abs(p.real) > ORIGIN_TOL else math.inf))
    return tuple(rows)


@dataclass(frozen=True)
class PoleZero:
    """Poles and zeros of the model (MATLAB's ``pzmap``).

    Attributes
    ----------
    poles : (4,) the poles (1/s), complex.
    zeros : per output, the zeros (1/s) of its transfer function from the input (none for x2).
    input : the input kind.
    """

    poles: np.ndarray
    zeros: dict[str, np.ndarray]
    input: str

    def plot(self) -> Any:
        """The pole-zero map (``lfjc_opt.analysis.figures.model_figure``).

        Returns
        -------
        matplotlib.figure.Figure
            Real part (1/s) against imaginary part (rad/s) of the poles and zeros.
        """
        from lfjc_opt.analysis.figures import model_figure  # noqa: PLC0415  (figures import this module)

        return model_figure(pz=self)


def pole_zero(model: Parameters | StateSpace | None = None, input: str = "voltage",
              outputs: tuple[str, ...] = ("xc", "x2")) -> PoleZero:
    """The poles of `model` and the zeros of each of `outputs`' transfer functions (MATLAB's ``pzmap``).

    Parameters
    ----------
    model : Parameters, StateSpace or None
        A rig, a `StateSpace`, or None (the handout's); see :func:`step_response`.
    input : str
        ``"voltage"`` or ``"force"`` (ignored for a StateSpace).
    outputs : tuple of str
        Names among ``xc, x2, dxc, dx2``.

    Returns
    -------
    PoleZero
        The poles (1/s) and, per output, its zeros (1/s).
    """
    ss = as_model(model, input)
    return PoleZero(poles(ss), {name: transfer_function(ss, name).zeros for name in outputs}, ss.input)
