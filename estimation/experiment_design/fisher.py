"""Fisher information of a driven experiment, from the same forward sensitivities the fit uses.

For a voltage input on a uniform grid, the fit's graph (:func:`estimation.fitting.problem.compiled`,
single shooting, every initial state free) gives ``JᵀJ`` over the fit's decision vector
``w = [theta / theta_nom, x0 / state_scale]`` with each output's residuals weighted by
``1 / sigma`` (its noise level): the Fisher information of the experiment. The fit estimates
the initial state too, so the information about the parameters is the Schur complement

    F = J_θᵀ J_θ - J_θᵀ J_x (J_xᵀ J_x)⁻¹ J_xᵀ J_θ        (p, p), relative units,

whose inverse, times ``theta_nom theta_nomᵀ``, is the Cramér-Rao bound that the fit's
covariance estimates. The design criteria are functions of this relative F (so they do not
depend on the parameters' units): D ``det(F)^(1/p)``, A ``trace(F⁻¹)``, E ``λ_min(F)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from estimation.errors import DesignError
from estimation.experiment_design.options import CRITERIA
from estimation.fitting.assembly import STATE_SCALE
from estimation.fitting.problem import Bound, Layout, Structure, compiled, residual_step
from estimation.fitting.settings import CLAMPED_PARAMETERS, check_names
from lfjc_opt.checks import as_vector, require_nonnegative, require_positive
from lfjc_opt.lazy import lazy_import
from lfjc_opt.model.eom import MODEL_PARAMETERS, PARAMETER_UNITS, STATE_NAMES, parameter_vector
from lfjc_opt.model.integrate import StepTerms, accumulated, rk4_sample, substeps_for
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.simulation.plant import Sensor

ca = lazy_import("casadi")

__all__ = ["Information", "information", "sensor_noise"]


#: Parameters an experiment can be designed for (Coulomb friction is left out: its nominal value
#: is often 0, where a relative precision means nothing, and its sensitivity is not smooth).
DESIGN_PARAMETERS = ("Mc", "Mc2", "Ks", "Beq1", "Beq2")
#: What the rig measures: the two encoders.
DESIGN_OUTPUTS = ("xc", "x2")
#: Order k of the smooth E criterion ``trace(F⁻ᵏ)^(1/k)``, within ``p^(1/k)`` of ``1/λ_min(F)``.
E_ORDER = 16
#: Smallest ``λ_min / λ_max`` of F for which every parameter counts as identifiable.
IDENTIFIABLE_RATIO = 1e-10



def sensor_noise(params: Parameters, noise_std: float = Sensor().noise_std) -> dict[str, float]:
    """Noise standard deviation of each encoder output of the rig `params`: white noise of
    `noise_std` and the quantisation of its encoder resolution, ``sqrt(noise_std² + res² / 12)``.

    Parameters
    ----------
    params : Parameters
        The rig (its encoder resolutions, m).
    noise_std : float
        The white noise's standard deviation (m), non-negative.

    Returns
    -------
    dict
        ``{"xc": ..., "x2": ...}``, each in m.

    Raises
    ------
    DesignError
        A negative `noise_std`.
    """
    require_nonnegative("noise_std", noise_std, DesignError)
    return {"xc": math.sqrt(noise_std**2 + params.enc_res_c**2 / 12.0),
            "x2": math.sqrt(noise_std**2 + params.enc_res_2**2 / 12.0)}


def noise_levels(params: Parameters, outputs: Sequence[str], noise: dict[str, float] | None) -> dict[str, float]:
    """The noise standard deviation (m) of each of `outputs`: from `noise` (a dict by output name),
    else the encoders' of the rig `params` (:func:`sensor_noise`); each checked positive."""
    if noise is None:
        return sensor_noise(params)
    missing = [o for o in outputs if o not in noise]
    if not isinstance(noise, dict) or missing:
        raise DesignError(f"noise must give a level (m) for every output {list(outputs)}; missing {missing}")
    return {o: require_positive(f"noise[{o!r}]", noise[o], DesignError) for o in outputs}


