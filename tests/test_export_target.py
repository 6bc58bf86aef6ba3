"""What a target engineer gets in the exported folder: the README's C snippets compile as
written against it (the folder alone on the include path), the plain C main loop builds with
its Makefile and runs the recorded trace, ``make bench`` runs on what the export wrote, the
header names units, limits and codes, the export prints the controller's RAM, and the
sanitizers find nothing on cold states."""

from __future__ import annotations

import dataclasses
import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from lfjc_opt import Parameters
from lfjc_opt.cli.main import main
from mpc import MPC, KalmanFilter, export_c
from mpc.export.binding import build, compiler
from mpc.export.data import TRACE_SECONDS, bench_trace

needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler (cc, gcc or clang) to build the export")

ROOT = Path(__file__).resolve().parents[1]
STRICT = "-std=c99 -Wall -Wextra -Werror -pedantic -ffp-contract=off"
RIG = dataclasses.replace(Parameters.handout(), v_max=5.0)
Ts = 0.01
BLOCK = re.compile(r"^```c\n(.*?)^```", re.S | re.M)


def controller() -> MPC:
    """S3's controller: a rate limit and a soft position limit."""
    return MPC(RIG, Ts=Ts, N=50, deadline=math.inf, stats_capacity=16, du_max=1.0, x_max=0.102,
               Q=(10.0, 200.0, 0.5, 0.5), R=0.05)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """The S3 controller with its Kalman filter exported as ``lfjc_mpc`` (the README's name) and
    built: the library and the main loop."""
    out = tmp_path_factory.mktemp("target") / "lfjc_mpc"
    py = controller()
    export_c(py, out, estimator=KalmanFilter(RIG, Ts))
    build(out, "all", f"CFLAGS={STRICT} -O2")
    build(out, "main_loop", f"CFLAGS={STRICT} -O2")
    return py, out


def snippets() -> list[tuple[str, str]]:
    """(where, code) of every C block of the README and the docs that includes the exported header."""
    found = []
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        found += [(path.name, code) for code in BLOCK.findall(path.read_text(encoding="utf-8")) if "lfjc_mpc.h" in code]
    return found


def test_the_readme_has_c_snippets_of_the_export():
    assert snippets(), "no C block of the README or the docs includes lfjc_mpc.h"


@needs_cc
def test_the_c_snippets_compile_as_written_with_the_folder_on_the_include_path(folder, tmp_path):
    """The project's and the exported README's C blocks, each its own translation unit, compiled
    under the strict flags with nothing but `-I <folder>` (the documented command)."""
    _, out = folder
    exported = [("exported README.md", code) for code in BLOCK.findall((out / "README.md").read_text())]
    assert exported
    for k, (where, code) in enumerate(snippets() + exported):
        source = tmp_path / f"snippet{k}.c"
        source.write_text(code)
        done = subprocess.run([compiler(), *STRICT.split(), "-I", str(out), "-c", str(source), "-o",
                               str(tmp_path / f"snippet{k}.o")], capture_output=True, text=True)
        assert done.returncode == 0, f"the C block {k} of {where} does not compile:\n{code}\n{done.stderr}"


