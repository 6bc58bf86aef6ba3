"""The NMPC and its MHE exported as C (CasADi-generated model and window pass, DAQP's C
solver) beside the Python NMPC and MHE: built strictly, run through ctypes in closed loop on
the friction rig (the one-call step, and prepare/feedback apart) and on cold states, every
move equal within 1e-8 V; bad input held; bad export targets refused."""

import dataclasses
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from simstruc_standin import SIMSTRUC

from lfjc_opt import Parameters
from lfjc_opt.cli.main import main
from lfjc_opt.simulation.plant import Plant, Sensor
from mpc import MHE, NMPC, ExportError, StepInputError
from mpc.export.binding import build, compiler, init_heap_bytes, struct_size
from mpc.export.data import TRACE_SECONDS, bench_trace
from mpc.export.generate import export_c
from mpc.export.nonlinear import BAD_INPUT, export_nmpc_c
from mpc.export.nonlinear_binding import NonlinearLibrary
from mpc.export.sources import DENSE_SOURCES
from mpc.solvers.base import BACKEND_ERROR, MAX_ITER, SOLVED, UNSOLVED

pytestmark = pytest.mark.filterwarnings("ignore::mpc.PlausibilityWarning")
needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler (cc, gcc or clang) to build the export")

RIG = dataclasses.replace(Parameters.handout(), Fcoul1=0.8, Fcoul2=1.0, v_coulomb=1e-3)
LIMITS = {"du_max": 1.0, "x_max": 0.3, "deflection_max": 0.02}
STRICT = "CFLAGS=-std=c99 -O2 -Wall -Wextra -Werror -pedantic -ffp-contract=off"
TOLERANCE = 1e-8
#: On cold states far outside the soft limits the QP is ill-conditioned (soft rows weighted
#: 2e7): DAQP's reassociated sums (its build flags, -fassociative-math) round differently in
#: the Python package's build and in this compiler's, and the moves differ by up to ~7e-8 V.
COLD_TOLERANCE = 1e-7


@pytest.fixture(scope="module")
def exported(tmp_path_factory, daqp_sdist):
    """The export of an NMPC (N = 20), built with the strict flags: a fresh Python twin (the
    same construction) and the library."""
    if compiler() is None:
        pytest.skip("no C compiler (cc, gcc or clang) to build the export")
    folder = tmp_path_factory.mktemp("nmpc") / "export"
    export_c(twin(), folder, estimator=MHE(RIG, 0.01, 20), name="lfjc_nmpc")
    return build(folder, "shared", STRICT)


def twin() -> NMPC:
    """The Python NMPC the export is made from (each test its own, fresh)."""
    return NMPC(RIG, 0.01, 20, **LIMITS)


def loop_moves(lib: NonlinearLibrary, split: bool) -> tuple[np.ndarray, np.ndarray]:
    """4 s on the sticking rig with encoder noise and quantisation, the target switching: the
    Python NMPC + MHE's moves and the C loop's on the same measurements."""
    nmpc, mhe = twin(), MHE(RIG, 0.01, 20)
    plant, sensor, x = Plant(RIG, 0.01), Sensor(), np.zeros(4)
    quantise, noise = sensor.quantiser(RIG), sensor.noise((400, 2), np.random.default_rng(3))
    py, c = np.zeros(400), np.zeros(400)
    for k in range(400):
        r = 0.05 if k < 200 else -0.03
        y = quantise(x[:2] + noise[k])
        if k == 0:
            mhe.reset(np.array([y[0], y[1], 0.0, 0.0]))
        x_hat, d = mhe.correct(y)
        if split:
            py[k], c[k] = nmpc.feedback(x_hat, r, d), lib.loop_feedback(y, r)
        else:
            nmpc.set_parameters(mhe.parameters)
            py[k], c[k] = nmpc.step(x_hat, r, d), lib.loop_step(y, r)
        mhe.predict(py[k])
        if split:
            nmpc.set_parameters(mhe.parameters)
            nmpc.prepare()
            lib.loop_prepare()
        x = plant.step(x, py[k])
    return py, c