def check_design_free(free: Sequence[str], outputs: Sequence[str], clamped: bool = False) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """`free` and `outputs` as tuples, checked: known names, no repeats, identifiable.

    Raises
    ------
    DesignError
        An unknown or repeated name, an empty list, or a clamped IP02 cart (the input then
        never reaches the load cart; Beq1 and Mc cannot be identified at all).
    """
    free = check_names("free", free, DESIGN_PARAMETERS, DesignError, empty=False)
    outputs = check_names("outputs", outputs, DESIGN_OUTPUTS, DesignError, empty=False)
    if clamped:
        lost = [n for n in free if n not in CLAMPED_PARAMETERS]
        if lost:
            raise DesignError(f"{', '.join(lost)} cannot be identified with the IP02 cart clamped: only "
                              f"{', '.join(CLAMPED_PARAMETERS)} act on the load cart's motion")
        raise DesignError("with the IP02 cart clamped the motor voltage does not reach the load cart, so "
                          "there is no input to design: record a free oscillation instead")
    return free, outputs


def fisher_structure(n: int, Ts: float, free: Sequence[str], outputs: Sequence[str], params: Parameters) -> Structure:
    """The fit's graph layout for one driven run of `n` samples every `Ts` s, single shooting,
    the four initial states free, outputs `outputs` (names), parameters `free` (names), the RK4
    substeps of :func:`lfjc_opt.model.integrate.substeps_for` for the rig `params`."""
    return Structure((Layout(int(n), float(Ts), (0,), tuple(STATE_NAMES.index(o) for o in outputs)),),
                     tuple(MODEL_PARAMETERS.index(f) for f in free), (0, 1, 2, 3), substeps_for(Ts, params),
                     "voltage", False, StepTerms.of(params), jit=False, continuity=True,
                     offsets=params.x2_offset != 0.0 or params.u_offset != 0.0)


def fixed_inputs(params: Parameters, nominal: Parameters, free: Sequence[str], outputs: Sequence[str],
                 noise: dict[str, float]) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """The fit graph's ``w`` at the rig `params` (relative to `nominal`), and its fixed inputs
    before the data (``p_base, theta_scale, state_scale``) and after the input (``y = 0, iw``)."""
    idx = [MODEL_PARAMETERS.index(f) for f in free]
    theta_nom = parameter_vector(nominal)[idx]
    p = parameter_vector(params)
    w = np.concatenate([p[idx] / theta_nom, np.zeros(4)])
    iw = np.array([1.0 / noise[o] for o in outputs])
    return w, [p, theta_nom, STATE_SCALE], iw


def schur(H: np.ndarray, p: int) -> np.ndarray:
    """The information (p, p) about the first `p` entries of `H` (n, n) with the rest unknown."""
    return H[:p, :p] - H[:p, p:] @ np.linalg.solve(H[p:, p:], H[p:, :p])


