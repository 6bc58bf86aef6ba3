"""The controller's small dense algebra never waits on BLAS threads: one thread while it runs.

With OpenBLAS's default threads, a matrix-vector product of the MPC's size can hand work to
threads that another process has descheduled, and the step waits for them (a first step of
2 s was seen on a 2-core machine). :class:`OneBlasThread` sets every loaded BLAS library to
one thread for the duration of a step and restores its count afterwards, through
threadpoolctl's controllers; the check that it is needed costs one C call per library.
"""

from __future__ import annotations

from typing import Any, Callable

from threadpoolctl import ThreadpoolController

__all__ = ["OneBlasThread"]


def _getter(lib: Any) -> Callable[[], int]:
    """The cheapest call returning `lib`'s thread count: OpenBLAS's own C function when
    threadpoolctl exposes it (its public `get_num_threads` looks the symbol up each time)."""
    symbol = getattr(lib, "_get_symbol", None)
    if lib.internal_api == "openblas" and getattr(lib, "threading_layer", "") != "openmp" and callable(symbol):
        function = symbol("openblas_get_num_threads")
        if function is not None:
            return function
    return lib.get_num_threads


class OneBlasThread:
    """Context manager: the BLAS libraries loaded now run on one thread inside it."""

    def __init__(self) -> None:
        self._libs = [lib for lib in ThreadpoolController().lib_controllers if lib.user_api == "blas"]
        self._get = [_getter(lib) for lib in self._libs]
        self._before: list[int] = []

    def needed(self) -> bool:
        """Whether some BLAS library is set to more than one thread."""
        for get in self._get:
            if get() != 1:
                return True
        return False

    def __enter__(self) -> "OneBlasThread":
        self._before = [get() for get in self._get]
        for lib, n in zip(self._libs, self._before):
            if n != 1:
                lib.set_num_threads(1)
        return self

    def __exit__(self, *exc: object) -> None:
        for lib, n in zip(self._libs, self._before):
            if n != 1:
                lib.set_num_threads(n)
