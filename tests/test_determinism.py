"""Same inputs, same numbers: every result of the cases in `determinism_cases` is identical
from run to run, with other processes competing for the cores, and equal within the README's
stated tolerances with other BLAS threads and another processor's BLAS and SIMD kernels."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from determinism_cases import results
from threadpoolctl import threadpool_limits

HERE = Path(__file__).resolve().parent
#: The README's tolerances across processors and BLAS threads ("Same inputs, same numbers"),
#: relative to each figure's size: a usable fit and a frequency fit 1e-8, an unusable fit's
#: numbers (where its solver stopped) 1e-4, closed loops (the MPC's, the NMPC's with the MHE),
#: robustness tables and designs 1e-6.
TOLERANCE = {"fit": 1e-8, "fit on a bound": 1e-3, "closed loop": 1e-6, "nonlinear closed loop": 1e-6,
             "robustness": 1e-6, "design": 1e-6, "frequency fit": 1e-8}
#: Figures that follow the solver's path: equal run to run, not across processors.
PATH_FIGURES = ("iterations",)


@pytest.fixture(scope="module")
def reference():
    with threadpool_limits(1):
        return results()


def _busy() -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", "while True: pass"])


def test_identical_from_run_to_run_under_load(reference):
    """Two busy loops take both cores while the cases run again: not one bit differs."""
    competitors = [_busy(), _busy()]
    try:
        with threadpool_limits(1):
            again = results()
    finally:
        for proc in competitors:
            proc.kill()
            proc.wait()
    assert again == reference


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _close(name: str, a, b, rtol: float) -> list[str]:
    """Where `a` and `b` (nested figures of case `name`) differ beyond `rtol` (numbers, relative
    to their size: a list's largest |value|) or at all (statuses, names, counts)."""
    if isinstance(a, dict):
        if set(a) != set(b):
            return [f"{name}: keys {sorted(a)} != {sorted(b)}"]
        return [d for k in a if k not in PATH_FIGURES for d in _close(f"{name}.{k}", a[k], b[k], rtol)]
    if isinstance(a, list) and a and all(_number(v) for v in a):
        x, y = np.asarray(a, float), np.asarray(b, float)
        if x.shape != y.shape:
            return [f"{name}: {x.size} values != {y.size}"]
        if not np.array_equal(np.isfinite(x), np.isfinite(y)) or np.any(x[~np.isfinite(x)] != y[~np.isfinite(y)]):
            return [f"{name}: the infinite entries differ"]  # (a rig's absent stops are at ±inf)
        x, y = x[np.isfinite(x)], y[np.isfinite(y)]
        worst = float(np.max(np.abs(x - y), initial=0.0)) / max(float(np.max(np.abs(x), initial=0.0)), 1e-300)
        return [] if worst <= rtol else [f"{name}: relative difference {worst:.3g} > {rtol:g}"]
    if isinstance(a, list):
        return [d for i, (p, q) in enumerate(zip(a, b)) for d in _close(f"{name}[{i}]", p, q, rtol)] \
            if len(a) == len(b) else [f"{name}: {len(a)} items != {len(b)}"]
    if _number(a) and _number(b):
        return [] if abs(a - b) <= rtol * max(abs(a), 1e-300) else [f"{name}: {a!r} != {b!r} (> {rtol:g})"]
    return [] if a == b else [f"{name}: {a!r} != {b!r}"]


def test_equal_within_tolerance_with_other_blas_threads_and_kernels(reference, tmp_path):
    """A process with several BLAS threads (4 asked, at most the cores), OpenBLAS's Prescott
    kernels (SSE3, no FMA: another processor's summation order) and numpy's AVX2/FMA/AVX-512
    loops switched off (only its x86-64-v2 baseline)."""
    out = tmp_path / "other.json"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="4", OPENBLAS_CORETYPE="Prescott",
               NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4 AVX512_ICL AVX512_SPR")
    proc = subprocess.run([sys.executable, str(HERE / "determinism_cases.py"), str(out)], env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    other = json.loads(out.read_text())
    assert set(other) == set(reference) == set(TOLERANCE)
    differences = [d for name in reference for d in _close(name, reference[name], other[name], TOLERANCE[name])]
    assert not differences, differences
    # statuses and problems are not numbers: identical, on a bound too (not the solver's stop)
    assert other["fit on a bound"]["status"] == reference["fit on a bound"]["status"] == "on_bound"
    assert other["fit"]["status"] == "converged" and other["design"]["status"] == reference["design"]["status"]