@needs_cc
@pytest.mark.parametrize("split", [False, True], ids=["one-call step", "prepare and feedback apart"])
def test_closed_loop_nmpc_and_mhe_every_move_equal(exported, split):
    """The C loop (MHE correct, its parameters to the NMPC, the step or the feedback, MHE
    predict, prepare) beside Python's on the same measurements: |u_C - u_Py| <= 1e-8 V at
    every sample, the rate limit acting and the carts sticking."""
    lib = NonlinearLibrary(exported, loop=True)
    py, c = loop_moves(lib, split)
    assert np.max(np.abs(c - py)) <= TOLERANCE
    assert np.max(np.abs(np.diff(py))) > 0.99 and lib.stats["solved"] == 400


@needs_cc
def test_the_controller_alone_follows_the_python_mhe(exported):
    """The exported NMPC fed the Python MHE's estimate, offset and parameters (and
    prepare() between samples at a moving offset): the Python NMPC's moves."""
    nmpc, lib = twin(), NonlinearLibrary(exported)
    mhe = MHE(RIG, 0.01, 20)
    plant, x, gaps = Plant(RIG, 0.01), np.zeros(4), []
    mhe.reset(np.zeros(4))
    for k in range(150):
        x_hat, d = mhe.correct(x[:2])
        u = nmpc.feedback(x_hat, 0.04, d + 0.2 * np.sin(0.1 * k))
        gaps.append(abs(lib.feedback(x_hat, 0.04, d + 0.2 * np.sin(0.1 * k)) - u))
        mhe.predict(u)
        nmpc.set_parameters(mhe.parameters)
        assert lib.set_parameters(mhe.parameters) == 0
        nmpc.prepare()
        lib.prepare()
        x = plant.step(x, u)
    assert max(gaps) <= TOLERANCE


@needs_cc
def test_cold_states_equal(exported):
    """300 random states, each from a cold start (soft limits violated, rate limit active):
    within :data:`COLD_TOLERANCE`, and most within 1e-8 V."""
    nmpc, lib = twin(), NonlinearLibrary(exported)
    nmpc.set_parameters(nmpc.sample_model.pe[:-1])
    rng = np.random.default_rng(2)
    xs = rng.uniform(-1, 1, (300, 4)) * np.array([0.2, 0.2, 0.5, 0.5])
    rs = rng.uniform(-0.2, 0.2, 300)
    gaps = []
    for x, r in zip(xs, rs):
        nmpc.reset()
        lib.reset()
        gaps.append(abs(lib.step(x, float(r)) - nmpc.step(x, float(r))))
    assert max(gaps) <= COLD_TOLERANCE and np.median(gaps) <= TOLERANCE


@needs_cc
def test_bad_input_holds_the_last_command(exported):
    """A NaN state, offset or measurement: the status code, the previous command held,
    nothing changed; a NaN parameter refused."""
    nmpc, lib = twin(), NonlinearLibrary(exported)
    u = lib.step(np.array([0.01, 0.0, 0.0, 0.0]), 0.05)
    assert lib.step(np.array([np.nan, 0.0, 0.0, 0.0]), 0.05) == u and lib.status == BAD_INPUT
    assert lib.step(np.zeros(4), 0.05, float("inf")) == u and lib.status == BAD_INPUT
    assert lib.stats["bad_input"] == 2 and lib.stats["steps"] == 1
    loop = NonlinearLibrary(exported, loop=True)
    u = loop.loop_step(np.array([0.001, 0.0]), 0.05)
    assert loop.loop_step(np.array([np.nan, 0.0]), 0.05) == u and loop.status == BAD_INPUT
    assert loop.loop_step(np.array([0.001, 0.0]), 0.05) != u and loop.status == SOLVED
    p = nmpc.sample_model.pe[:-1].copy()
    p[0] = np.nan
    assert lib.set_parameters(p) == BAD_INPUT


def test_a_folder_that_exists_is_refused(tmp_path):
    """A file, or a folder with something in it: an ExportError, nothing written."""
    nmpc = NMPC(RIG, 0.01, 5, **LIMITS)
    (tmp_path / "file").write_text("x")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("x")
    for target in (tmp_path / "file", tmp_path / "full"):
        with pytest.raises(ExportError, match="new or empty"):
            export_nmpc_c(nmpc, target)
    assert (tmp_path / "file").read_text() == "x" and sorted(p.name for p in (tmp_path / "full").iterdir()) == ["keep.txt"]
    with pytest.raises(ExportError, match="does not fit"):
        export_c(nmpc, tmp_path / "new", estimator=MHE(RIG, 0.02, 5))
    with pytest.raises(ExportError, match="C identifier"):
        export_nmpc_c(nmpc, tmp_path / "new", name="Bad-Name")


