"""python-control's models as the rig's: a ``StateSpace`` or ``TransferFunction`` (continuous or
discrete) brought into the rig's coordinates, and a linear model read back as a rig's lumped
values (a `RigModel` to simulate), for the simulators and the controllers alike.

The rig's state is ``[xc, x2, dxc, dx2]``. A python-control model of the rig measures the two
cart positions (``y = [xc, x2]``, its input moving their accelerations only, ``C B = 0``) or the
whole state (``C`` invertible); in either case ``T = [C; C A]`` (or ``C``) maps its states onto
``[y; dy/dt]``, the rig's, and the model is used as ``(T A T⁻¹, T B)``. A discrete one
(``dt > 0``) is first brought back to continuous time exactly (the ZOH's inverse, a matrix
logarithm). python-control is never imported here: its objects are recognised by their module,
so the toolkit runs without it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lfjc_opt.errors import LinearModelError, ParameterError
from lfjc_opt.lazy import lazy_import
from lfjc_opt.model.eom import INPUT_KINDS
from lfjc_opt.model.linear import POSITION_OUTPUTS, StateSpace
from lfjc_opt.rig.rig_model import RigModel

linalg = lazy_import("scipy.linalg")

#: Number of states ``[xc, x2, dxc, dx2]``.
NX = 4
#: Relative tolerance of the structure checks (C B = 0, the two-cart form of A).
_TOL = 1e-9


def is_control_model(model: Any) -> bool:
    """Whether `model` is a python-control ``StateSpace`` or ``TransferFunction``."""
    return type(model).__module__.startswith("control.") and type(model).__name__ in ("StateSpace",
                                                                                      "TransferFunction")


def from_control(model: Any) -> StateSpace:
    """The python-control model `model` in the rig's coordinates (see the module docstring).

    The input kind is the model's input name when it is one (``"voltage"``, ``"force"``, as
    :meth:`lfjc_opt.StateSpace.to_control` names it), else ``"force"``: a bare model's input has
    no known limit, so a controller needs its ``u_max``.

    Raises
    ------
    LinearModelError
        Naming the problem: not 1 input, not 4 states, outputs that are neither the two
        positions nor the whole state, a direct feedthrough, transfer functions of the two
        positions with different denominators, a discrete model without a sample time or
        without a continuous counterpart.
    """
    if type(model).__name__ == "TransferFunction":
        A, B, C, D = _realise(model)
    else:
        A, B, C, D = (np.asarray(getattr(model, name), dtype=float) for name in ("A", "B", "C", "D"))
    if A.shape != (NX, NX) or B.shape != (NX, 1):
        raise LinearModelError(f"a model of the two-cart rig has 4 states [xc, x2, dxc, dx2] and 1 input: got "
                         f"{A.shape[0]} states and {B.shape[1]} inputs (A {A.shape}, B {B.shape})")
    if C.shape[0] not in (2, NX):
        raise LinearModelError(f"the model's outputs must be the two cart positions [xc, x2] (2 outputs) or the whole "
                         f"state (4 outputs): got {C.shape[0]} output(s); from one output the other cart's "
                         "position is not determined")
    if np.any(D != 0.0):
        raise LinearModelError(f"the model has a direct feedthrough D = {D.ravel().tolist()}: the positions of a rig "
                         "do not jump with its input (D must be 0)")
    A, B = _continuous(A, B, model.dt)
    T = C if C.shape[0] == NX else np.vstack([C, C @ A])
    if C.shape[0] == 2 and np.max(np.abs(C @ B)) > _TOL * max(1.0, np.max(np.abs(C)) * np.max(np.abs(B))):
        raise LinearModelError(f"the input moves the outputs' rates directly (C B = {(C @ B).ravel().tolist()}): the "
                         "outputs must be the two cart positions, which the input accelerates")
    if np.linalg.cond(T) > 1e10:
        raise LinearModelError("the outputs and their rates do not determine the model's state ([C; C A] is singular): "
                         "its outputs must be the two cart positions [xc, x2]")
    if not np.array_equal(T, np.eye(NX)):
        B = T @ B
        A = np.linalg.solve(T.T, (T @ A).T).T                        # T A T⁻¹
    names = list(getattr(model, "input_labels", []))
    kind = names[0] if len(names) == 1 and names[0] in INPUT_KINDS else "force"
    return StateSpace(A, B, POSITION_OUTPUTS.copy(), np.zeros((2, 1)), kind)


def _realise(tf: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A realisation (A, B, C, D) of the single-input transfer function `tf`: the controllable
    canonical form of the common denominator, one output row per numerator."""
    if tf.ninputs != 1:
        raise LinearModelError(f"a transfer function of the rig has 1 input, got {tf.ninputs}")
    if tf.noutputs != 2:
        raise LinearModelError(f"a transfer function of the rig gives both cart positions [xc; x2] (2 outputs, e.g. "
                         f"control.tf([[num_xc], [num_x2]], [[den], [den]])), got {tf.noutputs} output(s): from "
                         "one output the other cart's position is not determined")
    nums = [np.trim_zeros(np.atleast_1d(np.asarray(tf.num[i][0], dtype=float)), "f") for i in range(2)]
    dens = [np.trim_zeros(np.atleast_1d(np.asarray(tf.den[i][0], dtype=float)), "f") for i in range(2)]
    den = dens[0] / dens[0][0]
    if dens[1].size != den.size or not np.allclose(dens[1] / dens[1][0], den, rtol=1e-9, atol=0.0):
        raise LinearModelError(f"the transfer functions of xc and x2 must share their denominator, got {dens[0].tolist()} "
                         f"and {dens[1].tolist()}")
    n = den.size - 1
    if n != NX:
        raise LinearModelError(f"a model of the two-cart rig has 4 states: the denominator is of order {n}")
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1] = -den[:0:-1]
    B = np.zeros((n, 1))
    B[-1, 0] = 1.0
    C = np.zeros((2, n))
    D = np.zeros((2, 1))
    for i in range(2):
        if nums[i].size > n:
            raise LinearModelError(f"the transfer function of output {i} is not proper: its numerator is of order "
                             f"{nums[i].size - 1}, above the denominator's {n}")
        num = nums[i] / dens[i][0] if nums[i].size else np.zeros(1)
        num = np.concatenate([np.zeros(n + 1 - num.size), num])      # descending, order n
        D[i, 0] = num[0]
        C[i] = (num[1:] - num[0] * den[1:])[::-1]
    return A, B, C, D


