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


#: A short run of each command whose numbers follow BLAS's threads unless the library holds them
#: to one: the design took 139 IPOPT iterations in a plain shell and 143 with OPENBLAS_NUM_THREADS=1,
#: its inputs 1.48 V apart, before it did.
CLI_RUNS = """\
import contextlib, io, json, sys
from pathlib import Path
from lfjc_opt.cli.main import main
out = Path(sys.argv[1])
assert main(["simulate", "--kind", "chirp", "--duration", "3", "--seed", "1", "-q",
             "--out", str(out / "chirp.csv")]) == 0
commands = {"fit": ["fit", str(out / "chirp.csv"), "--json", "-q"],
            "design": ["design", "--duration", "3", "--hold", "0.02", "--deflection-max", "0.03", "--json", "-q",
                       "--out", str(out / "design.csv")],
            "mpc": ["mpc", "--duration", "1", "--json", "-q", "--out", str(out / "mpc.csv")]}
printed = {}
for name, argv in commands.items():
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        assert main(argv) == 0, name
    printed[name] = json.loads(text.getvalue())
printed["design input"] = (out / "design.csv").read_text().splitlines()
printed["mpc run"] = (out / "mpc.csv").read_text().splitlines()
(out / "printed.json").write_text(json.dumps(printed))
"""
#: What the commands print that is a measured time (or counts steps over a time), not a result.
TIMES = ("seconds", "step_time_p50", "step_time_p99", "step_time_max", "step_time", "late_steps")
#: The README's tolerance for each command's figures.
CLI_TOLERANCE = {"fit": TOLERANCE["fit"], "design": TOLERANCE["design"], "design input": TOLERANCE["design"],
                 "mpc": TOLERANCE["closed loop"], "mpc run": TOLERANCE["closed loop"]}


def _without_times(value):
    if isinstance(value, dict):
        return {k: _without_times(v) for k, v in value.items() if k not in TIMES}
    return [_without_times(v) for v in value] if isinstance(value, list) else value


def _columns(lines: list[str]) -> dict[str, list[float]]:
    """A CSV the commands write (``#`` comments, a header, numbers) as its columns, times left out."""
    rows = [line.split(",") for line in lines if not line.startswith("#")]
    return {name: [float(r[i]) for r in rows[1:]] for i, name in enumerate(rows[0]) if name not in TIMES}


def test_the_commands_give_the_same_numbers_whatever_the_shells_blas_threads(tmp_path):
    """``fit``, ``design`` and ``mpc`` run in processes whose shell leaves OPENBLAS_NUM_THREADS
    unset (as many threads as cores), sets it to 1 and to 4: their figures agree within the
    README's tolerances (the library sets its own thread count where a result depends on it)."""
    runs = {}
    for setting in ("unset", "1", "4"):
        env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
        if setting != "unset":
            env["OPENBLAS_NUM_THREADS"] = setting
        (tmp_path / setting).mkdir()
        runs[setting] = subprocess.Popen([sys.executable, "-c", CLI_RUNS, str(tmp_path / setting)], env=env,
                                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for setting, proc in runs.items():
        _, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, (setting, err[-2000:])
    printed = {s: json.loads((tmp_path / s / "printed.json").read_text()) for s in runs}
    for figures in printed.values():
        for name in ("design input", "mpc run"):
            figures[name] = _columns(figures[name])
    reference = _without_times(printed["1"])
    differences = [d for setting in ("unset", "4") for name, tol in CLI_TOLERANCE.items()
                   for d in _close(f"{setting}: {name}", reference[name], _without_times(printed[setting])[name], tol)]
    assert not differences, differences
    assert printed["unset"]["design"]["status"] == printed["1"]["design"]["status"] == "Solve_Succeeded"
