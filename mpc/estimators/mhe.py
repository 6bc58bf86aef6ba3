"""Moving-horizon estimation of the state and of slowly drifting model parameters.

At sample k the window holds the samples j = k-M … k, and the estimate of ``z = [x; θ]``
(θ: chosen parameters held as random walks, e.g. the Coulomb forces, Ks and an input offset)
solves

    minimise   |z_{k-M} - z̄|²_{Π⁻¹} + sum_{j=k-M}^{k} |y_j - [I 0] x_j|²_{V⁻¹}
               + sum_{j=k-M}^{k-1} |z_{j+1} - f(z_j, u_j)|²_{W_j⁻¹}

subject to bounds on θ, with f and W_j as in :mod:`mpc.estimators.window`. Each sample takes
one Gauss-Newton step (``iterations`` for more) from the previous window's trajectory
shifted: the model linearised along it and the linear least-squares problem solved exactly
by a Kalman filter and an RTS smoother, stage by stage in O(M) (two compiled calls: the
forward pass between samples, the newest measurement's update and the smoother at the
sample; see :mod:`mpc.estimators.window`).
Bounds are applied by projecting the step onto them.

The arrival cost (z̄, Π) is updated by the filtering update, linearised at the MHE's own
(smoothed) estimate of the sample that leaves the window: the window pass's first
measurement update and prediction are that EKF step, so it costs nothing extra. It counts
no data twice (the smoothed prior of CasADi's spring-damper example reuses the window's data
and adds its process noise as a scalar to every entry of Π), and on a linear model it is the
Kalman filter's prior: with no free parameters and Π the steady-state filter's, the MHE *is*
the steady-state Kalman filter. Until M samples have arrived the estimator runs that EKF.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, Sequence

import numpy as np

from lfjc_opt.checks import require_count, require_positive
from lfjc_opt.model.codegen import LOOP_FLAGS, Evaluator, compiled
from lfjc_opt.model.eom import STATE_NAMES
from mpc.control.model import NX
from mpc.errors import StepInputError, WeightError
from mpc.estimators.interface import SampledEstimator
from mpc.estimators.kalman import KalmanFilter
from mpc.estimators.window import NY, AugmentedModel
from mpc.nonlinear.sample_model import INPUT_OFFSET, SampleModel, rig_model

__all__ = ["MHE"]

#: The parameters estimated by default (the Coulomb forces where the rig has them).
DEFAULT_ESTIMATED: tuple[str, ...] = ("Fcoul1", "Fcoul2", "Ks", INPUT_OFFSET)
_COULOMB = ("Fcoul1", "Fcoul2")
#: Random-walk step per sample of the default parameters (N, N, N/m, V); others: 0.1 % of
#: their nominal value.
PARAMETER_STD: Mapping[str, float] = {"Fcoul1": 0.02, "Fcoul2": 0.02, "Ks": 0.2, INPUT_OFFSET: 0.005}
#: Initial standard deviation of the default parameters; others: 10 % of their nominal value.
INITIAL_STD: Mapping[str, float] = {"Fcoul1": 0.3, "Fcoul2": 0.3, "Ks": 10.0, INPUT_OFFSET: 0.2}
#: Largest window (transitions): the window pass is unrolled, its graph grows with M.
MAX_WINDOW = 200
#: Bound of the estimated input offset (V).
OFFSET_BOUND = 2.0
#: Lower bound of an estimated parameter, relative to its nominal value; the Coulomb forces'
#: matters most: at rest friction is not observable, and without it the encoder noise pulled
#: Fcoul2 to 0 within 0.5 s, freeing a stuck cart in the model.
LOWER_FACTOR = 0.5
#: Upper bound of an estimated parameter other than the Coulomb forces (whose bound is the
#: sample map's ``coulomb_limit``), relative to its nominal value.
UPPER_FACTOR = 2.0


class MHE(SampledEstimator):
    """Moving-horizon estimator of the state and of random-walk parameters (module docstring),
    with the interface of :class:`mpc.KalmanFilter` (``reset``, ``correct(y) -> (x_hat, d_hat)``,
    ``predict(u)``) and the parameter estimate (:attr:`mpc.MHE.parameters`) for a controller's
    ``set_parameters``.

    Parameters
    ----------
    model
        The rig (as :class:`mpc.NMPC` takes it: Parameters, a RigModel of either input kind, or
        an object with ``to_model()`` or ``to_parameters()``): the nominal parameters. For a
        force input every force below (noise, bounds, the offset) is in the model's volt units.
    Ts
        Sample time (s).
    M
        Window length (transitions; M + 1 samples), 1 to ``MAX_WINDOW``.
    estimate
        Names of the parameters to estimate (of ``sample_model.names``; ``"input_offset"``
        is the offset in V, returned as d_hat), possibly empty; None: ``DEFAULT_ESTIMATED``,
        less the Coulomb forces the rig does not have (nominal 0: a frictionless model).
    input_std
        Process noise as an input-referred voltage σ_u (V) acting through the model.
    measurement_std
        Standard deviation of each encoder position (m).
    parameter_std, initial_std
        Per name: the random walk's step per sample, and the initial standard deviation
        (parameter units); defaults ``PARAMETER_STD``, ``INITIAL_STD``.
    bounds
        Per name: (lower, upper), for the estimated parameters and the states ``xc, x2, dxc,
        dx2`` (SI units); parameter defaults: Coulomb forces within [0.5 × nominal,
        ``sample_model.coulomb_limit``], the offset within ±2 V, others within [0.5, 2] ×
        nominal; states unbounded by default.
    iterations
        Gauss-Newton steps per sample (1: real time).
    sample_model
        The sample map (default: the rig's friction model, :meth:`SampleModel.of_rig`;
        :meth:`SampleModel.linear` for the exact linear model).
    initial_covariance
        Π of the states (4, 4) at the first sample; default the steady-state Kalman filter's
        prior covariance with these noise levels (the matching arrival cost).
    state_std
        Additive state noise W_0 = state_std² I (SI units), the filter's 1e-6.
    compile
        Compile the window pass to C (see ``lfjc_opt.model.codegen``).

    Attributes
    ----------
    names : the estimated parameters. failures : window passes that returned non-finite
    values (the last valid iterate was kept, the prior moved on: see ``_window_step``).
    lower, upper : (nz,) the bounds of z = [x; θ]. pe0 : the nominal extended parameters.
    Pi0 : (nz, nz) the first arrival cost's covariance. window_functions : the CasADi
    Functions (forward, finish) of the window pass and (update, predict) of the EKF (compiled
    here), then (stage, smoother), the per-sample steps forward and finish run over the window
    (:class:`mpc.estimators.window.AugmentedModel`; the C export generates code from the last
    four).

    Raises
    ------
    WeightError
        A bad window, noise level, bound or unknown parameter name.
    ModelError
        A model without a rig.

    Examples
    --------
    >>> import numpy as np
    >>> from lfjc_opt import Parameters
    >>> from mpc import MHE
    >>> estimator = MHE(Parameters(), 0.01, M=10, compile=False)
    >>> x_hat, d_hat = estimator.correct(np.array([0.0, 0.0]))  # the encoders' xc, x2 (m)
    >>> x_hat.shape
    (4,)
    """

    def __init__(self, model: Any, Ts: float = 0.01, M: int = 50, *, estimate: Sequence[str] | None = None,
                 input_std: float = 0.2, measurement_std: float = 3e-5,
                 parameter_std: Mapping[str, float] | None = None, initial_std: Mapping[str, float] | None = None,
                 bounds: Mapping[str, tuple[float, float]] | None = None, iterations: int = 1,
                 sample_model: SampleModel | None = None, initial_covariance: Any = None,
                 state_std: float = 1e-6, compile: bool | None = None) -> None:
        rig = rig_model(model)
        self.M = require_count("M (window, samples)", M, 1, MAX_WINDOW, WeightError)
        self.iterations = require_count("iterations", iterations, 1, 50, WeightError)
        sm = SampleModel.of_rig(rig, Ts) if sample_model is None else sample_model
        self.sample_model = sm
        self.Ts = sm.Ts
        if estimate is None:
            estimate = [n for n in DEFAULT_ESTIMATED if n not in _COULOMB or sm.pe[sm.index(n)] > 0.0]
        self.names = tuple(estimate)
        for name in self.names:
            if name not in sm.names:
                raise WeightError(f"unknown parameter to estimate {name!r}; valid: {', '.join(sm.names)}")
        if len(set(self.names)) != len(self.names):
            raise WeightError(f"estimate names a parameter twice: {self.names}")
        su = require_positive("input_std", input_std, WeightError)
        sv = require_positive("measurement_std", measurement_std, WeightError)
        sw = require_positive("state_std", state_std, WeightError)
        theta = [sm.index(n) for n in self.names]
        self.pe0 = sm.pe.copy()
        steps = [self._setting(parameter_std, PARAMETER_STD, n, 1e-3) for n in self.names]
        spread = [self._setting(initial_std, INITIAL_STD, n, 0.1) for n in self.names]
        lower, upper = np.full(NX + len(theta), -np.inf), np.full(NX + len(theta), np.inf)
        bounds = dict(bounds or {})
        unknown = sorted(set(bounds) - set(self.names) - set(STATE_NAMES))
        if unknown:
            raise WeightError(f"bounds for {unknown}: neither a state ({', '.join(STATE_NAMES)}) nor an estimated "
                              f"parameter ({', '.join(self.names) or 'none'})")
        for i, name in enumerate(STATE_NAMES):
            if name in bounds:
                lower[i], upper[i] = self._pair(name, bounds[name])
        for k, name in enumerate(self.names):
            lower[NX + k], upper[NX + k] = self._bounds(bounds, name)
        self.lower, self.upper = lower, upper
        self._columns = (lower[:, None], upper[:, None])   # the bounds of a trajectory's columns
        V = sv**2 * np.eye(NY)
        self._model = AugmentedModel(sm, theta, su, sw**2 * np.eye(NX), steps, V)
        self.nz = self._model.nz
        if initial_covariance is None:
            frictionless = dataclasses.replace(rig, params=dataclasses.replace(rig.params, Fcoul1=0.0, Fcoul2=0.0))
            Pi_x = KalmanFilter(frictionless, self.Ts, measurement_std=sv, input_std=su).P_prior
        else:
            Pi_x = np.asarray(initial_covariance, dtype=float)
            if Pi_x.shape != (NX, NX) or not np.all(np.isfinite(Pi_x)) or np.linalg.eigvalsh(0.5 * (Pi_x + Pi_x.T)).min() <= 0:
                raise WeightError("initial_covariance must be a finite symmetric positive definite (4, 4) matrix")
        self.Pi0 = np.zeros((self.nz, self.nz))
        self.Pi0[:NX, :NX] = 0.5 * (Pi_x + Pi_x.T)
        self.Pi0[NX:, NX:] = np.diag(np.square(spread))
        update, predict = self._model.ekf()
        self.window_functions = (self._model.forward(self.M), self._model.finish(self.M), update, predict,
                                 self._model.stage(), self._model.smoother())
        self._forward, self._window, self._update, self._predict = (
            Evaluator(compiled(f, compile, LOOP_FLAGS)) for f in self.window_functions[:4])
        self._theta_index = theta
        self.failures = 0
        self.reset()

    def _setting(self, given: Mapping[str, float] | None, defaults: Mapping[str, float], name: str,
                 relative: float) -> float:
        """A parameter's noise level: given, else its default, else `relative` × |nominal|."""
        if given and name in given:
            return require_positive(f"{name} standard deviation", given[name], WeightError)
        if name in defaults:
            return defaults[name]
        return max(relative * abs(self.pe0[self.sample_model.index(name)]), 1e-12)

    @staticmethod
    def _pair(name: str, value: Any) -> tuple[float, float]:
        """A (lower, upper) pair of numbers, lower < upper (either may be infinite)."""
        try:
            lo, hi = (float(v) for v in value)
        except (TypeError, ValueError) as exc:
            raise WeightError(f"the bounds of {name} must be a pair (lower, upper), got {value!r}") from exc
        if math.isnan(lo) or math.isnan(hi) or not lo < hi:
            raise WeightError(f"the bounds of {name} must have lower < upper, got ({lo}, {hi})")
        return lo, hi

    def _bounds(self, given: Mapping[str, Any], name: str) -> tuple[float, float]:
        """(lower, upper) of an estimated parameter, checked to contain its nominal value."""
        nominal = self.pe0[self.sample_model.index(name)]
        if name in given:
            lo, hi = self._pair(name, given[name])
        elif name == INPUT_OFFSET:
            lo, hi = -OFFSET_BOUND, OFFSET_BOUND
        elif name in _COULOMB:
            lo, hi = LOWER_FACTOR * nominal, self.sample_model.coulomb_limit
        else:
            lo, hi = sorted((LOWER_FACTOR * nominal, UPPER_FACTOR * nominal))
        if math.isnan(lo) or math.isnan(hi) or not lo <= nominal <= hi or lo == hi:
            raise WeightError(f"the bounds of {name} must hold its nominal value {nominal:g} with room, got ({lo}, {hi})"
                              + ("; raise the sample model's coulomb_limit" if name.startswith("Fcoul") else ""))
        return lo, hi

    # ------------------------------------------------------------------ run time
    def _restart(self, x0: np.ndarray) -> None:
        """Restart at the state `x0` (4,) with the nominal parameters and Π."""
        z0 = np.zeros(self.nz)
        z0[:NX] = x0
        z0[NX:] = self.pe0[self._theta_index]
        self._first = (z0.copy(), self.Pi0.copy())      # the prior at sample 0
        self._m, self._P = z0.copy(), self.Pi0.copy()   # filling phase: the EKF's prior
        self._zbar, self._Pi = self._first              # arrival cost of the first full window
        self._Y = np.zeros((NY, self.M + 1))
        self._U = np.zeros(self.M)
        self._Z = np.repeat(z0[:, None], self.M + 1, axis=1)
        self._count = 0
        self._z = z0.copy()
        self._prepared = False                          # the next window's forward pass has run

    def _fuse(self, y: np.ndarray) -> tuple[np.ndarray, float]:
        """The positions `y` (2,) of the next sample: the EKF's measurement update while the
        window fills, then the window's Gauss-Newton step(s)."""
        k, M = self._count, self.M
        if k < M:                                        # filling: the EKF's measurement update
            self._Y[:, k] = y
            self._m, self._P = self._measurement_update(self._m, self._P, y)
            z = self._m
            self._Z[:, k] = z
        else:
            if k > M:
                self._Y[:, :-1] = self._Y[:, 1:]
            self._Y[:, -1] = y
            self._window_step()
            z = self._Z[:, -1]
        self._count += 1
        self._z = z.copy()
        return self._z[:NX].copy(), self.offset

    def _measurement_update(self, m: np.ndarray, P: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The EKF's measurement update of the mean `m` (nz,) and covariance `P` (nz, nz) with
        the positions `y` (2,), projected on the bounds."""
        ev = self._update
        ev.inputs[0][:, 0] = m
        ev.inputs[1][:] = P
        ev.inputs[2][:, 0] = y
        ev()
        return self._project(ev.outputs[0][:, 0]), ev.outputs[1].copy()

    def _project(self, v: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """`v` (nz,) or a trajectory (nz, n) projected on the bounds (into `out` when given):
        ``min(max(v, lower), upper)``, as ``np.clip`` but without its overhead."""
        lower, upper = (self.lower, self.upper) if v.ndim == 1 else self._columns
        return np.minimum(np.maximum(v, lower, out=out), upper, out=out)

    def _time_update(self, m: np.ndarray, P: np.ndarray, u: float) -> tuple[np.ndarray, np.ndarray]:
        """The EKF's prediction of the mean `m` (nz,) and covariance `P` over one sample with the
        command `u` (V), linearised at `m`, projected on the bounds."""
        ev = self._predict
        ev.inputs[0][:, 0] = m
        ev.inputs[1][0, 0] = u
        ev.inputs[2][:, 0] = self.pe0
        ev.inputs[3][:] = P
        ev()
        return self._project(ev.outputs[0][:, 0]), ev.outputs[1].copy()

    def _window_step(self) -> None:
        """Gauss-Newton step(s) over the full window, projected on the bounds; the next prior.

        The first step's forward pass ran in :meth:`predict` where it could (``_prepared``):
        it needs no new data. A pass that returns non-finite values is counted in `failures`
        and keeps the last valid iterate (the predicted trajectory when the first fails); the
        prior then still moves on one sample, to the next window's first: the last valid
        pass's, or else the EKF step of the current prior over the sample leaving the window."""
        fw, ev = self._forward, self._window
        prior = None
        for i in range(self.iterations):
            if i or not self._prepared:
                self._forward_pass(self._Y[:, :-1])
            ev.inputs[2][:, 0] = self._Y[:, -1]
            ev()
            Z, zbar, Pi = ev.outputs[0], fw.outputs[0][:, 0], fw.outputs[2]
            if not math.isfinite(float(Z.sum() + zbar.sum() + Pi.sum())):   # a NaN or inf anywhere
                self.failures += 1
                break
            self._project(Z, out=self._Z)
            prior = (self._project(zbar), Pi.copy())          # Pi: symmetric, each entry computed once
        self._prepared = False
        if prior is None:
            prior = self._time_update(*self._measurement_update(self._zbar, self._Pi, self._Y[:, 0]), self._U[0])
        self._zbar, self._Pi = prior

    def _forward_pass(self, Y: np.ndarray) -> None:
        """The window's forward pass from the current trajectory, inputs and prior, with `Y` (2, M)
        its samples before the newest; its results are handed to the finishing pass."""
        fw, ev = self._forward, self._window
        fw.inputs[0][:] = self._Z
        fw.inputs[1][0, :] = self._U
        fw.inputs[2][:] = Y
        fw.inputs[3][:, 0] = self._zbar
        fw.inputs[4][:] = self._Pi
        fw.inputs[5][:, 0] = self.pe0
        fw()
        m_prior, P_last, _, m_post, J, _ = fw.outputs
        for target, source in zip(ev.inputs[:2] + ev.inputs[3:], (m_prior, P_last, m_post, J)):
            target[:] = source                           # finish(m-, P-_M, y, m+, J)

    def _advance(self, u: float) -> None:
        """The command `u` (V) applied over the sample just corrected: the EKF's time update while
        the window fills, then the window shifted and its last sample predicted; once the next
        sample completes a window, that window's forward pass (the work between samples)."""
        k, M = self._count, self.M                       # samples received so far
        if k == 0:
            raise StepInputError("predict(u) follows correct(y): no sample has been corrected yet")
        if k <= M:                                       # filling: the EKF's time update
            self._U[k - 1] = u
            self._m, self._P = self._time_update(self._m, self._P, u)
            self._Z[:, k] = self._m
        else:
            self._U[:-1] = self._U[1:]
            self._U[-1] = u
            self._Z[:, :-1] = self._Z[:, 1:]
        if k >= M:                                       # the next sample's window: its older samples
            self._forward_pass(self._Y[:, 1:] if k > M else self._Y[:, :M])
            self._prepared = True
        if k > M:                                        # the newest sample predicted: f(z, u) (nz,)
            self._Z[:NX, -1] = self._forward.outputs[5][:, 0]
            self._project(self._Z[:, -1], out=self._Z[:, -1])

    # ------------------------------------------------------------------ results
    @property
    def offset(self) -> float:
        """The latest input offset estimate (V, the input's unit); 0 when it is not estimated."""
        return float(self._z[NX + self.names.index(INPUT_OFFSET)]) if INPUT_OFFSET in self.names else 0.0

    @property
    def estimates(self) -> dict[str, float]:
        """The latest estimate of each estimated parameter, by name (in the order of `estimate`),
        each in its parameter's unit (SI; volt units for a force input; the offset in V)."""
        return {name: float(self._z[NX + k]) for k, name in enumerate(self.names)}

    @property
    def parameters(self) -> np.ndarray:
        """The model's parameters (n - 1,) with the latest estimates, ordered as
        ``sample_model.names`` without the offset, each in its unit (SI; volt units for a force
        input): what :meth:`mpc.NMPC.set_parameters` takes."""
        pe = self.pe0.copy()
        pe[self._theta_index] = self._z[NX:]
        return pe[:-1]