def _continuous(A: np.ndarray, B: np.ndarray, dt: Any) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the continuous model whose exact ZOH discretisation at `dt` (s) is the discrete
    (A, B); unchanged for a continuous model (dt = 0 or None)."""
    if dt is None or (not isinstance(dt, bool) and dt == 0):
        return A, B
    if dt is True or not np.isfinite(dt) or dt <= 0:
        raise LinearModelError(f"a discrete model needs its sample time: got dt = {dt!r} (give control.ss(..., dt=Ts))")
    M = np.zeros((NX + 1, NX + 1))
    M[:NX, :NX], M[:NX, NX:] = A, B
    M[NX, NX] = 1.0
    L = linalg.logm(M)
    if np.max(np.abs(np.imag(L))) > 1e-9 * max(1.0, np.max(np.abs(L))):
        raise LinearModelError("the discrete model has no continuous counterpart (an eigenvalue of A on the negative "
                         "real axis): no ZOH of a rig gives it")
    L = np.real(L) / float(dt)
    return L[:NX, :NX], L[:NX, NX:]


def lumped_rig(ss: StateSpace) -> RigModel:
    """The rig whose linear model is `ss` (in the rig's coordinates), by its lumped values: the
    force-input :meth:`lfjc_opt.RigModel.lumped` with gain 1 whose masses, stiffness and
    damping reproduce A and B (a voltage model's back-EMF joins Beq1). A model linearised from a
    rig (``ss.params`` set) gives that rig.

    Raises
    ------
    LinearModelError
        A model that is not a two-cart rig: A not of the form ``[[0, I], [-M⁻¹ K, -M⁻¹ D]]``
        with the spring ``K = Ks [[1, -1], [-1, 1]]`` and diagonal damping, or an input that
        does not push cart 1 alone, forwards.
    """
    if ss.params is not None:
        return RigModel(ss.params, ss.input)
    A, b = ss.A, ss.B[:, 0]
    scale = max(1.0, float(np.max(np.abs(A))), float(np.max(np.abs(b))))
    form = np.array([[0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)
    zeros = (A[:2] - form, A[2, 0] + A[2, 1], A[3, 0] + A[3, 1], A[2, 3], A[3, 2], b[:2], b[3])
    if any(np.max(np.abs(z)) > _TOL * scale for z in zeros):
        raise LinearModelError("the model is not a two-cart rig (A = [[0, I], [-M⁻¹ K, -M⁻¹ D]] with a spring between "
                         "the carts, the input on cart 1): it cannot be simulated as a plant; simulate it as a "
                         "rig's Parameters or RigModel")
    if not b[2] > 0.0 or not A[2, 1] > 0.0 or not A[3, 0] > 0.0:
        raise LinearModelError(f"the model is not a two-cart rig: the input must push cart 1 forwards (B[2] = {b[2]:g}) "
                         f"and the spring pull both carts together (A[2, 1] = {A[2, 1]:g}, A[3, 0] = {A[3, 0]:g})")
    Mc = 1.0 / b[2]
    Ks = A[2, 1] * Mc
    Mc2 = Ks / A[3, 0]
    damping = [0.0 if abs(a) <= _TOL * scale else -a for a in (A[2, 2], A[3, 3])]   # rounding of a zero
    try:
        return RigModel.lumped(Mc=Mc, Mc2=Mc2, Ks=Ks, Beq1=damping[0] * Mc, Beq2=damping[1] * Mc2,
                               name="state-space model")
    except ParameterError as exc:
        raise LinearModelError(f"the model's lumped values are not a rig's: {exc}") from exc