@needs_cc
def test_the_generated_model_compiles_strictly(exported):
    """CasADi's generated file (the NMPC's and the MHE's Functions) alone with the strict
    flags: no warning."""
    done = subprocess.run([compiler(), "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-ffp-contract=off",
                           "-c", "lfjc_nmpc_model.c", "-o", "/dev/null"], cwd=exported.parent, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


@needs_cc
def test_export_command_nonlinear(tmp_path, capsys, daqp_sdist):
    """``lfjc-opt export --nonlinear --build``: the NMPC and MHE exported and built, code size
    and RAM printed; a Kalman filter with a disturbance state refused for it."""
    out = tmp_path / "c"
    assert main(["export", "--nonlinear", "--N", "10", "--mhe-window", "10", "--du-max", "1", "--build",
                 "--name", "rig_nmpc", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "exported: NMPC N=10, Ts=0.01 s" in printed and "MHE M=10" in printed
    assert "code + data:" in printed and "RAM: sizeof(rig_nmpc_loop_t) =" in printed
    assert "int rig_nmpc_loop_step(" in (out / "rig_nmpc.h").read_text()
    assert "README.md, main_loop.c, rig_nmpc_bench.c, bench_input.bin, sfun_rig_nmpc.c" in printed
    kb = float(re.search(r"RAM: sizeof\(rig_nmpc_loop_t\) = ([\d.]+) kB \(this machine's compiler\)", printed).group(1))
    assert kb == pytest.approx(struct_size(out, "rig_nmpc", "rig_nmpc_loop_t") / 1024, abs=0.06)
    heap = re.search(r"RAM allocated at init \(DAQP's workspace\): ([\d.]+) kB, measured by ./main_loop; "
                     r"([\d.]+) kB with the struct", printed)
    if heap is not None:  # glibc: the main loop counts what the init allocates
        assert float(heap.group(1)) > 0 and float(heap.group(2)) == pytest.approx(kb + float(heap.group(1)), abs=0.11)
    else:
        assert "RAM allocated at init (DAQP's workspace): not measurable here" in printed
    assert main(["export", "--nonlinear", "--N", "5", "--estimator", "none", "--iter-limit", "40", "--name", "rig_nmpc",
                 "--out", str(tmp_path / "e")]) == 0                  # the RAM without --build too
    printed = capsys.readouterr().out
    assert "DAQP iter_limit 40" in printed and "RAM: sizeof(rig_nmpc_t) =" in printed and "code + data:" not in printed
    assert main(["export", "--nonlinear", "--estimator", "kf+d", "--out", str(tmp_path / "d")]) == 2
    assert "--nonlinear takes" in capsys.readouterr().err


#: A plain C program on the exported loop: 120 one-call samples, 60 prepared ones, a NaN.
SANITIZED_MAIN = r"""
#include <math.h>
#include <stdio.h>
#include "lfjc_nmpc.h"
static lfjc_nmpc_loop_t loop;
int main(void)
{
    double y[2], u = 0.0;
    int k;
    if (lfjc_nmpc_loop_init(&loop)) return 1;
    for (k = 0; k < 120; k++) {
        y[0] = 0.0005 * k; y[1] = 0.0004 * k;
        if (lfjc_nmpc_loop_step(&loop, y, 0.05, &u) != LFJC_NMPC_STATUS_SOLVED) return 2;
    }
    for (k = 0; k < 60; k++) {
        y[0] = 0.05; y[1] = 0.049;
        if (lfjc_nmpc_loop_feedback(&loop, y, -0.03, &u) != LFJC_NMPC_STATUS_SOLVED) return 3;
        (void)lfjc_nmpc_loop_prepare(&loop);
    }
    y[0] = NAN;
    if (lfjc_nmpc_loop_step(&loop, y, 0.0, &u) != LFJC_NMPC_STATUS_BAD_INPUT) return 4;
    printf("%.17g\n", u);
    lfjc_nmpc_loop_free(&loop);
    return 0;
}
"""


@needs_cc
def test_the_loop_runs_clean_under_the_sanitizers(exported, tmp_path):
    """The export and DAQP built with -fsanitize=address,undefined into a plain C program:
    it runs its samples with no error report (every array of the generated code in bounds)."""
    folder = exported.parent
    (tmp_path / "main.c").write_text(SANITIZED_MAIN)
    program = tmp_path / "main"
    sources = [str(folder / "lfjc_nmpc.c"), str(folder / "lfjc_nmpc_model.c"),
               *(str(folder / "daqp" / "src" / f) for f in DENSE_SOURCES)]     # as make builds it
    done = subprocess.run([compiler(), "-std=c99", "-O0", "-g", "-fsanitize=address,undefined", "-fno-omit-frame-pointer",
                           "-fno-sanitize-recover=all", f"-I{folder}", f"-I{folder / 'daqp' / 'include'}",
                           str(tmp_path / "main.c"), *sources, "-o", str(program), "-lm"], capture_output=True, text=True)
    if done.returncode and "asan" in done.stderr.lower():
        pytest.skip(f"the compiler has no sanitizer runtime: {done.stderr.strip()[-200:]}")
    assert done.returncode == 0, done.stderr[-2000:]
    run = subprocess.run([str(program)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert abs(float(run.stdout)) <= 10.0 and "runtime error" not in run.stderr


@needs_cc
def test_all_of_daqp_or_its_dense_path_the_same_moves(exported, tmp_path):
    """The default build links DAQP's dense-QP path only (the other features stubbed); built
    with every DAQP source (``DAQP_FEATURES=all``) the loop and 100 cold states give the same
    moves bit for bit."""
    folder = tmp_path / "export"
    shutil.copytree(exported.parent, folder, ignore=shutil.ignore_patterns("build", "*.so", "*.a"))
    so = build(folder, "shared", STRICT, "DAQP_FEATURES=all")
    assert exported.stat().st_size < so.stat().st_size
    full, dense = NonlinearLibrary(so, loop=True), NonlinearLibrary(exported, loop=True)
    for k in range(150):
        y, r = np.array([0.0005 * k, 0.0004 * k]), 0.05 if k < 80 else -0.03
        assert full.loop_step(y, r) == dense.loop_step(y, r)
    for lib in (full, dense):
        lib.reset()
    rng = np.random.default_rng(8)
    for x, r in zip(rng.uniform(-1, 1, (100, 4)) * np.array([0.2, 0.2, 0.5, 0.5]), rng.uniform(-0.2, 0.2, 100)):
        full.reset()
        dense.reset()
        assert full.step(x, float(r)) == dense.step(x, float(r))


@needs_cc
def test_linked_to_the_python_daqp_every_move_is_the_same(tmp_path, daqp_sdist):
    """N = M = 50, soft limits and rate limit, 4 s of target switches, then 300 cold states:
    the exported controller and estimator objects linked to the DAQP binary the Python package
    runs (its extension module exports DAQP's C API) give every move of the Python pair (and
    of the Python NMPC) bit for bit: Python and C
    run the same generated code; only a DAQP built from source rounds its reassociated sums
    differently (the source-built library's gap is reported by benchmarks/nmpc.py)."""
    import daqp  # noqa: PLC0415

    limits = {"du_max": 1.0, "x_max": 0.3, "deflection_max": 0.05}
    folder = tmp_path / "c"
    export_c(NMPC(RIG, 0.01, 50, **limits), folder, estimator=MHE(RIG, 0.01, 50), name="lfjc_nmpc")
    build(folder, "all")
    linked = folder / "linked.so"
    done = subprocess.run([compiler(), "-shared", "-o", str(linked), str(folder / "build" / "lfjc_nmpc.o"),
                           str(folder / "build" / "lfjc_nmpc_model.o"), daqp.__file__, "-lm"], capture_output=True, text=True)
    if done.returncode:
        pytest.skip(f"the daqp extension module cannot be linked against here: {done.stderr.strip()[-300:]}")
    nmpc, mhe, lib = NMPC(RIG, 0.01, 50, **limits), MHE(RIG, 0.01, 50), NonlinearLibrary(linked, loop=True)
    plant, x = Plant(RIG, 0.01), np.zeros(4)
    noise = np.random.default_rng(5).normal(0, 2e-5, (400, 2))
    py, c = np.zeros(400), np.zeros(400)
    for k in range(400):
        y = x[:2] + noise[k]
        if k == 0:
            mhe.reset(np.array([y[0], y[1], 0.0, 0.0]))
        x_hat, d = mhe.correct(y)
        nmpc.set_parameters(mhe.parameters)
        py[k] = nmpc.step(x_hat, 0.05 if (k // 100) % 2 == 0 else -0.05, d)
        c[k] = lib.loop_step(y, 0.05 if (k // 100) % 2 == 0 else -0.05)
        mhe.predict(py[k])
        x = plant.step(x, py[k])
    assert np.array_equal(c, py)
    assert np.max(np.abs(np.diff(py))) > 0.99
    rng = np.random.default_rng(2)                          # and 300 cold states, the same way
    nmpc.set_parameters(nmpc.sample_model.pe[:-1])
    assert lib.set_parameters(nmpc.sample_model.pe[:-1]) == 0
    for x0, r in zip(rng.uniform(-1, 1, (300, 4)) * np.array([0.2, 0.2, 0.5, 0.5]), rng.uniform(-0.2, 0.2, 300)):
        nmpc.reset()
        lib.reset()
        assert lib.step(x0, float(r)) == nmpc.step(x0, float(r))


@needs_cc
def test_the_c_blocks_of_the_docs_and_the_readme_compile_against_an_export(exported, tmp_path):
    """The C export page's nonlinear snippets (those including lfjc_nmpc.h) and the exported
    README's, each its own translation unit, compiled under the strict flags with nothing but
    the export folder on the include path; the README's RAM is sizeof the loop within 2 %."""
    page = (Path(__file__).resolve().parents[1] / "docs" / "guide" / "export.md").read_text(encoding="utf-8")
    blocks = [code for code in re.findall(r"^```c\n(.*?)^```", page, re.S | re.M) if "lfjc_nmpc.h" in code]
    assert blocks, "the C export page has no block including lfjc_nmpc.h"
    readme = (exported.parent / "README.md").read_text()
    exported_blocks = re.findall(r"^```c\n(.*?)^```", readme, re.S | re.M)
    assert exported_blocks and "lfjc_nmpc_loop_feedback(&ctl" in exported_blocks[0]
    compile_as_written(blocks + exported_blocks, exported.parent, tmp_path)
    kb = float(re.search(r"one `lfjc_nmpc_loop_t` is about (\d+) kB", readme).group(1))
    assert 1024 * kb == pytest.approx(NonlinearLibrary(exported, loop=True).struct_bytes, rel=0.02)

def _closed_loop_beside(py: NMPC, lib: NonlinearLibrary, samples: int) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """`samples` steps of the friction rig under the Python NMPC, the target switching every
    0.75 s, the C controller stepped on the same states: both moves and the C statuses."""
    plant, x = Plant(RIG, 0.01), np.zeros(4)
    u_py, u_c, status = np.zeros(samples), np.zeros(samples), []
    for k in range(samples):
        r = 0.05 if (k // 75) % 2 == 0 else -0.05
        u_py[k], u_c[k] = py.step(x, r), lib.step(x, r)
        status.append(lib.status)
        x = plant.step(x, u_py[k])
    return u_py, u_c, status


@needs_cc
def test_an_iteration_cap_takes_the_same_fallbacks(tmp_path, daqp_sdist):
    """DAQP capped at 30 iterations (the NMPC's iter_limit, the export's LFJC_NMPC_ITER_LIMIT):
    over 3 s of target switches many solves hit the cap, on both sides at the same steps: the
    same status at every step, the same rung of the ladder (the previous plan shifted, then
    the LQR) and every move within 1e-8 V."""
    export_c(NMPC(RIG, 0.01, 20, iter_limit=30, **LIMITS), tmp_path / "c", name="lfjc_nmpc")
    assert "#define LFJC_NMPC_ITER_LIMIT 30" in (tmp_path / "c" / "lfjc_nmpc.h").read_text()
    py, lib = NMPC(RIG, 0.01, 20, iter_limit=30, **LIMITS), NonlinearLibrary(build(tmp_path / "c", "shared", STRICT))
    u_py, u_c, status = _closed_loop_beside(py, lib, 300)
    s, c = py.stats, lib.stats
    assert np.max(np.abs(u_c - u_py)) <= TOLERANCE
    assert status == s.status.tolist() and set(status) == {SOLVED, MAX_ITER}
    assert (c["solved"], c["fallback_shifted"], c["fallback_lqr"]) == (s.solved, s.fallback_shifted, s.fallback_lqr)
    assert s.solved > 10 and s.fallback_shifted > 10 and s.fallback_lqr > 10


@needs_cc
@pytest.mark.filterwarnings("ignore::mpc.SolverFailureWarning")
@pytest.mark.parametrize(("parameter", "value", "expected"), [("Mc", 1e-300, BACKEND_ERROR), ("x2_offset", 1e300, UNSOLVED)],
                         ids=["a non-finite model: non-finite solution", "a horizon DAQP finds infeasible"])
def test_a_qp_that_fails_takes_the_same_fallbacks(exported, parameter, value, expected):
    """Parameters the horizon cannot take, set on both sides after 40 solved steps: every
    following QP fails with the same status, the previous plan is applied shifted for N - 1
    samples, then the saturated LQR; the parameters restored, both solve again. Every move
    equal within 1e-8 V."""
    py, lib = twin(), NonlinearLibrary(exported)
    plant, x = Plant(RIG, 0.01), np.zeros(4)
    p = py.parameters
    bad = p.copy()
    bad[py.sample_model.names.index(parameter)] = value
    status, gaps = [], []
    for k in range(100):
        if k in (40, 70):
            assert lib.set_parameters(bad if k == 40 else p) == 0
            py.set_parameters(bad if k == 40 else p)
        u = py.step(x, 0.05)
        gaps.append(abs(lib.step(x, 0.05) - u))
        status.append((lib.status, int(py.stats.status[-1])))
        x = plant.step(x, u)
    assert max(gaps) <= TOLERANCE
    assert status == [(SOLVED, SOLVED)] * 40 + [(expected, expected)] * 30 + [(SOLVED, SOLVED)] * 30
    s, c = py.stats, lib.stats
    assert (c["fallback_shifted"], c["fallback_lqr"]) == (s.fallback_shifted, s.fallback_lqr) == (py.N - 1, 30 - py.N + 1)


@needs_cc
def test_a_non_finite_measurement_holds_the_command_on_both_sides(exported):
    """A NaN position at one sample of the loop: the C loop returns BAD_INPUT and the previous
    command, the Python MHE refuses it (StepInputError) and the application holds the previous
    command; neither estimator nor controller changed, so every later move is equal."""
    lib = NonlinearLibrary(exported, loop=True)
    nmpc, mhe = twin(), MHE(RIG, 0.01, 20)
    plant, x = Plant(RIG, 0.01), np.zeros(4)
    py, c = np.zeros(120), np.zeros(120)
    for k in range(120):
        y = x[:2] + (np.array([np.nan, 0.0]) if k == 60 else 0.0)
        if k == 0:
            mhe.reset(np.array([y[0], y[1], 0.0, 0.0]))
        c[k] = lib.loop_step(y, 0.05)
        if k == 60:
            with pytest.raises(StepInputError, match="finite"):
                mhe.correct(y)
            py[k] = py[k - 1]
            assert lib.status == BAD_INPUT
        else:
            x_hat, d = mhe.correct(y)
            nmpc.set_parameters(mhe.parameters)
            py[k] = nmpc.step(x_hat, 0.05, d)
            mhe.predict(py[k])
        x = plant.step(x, py[k])
    assert c[60] == c[59] and np.max(np.abs(c - py)) <= TOLERANCE
    assert lib.stats["bad_input"] == 1 and lib.stats["solved"] == 119


@pytest.fixture(scope="module")
def target_folder(exported):
    """The export of :func:`exported` (the NMPC and its MHE) with its static library and the
    plain C main loop built by its Makefile under the strict flags."""
    folder = exported.parent
    build(folder, "all", STRICT)
    build(folder, "main_loop", STRICT)
    return folder


@needs_cc
def test_the_main_loop_runs_the_recorded_trace_through_the_loop_api(target_folder):
    """``./main_loop bench_input.bin``: the measured positions of the recorded trace into the
    loop's feedback, its preparation between samples; every command it prints is the one the
    same library gives through ctypes driven so (bit for bit: the same objects), within the
    limits, and it prints sizeof the loop struct. (Its moves equal the Python loop's where DAQP
    is the Python package's binary: ``test_linked_to_the_python_daqp_every_move_is_the_same``.)"""
    done = subprocess.run(["./main_loop", "bench_input.bin"], cwd=target_folder, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    rows = np.array([line.split() for line in done.stdout.splitlines()], dtype=float)
    trace = np.fromfile(target_folder / "bench_input.bin").reshape(-1, 5)
    assert rows.shape == (round(TRACE_SECONDS / 0.01), 3) and np.all(rows[:, 2] == SOLVED)
    lib = NonlinearLibrary(exported_library(target_folder), loop=True)
    c = np.zeros(len(trace))
    for k, (xc, x2, _, _, r) in enumerate(trace):
        c[k] = lib.loop_feedback(np.array([xc, x2]), r)
        lib.loop_prepare()
    assert np.array_equal(rows[:, 1], c)
    assert np.max(np.abs(c)) <= twin().u_max and np.max(np.abs(np.diff(c))) <= 1.0 + 1e-12
    size = int(re.search(r"sizeof = (\d+) bytes", done.stderr).group(1))
    assert size == lib.struct_bytes
    # what the init allocates (DAQP's workspace), RAM besides the struct: the same in every run
    heap = re.search(r"allocated at init = (\d+) bytes \((DAQP's workspace|not measured here)\)", done.stderr)
    assert heap is not None and init_heap_bytes(target_folder) == (
        int(heap.group(1)) if heap.group(2) == "DAQP's workspace" else None)
    assert heap.group(2) == "not measured here" or int(heap.group(1)) > 0


def exported_library(folder: Path) -> Path:
    """The shared library built in `folder`."""
    return next(folder.glob("lib*.so"))


@needs_cc
def test_make_bench_runs_on_what_the_export_wrote(target_folder):
    """The recorded trace is the NMPC's linear model's closed loop, and ``make bench`` times
    the feedback and the preparation apart on it."""
    trace = np.fromfile(target_folder / "bench_input.bin", dtype=np.float64).reshape(-1, 5)
    assert np.array_equal(trace, bench_trace(twin())) and np.ptp(trace[:, 4]) > 0.05
    done = subprocess.run(["make", "-s", "bench", "BENCH_REPEATS=2", STRICT], cwd=target_folder,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert f"{trace.shape[0]} records x 2 repetitions" in done.stdout
    for phase in ("feedback CPU", "prepare CPU", "prepare+feed CPU"):
        assert re.search(rf"{re.escape(phase)} +median +[\d.]+ +p99 +[\d.]+ +max +[\d.]+ us", done.stdout)
    out = np.fromfile(target_folder / "bench_output.bin").reshape(2, trace.shape[0], 7)
    assert np.array_equal(out[0, :, 0], out[1, :, 0]) and np.all(out[:, :, 5] == SOLVED)   # fresh per repetition
    assert np.all(out[:, :, [1, 2, 3, 4]] >= 0.0)


#: A driver of the S-function on the stand-in simstruc.h: its ports and sample time, then
#: 150 sample hits (mdlOutputs, mdlUpdate) beside a loop of the library's own.
SFUNCTION_DRIVER = r"""
#include <stdlib.h>
#include "sfun_lfjc_nmpc.c"
static lfjc_nmpc_loop_t direct;
int main(void) {
    SimStruct s = {0};
    real_T y[2], r = 0.05, u = 0.0, status = 0.0;
    double u_direct;
    int k;
    mdlInitializeSizes(&s);
    mdlInitializeSampleTimes(&s);
    if (s.nin != 2 || s.in_w[0] != 2 || s.in_w[1] != 1 || s.nout != 2 || s.ts != LFJC_NMPC_TS || s.dwork_type != SS_DOUBLE)
        return 1;
    s.dwork = calloc((size_t)s.dwork_w, sizeof(real_T));
    if (s.dwork == NULL || (size_t)s.dwork_w * sizeof(real_T) < sizeof(lfjc_nmpc_loop_t)) return 2;
    s.in[0] = y; s.in[1] = &r; s.out[0] = &u; s.out[1] = &status;
    mdlStart(&s);
    if (s.error != NULL || lfjc_nmpc_loop_init(&direct) != 0) return 3;
    for (k = 0; k < 150; k++) {
        y[0] = 0.05 * (1.0 - 1.0 / (1.0 + 0.05 * k)); y[1] = 0.9 * y[0];
        r = k < 75 ? 0.05 : -0.05;
        mdlOutputs(&s, 0);
        if (lfjc_nmpc_loop_feedback(&direct, y, r, &u_direct) != (int)status || u != u_direct) return 4;
        mdlUpdate(&s, 0);
        (void)lfjc_nmpc_loop_prepare(&direct);
    }
    mdlTerminate(&s);
    lfjc_nmpc_loop_free(&direct);
    free(s.dwork);
    return direct.nmpc.stats.solved == 150 ? 0 : 5;
}
"""


@needs_cc
def test_the_sfunction_wrapper_runs_the_two_phases(target_folder, tmp_path):
    """The S-function, compiled strictly against a stand-in of simstruc.h (not Simulink's),
    sets its ports and sample time, sets the loop up in its DWork and gives the library's
    moves: the feedback in mdlOutputs, the preparation in mdlUpdate."""
    (tmp_path / "simstruc.h").write_text(SIMSTRUC)
    (tmp_path / "cg_sfun.h").write_text("/* code generation's trailer: nothing outside Simulink */\n")
    (tmp_path / "driver.c").write_text(SFUNCTION_DRIVER)
    done = subprocess.run([compiler(), *STRICT.removeprefix("CFLAGS=").split(), "-Wno-unused-function",
                           f"-I{tmp_path}", f"-I{target_folder}", str(tmp_path / "driver.c"),
                           str(target_folder / "liblfjc_nmpc.a"), "-lm", "-o", str(tmp_path / "driver")],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert subprocess.run([str(tmp_path / "driver")]).returncode == 0


@needs_cc
def test_the_readme_documents_and_its_c_compiles_without_the_estimator_too(tmp_path, daqp_sdist):
    """An export without the MHE: its README's C block (the controller's own feedback and
    preparation) compiles as written against the folder, the header says there is no
    estimator, the README gives units, limits, every status code and the RAM, within 2 % of
    sizeof as this machine's compiler lays the struct out."""
    files = export_c(NMPC(RIG, 0.01, 10, iter_limit=50, **LIMITS), tmp_path / "c", name="lfjc_nmpc")
    readme, header = files.readme.read_text(), files.h.read_text()
    assert "#define LFJC_NMPC_HAS_ESTIMATOR 0" in header and "#define LFJC_NMPC_ITER_LIMIT 50" in header
    for words in ("in m", "m/s", "in V", "|u| <= 10 V", "|u_k - u_(k-1)| <= 1 V", "ITER_LIMIT` = 50", "make size",
                  *(f"`LFJC_NMPC_STATUS_{c}`" for c in ("SOLVED", "MAX_ITER", "UNSOLVED", "BACKEND_ERROR", "BAD_INPUT",
                                                         "SETUP_FAILED"))):
        assert words in readme, words
    blocks = re.findall(r"^```c\n(.*?)^```", readme, re.S | re.M)
    assert blocks and "lfjc_nmpc_feedback(&ctl" in blocks[0]
    compile_as_written(blocks, tmp_path / "c", tmp_path)
    kb = float(re.search(r"one `lfjc_nmpc_t` is about (\d+) kB", readme).group(1))
    assert files.ram_estimate == pytest.approx(struct_size(tmp_path / "c", "lfjc_nmpc"), rel=0.02)
    assert kb == pytest.approx(files.ram_estimate / 1024, abs=0.5)
    assert np.array_equal(np.fromfile(files.bench_input).reshape(-1, 5), bench_trace(NMPC(RIG, 0.01, 10, **LIMITS)))
    folder = tmp_path / "c"                           # its main loop, harness and S-function build too
    build(folder, "main_loop", STRICT)
    build(folder, "lfjc_nmpc_bench", STRICT)
    done = subprocess.run(["./main_loop", "bench_input.bin"], cwd=folder, capture_output=True, text=True)
    assert done.returncode == 0 and len(done.stdout.splitlines()) == round(TRACE_SECONDS / 0.01), done.stderr
    (tmp_path / "simstruc.h").write_text(SIMSTRUC)
    (tmp_path / "cg_sfun.h").write_text("/* code generation's trailer: nothing outside Simulink */\n")
    sfun = subprocess.run([compiler(), *STRICT.removeprefix("CFLAGS=").split(), "-Wno-unused-function", f"-I{tmp_path}",
                           f"-I{folder}", "-c", str(folder / "sfun_lfjc_nmpc.c"), "-o", str(tmp_path / "sfun.o")],
                          capture_output=True, text=True)
    assert sfun.returncode == 0, sfun.stderr


def compile_as_written(blocks: list[str], folder: Path, tmp_path: Path) -> None:
    """Each C block of `blocks` its own translation unit, compiled under the strict flags with
    nothing but the export `folder` on the include path."""
    for k, code in enumerate(blocks):
        source = tmp_path / f"snippet{k}.c"
        source.write_text(code)
        done = subprocess.run([compiler(), *STRICT.removeprefix("CFLAGS=").split(), "-I", str(folder), "-c",
                               str(source), "-o", str(tmp_path / f"snippet{k}.o")], capture_output=True, text=True)
        assert done.returncode == 0, f"the C block {k} does not compile:\n{code}\n{done.stderr}"
