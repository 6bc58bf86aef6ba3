"""DAQP's scaled LDP rows ``M`` of the exported QP, computed as DAQP's C code forms them at its
set-up, operation by operation, so the exported controller can keep them as constant data
(flash) instead of forming them into its RAM.

DAQP (``utils.c``, version 0.11.0) factorises the Hessian ``H = R' R`` into the packed upper
triangle of ``R`` with reciprocal diagonals (``daqp_form_R``), inverts it in place
(``daqp_invert_R``), forms ``M = A R^-1`` column by column from the diagonal up
(``daqp_rinv_product_block``) and scales each row to unit length (``daqp_normalize_M``). Every
step below performs the same roundings in the same order (numpy's elementwise operations are
single IEEE operations; no sum is reassociated), so the doubles are those of a C99 build
without contraction (``-ffp-contract=off``). The exported ``<name>_init`` still lets DAQP form
``M`` (into scratch memory) and checks it against these constants bit for bit.
"""

from __future__ import annotations

import numpy as np


def _factor(H: np.ndarray, zero_tol: float) -> np.ndarray | None:
    """``daqp_form_R`` of the symmetric `H` (n, n): the upper factor (n, n; the strict lower
    triangle 0) with reciprocal diagonals, or None where DAQP would regularise."""
    n = H.shape[0]
    R = np.triu(0.5 * (H + H.T), 1)
    R[np.diag_indices(n)] = np.diag(H)
    pivots = np.empty(n)
    for i in range(n):
        pivot = R[i, i]
        for k in range(i):
            pivot -= R[k, i] * R[k, i]
        if not pivot > zero_tol:
            return None
        pivots[i] = pivot
        inv = 1.0 / np.sqrt(pivot)
        row = R[i, i + 1:].copy()
        for k in range(i):
            row -= R[k, i] * R[k, i + 1:]
        R[i, i + 1:] = row * inv
        R[i, i] = inv
    if pivots.min() <= zero_tol * pivots.max():
        return None
    return R


def _invert(R: np.ndarray) -> np.ndarray:
    """``daqp_invert_R``: the factor from :func:`_factor` inverted in place, row by row."""
    n = R.shape[0]
    for k in range(n):
        R[k, k + 1:] *= -R[k, k]
        for i in range(k + 1, n):
            R[k, i] *= R[i, i]
            R[k, i + 1:] -= R[i, i + 1:] * R[k, i]
    return R


def _product(A: np.ndarray, Rinv: np.ndarray) -> np.ndarray:
    """``daqp_rinv_product_block``: ``M = A Rinv`` (rows, n), each column's sum from its
    diagonal term up (the tiles' first columns start from 0, an odd n's column 0 is one term)."""
    n = Rinv.shape[0]
    M = np.empty((A.shape[0], n))
    for i0 in range(n - 2, -1, -2):
        first = np.zeros(A.shape[0])
        second = A[:, i0 + 1] * Rinv[i0 + 1, i0 + 1]
        for j in range(i0, -1, -1):
            first += A[:, j] * Rinv[j, i0]
            second += A[:, j] * Rinv[j, i0 + 1]
        M[:, i0], M[:, i0 + 1] = first, second
    if n % 2:
        M[:, 0] = A[:, 0] * Rinv[0, 0]
    return M


def scaled_rows(H: np.ndarray, A: np.ndarray, zero_tol: float) -> np.ndarray | None:
    """DAQP's normalised LDP rows of the QP with Hessian `H` (n, n) and general rows `A`
    (rows, n), as its set-up forms them with the zero tolerance `zero_tol`.

    Parameters
    ----------
    H
        The Hessian over DAQP's variables, symmetric and not diagonal.
    A
        The general rows (their bounds apart).
    zero_tol
        DAQP's ``zero_tol`` at its set-up.

    Returns
    -------
    numpy.ndarray or None
        ``M`` (rows, n), row i of ``A R^-1`` divided by its norm (a row whose squared norm
        is below `zero_tol`, which DAQP leaves out, as it is); None where DAQP would form them
        otherwise (a diagonal or regularised Hessian), which this module does not reproduce.
    """
    n = H.shape[0]
    off = H[~np.eye(n, dtype=bool)]
    if n < 2 or A.shape[0] == 0 or not np.any(np.abs(off) > zero_tol):
        return None
    R = _factor(np.asarray(H, dtype=np.float64), zero_tol)
    if R is None:
        return None
    M = _product(np.asarray(A, dtype=np.float64), _invert(R))
    norm = np.zeros(M.shape[0])
    for j in range(n):
        norm += M[:, j] * M[:, j]
    zero = norm < zero_tol                  # DAQP leaves these rows out of the LDP, unscaled
    return np.where(zero[:, None], M, M * (1.0 / np.sqrt(np.where(zero, 1.0, norm)))[:, None])