@dataclass(frozen=True)
class Information:
    """The Fisher information of an experiment about the parameters `free`, and its bounds.

    Attributes
    ----------
    free : the parameters, in order.
    fisher : (p, p) information about ``theta / theta_nom`` (relative units, dimensionless).
    nominal : nominal value of each (SI units).
    covariance : (p, p) Cramér-Rao bound of the estimates (SI units).
    stderr, relative_stderr : predicted standard deviation of each (SI) and divided by its value.
    """

    free: tuple[str, ...]
    fisher: np.ndarray
    nominal: dict[str, float]

    @property
    def covariance(self) -> np.ndarray:
        """(p, p) Cramér-Rao covariance of the estimates (SI units)."""
        scale = np.array([self.nominal[n] for n in self.free])
        return np.linalg.inv(self.fisher) * np.outer(scale, scale)

    @property
    def relative_stderr(self) -> dict[str, float]:
        """Predicted standard deviation of each parameter divided by its nominal value."""
        return {n: float(v) for n, v in zip(self.free, np.sqrt(np.diag(np.linalg.inv(self.fisher))))}

    @property
    def stderr(self) -> dict[str, float]:
        """Predicted standard deviation of each parameter (SI units)."""
        return {n: v * self.nominal[n] for n, v in self.relative_stderr.items()}

    @property
    def d_value(self) -> float:
        """The D criterion's geometric mean ``det(F)^(1/p)`` (larger is better)."""
        sign, logdet = np.linalg.slogdet(self.fisher)
        return float(np.exp(logdet / len(self.free))) if sign > 0 else 0.0

    @property
    def a_value(self) -> float:
        """The A criterion ``trace(F⁻¹)``: the sum of relative variances (smaller is better)."""
        return float(np.trace(np.linalg.inv(self.fisher)))

    @property
    def e_value(self) -> float:
        """The E criterion ``λ_min(F)`` (larger is better)."""
        return float(np.linalg.eigvalsh(self.fisher)[0])

    @property
    def worst_relative_stderr(self) -> float:
        """The largest relative standard deviation over the parameters."""
        return max(self.relative_stderr.values())

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types: stderr, relative_stderr, the three criteria, fisher, units.

        Returns
        -------
        dict
            ``stderr``, ``relative_stderr``, ``d_value``, ``a_value``, ``e_value``, ``fisher`` and
            ``units`` (per free parameter).
        """
        return {"stderr": self.stderr, "relative_stderr": self.relative_stderr, "d_value": self.d_value,
                "a_value": self.a_value, "e_value": self.e_value, "fisher": self.fisher.tolist(),
                "units": {n: PARAMETER_UNITS[n] for n in self.free}}


def information(vm: Any, params: Parameters | None = None, free: Sequence[str] = ("Ks", "Beq1", "Beq2"), *,
                Ts: float = 1e-3, outputs: Sequence[str] = DESIGN_OUTPUTS,
                noise: dict[str, float] | None = None) -> Information:
    """The Fisher information about `free` of a run from rest under the input `vm`.

    Parameters
    ----------
    vm
        (N,) motor voltage (V) at the samples ``k Ts``, held over each sample (a log's ``vm``).
    params
        The rig (the handout's when None).
    free
        Parameters to be estimated, from ``DESIGN_PARAMETERS``.
    Ts
        Sample time (s) of `vm` and of the measurements.
    outputs
        Measured positions, from ``DESIGN_OUTPUTS``.
    noise
        Noise standard deviation (m) per output; :func:`sensor_noise` when None.

    Returns
    -------
    Information
        F and the Cramér-Rao bounds of a fit that also estimates the initial state.

    Raises
    ------
    DesignError
        Unknown names, or fewer than 3 samples.
    """
    params = Parameters.handout() if params is None else params
    free, outputs = check_design_free(free, outputs)
    vm = as_vector(vm, None, "vm")
    if vm.size < 3:
        raise DesignError(f"vm needs at least 3 samples, got {vm.size}")
    noise = noise_levels(params, outputs, noise)
    structure = fisher_structure(vm.size, require_positive("Ts", Ts, DesignError), free, outputs, params)
    w, before, iw = fixed_inputs(params, params, free, outputs, noise)
    data = [np.clip(vm, -params.v_max, params.v_max).reshape(1, -1), np.zeros((len(outputs), vm.size)), iw]
    H = Bound(compiled(structure).jacobians, before + data)(w)[1]
    return Information(free, schur(H, len(free)), {n: float(getattr(params, n)) for n in free})


def criterion_loss(criterion: str, p: int) -> ca.Function:
    """``loss(F (p, p)) -> scalar``: the log of a criterion of the information F, as a quantity to
    minimise: D ``-log det(F) / p``, A ``log trace(F⁻¹)``, E ``log trace(F⁻ᵏ) / k`` (k =
    :data:`E_ORDER`, a smooth stand-in for ``-log λ_min(F)`` within ``log(p) / k`` of it).
    F scaled to O(1) (e.g. divided by the D value of a starting design) keeps every loss O(1)."""
    if criterion not in CRITERIA:
        raise DesignError(f"unknown criterion {criterion!r}; valid: {', '.join(CRITERIA)}")
    F = ca.SX.sym("F", p, p)
    if criterion == "D":
        loss = -ca.log(ca.det(F)) / p
    else:
        C = ca.solve(F, ca.SX.eye(p))
        if criterion == "A":
            loss = ca.log(ca.trace(C))
        else:
            power = C / ca.trace(C)  # keeps C^k finite: log tr(C^k)/k = log tr C + log tr((C/tr C)^k)/k
            for _ in range(int(math.log2(E_ORDER))):
                power = power @ power
            loss = ca.log(ca.trace(C)) + ca.log(ca.trace(power)) / E_ORDER
    return ca.Function(f"loss_{criterion}", [F], [loss])


def quadratic_information(rig: Parameters, nominal: Parameters, free: Sequence[str], outputs: Sequence[str],
                          noise: dict[str, float], basis: np.ndarray, step: float, weight: float = 1.0) -> np.ndarray:
    """Q (p, p, n_z, n_z) with ``F_ij(z) = zᵀ Q_ij z``: the information about `free` (relative to
    the rig `nominal`) of the rig `rig`, started at rest, under the input ``u = basis @ z``.

    Without Coulomb friction the model is linear, so the parameter sensitivities are a linear,
    time-invariant map of the input and the initial-state sensitivities do not depend on it:
    one run of the fit's own sensitivity step (:mod:`estimation.fitting.problem`) under a unit input over
    the first sample gives every response, by convolution with the columns of `basis`, and the
    Schur complement over the initial state is a quadratic form too.

    Parameters
    ----------
    rig, nominal
        The rig simulated, and the one whose values make the parameters relative.
    free, outputs, noise
        Parameter names, measured positions and their noise levels (m).
    basis
        (n_d, n_z) the input (V) at the samples ``k step`` per unit of each z; after the last
        row the input is zero (one more sample is measured).
    step
        Sample time (s) of the grid.
    weight
        Factor on every residual's weight (``sqrt`` of the samples each grid sample stands for).

    Raises
    ------
    DesignError
        A rig with Coulomb friction (its information is not a quadratic form of the input).
    """
    if rig.Fcoul1 != 0 or rig.Fcoul2 != 0:
        raise DesignError("an experiment design needs a rig without Coulomb friction (Fcoul1 = Fcoul2 = 0): "
                          "only then is its information a quadratic form of the input")
    idx = tuple(MODEL_PARAMETERS.index(f) for f in free)
    rows = tuple(STATE_NAMES.index(o) for o in outputs)
    p, ny, n = len(idx), len(rows), basis.shape[0] + 1
    step_fn = rk4_sample(step, substeps_for(step, rig), "voltage", v_coulomb=rig.v_coulomb, coulomb=False)
    start = np.concatenate([np.zeros(4), np.hstack([np.zeros((4, p)), np.eye(4)]).ravel(order="F")])
    impulse = np.zeros((1, n))
    impulse[0, 0] = 1.0
    iw = weight / np.array([noise[o] for o in outputs])
    Jt = np.asarray(accumulated(residual_step(step_fn, rows, idx, 4, True), n)(
        start, impulse, np.zeros((ny, n)), iw, parameter_vector(rig))[2]).reshape(p + 4, n, ny)
    theta_nom = parameter_vector(nominal)[list(idx)]
    size = 1 << int(n + basis.shape[0]).bit_length()
    spectra = np.fft.rfft(basis, size, axis=0)
    A = [np.vstack([np.fft.irfft(np.fft.rfft(theta_nom[i] * Jt[i, :, o], size)[:, None] * spectra, size, axis=0)[:n]
                    for o in range(ny)]) for i in range(p)]  # (ny n, n_z): weighted output sensitivities to theta_i per unit of z
    S = np.vstack([Jt[p:, :, o].T for o in range(ny)])  # (ny n, 4): ... to the initial state
    C = [a.T @ S for a in A]
    Hxx = S.T @ S
    Q = np.empty((p, p, basis.shape[1], basis.shape[1]))
    for i in range(p):
        for j in range(i, p):
            Q[i, j] = A[i].T @ A[j] - C[i] @ np.linalg.solve(Hxx, C[j].T)
            Q[j, i] = Q[i, j].T
    return Q
