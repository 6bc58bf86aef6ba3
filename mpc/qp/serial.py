"""Matrix-vector products that run on the calling thread, whatever the BLAS thread setting.

OpenBLAS computes ``M @ v`` on the calling thread below 115 200 × GEMM_MULTITHREAD_THRESHOLD
(4) = 460 800 entries of M and hands larger products to its thread pool (measured with
OpenBLAS 0.3.31 set to 2 threads: no other thread runs at 460 700 entries, its pool does at
460 800). A threaded product gives the same bits, but the step then waits for threads that
another process may have descheduled, and OpenBLAS's thread count is one setting for the
whole process (its ``openblas_set_num_threads_local`` too), so it cannot be lowered for one
caller without lowering it for every thread. The MPC's per-step maps are therefore split, once
at construction, into blocks of rows below the threshold; smaller maps (every map of the
benchmark's scenarios) are used as they are.

Matrix-matrix products are another matter: OpenBLAS's threaded gemm splits its work by the
thread count, and the last bits of the result follow (the condensed QP built with one thread
and with two differed by 7e-15, the moves by 2e-11 V). A controller is therefore built with
BLAS on one thread (:func:`one_blas_thread`): the only place the setting is changed, for the
whole process but only while the controller is built.
"""

from __future__ import annotations

import contextlib
from typing import Callable, Iterator

import numpy as np
from threadpoolctl import ThreadpoolController

#: Most entries of a block handed to BLAS at once (below OpenBLAS's 460 800, with a margin).
SERIAL_ENTRIES = 400_000
#: Blocks hold a multiple of this many rows: OpenBLAS's gemv kernels work on groups of rows
#: that divide it, so the blocks give the bits of the whole product (measured on x86-64).
_ROW_GROUP = 64


def serial_matvec(M: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """``v -> M @ v`` for the matrix `M` (rows, cols) and a vector v (cols,), computed on the
    calling thread: `M`'s own product when it has at most :data:`SERIAL_ENTRIES` entries,
    else its blocks of rows, each below it, concatenated."""
    M = np.ascontiguousarray(M, dtype=float)
    if M.size <= SERIAL_ENTRIES:
        return M.dot
    rows = max(_ROW_GROUP, SERIAL_ENTRIES // M.shape[1] // _ROW_GROUP * _ROW_GROUP)
    blocks = [M[i:i + rows] for i in range(0, M.shape[0], rows)]

    def product(v: np.ndarray) -> np.ndarray:
        return np.concatenate([block @ v for block in blocks])

    return product


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Every loaded BLAS library on one thread inside the block, its count restored after:
    the products made there give the same bits whatever the caller's setting."""
    with ThreadpoolController().limit(limits=1, user_api="blas"):
        yield
