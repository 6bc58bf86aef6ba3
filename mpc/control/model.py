"""The controller's model: resolve what the user passed, discretise it, check it, solve the DARE.

`model` arguments across the package accept a :class:`lfjc_opt.Parameters` (the motor voltage
as input), a :class:`lfjc_opt.RigModel` (a rig with its input kind and limit: a fitted-model
file's, whose input may be the lab's force in volt units), a :class:`lfjc_opt.StateSpace`, a
python-control ``StateSpace`` or ``TransferFunction`` (continuous or discrete, brought into the
rig's coordinates: ``lfjc_opt.rig.control_models``), a rig file's path or a preset's name, or
any object with a ``to_model()`` method returning a RigModel or a ``to_parameters()`` method
returning a `Parameters` (e.g. a FitResult of the estimation package; duck-typed, so `mpc`
never imports `estimation`). The controller's input ``u`` is the model's: the motor voltage
(V), or the command read as a force in volt units (V), limited to the model's input limit.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from lfjc_opt.checks import as_matrix, require_positive
from lfjc_opt.errors import LinearModelError
from lfjc_opt.lazy import lazy_import
from lfjc_opt.model.discretise import c2d_zoh
from lfjc_opt.model.linear import StateSpace, state_space
from lfjc_opt.rig.control_models import NX, from_control, is_control_model, lumped_rig
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.rig_model import RigModel
from mpc.control.conversion import model_file
from mpc.errors import ModelError, WeightError

linalg = lazy_import("scipy.linalg")

#: Relative tolerance of the symmetry / PSD / stabilisability checks.
_TOL = 1e-9


@dataclass(frozen=True)
class Discrete:
    """The exact ZOH model ``x[k+1] = Ad x[k] + Bd u[k]`` at `Ts` (s); Ad (4, 4), Bd (4, 1);
    `limit` is the model's own input limit (V: a voltage's v_max, a force input's limit; None
    for a bare StateSpace or a force input without one)."""

    Ad: np.ndarray
    Bd: np.ndarray
    Ts: float
    model: StateSpace
    limit: float | None = None


def resolve_model(model: Any) -> tuple[StateSpace, float | None]:
    """The `StateSpace` of `model` (see the module docstring) and its input limit (V; None when
    it has none: a bare StateSpace, a force input without a limit).

    Raises
    ------
    ModelError
        When `model` is none of these, or a StateSpace of wrong shapes.
    """
    if is_control_model(model):
        model = _converted(from_control, model)
    elif isinstance(model, (str, os.PathLike)):
        model = model_file(model)
    if isinstance(model, StateSpace):
        if np.shape(model.A) != (NX, NX) or np.shape(model.B) != (NX, 1):
            raise ModelError(f"model must have A (4, 4) and B (4, 1), got A {np.shape(model.A)}, B {np.shape(model.B)}")
        limit = model.params.v_max if model.params is not None and model.input == "voltage" else None
        return model, limit
    if isinstance(model, Parameters):
        return state_space(model, input="voltage"), model.v_max
    to_model = getattr(model, "to_model", None)
    if not isinstance(model, RigModel) and callable(to_model):
        model = to_model()
        if not isinstance(model, RigModel):
            raise ModelError(f"model.to_model() must return a RigModel, got {type(model).__name__}")
    if isinstance(model, RigModel):
        return state_space(model.params, input=model.input), model.limit if np.isfinite(model.limit) else None
    to_parameters = getattr(model, "to_parameters", None)
    if callable(to_parameters):
        params = to_parameters()
        if not isinstance(params, Parameters):
            raise ModelError(f"model.to_parameters() must return Parameters, got {type(params).__name__}")
        return state_space(params, input="voltage"), params.v_max
    raise ModelError("model must be a Parameters, a RigModel, a StateSpace (ours or python-control's), a "
                     "python-control TransferFunction, a rig file or preset name, or an object with to_model() or "
                     f"to_parameters() (e.g. a FitResult), got {type(model).__name__}")


def plant_model(model: Any) -> RigModel:
    """The rig a closed-loop run simulates for `model`: a RigModel as it is; a rig file or a
    preset read; a StateSpace linearised from a rig (``params`` set) that rig; any other model
    :func:`resolve_model` takes, the rig of its lumped values
    (``lfjc_opt.rig.control_models.lumped_rig``).

    Raises
    ------
    ModelError
        A model that is none of these, or a linear model that is not a two-cart rig.
    """
    if isinstance(model, RigModel):
        return model
    if isinstance(model, (str, os.PathLike)):
        return model_file(model)
    if isinstance(model, Parameters):
        return RigModel(model)
    to_model = getattr(model, "to_model", None)
    if callable(to_model) and isinstance(to_model(), RigModel):
        return to_model()
    return _converted(lumped_rig, resolve_model(model)[0])


def _converted(convert: Callable[[Any], Any], model: Any) -> Any:
    """``convert(model)`` (a conversion of :mod:`lfjc_opt.rig.control_models`), its
    LinearModelError raised as the controllers' ModelError."""
    try:
        return convert(model)
    except LinearModelError as exc:
        raise ModelError(str(exc)) from exc


