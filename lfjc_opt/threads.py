"""BLAS and OpenMP on one thread while a result is computed, whatever the caller's environment.

A threaded BLAS splits its sums by the thread count, so the last bits of a product follow it,
and an iterative solve then takes another path: the experiment design ``lfjc-opt design
--duration 10 --hold 0.02 --deflection-max 0.03`` took 225 IPOPT iterations in a shell without
``OPENBLAS_NUM_THREADS`` (2 threads on 2 cores) and 280 with it set to 1, and its inputs
differed by up to 2.19 V. The solves and fits whose numbers the README states therefore run
inside :func:`one_thread`, which sets every BLAS and OpenMP library loaded in the process to
one thread and restores their counts after (threadpoolctl): numpy's and scipy's OpenBLAS, and
CasADi's own (``libcasadi-tp-openblas``, the one IPOPT's MUMPS calls), a name threadpoolctl
does not know, which this module registers and loads (with CasADi's IPOPT plugin) before it
sets the limit.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator

from threadpoolctl import OpenBLASController, ThreadpoolController, register

from lfjc_opt.lazy import lazy_import

ca = lazy_import("casadi")


class _CasadiOpenBLAS(OpenBLASController):
    """CasADi's own OpenBLAS build, loaded by its IPOPT and LAPACK plugins."""

    filename_prefixes = ("libcasadi-tp-openblas",)


register(_CasadiOpenBLAS)

#: The libraries found by the last scan, and how many modules were imported then.
_scanned: tuple[int, ThreadpoolController] | None = None


def _libraries() -> ThreadpoolController:
    """The BLAS and OpenMP libraries of the process (CasADi's OpenBLAS loaded first, with IPOPT's
    plugin): a scan takes milliseconds, so it is kept until a module is imported (which may load
    another library: scipy.linalg its OpenBLAS)."""
    global _scanned
    if _scanned is None or _scanned[0] != len(sys.modules):
        if _scanned is None:  # once: CasADi says so on stderr when a plugin is loaded again
            with contextlib.suppress(RuntimeError):  # a CasADi built without IPOPT
                ca.load_nlpsol("ipopt")
        _scanned = (len(sys.modules), ThreadpoolController())
    return _scanned[1]


@contextlib.contextmanager
def one_thread() -> Iterator[None]:
    """A context (or, called, a decorator) in which every BLAS and OpenMP library of the process
    runs on one thread; their counts are restored after."""
    with _libraries().limit(limits=1):
        yield
