"""Linear analysis: poles, stability, system type, controllability/observability, and the
free-oscillation relations of the handout's Assignment 3."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lfjc_opt.checks import as_matrix, require_positive
from lfjc_opt.errors import ParameterError
from lfjc_opt.model.linear import StateSpace

__all__ = [
    "Stability", "poles", "stability", "system_type", "obsv", "ctrb", "observability_rank",
    "controllability_rank", "oscillation_from_physical", "physical_from_oscillation",
]

#: Poles with |λ| below this (1/s) count as being at the origin.
ORIGIN_TOL = 1e-8


@dataclass(frozen=True)
class Stability:
    """A stability verdict (:func:`stability`).

    Attributes
    ----------
    stable : bool
        Whether the model is asymptotically stable.
    verdict : str
        ``"asymptotically stable"``, ``"marginally stable"`` or ``"unstable"``.
    reason : str
        Why, naming the poles.
    """

    stable: bool
    verdict: str
    reason: str


def poles(model: StateSpace) -> np.ndarray:
    """Open-loop poles of `model`: the eigenvalues of its A, sorted by descending real part.

    Parameters
    ----------
    model : StateSpace
        The linear model (:func:`lfjc_opt.state_space`).

    Returns
    -------
    numpy.ndarray
        (4,) complex poles (1/s); those within rounding of the origin are exactly 0.

    Examples
    --------
    >>> from lfjc_opt import poles, state_space
    >>> poles(state_space()).round(2)
    array([ 0.  +0.j  , -2.35+20.27j, -2.35-20.27j, -8.79 +0.j  ])
    """
    lam = np.linalg.eigvals(model.A)
    lam[np.abs(lam) < ORIGIN_TOL] = 0.0
    return lam[np.lexsort((-lam.imag, -lam.real))]


def _origin_count(lam: np.ndarray) -> int:
    return int(np.sum(np.abs(lam) < ORIGIN_TOL))


def stability(model: StateSpace) -> Stability:
    """Verdict on `model`: asymptotically stable, marginally stable (simple poles on the
    imaginary axis) or unstable, with the reason.

    Parameters
    ----------
    model : StateSpace
        The linear model.

    Returns
    -------
    Stability
        `stable` (asymptotically), the one-word `verdict` and its `reason`.
    """
    lam = poles(model)
    rhp = lam[lam.real > ORIGIN_TOL]
    if rhp.size:
        return Stability(False, "unstable", f"{rhp.size} pole(s) in the right half-plane: {_fmt(rhp)}")
    axis = lam[np.abs(lam.real) <= ORIGIN_TOL]
    if axis.size == 0:
        return Stability(True, "asymptotically stable", "all poles in the open left half-plane")
    n0 = _origin_count(lam)
    repeated = n0 > 1 and np.linalg.matrix_rank(model.A, tol=1e-9) > model.A.shape[0] - n0
    if repeated:
        return Stability(False, "unstable", f"{n0} poles at the origin in one Jordan block (a repeated integrator)")
    where = "one pole at the origin (an integrator)" if n0 == 1 and axis.size == 1 else f"poles on the imaginary axis: {_fmt(axis)}"
    return Stability(False, "marginally stable", f"not asymptotically stable: {where}")


def _fmt(lam: np.ndarray) -> str:
    return ", ".join(f"{z.real:.3f}{z.imag:+.3f}j" if z.imag else f"{z.real:.3f}" for z in lam)


def system_type(model: StateSpace) -> int:
    """System type of `model`: the number of open-loop poles at the origin (free integrators).

    Parameters
    ----------
    model : StateSpace
        The linear model.

    Returns
    -------
    int
        The poles at the origin (1 for the rig: the carts' common position).
    """
    return _origin_count(poles(model))


def _power_stack(A: np.ndarray, M: np.ndarray, left: bool) -> np.ndarray:
    n = A.shape[0]
    blocks, cur = [M], M
    for _ in range(n - 1):
        cur = cur @ A if left else A @ cur
        blocks.append(cur)
    return np.vstack(blocks) if left else np.hstack(blocks)


def obsv(A: Any, C: Any) -> np.ndarray:
    """Observability matrix ``[C; CA; …; CA^{n-1}]``.

    Parameters
    ----------
    A : array_like
        (n, n) state matrix.
    C : array_like
        (ny, n) output matrix.

    Returns
    -------
    numpy.ndarray
        (n·ny, n) observability matrix.

    Raises
    ------
    ShapeError
        A not square, or C without n columns.
    """
    A = as_matrix(A, (None, None), "A")
    return _power_stack(A, as_matrix(C, (None, A.shape[0]), "C"), left=True)


def ctrb(A: Any, B: Any) -> np.ndarray:
    """Controllability matrix ``[B, AB, …, A^{n-1}B]``.

    Parameters
    ----------
    A : array_like
        (n, n) state matrix.
    B : array_like
        (n, nu) input matrix, or (n,) for one input.

    Returns
    -------
    numpy.ndarray
        (n, n·nu) controllability matrix.

    Raises
    ------
    ShapeError
        A not square, or B without n rows.
    """
    A = as_matrix(A, (None, None), "A")
    B = np.asarray(B, dtype=float)
    return _power_stack(A, as_matrix(B.reshape(-1, 1) if B.ndim == 1 else B, (A.shape[0], None), "B"), left=False)


def observability_rank(model: StateSpace, C: Any) -> int:
    """Rank of the observability matrix of (A, C), A of `model`.

    Parameters
    ----------
    model : StateSpace
        The linear model; its A (4, 4) is used.
    C : array_like
        (ny, 4) the measured combination of states, e.g. ``[[1, 0, 0, 0]]`` for xc alone.

    Returns
    -------
    int
        4 when the state is observable from C.
    """
    return int(np.linalg.matrix_rank(obsv(model.A, C)))


def controllability_rank(model: StateSpace) -> int:
    """Rank of the controllability matrix of `model`'s (A, B).

    Parameters
    ----------
    model : StateSpace
        The linear model.

    Returns
    -------
    int
        4 when the state is controllable from the input.
    """
    return int(np.linalg.matrix_rank(ctrb(model.A, model.B)))


def oscillation_from_physical(Ks: float, Beq2: float, Mc2: float) -> tuple[float, float]:
    """The oscillation of the load cart against a clamped IP02: ``wn = sqrt(Ks/Mc2)``,
    ``zeta = Beq2/(2 sqrt(Mc2 Ks))``.

    Parameters
    ----------
    Ks : float
        Spring stiffness (N/m), positive.
    Beq2 : float
        Load cart's viscous damping (N·s/m), non-negative.
    Mc2 : float
        Load cart's mass (kg), positive.

    Returns
    -------
    wn, zeta : float
        Natural frequency (rad/s) and damping ratio.

    Raises
    ------
    ParameterError
        A value out of its range.
    """
    Ks, Mc2 = require_positive("Ks", Ks), require_positive("Mc2", Mc2)
    if not math.isfinite(Beq2) or Beq2 < 0:
        raise ParameterError(f"Beq2 must be non-negative and finite, got {Beq2!r}")
    return math.sqrt(Ks / Mc2), Beq2 / (2.0 * math.sqrt(Mc2 * Ks))


def physical_from_oscillation(wn: float, zeta: float, Mc2: float) -> tuple[float, float]:
    """Assignment 3's inverse of :func:`oscillation_from_physical`: ``Ks = Mc2 wn²``,
    ``Beq2 = 2 zeta wn Mc2``.

    Parameters
    ----------
    wn : float
        Natural frequency (rad/s), positive.
    zeta : float
        Damping ratio, in [0, 1).
    Mc2 : float
        Load cart's mass (kg), positive.

    Returns
    -------
    Ks, Beq2 : float
        Spring stiffness (N/m) and viscous damping (N·s/m).

    Raises
    ------
    ParameterError
        A value out of its range.
    """
    wn, Mc2 = require_positive("wn", wn), require_positive("Mc2", Mc2)
    if not math.isfinite(zeta) or not 0.0 <= zeta < 1.0:
        raise ParameterError(f"zeta must be in [0, 1) for an oscillation, got {zeta!r}")
    return Mc2 * wn**2, 2.0 * zeta * wn * Mc2