def discretise(model: Any, Ts: float) -> Discrete:
    """Resolve `model` and discretise it exactly (ZOH) at `Ts` seconds; checks stabilisability.

    Raises
    ------
    WeightError
        When `Ts` is not a positive finite number, or so short that the discrete model of a
        stabilisable plant is not stabilisable in floating point (Ad rounds to the identity
        where the input acts).
    ModelError
        When the model is unusable or (Ad, Bd) is not stabilisable.
    """
    ss, limit = resolve_model(model)
    try:
        Ts = require_positive("Ts", Ts)
    except ValueError as exc:
        raise WeightError(f"Ts (sample time, s) must be positive and finite, got {Ts!r}") from exc
    Ad, Bd = c2d_zoh(ss.A, ss.B, Ts)
    lam = _unstabilisable_mode(Ad, Bd, lambda v: abs(v) >= 1.0 - 1e-9)
    if lam is not None:
        if _unstabilisable_mode(ss.A, ss.B, lambda v: v.real >= -1e-9) is None:
            raise WeightError(f"Ts = {Ts:g} s is too short for this model: over one sample the input moves "
                              f"the state by |Bd| = {np.linalg.norm(Bd):.3g}, lost in the rounding of Ad "
                              f"(eigenvalue {lam:.6g}), so the discrete model cannot be controlled; use a "
                              "longer sample time (this rig's controllers run at 1e-5 s or more)")
        raise ModelError(f"(Ad, Bd) is not stabilisable: the mode at eigenvalue {lam:.6g} "
                         "(|λ| >= 1) cannot be moved by the input")
    return Discrete(Ad, Bd, Ts, ss, limit)


def _unstabilisable_mode(A: np.ndarray, B: np.ndarray, unstable: Callable[[complex], bool]) -> complex | None:
    """PBH test: the first eigenvalue λ of `A` with ``unstable(λ)`` that the input `B` cannot
    move, or None when there is none."""
    n = A.shape[0]
    for lam in np.linalg.eigvals(A):
        if unstable(lam):
            s = np.linalg.svd(np.hstack([lam * np.eye(n) - A, B]), compute_uv=False)
            if s[-1] <= _TOL * max(1.0, s[0]):
                return complex(lam)
    return None


def check_weights(Q: Any, R: Any) -> tuple[np.ndarray, float]:
    """Validate the state weight `Q` ((4, 4) symmetric PSD, or its diagonal (4,)) and `R` > 0.

    Units: Q weighs ``[m, m, m/s, m/s]`` errors (1/m², s²/m²), R the voltage (1/V²).

    Raises
    ------
    WeightError
        Q not (4, 4), not symmetric, not PSD, non-finite; R not a positive finite scalar.
    """
    try:
        Qa = np.asarray(Q, dtype=float)
    except (TypeError, ValueError) as exc:
        raise WeightError(f"Q must be numeric, got {Q!r}") from exc
    if Qa.shape == (NX,):
        Qa = np.diag(Qa)
    try:
        Qa = as_matrix(Qa, (NX, NX), "Q")
    except ValueError as exc:
        raise WeightError(f"Q must be a (4, 4) matrix or its diagonal (4,), got shape {Qa.shape}"
                          + ("" if np.all(np.isfinite(Qa)) else " with non-finite entries")) from exc
    scale = max(1.0, float(np.max(np.abs(Qa))))
    if not np.allclose(Qa, Qa.T, rtol=0.0, atol=_TOL * scale):
        raise WeightError(f"Q must be symmetric, got max |Q - Q'| = {np.max(np.abs(Qa - Qa.T)):.3g}")
    lam_min = float(np.linalg.eigvalsh(Qa).min())
    if lam_min < -_TOL * scale:
        raise WeightError(f"Q must be positive semidefinite, got smallest eigenvalue {lam_min:.3g}")
    try:
        Rv = float(np.asarray(R, dtype=float).reshape(-1)[0]) if np.size(R) == 1 else None
    except (TypeError, ValueError) as exc:
        raise WeightError(f"R must be a positive scalar (1/V²), got {R!r}") from exc
    if Rv is None or not np.isfinite(Rv) or Rv <= 0.0:
        raise WeightError(f"R must be a positive finite scalar (1/V²), got {R!r}")
    return 0.5 * (Qa + Qa.T), Rv


