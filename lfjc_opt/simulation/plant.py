"""Simulation of the continuous plant under a sampled, held, saturated input; sensor model."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lfjc_opt.checks import as_vector, require_nonnegative, require_positive, uniform_sample_time
from lfjc_opt.errors import LfjcError, LinearModelError, ParameterError, ShapeError
from lfjc_opt.io.log import Log
from lfjc_opt.model.eom import INPUT_NAMES, check_input_kind, parameter_vector
from lfjc_opt.model.integrate import StepTerms, accumulated, piece_lengths, sample_step, substeps_for
from lfjc_opt.model.linear import StateSpace
from lfjc_opt.rig.control_models import from_control, is_control_model, lumped_rig
from lfjc_opt.rig.model_files import load_model
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.rig_model import RigModel

__all__ = ["Plant", "simulate", "Sensor"]


def saturate(u: Any, limit: float) -> Any:
    """Clip `u` to ``[-limit, limit]`` (the amplifier); NaN is an error, not a silent value.

    A Python float (one command of a closed loop) comes back as a float without a round trip
    through numpy; anything else as an array of `u`'s shape.
    """
    if isinstance(u, float):
        if u != u:
            raise LfjcError("input command contains NaN")
        return min(max(u, -limit), limit)
    u = np.asarray(u, dtype=float)
    if np.any(np.isnan(u)):
        raise LfjcError("input command contains NaN")
    return np.clip(u, -limit, limit)


class Plant:
    """The continuous plant stepped one sample at a time (for closed-loop simulation).

    ``Plant(params, Ts).step(x, u)`` returns the state (4,) after `Ts` seconds with `u` held.
    The one-sample map is the rig's (RK4 for the viscous and smooth-coulomb laws, the
    time-stepping step for the stick-slip law, with its stops), a CasADi Function built once;
    `step` evaluates it through preallocated buffers (no conversion of arguments per call).

    Parameters
    ----------
    params : Parameters
        The rig.
    Ts : float
        Sample time (s), positive.
    input : str
        ``"voltage"`` (saturated at ±v_max) or ``"force"`` (at ±`input_limit`).
    clamp_cart : bool
        Hold the IP02 cart still (the free-oscillation experiment).
    substeps : int or None
        Integration steps per sample; by default enough for the rig's fastest mode.
    input_limit : float or None
        A force input's saturation (its units; None: none); must be None for a voltage input.

    Attributes
    ----------
    limit : float
        The saturation of the input (V, or the force input's units; inf for none).

    Raises
    ------
    LfjcError, ParameterError
        An `input_limit` for a voltage input; a sample time or limit that is not positive.
    """

    def __init__(self, params: Parameters, Ts: float, *, input: str = "voltage",
                 clamp_cart: bool = False, substeps: int | None = None, input_limit: float | None = None) -> None:
        self.params = params
        self.Ts = require_positive("Ts", Ts)
        self.input = check_input_kind(input)
        self.substeps = substeps if substeps is not None else substeps_for(self.Ts, params)
        self._F = sample_step(self.Ts, self.substeps, input, StepTerms.of(params), clamp_cart=clamp_cart)
        self._p = parameter_vector(params)
        if input == "voltage":
            if input_limit is not None:
                raise LfjcError("a voltage input saturates at the rig's v_max: set v_max, not input_limit")
            self.limit = params.v_max
        else:
            self.limit = np.inf if input_limit is None else require_positive("input_limit", input_limit)
        self._x_in, self._u_in, self._x_out = np.zeros(4), np.zeros(1), np.zeros(4)
        self._buffer, self._evaluate = self._F.buffer()
        for i, arg in enumerate((self._x_in, self._u_in, self._p)):
            self._buffer.set_arg(i, memoryview(arg))
        self._buffer.set_res(0, memoryview(self._x_out))

    @classmethod
    def of(cls, model: RigModel, Ts: float, **options: Any) -> "Plant":
        """The plant of the rig model `model` (its input kind and, for a force, its input limit).

        Parameters
        ----------
        model : RigModel
            The rig and its input (voltage, or a force with its limit).
        Ts : float
            Sample time (s).
        **options
            ``clamp_cart``, ``substeps``, as for the constructor.

        Returns
        -------
        Plant
            The plant stepped by `Ts`.
        """
        limit = model.input_limit if model.input == "force" else None
        return cls(model.params, Ts, input=model.input, input_limit=limit, **options)

    def applied(self, u: Any) -> Any:
        """The input the plant actually receives: `u` clipped to ±v_max for voltage input.

        Parameters
        ----------
        u : float or array_like
            The command (V, or the force input's units), any shape.

        Returns
        -------
        float or numpy.ndarray
            `u` clipped to ``±limit``: a float for a float, else an array of `u`'s shape.
        """
        return saturate(u, self.limit)

    def step(self, x: Any, u: float) -> np.ndarray:
        """State (4,) after one sample from state `x` (4,) with input `u` (V or N) held.

        Parameters
        ----------
        x : array_like, shape (4,)
            The state ``[xc, x2, dxc, dx2]`` (m, m, m/s, m/s).
        u : float
            The input held over the sample (V, or the force input's units), clipped to ``±limit``.

        Returns
        -------
        numpy.ndarray, shape (4,)
            The state one sample later.

        Raises
        ------
        ShapeError
            `x` is not of shape (4,).
        """
        u = saturate(float(u), self.limit)
        try:
            self._x_in[:] = x
        except (ValueError, TypeError) as exc:
            raise ShapeError(f"x must be a state of shape (4,), got {np.shape(x)}") from exc
        self._u_in[0] = u
        self._evaluate()
        return self._x_out.copy()

    def run(self, x0: Any, u: Any) -> np.ndarray:
        """States (N+1, 4) at the sample times from `x0` (4,) under inputs `u` (N,).

        Parameters
        ----------
        x0 : array_like, shape (4,)
            The initial state ``[xc, x2, dxc, dx2]`` (m, m, m/s, m/s).
        u : array_like, shape (N,)
            The input of each sample (V, or the force input's units), clipped to ``±limit``.

        Returns
        -------
        numpy.ndarray, shape (N+1, 4)
            `x0`, then the state after each sample.
        """
        u = self.applied(as_vector(u, None, "u"))
        x = as_vector(x0, 4, "x0")
        states, k = [x.reshape(1, 4)], 0
        for n in piece_lengths(u.size) if u.size else []:
            xs = np.asarray(accumulated(self._F, n)(x, u[k:k + n].reshape(1, -1), self._p))
            states.append(xs.T)
            x, k = xs[:, -1], k + n
        return np.vstack(states)


def simulate_states(params: Parameters, t: Any, u: Any, x0: Any = None, *, input: str = "voltage",
                    clamp_cart: bool = False, substeps: int | None = None,
                    input_limit: float | None = None) -> np.ndarray:
    """The true states of the rig `params` on a uniform grid `t` (N,) s with `u` (N,) held over
    each sample: the arrays :func:`simulate` puts in its log.

    Parameters
    ----------
    params : Parameters
        The rig.
    t : array_like
        (N,) uniformly sampled times (s).
    u : array_like
        (N,) the input (V, or the force input's units), held from ``t[k]`` to ``t[k+1]``;
        ``u[-1]`` acts after the last sample, so is unused.
    x0 : array_like or None
        (4,) initial state ``[xc, x2, dxc, dx2]`` (m, m, m/s, m/s); rest when None.
    input, clamp_cart, substeps, input_limit
        As for :class:`Plant`.

    Returns
    -------
    numpy.ndarray
        (N, 4) the true states at the sample times; the input saturated at ±v_max (voltage) or
        ±input_limit (force).

    Examples
    --------
    >>> import numpy as np
    >>> from lfjc_opt import Parameters, simulate
    >>> t = np.arange(0.0, 1.0, 0.01)
    >>> x = simulate(Parameters(), t, np.ones_like(t))  # 1 V for 1 s, from rest
    >>> x.shape, x[-1, :2].round(3)
    ((100, 4), array([0.106, 0.105]))
    """
    t = as_vector(t, None, "t")
    u = as_vector(u, t.size, "u")
    Ts = uniform_sample_time(t)
    x0 = np.zeros(4) if x0 is None else x0
    plant = Plant(params, Ts, input=input, clamp_cart=clamp_cart, substeps=substeps, input_limit=input_limit)
    return plant.run(x0, u[:-1])


def simulate(model: Parameters | RigModel | str | Path, u: Any, t: Any, x0: Any = None, *,
             input: str | None = None, clamp_cart: bool = False, substeps: int | None = None,
             input_limit: float | None = None, name: str = "simulated") -> Log:
    """Simulate `model` under the command `u` on the time grid `t`, as MATLAB's ``lsim(sys, u, t)``.

    The nonlinear plant (friction, the amplifier's saturation), `u` held over each sample.

    Parameters
    ----------
    model
        A rig (`Parameters`: a voltage input unless `input` says otherwise), a `RigModel` (its
        input kind and, for a force, its input limit), a model file or preset name
        (:func:`lfjc_opt.rig.model_files.load_model`), or a linear model of a two-cart rig: a
        `StateSpace` or python-control's ``StateSpace`` / ``TransferFunction`` (continuous or
        discrete; from the input to ``[xc; x2]`` or to the whole state), simulated as the rig
        of its lumped values (``lfjc_opt.rig.control_models.lumped_rig``: a force input of gain
        1, the rig it was linearised from when it has one).
    u
        The command (N,): the motor voltage (V), or for a force model the cart force in that
        model's units (``lfjc_opt.model.eom.INPUT_UNITS``).
    t
        Sample times (N,) s, uniformly spaced.
    x0
        Initial state (4,) ``[xc, x2, dxc, dx2]`` (m, m/s); rest when None.
    input
        ``"voltage"`` or ``"force"``: the kind of a `Parameters` (voltage when None); a model
        that states its kind must state this one.
    clamp_cart, substeps, input_limit
        As for :class:`Plant` (`input_limit` overrides a force model's own).
    name
        The log's name.

    Returns
    -------
    Log
        `t`, the command `u` as given (column ``vm``), the true states ``xc, x2, dxc, dx2`` at
        the sample times (no sensor: :class:`Sensor` adds encoder noise), its `input` kind set
        (``u[-1]`` acts after the last sample, so is unused). ``log.plot()``, ``log.window()``,
        ``log.to_csv()`` and ``compare_models(log, ...)`` work on it.

    Raises
    ------
    ShapeError
        When `u` and `t` differ in length or `x0` is not (4,).
    LogError
        When `t` is not uniformly increasing.
    ParameterError
        When `model` is none of the above, a file that cannot be read, or a model of another
        input kind than `input`.
    LinearModelError
        A linear model that is not one of a two-cart rig (not 4 states and 1 input, outputs
        that are neither the two positions nor the whole state, a structure no rig has).

    Examples
    --------
    >>> import numpy as np, lfjc_opt
    >>> t = np.arange(0.0, 2.0, 1e-3)
    >>> log = lfjc_opt.simulate(lfjc_opt.Parameters.handout(), np.where(t > 0.1, 1.0, 0.0), t)
    >>> log.columns
    ('t', 'vm', 'xc', 'x2', 'dxc', 'dx2')
    """
    rig = _as_rig_model(model, input)
    if input is not None and rig.input != input:
        raise ParameterError(f"input {input!r}, but {rig.description} takes a {rig.input} input: its values are in "
                             "that kind's units; leave input out")
    kind = rig.input
    limit = input_limit if input_limit is not None else (rig.input_limit if kind == "force" else None)
    t = as_vector(t, None, "t")
    u = as_vector(u, t.size, "u")
    x = simulate_states(rig.params, t, u, x0, input=kind, clamp_cart=clamp_cart, substeps=substeps, input_limit=limit)
    what = (f"{rig.name or 'the rig'} simulated under a given {INPUT_NAMES[kind]}, {u.size} samples at "
            f"{1.0 / (t[1] - t[0]):.6g} Hz")
    return Log(t=t, vm=u, xc=x[:, 0], x2=x[:, 1], dxc=x[:, 2], dx2=x[:, 3], name=name, description=what, input=kind)


def _as_rig_model(model: Any, input: str | None) -> RigModel:
    """`model` (Parameters, RigModel, a file or preset name, a linear model of a two-cart rig) as
    a RigModel."""
    if isinstance(model, RigModel):
        return model
    if isinstance(model, Parameters):
        return RigModel(model, check_input_kind(input or "voltage"))
    if isinstance(model, (str, Path)):
        return load_model(model, default_input=input or "voltage")
    if is_control_model(model):
        model = from_control(model)
    if isinstance(model, StateSpace):
        if np.shape(model.A) != (4, 4) or np.shape(model.B) != (4, 1):
            raise LinearModelError(f"a model of the two-cart rig has A (4, 4) and B (4, 1), got A "
                                   f"{np.shape(model.A)}, B {np.shape(model.B)}")
        return lumped_rig(model)
    raise ParameterError("simulate needs Parameters, a RigModel, a model file, a StateSpace or a python-control "
                         f"StateSpace or TransferFunction, got {type(model).__name__}")


@dataclass(frozen=True)
class Sensor:
    """Encoder model: Gaussian noise of `noise_std`, then quantisation to `resolution`.

    Attributes
    ----------
    noise_std : float
        Standard deviation of the position noise (m), non-negative.
    resolution : float or None
        Quantisation step (m); None uses each cart's encoder resolution from the parameters,
        0 turns quantisation off.
    """

    noise_std: float = 2e-5
    resolution: float | None = None

    def __post_init__(self) -> None:
        require_nonnegative("noise_std", self.noise_std)
        if self.resolution is not None:
            require_nonnegative("resolution", self.resolution)

    def measure(self, positions: Any, params: Parameters, rng: np.random.Generator) -> np.ndarray:
        """Measured positions (N, 2) from the true positions, as the encoders read them.

        Parameters
        ----------
        positions : array_like, shape (N, 2)
            True ``[xc, x2]`` (m).
        params : Parameters
            The rig, for its encoder resolutions (unless this sensor sets one).
        rng : numpy.random.Generator
            The source of the noise.

        Returns
        -------
        numpy.ndarray, shape (N, 2)
            `positions` plus noise, then quantised (m).
        """
        positions = np.asarray(positions, dtype=float)
        return self.quantiser(params)(positions + self.noise(np.shape(positions), rng))

    def read(self, log: Log, params: Parameters, rng: np.random.Generator) -> Log:
        """`log` (true positions, e.g. from :func:`simulate`) as the encoders of `params` read it.

        Parameters
        ----------
        log : Log
            A log of the true positions.
        params : Parameters
            The rig, for its encoder resolutions (unless this sensor sets one).
        rng : numpy.random.Generator
            The source of the noise.

        Returns
        -------
        Log
            `log` with its positions measured (noise, then quantised), its velocities left out
            (the rig logs none), everything else kept.
        """
        y = self.measure(np.column_stack([log.xc, log.x2]), params, rng)
        return dataclasses.replace(log, xc=y[:, 0], x2=y[:, 1], dxc=None, dx2=None)

    def noise(self, shape: tuple[int, ...], rng: np.random.Generator) -> np.ndarray:
        """Encoder noise of `shape` (m) from `rng`.

        Drawing (n, 2) at once gives the same values as n draws of (1, 2), so a closed loop can
        draw its whole run up front.

        Parameters
        ----------
        shape : tuple of int
            The shape of the draw, e.g. ``(n, 2)``.
        rng : numpy.random.Generator
            The source of the noise.

        Returns
        -------
        numpy.ndarray
            Gaussian noise of standard deviation ``noise_std`` (m), of `shape`.
        """
        return self.noise_std * rng.standard_normal(shape)

    def quantiser(self, params: Parameters) -> Callable[[np.ndarray], np.ndarray]:
        """The encoders of `params` as a function.

        Built once per run; each call is three array operations, with no per-call set-up.

        Parameters
        ----------
        params : Parameters
            The rig, for its encoder resolutions (unless this sensor sets one).

        Returns
        -------
        callable
            Positions (..., 2) in m to the same rounded to each cart's resolution (unchanged
            where it is 0).
        """
        res = np.array([params.enc_res_c, params.enc_res_2]) if self.resolution is None else np.full(2, self.resolution)
        on = res > 0
        step = np.where(on, res, 1.0)

        def quantise(y: np.ndarray) -> np.ndarray:
            return np.where(on, np.round(y / step) * step, y)

        return quantise
