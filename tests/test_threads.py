"""lfjc_opt.threads.one_thread reaches every BLAS library the process has loaded (numpy's and
scipy's OpenBLAS, and CasADi's own, which IPOPT's MUMPS calls) and gives their counts back."""

import sys
from pathlib import Path

import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from lfjc_opt.threads import one_thread


def _blas() -> dict[str, int]:
    """Thread count of each BLAS library threadpoolctl finds, by its file's real path."""
    return {str(Path(i["filepath"]).resolve()): i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the loaded libraries from /proc/self/maps")
def test_one_thread_holds_every_loaded_openblas_to_one_thread_and_restores_it():
    with one_thread():
        pass  # CasADi's OpenBLAS is loaded now
    with threadpool_limits(limits=2):
        before = _blas()
        with one_thread():
            inside = _blas()
        after = _blas()
    maps = {str(Path(line.split()[-1]).resolve()) for line in Path("/proc/self/maps").read_text().splitlines()
            if "openblas" in line.rsplit("/", 1)[-1]}
    assert maps and set(inside) == maps, (sorted(inside), sorted(maps))
    assert any("casadi" in p for p in inside) and set(inside.values()) == {1}
    # restored to the counts before; a library built single-threaded (a solver's bundled
    # OpenBLAS, loaded by an earlier test) stays at 1 whatever the limit asks
    assert after == before and 2 in before.values()


def test_the_solver_plugin_is_loaded_once_however_often_the_libraries_are_scanned(capfd):
    """CasADi writes "Solver ipopt is already in use" to stderr when its plugin is loaded again;
    a scan runs again after every import (a fit's workers printed it into the README's --cv)."""
    import importlib

    with one_thread():
        pass
    capfd.readouterr()
    for name in ("colorsys", "wave", "netrc"):
        importlib.import_module(name)  # a module more: the next scan looks again
        with one_thread():
            pass
    assert "already in use" not in capfd.readouterr().err
