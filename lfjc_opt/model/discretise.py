"""Exact zero-order-hold discretisation via the matrix exponential."""

from __future__ import annotations

from typing import Any

import numpy as np

from lfjc_opt.checks import as_matrix, require_positive
from lfjc_opt.lazy import lazy_import

linalg = lazy_import("scipy.linalg")

__all__ = ["c2d_zoh"]


def c2d_zoh(A: Any, B: Any, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation: ``Ad = e^{A Ts}``, ``Bd = ∫_0^Ts e^{A s} ds B``.

    Uses one matrix exponential of the block matrix ``[[A, B], [0, 0]] Ts``.

    Parameters
    ----------
    A : (n, n)
    B : (n, m)
    Ts : sample time (s), > 0

    Returns
    -------
    Ad : (n, n), Bd : (n, m)
    """
    n = np.shape(A)[0] if np.ndim(A) == 2 else -1
    A = as_matrix(A, (n, n), "A (square)")
    B = np.asarray(B, dtype=float)
    B = as_matrix(B.reshape(n, 1) if B.ndim == 1 else B, (n, None), "B")
    Ts = require_positive("Ts", Ts)
    m = B.shape[1]
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A * Ts
    block[:n, n:] = B * Ts
    E = linalg.expm(block)
    return E[:n, :n], E[:n, n:]