def dare(Ad: np.ndarray, Bd: np.ndarray, Q: np.ndarray, R: float) -> tuple[np.ndarray, np.ndarray]:
    """Stabilising DARE solution P (4, 4) and LQR gain ``K = (R + Bd'P Bd)^-1 Bd'P Ad`` (1, 4).

    `Ad` (4, 4), `Bd` (4, 1): the discrete model; `Q` (4, 4) PSD, `R` > 0 (1/V²): the weights.

    Raises
    ------
    ModelError
        When the DARE has no stabilising solution ((Q, Ad) not detectable).
    """
    Rm = np.array([[R]])
    try:
        P = linalg.solve_discrete_are(Ad, Bd, Q, Rm)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ModelError(f"the DARE has no stabilising solution ((Q, Ad) must be detectable): {exc}") from exc
    K = np.linalg.solve(Rm + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    if not np.all(np.isfinite(K)) or np.max(np.abs(np.linalg.eigvals(Ad - Bd @ K))) >= 1.0:
        raise ModelError("the DARE solution does not stabilise (Ad, Bd): (Q, Ad) must be detectable")
    return 0.5 * (P + P.T), K


def reference_equilibrium(ss: StateSpace, row: np.ndarray) -> tuple[np.ndarray, float]:
    """The equilibrium ``(x_ref (4,), v_ref)`` of the model `ss` at which the referenced quantity
    ``row' x`` is 1 (`row` (4,) over ``[xc, x2, dxc, dx2]``): ``A x_ref + B v_ref = 0``,
    ``row' x_ref = 1``, so a target r is held at ``x_ref r`` with the net input ``v_ref r``.
    For the two-cart rig (no spring to ground) it is both carts there at rest with no input,
    ``[1, 1, 0, 0] / (row_0 + row_1)``, taken exactly; otherwise the linear system is solved.

    Raises
    ------
    ModelError
        When the model holds no such equilibrium (e.g. a deflection of the free two-cart rig:
        at rest the spring's force on the load cart must vanish, so the deflection does).
    """
    rigid = np.array([1.0, 1.0, 0.0, 0.0])
    scale = max(1.0, float(np.max(np.abs(ss.A))))
    along = float(row @ rigid)
    if np.max(np.abs(ss.A @ rigid)) <= _TOL * scale and along != 0.0:
        return rigid / along, 0.0
    M = np.zeros((NX + 1, NX + 1))
    M[:NX, :NX], M[:NX, NX:], M[NX, :NX] = ss.A, ss.B, row
    rhs = np.zeros(NX + 1)
    rhs[NX] = 1.0
    sol = np.linalg.lstsq(M, rhs, rcond=None)[0]
    if np.max(np.abs(M @ sol - rhs)) > 1e-6:
        raise ModelError(f"the model has no equilibrium holding the referenced quantity {row.tolist()} · x at a "
                         "target other than 0 (on the free two-cart rig the deflection is 0 at rest: the spring's "
                         "force on the load cart must vanish); reference a position or a combination of the two")
    return sol[:NX], float(sol[NX])


#: Fewest samples per period of the model's fastest mode before a sample time is too slow
#: (the rule of thumb of sampled-data design: 10 or more).
SAMPLES_PER_PERIOD = 10


def plausibility_warnings(disc: Discrete, u_max: float) -> list[str]:
    """What looks wrong with a controller of the model `disc` and input limit `u_max` (V):
    a limit above the model's own (the rig's ``v_max``, a force input's limit: the amplifier
    would clip what the controller plans),
    a sample time with fewer than :data:`SAMPLES_PER_PERIOD` samples per period of the
    fastest open-loop mode (the spring's, ~20 rad/s on the handout's rig). Empty when none."""
    found = []
    if disc.limit is not None and u_max > disc.limit:
        what = "v_max" if disc.model.input == "voltage" else "input limit"
        found.append(f"u_max = {u_max:g} V is above the rig's {what} = {disc.limit:g} V (its amplifier "
                     "/ DAC range): the plant clips what the controller plans; set it in the rig's "
                     "parameters if its amplifier really allows more")
    fastest = float(np.max(np.abs(np.linalg.eigvals(disc.model.A))))
    if fastest > 0.0:
        period = 2.0 * np.pi / fastest
        if disc.Ts > period / SAMPLES_PER_PERIOD:
            found.append(f"Ts = {disc.Ts:g} s is too slow for the model's fastest mode ({fastest:.3g} rad/s, "
                         f"period {period:.3g} s, {period / disc.Ts:.2g} samples per period): use "
                         f"Ts <= {period / SAMPLES_PER_PERIOD:.2g} s")
    return found
