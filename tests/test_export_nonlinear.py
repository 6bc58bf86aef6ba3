"""The NMPC and its MHE exported as C (CasADi-generated model and window pass, DAQP's C
solver) beside the Python NMPC and MHE: built strictly, run through ctypes in closed loop on
the friction rig (the one-call step, and prepare/feedback apart) and on cold states, every
move equal within 1e-8 V; bad input held; bad export targets refused."""

import dataclasses
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from lfjc_opt import Parameters
from lfjc_opt.cli.main import main
from lfjc_opt.simulation.plant import Plant, Sensor
from mpc import MHE, NMPC, ExportError, StepInputError
from mpc.export.binding import build, compiler
from mpc.export.generate import export_c
from mpc.export.nonlinear import BAD_INPUT, export_nmpc_c
from mpc.export.nonlinear_binding import NonlinearLibrary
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
    sources = [str(folder / "lfjc_nmpc.c"), str(folder / "lfjc_nmpc_model.c"), *map(str, (folder / "daqp" / "src").glob("*.c"))]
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
def test_the_c_block_of_the_docs_compiles_against_an_export(exported, tmp_path):
    """The C export page's nonlinear snippet (it includes lfjc_nmpc.h), its own translation
    unit, compiled under the strict flags with nothing but the export folder on the include path."""
    page = (Path(__file__).resolve().parents[1] / "docs" / "guide" / "export.md").read_text(encoding="utf-8")
    blocks = [code for code in re.findall(r"^```c\n(.*?)^```", page, re.S | re.M) if "lfjc_nmpc.h" in code]
    assert blocks, "the C export page has no block including lfjc_nmpc.h"
    folder = exported.parent
    for k, code in enumerate(blocks):
        source = tmp_path / f"snippet{k}.c"
        source.write_text(code)
        done = subprocess.run([compiler(), *STRICT.removeprefix("CFLAGS=").split(), "-I", str(folder), "-c",
                               str(source), "-o", str(tmp_path / f"snippet{k}.o")], capture_output=True, text=True)
        assert done.returncode == 0, f"the C block {k} does not compile:\n{code}\n{done.stderr}"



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