@needs_cc
def test_the_main_loop_runs_the_recorded_trace_within_the_limits(folder):
    py, out = folder
    done = subprocess.run(["./main_loop", "bench_input.bin"], cwd=out, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    rows = np.array([line.split() for line in done.stdout.splitlines()], dtype=float)
    assert rows.shape == (round(TRACE_SECONDS / Ts), 3) and np.all(rows[:, 2] == 0)     # every step solved
    u = rows[:, 1]
    assert np.all(np.abs(u) <= RIG.v_max) and np.max(np.abs(np.diff(u))) <= 1.0 + 1e-12
    assert np.max(np.abs(u)) > 0.99 * RIG.v_max                     # the trace's steps saturate it
    size = int(re.search(r"sizeof\(lfjc_mpc_t\) = (\d+) bytes", done.stderr).group(1))
    assert size > 8 * py.N * py.N                                    # the Hessian's factor at least


@needs_cc
def test_make_bench_runs_on_what_the_export_wrote(folder):
    """The recorded trace is the controller's closed loop, and ``make bench`` times the step on it."""
    py, out = folder
    trace = np.fromfile(out / "bench_input.bin", dtype=np.float64).reshape(-1, 5)
    assert np.array_equal(trace, bench_trace(py)) and trace.shape[0] == round(TRACE_SECONDS / Ts)
    assert np.ptp(trace[:, 4]) > 0.1 and np.ptp(trace[:, 1]) > 0.05  # target steps the load cart follows
    done = subprocess.run(["make", "-s", "bench", "BENCH_REPEATS=2", f"CFLAGS={STRICT} -O2"], cwd=out,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert f"{trace.shape[0]} records x 2 repetitions" in done.stdout and "p99" in done.stdout
    assert (out / "bench_output.bin").stat().st_size == 2 * trace.shape[0] * 5 * 8


def test_the_header_documents_units_limits_and_codes(tmp_path):
    py = controller()
    export_c(py, tmp_path / "h")
    header = (tmp_path / "h" / "lfjc_mpc.h").read_text()
    value = lambda macro: float.fromhex(re.search(rf"#define LFJC_MPC_{macro} (\S+)", header).group(1))  # noqa: E731
    assert value("U_MAX") == py.u_max and value("DU_MAX") == 1.0 and value("R_MAX") == py.r_max
    for words in ("in m", "m/s", "in V", "STATUS_MAX_ITER", "BAD_INPUT", "HAS_RATE_LIMIT 1", '"daqp/include/api.h"'):
        assert words in header


@needs_cc
def test_the_export_prints_the_controllers_ram(folder, tmp_path, capsys):
    """The CLI's RAM line is sizeof the struct as the compiler lays it out (main_loop prints it too)."""
    _, built = folder
    assert main(["export", "--vmax", "5", "--du-max", "1", "--x-max", "0.102", "--q", "10,200,0.5,0.5", "--r", "0.05",
                 "--out", str(tmp_path / "c")]) == 0
    printed = capsys.readouterr().out
    kb = float(re.search(r"RAM: sizeof\(lfjc_mpc_t\) = ([\d.]+) kB", printed).group(1))
    loop = subprocess.run(["./main_loop", "bench_input.bin"], cwd=built, capture_output=True, text=True).stderr
    assert kb == pytest.approx(int(re.search(r"= (\d+) bytes", loop).group(1)) / 1024, abs=0.06)


SANITIZE = f"{STRICT} -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all"


def _sanitizers_work(tmp_path: Path) -> bool:
    probe = tmp_path / "probe.c"
    probe.write_text("int main(void) { return 0; }\n")
    return subprocess.run([compiler(), *SANITIZE.split(), str(probe), "-o", str(tmp_path / "probe")],
                          capture_output=True).returncode == 0


@needs_cc
def test_sanitizers_find_nothing_on_cold_states(tmp_path):
    """S3 (its general rows built at init) compiled with AddressSanitizer and UBSan, stepped
    through the recorded trace (``make bench``) and from 60 random cold states, each from a
    reset (DAQP's working set then fills to over a hundred rows)."""
    if not _sanitizers_work(tmp_path):
        pytest.skip("the C compiler cannot build with -fsanitize=address,undefined here")
    out = tmp_path / "asan"
    export_c(controller(), out, rows="init")
    build(out, "bench", f"CFLAGS={SANITIZE}", "BENCH_REPEATS=1")
    rng = np.random.default_rng(11)
    states = np.hstack([rng.uniform(-1, 1, (60, 4)) * [0.2, 0.2, 1.0, 1.0], rng.uniform(-0.2, 0.2, (60, 1))])
    states.tofile(out / "cold.bin")
    done = subprocess.run(["./lfjc_mpc_bench", "cold.bin", "cold_out.bin", "1", "1"], cwd=out, capture_output=True,
                          text=True)
    assert done.returncode == 0 and "runtime error" not in done.stderr, done.stderr[-2000:]
    moves = np.fromfile(out / "cold_out.bin").reshape(-1, 5)
    assert np.all(moves[:, 3] == 0) and moves[:, 4].max() > 50      # every step solved, long active-set paths
    assert np.all(np.abs(moves[:, 0]) <= 1.0)                       # from rest: the rate limit holds
