"""The model's frequency response: transfer functions, Bode data, resonance and anti-resonance.

Everything comes from the CasADi equations of motion: the numeric transfer functions from the
linearised ``A, B`` of :func:`lfjc_opt.model.linear.state_space`, and :func:`response_function` (for
fits) from the same symbolic EOM, differentiated by ``casadi.jacobian``.

For a single-input, single-output ``G(s) = c (sI - A)⁻¹ b`` the numerator and denominator are

    den(s) = det(sI - A),    num(s) = det(sI - A + b c) - det(sI - A),

(the matrix determinant lemma), both in descending powers of s. With input Fc (force) the
closed forms are ``xc/Fc = (Mc2 s² + Beq2 s + Ks) / (s D(s))``, ``x2/Fc = Ks / (s D(s))``,
``D(s) = (Mc s + Beq1)(Mc2 s² + Beq2 s + Ks) + Ks (Mc2 s + Beq2)``; the voltage input multiplies
the numerators by ``force_gain`` and adds ``emf_damping`` to Beq1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from lfjc_opt.analysis.gains import gain_db, gain_unit
from lfjc_opt.checks import as_vector
from lfjc_opt.errors import OutputNameError, ParameterError
from lfjc_opt.lazy import lazy_import
from lfjc_opt.model.eom import MODEL_PARAMETERS, STATE_NAMES, check_input_kind, dynamics
from lfjc_opt.model.linear import StateSpace, state_space
from lfjc_opt.rig.parameters import Parameters

ca = lazy_import("casadi")

__all__ = [
    "TransferFunction", "transfer_function", "FrequencyResponse", "frequency_response", "Mode", "Modes",
    "modes",
]

#: Outputs with a transfer function: the states ``xc, x2`` (m) and ``dxc, dx2`` (m/s).
FREQUENCY_OUTPUTS = STATE_NAMES
#: Polynomial coefficients below this fraction of the largest one are round-off (set to 0):
#: the rig's genuine coefficients span about 5 decades.
COEFFICIENT_RTOL = 1e-10



def _check_output(output: str) -> int:
    if output not in FREQUENCY_OUTPUTS:
        raise OutputNameError(f"unknown output {output!r}; valid outputs: {', '.join(FREQUENCY_OUTPUTS)}")
    return FREQUENCY_OUTPUTS.index(output)


def as_model(model: Parameters | StateSpace | None, input: str) -> StateSpace:
    """`model` as a StateSpace: itself, or the rig (the handout's when None) linearised for
    the `input` kind (``"voltage"`` or ``"force"``)."""
    if isinstance(model, StateSpace):
        return model
    if model is not None and not isinstance(model, Parameters):
        raise ParameterError(f"model must be Parameters or a StateSpace, got {type(model).__name__}")
    return state_space(model, input=check_input_kind(input))


def _clean(poly: np.ndarray) -> np.ndarray:
    poly = np.where(np.abs(poly) < COEFFICIENT_RTOL * np.max(np.abs(poly), initial=0.0), 0.0, poly)
    nonzero = np.flatnonzero(poly)
    return poly[nonzero[0]:] if nonzero.size else np.zeros(1)


@dataclass(frozen=True)
class TransferFunction:
    """``G(s) = num(s) / den(s)`` from `input` (V: the motor voltage or a force in volt units) to `output` (m or m/s).

    Attributes
    ----------
    num, den : coefficients in descending powers of s; `den` is monic (leading coefficient 1).
    input : ``"voltage"`` or ``"force"``.
    output : one of ``FREQUENCY_OUTPUTS``.
    """

    num: np.ndarray
    den: np.ndarray
    input: str
    output: str

    @property
    def unit(self) -> str:
        """Unit of the gain, e.g. ``"m/V"`` or ``"(m/s)/V"`` (per V of the input, whatever its kind)."""
        return gain_unit(self.output, self.input)

    @property
    def poles(self) -> np.ndarray:
        """Roots of `den` (1/s), complex, sorted by descending real part."""
        return _sorted_roots(self.den)

    @property
    def zeros(self) -> np.ndarray:
        """Roots of `num` (1/s), complex, sorted by descending real part (empty when constant)."""
        return _sorted_roots(self.num)

    def __call__(self, s: Any) -> np.ndarray:
        """``G(s)`` at complex `s` (any shape, 1/s)."""
        s = np.asarray(s, dtype=complex)
        return np.polyval(self.num, s) / np.polyval(self.den, s)

    def to_control(self) -> Any:
        """A ``control.TransferFunction`` (needs the optional python-control package).

        Returns
        -------
        control.TransferFunction
            The same numerator and denominator, with the input and output named.

        Raises
        ------
        ImportError
            When python-control is not installed.
        """
        try:
            import control  # noqa: PLC0415  (optional dependency)
        except ImportError as exc:
            raise ImportError("to_control() needs python-control: pip install control") from exc
        return control.tf(self.num, self.den, inputs=[self.input], outputs=[self.output])


def _sorted_roots(poly: np.ndarray) -> np.ndarray:
    r = np.roots(poly).astype(complex) if poly.size > 1 else np.zeros(0, dtype=complex)
    return r[np.lexsort((-r.imag, -r.real))]


def transfer_function(model: Parameters | StateSpace | None = None, output: str = "xc",
                      input: str = "voltage") -> TransferFunction:
    """The transfer function from the input to one output of the linearised CasADi model.

    Parameters
    ----------
    model
        A rig (linearised with :func:`lfjc_opt.model.linear.state_space`), a ready `StateSpace`
        (its own input kind is used), or None for the handout's rig.
    output
        ``"xc"``, ``"x2"`` (m) or ``"dxc"``, ``"dx2"`` (m/s).
    input
        ``"voltage"`` (Vm, V) or ``"force"`` (Fc, N); ignored for a `StateSpace`.

    Returns
    -------
    TransferFunction
        ``num = det(sI - A + b c) - det(sI - A)``, ``den = det(sI - A)``, coefficients below
        ``COEFFICIENT_RTOL`` of the largest set to 0 (so the integrator's pole is exactly 0),
        and a common root at s = 0 cancelled (a velocity's response has no integrator).
    """
    ss = as_model(model, input)
    c = np.eye(4)[_check_output(output)].reshape(1, 4)
    den = _clean(np.real(np.poly(ss.A)))
    num = _clean(np.real(np.poly(ss.A - ss.B @ c)) - np.real(np.poly(ss.A)))
    while num.size > 1 and num[-1] == 0.0 and den[-1] == 0.0:  # a velocity cancels the integrator
        num, den = num[:-1], den[:-1]
    return TransferFunction(num, den, ss.input, output)


def transfer_functions(model: Parameters | StateSpace | None = None, input: str = "voltage",
                       outputs: tuple[str, ...] = ("xc", "x2")) -> dict[str, TransferFunction]:
    """:func:`transfer_function` for each of `outputs` of `model` (see there for `input`)."""
    return {name: transfer_function(model, name, input) for name in outputs}


@dataclass(frozen=True)
class FrequencyResponse:
    """A model's response on a frequency grid.

    Attributes
    ----------
    frequency : (n,) frequencies (Hz).
    response : per output, (n,) complex ``G(j 2π f)`` (m/V or (m/s)/V).
    input : the input kind.
    """

    frequency: np.ndarray
    response: dict[str, np.ndarray]
    input: str

    def gain(self, output: str, db: bool = False) -> np.ndarray:
        """``|G|`` (n,) of `output` in m/V (or (m/s)/V); with `db`, in dB re 1 m/V
        (``lfjc_opt.analysis.gains.gain_db``).

        Parameters
        ----------
        output : str
            One of the response's outputs (``"xc"``, ``"x2"``, ``"dxc"``, ``"dx2"``).
        db : bool
            Whether to give the gain in dB re 1 m/V (or (m/s)/V).

        Returns
        -------
        numpy.ndarray, shape (n,)
            The gain at each frequency of the grid.
        """
        gain = np.abs(self._get(output))
        return gain_db(gain) if db else gain

    def phase(self, output: str) -> np.ndarray:
        """Phase (n,) of `output` in degrees, unwrapped along the grid.

        Parameters
        ----------
        output : str
            One of the response's outputs (``"xc"``, ``"x2"``, ``"dxc"``, ``"dx2"``).

        Returns
        -------
        numpy.ndarray, shape (n,)
            The phase at each frequency of the grid (deg).
        """
        return np.degrees(np.unwrap(np.angle(self._get(output))))

    def plot(self, db: bool = False, modes: "Modes | None" = None) -> Any:
        """The Bode diagram of this response (``lfjc_opt.analysis.figures.model_figure``):
        gain in m/V on a log axis (dB re 1 m/V with `db`) over the phase (deg), against
        frequency (Hz), the resonance and anti-resonance of `modes` marked.

        Parameters
        ----------
        db : bool
            Whether to draw the gain in dB re 1 m/V.
        modes : Modes or None
            The modes whose resonance and anti-resonance to mark; None: none.

        Returns
        -------
        matplotlib.figure.Figure
            The figure.

        Raises
        ------
        EmptyResultError
            When the response holds no output or no frequency.
        """
        from lfjc_opt.analysis.figures import model_figure  # noqa: PLC0415  (figures import this module)

        return model_figure(bode=self, modes=modes, db=db)

    def _get(self, output: str) -> np.ndarray:
        if output not in self.response:
            raise OutputNameError(f"no output {output!r} in this response; it has {', '.join(self.response)}")
        return self.response[output]


def frequency_response(model: Parameters | StateSpace | None, frequency: Any, outputs: tuple[str, ...] = ("xc", "x2"),
                       input: str = "voltage") -> FrequencyResponse:
    """``C (jωI - A)⁻¹ B`` of the linearised model at `frequency` (n,) Hz, ω = 2π f.

    Parameters
    ----------
    model : Parameters, StateSpace or None
        A rig, a `StateSpace`, or None (the handout's); see :func:`transfer_function`.
    frequency : array_like
        (n,) frequencies (Hz), finite and positive (the integrator makes f = 0 infinite).
    outputs : tuple of str
        Names among ``xc, x2`` (m) and ``dxc, dx2`` (m/s).
    input : str
        ``"voltage"`` or ``"force"`` (ignored for a `StateSpace`).

    Returns
    -------
    FrequencyResponse
        The complex response (n,) per output, in m/V or (m/s)/V; evaluated by a linear solve per
        frequency (not from the polynomials: better conditioned).

    Raises
    ------
    ParameterError, OutputNameError
        A frequency that is not positive; an unknown output.

    Examples
    --------
    >>> from lfjc_opt import Parameters, frequency_response
    >>> response = frequency_response(Parameters(), [1.0, 5.0])
    >>> abs(response.response["x2"]).round(4)
    array([0.0173, 0.0007])
    """
    ss = as_model(model, input)
    f = as_vector(frequency, None, "frequency")
    if np.any(f <= 0):
        raise ParameterError(f"frequencies must be positive (Hz), got a minimum of {f.min()!r}")
    rows = [_check_output(name) for name in outputs]
    jw = 2j * np.pi * f
    X = np.linalg.solve(jw[:, None, None] * np.eye(4) - ss.A, np.broadcast_to(ss.B.astype(complex), (f.size, 4, 1)))
    return FrequencyResponse(f, {name: X[:, row, 0] for name, row in zip(outputs, rows)}, ss.input)


@dataclass(frozen=True)
class Mode:
    """A lightly damped pair of roots ``-ζ ωn ± j ωn √(1 - ζ²)``.

    Attributes
    ----------
    wn : float
        Natural frequency (rad/s); `hz` gives it in Hz.
    zeta : float
        Damping ratio.
    """

    wn: float
    zeta: float

    @property
    def hz(self) -> float:
        """Natural frequency in Hz, ``wn / 2π``."""
        return self.wn / (2.0 * math.pi)

    @property
    def wd(self) -> float:
        """Damped frequency ``wn √(1 - ζ²)`` (rad/s)."""
        return self.wn * math.sqrt(max(1.0 - self.zeta**2, 0.0))


@dataclass(frozen=True)
class Modes:
    """The rig's resonance and anti-resonance.

    Attributes
    ----------
    resonance : the complex pole pair (both carts moving against the spring), or None when the
        poles are all real (overdamped).
    antiresonance : the complex zero pair of ``xc / input`` (the load cart against a still IP02
        cart: ``wn = √(Ks / Mc2)``, ``ζ = Beq2 / (2 √(Ks Mc2))``), or None when real.
    poles : (4,) all poles (1/s); one is 0 (the cart's position integrates its velocity).
    """

    resonance: Mode | None
    antiresonance: Mode | None
    poles: np.ndarray


def _complex_mode(roots: np.ndarray) -> Mode | None:
    upper = roots[roots.imag > 0]
    if upper.size == 0:
        return None
    r = upper[np.argmin(np.abs(upper))]
    return Mode(wn=float(abs(r)), zeta=float(-r.real / abs(r)))


def modes(model: Parameters | StateSpace | None = None, input: str = "voltage") -> Modes:
    """Resonance (poles) and anti-resonance (zeros of ``xc / input``) of `model`.

    Parameters
    ----------
    model : Parameters, StateSpace or None
        A rig, a `StateSpace`, or None (the handout's); see :func:`transfer_function`.
    input : str
        ``"voltage"`` or ``"force"``; the damping does not depend on it.

    Returns
    -------
    Modes
        The resonance, the anti-resonance (each a :class:`Mode`, or None when real) and the poles.
    """
    G = transfer_function(model, "xc", input)
    return Modes(_complex_mode(G.poles), _complex_mode(G.zeros), G.poles)


@lru_cache(maxsize=None)
def response_function(input: str = "voltage") -> ca.Function:
    """``H(p[9], w) -> (re[4], im[4])``: the state's response ``(jωI - A(p))⁻¹ B(p)`` to the input
    at ω = `w` rad/s, ``A(p), B(p)`` the Jacobians of the CasADi EOM at rest without Coulomb
    friction; rows ``xc, x2`` (m per V), ``dxc, dx2`` (m/s per V).

    `input` is ``"voltage"`` or ``"force"``. The complex solve is written as a real one,
    ``[[-A, -ωI], [ωI, -A]] [re; im] = [B; 0]``, so the Function is differentiable in `p`.
    """
    check_input_kind(input)
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u")
    p, w = ca.SX.sym("p", len(MODEL_PARAMETERS)), ca.SX.sym("w")
    rhs = dynamics(input, coulomb=False, residual=False)(x, u, p)
    A = ca.substitute(ca.jacobian(rhs, x), ca.vertcat(x, u), ca.DM.zeros(5))
    B = ca.substitute(ca.jacobian(rhs, u), ca.vertcat(x, u), ca.DM.zeros(5))
    eye = ca.SX.eye(4)
    M = ca.vertcat(ca.horzcat(-A, -w * eye), ca.horzcat(w * eye, -A))
    z = ca.solve(M, ca.vertcat(B, ca.SX.zeros(4)))
    return ca.Function("frequency_response", [p, w], [z[:4], z[4:]], ["p", "w"], ["re", "im"])
