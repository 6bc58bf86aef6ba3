"""The MPC exported as C: compiled with the system compiler under strict flags, loaded through
ctypes and run as the controller of simulate_closed_loop beside the Python controller (every
move within 1e-9 V, the same active sets, solver calls, statuses and fallbacks); exact
constants, no dynamic memory, bad input refused, the S-function wrapper's calls; DAQP's
sources refused when altered or unavailable; the ``export`` command. The tests that export need
DAQP's sources (the ``daqp_sdist`` fixture): without them (offline, never fetched) they skip,
naming the command that fetches them."""

from __future__ import annotations

import dataclasses
import math
import re
import shutil
import subprocess

import numpy as np
import pytest
from export_twin import Twin
from simstruc_standin import SIMSTRUC

from lfjc_opt import Parameters
from lfjc_opt.cli.main import main
from mpc import MPC, ExportError, KalmanFilter, StateLimit, StepInputError, export_c, simulate_closed_loop
from mpc.export.binding import CController, ExportedLibrary, MeasurementTap, build, compiler, object_sizes
from mpc.export.data import controller_data
from mpc.export.generate import WHEEL_FLAGS
from mpc.export.ldp import scaled_rows
from mpc.export.sources import installed_version
from mpc.solvers.daqp import DAQPForm

#: The tests that build the export; the others need no compiler.
needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler (cc, gcc or clang) to build the export")

Ts = 0.01
RIG = dataclasses.replace(Parameters.handout(), v_max=5.0)
WEIGHTS = dict(Q=(10.0, 200.0, 0.5, 0.5), R=0.05)
S3 = dict(du_max=1.0, x_max=0.102)
TOL = 1e-9                                   # V: the bound on |u_C - u_py|
STRICT = "-std=c99 -O2 -Wall -Wextra -Werror -pedantic -ffp-contract=off"


def controller(**options) -> MPC:
    return MPC(RIG, Ts=Ts, N=50, deadline=math.inf, stats_capacity=16, **WEIGHTS, **options)


def switching(t: float) -> float:
    """S1's target: +-0.1 m, switching every second."""
    return 0.1 if int(round(t / Ts)) // 100 % 2 == 0 else -0.1


def exported(tmp_path_factory, tag: str, py: MPC, kf: KalmanFilter | None, *make_args: str,
             rows: str = "const") -> ExportedLibrary:
    directory = tmp_path_factory.mktemp(tag)
    export_c(py, directory, estimator=kf, rows=rows)
    return ExportedLibrary(build(directory, "shared", f"CFLAGS={STRICT}", *make_args))


@pytest.fixture(scope="module")
def box(tmp_path_factory, daqp_sdist):
    """S1/S2's controller with a Kalman filter, the default build (DAQP's dense path)."""
    py = controller()
    return py, exported(tmp_path_factory, "box", py, KalmanFilter(RIG, Ts))


@pytest.fixture(scope="module")
def soft(tmp_path_factory, daqp_sdist):
    """S3's controller with a Kalman filter estimating an input disturbance (default build)."""
    py = controller(**S3)
    return py, exported(tmp_path_factory, "soft", py, KalmanFilter(RIG, Ts, disturbance=True))


@pytest.fixture(scope="module")
def soft_init(tmp_path_factory, daqp_sdist):
    """S3's controller as `soft`, its general rows built at init from their segments."""
    py = controller(**S3)
    return py, exported(tmp_path_factory, "soft_init", py, KalmanFilter(RIG, Ts, disturbance=True), rows="init")


def cold_runs(count: int = 8):
    """S2: runs of 0.3 s from random states towards random targets, each from a reset."""
    rng = np.random.default_rng(3)
    return [(rng.uniform(-1, 1, 4) * [0.2, 0.2, 1.0, 1.0], float(rng.uniform(-0.2, 0.2)), 0.3, seed)
            for seed in range(count)]


def run_twin(py, lib, runs, *, kf: bool, disturbance: bool = False) -> Twin:
    tap = MeasurementTap(KalmanFilter(RIG, Ts, disturbance=disturbance)) if kf else None
    twin = Twin(py, lib, tap)
    for x0, reference, duration, seed in runs:
        simulate_closed_loop(twin, RIG, x0, reference, duration, estimator=tap, offset_free=disturbance, seed=seed)
    return twin


def check_equal(twin: Twin, py: MPC) -> None:
    rec = twin.record
    du = np.abs(np.array(rec.u_py) - np.array(rec.u_c))
    assert du.max() <= TOL, f"max |u_C - u_py| = {du.max():.2e} V at step {int(du.argmax())}"
    assert rec.solver_py == rec.solver_c, "the shortcut / solver decision differs"
    assert all(rec.same_active), f"active sets differ at steps {[i for i, s in enumerate(rec.same_active) if not s]}"
    assert rec.status_py == rec.status_c
    assert sum(rec.solver_py) > 0 and max(rec.n_active) > 0, "the scenario never reached the solver"
    assert np.all(np.abs(rec.u_c) <= py.u_max)


@needs_cc
@pytest.mark.parametrize("kf", [True, False], ids=["C Kalman filter", "state from Python"])
def test_s1_s2_moves_equal_python(box, kf):
    py, lib = box
    twin = run_twin(py, lib, [(np.zeros(4), switching, 3.0, 0)] + cold_runs(), kf=kf)
    check_equal(twin, py)
    assert max(twin.record.n_active) >= 20      # the cold states drive many bounds active


@needs_cc
@pytest.mark.parametrize("kf", [True, False], ids=["C Kalman filter with disturbance", "state from Python"])
def test_s3_moves_equal_python(soft, kf):
    py, lib = soft
    twin = run_twin(py, lib, [(np.zeros(4), switching, 3.0, 0)], kf=kf, disturbance=True)
    check_equal(twin, py)
    steps = np.abs(np.diff(twin.record.u_c))
    assert 1.0 - 1e-12 <= steps.max() <= 1.0 + 1e-12          # the rate limit is reached and holds in C


@needs_cc
def test_state_limits_moves_equal_python(tmp_path_factory, daqp_sdist):
    """Hard limits on the carts' speeds and a soft one on their midpoint: the same rows in C."""
    limits = [StateLimit("dxc", -0.4, 0.4, soft=False), StateLimit("dx2", -0.4, 0.4, soft=False),
              StateLimit([0.5, 0.5, 0.0, 0.0], -0.08, 0.08)]
    py = controller(state_limits=limits)
    lib = exported(tmp_path_factory, "state_limits", py, None)
    twin = run_twin(py, lib, [(np.zeros(4), switching, 2.0, 0)], kf=False)
    check_equal(twin, py)


@needs_cc
def test_s3_rows_built_at_init_give_the_same_moves(soft, soft_init):
    """The general rows built at init from their segments: Python's moves in closed loop, and
    bit for bit the moves of the rows kept as constants on cold states; the struct holds them
    and DAQP's scaled form of them (16 bytes per entry more RAM than the constants), and the
    code + data fall under 100 kB at N = 50."""
    py, lib = soft_init
    check_equal(run_twin(py, lib, [(np.zeros(4), switching, 3.0, 0)], kf=True, disturbance=True), py)
    const = soft[1]
    rng = np.random.default_rng(5)
    for _ in range(40):
        x, r = rng.uniform(-1, 1, 4) * [0.2, 0.2, 1.0, 1.0], float(rng.uniform(-0.2, 0.2))
        const.reset()
        lib.reset()
        assert lib.step_state(x, r, 0.3) == const.step_state(x, r, 0.3)
    dims = lib.dims
    assert lib.size - const.size == 16 * (dims["M"] - dims["MS"]) * dims["NC"]
    if shutil.which("size") is not None:
        build(lib.path.parent, "all", f"CFLAGS={STRICT}")
        assert sum(object_sizes(lib.path.parent).values()) <= 100 * 1024


@needs_cc
def test_the_set_up_in_the_struct_is_daqps_own(soft, tmp_path):
    """The workspace laid out in the struct gives the moves of DAQP's own setup_daqp (its heap
    workspace, all of DAQP compiled) bit for bit, from cold states and after a first move; its
    scaled rows are constants, every bit the one DAQP forms at init."""
    py = soft[0]
    export_c(py, tmp_path)
    source = (tmp_path / "lfjc_mpc.c").read_text()
    assert "static const double LDP_M[" in source and soft[1].stats()["ldp_differs"] == 0
    anchor = "    w->settings = &c->settings;\n    w->n = LFJC_MPC_NC;"
    settings = re.search(r"(    c->settings\.primal_tol.*?)\n#if LFJC_MPC_NS > 0", source, re.S)
    assert anchor in source and settings
    (tmp_path / "lfjc_mpc.c").write_text(source.replace(anchor, (
        "    w->settings = &c->settings;\n    flag = setup_daqp(&c->qp, w, NULL);\n    if (flag < 0)\n        return flag;\n"
        f"{settings.group(1)}\n    daqp_set_soft_weights(w, (c_float *)SOFT_RHO, (c_float *)SOFT_RHO, (c_float *)SOFT_W, "
        "(c_float *)SOFT_W);\n    c->res.x = c->x_out;\n    c->res.lam = c->lam_out;\n    return 1;\n"
        "    w->n = LFJC_MPC_NC;")))
    theirs = ExportedLibrary(build(tmp_path, "shared", f"CFLAGS={STRICT} -Wno-unreachable-code", "DAQP_FEATURES=all"))
    ours = soft[1]
    rng = np.random.default_rng(2)
    for _ in range(30):
        x1, x = rng.uniform(-1, 1, (2, 4)) * [0.2, 0.2, 1.0, 1.0]
        r = float(rng.uniform(-0.2, 0.2))
        for first in (False, True):
            ours.reset()
            theirs.reset()
            if first:
                assert ours.step_state(x1, -r, 0.0) == theirs.step_state(x1, -r, 0.0)
            assert ours.step_state(x, r, 0.0) == theirs.step_state(x, r, 0.0)
            assert np.array_equal(ours.duals(), theirs.duals())


@needs_cc
def test_the_box_controller_fits_64_kB_of_ram(box, tmp_path):
    """S1/S2's controller (N = 50, Kalman filter): one instance within 64 kB, as the export
    estimates it."""
    py, lib = box
    files = export_c(py, tmp_path, estimator=KalmanFilter(RIG, Ts))
    assert lib.size <= 64 * 1024 and abs(files.ram_estimate - lib.size) <= 0.02 * lib.size


@needs_cc
def test_daqp_compiled_as_its_wheel_gives_python_s_moves(tmp_path_factory, daqp_sdist):
    """DAQP's files compiled with its own setup.py's flags (reassociated sums): S3 in closed loop
    as Python, within the same bound."""
    py = controller(**S3)
    lib = exported(tmp_path_factory, "wheel", py, None, f"DAQP_CFLAGS={WHEEL_FLAGS}")
    check_equal(run_twin(py, lib, [(np.zeros(4), switching, 3.0, 0)], kf=False), py)




@needs_cc
def test_injected_failures_fall_back_alike(tmp_path_factory, daqp_sdist):
    """An iteration cap of 5 makes DAQP fail on most constrained steps, on both sides (here
    with all of DAQP compiled: the other build gives the same moves)."""
    py = controller(solver_options={"iter_limit": 5})
    lib = exported(tmp_path_factory, "capped", py, None, "DAQP_FEATURES=all")
    twin = run_twin(py, lib, [(np.zeros(4), switching, 3.0, 0)] + cold_runs(), kf=False)
    check_equal(twin, py)
    s, c = py.stats, lib.stats()
    assert (c["fallback_shifted"], c["fallback_lqr"]) == (s.fallback_shifted, s.fallback_lqr)
    assert s.fallback_shifted > 10 and s.fallback_lqr > 0 and c["solver_failures"] == s.fallbacks


def test_constants_round_trip(tmp_path, daqp_sdist):
    """Every exported Hessian entry reads back as the same double; the header's sizes are DAQP's."""
    py = controller(**S3)
    files = export_c(py, tmp_path)
    body = re.search(r"static const double H\[\d+\] = \{(.*?)\};", files.c.read_text(), re.S).group(1)
    values = np.array([float.fromhex(v.strip("() \n")) for v in body.split(",")])
    form = DAQPForm(py.qp)
    assert np.array_equal(values, form.H.reshape(-1))
    header = files.h.read_text()
    assert f"#define LFJC_MPC_M {form.sense.size} " in header and f"#define LFJC_MPC_NC {form.nc} " in header


def test_the_exported_scaled_rows_are_the_ldp_transform():
    """The constants LDP_M are A R^-1 (H = R' R) with each row scaled to unit length, the rows
    DAQP leaves out (squared norm below zero_tol) unscaled, and the first move's variable is
    bounded alone by its box and the rate row from the previous command."""
    for blocks in (None, 10):
        d = controller_data(controller(**S3, blocks=blocks))
        M = scaled_rows(d.H, d.A, 1e-11)
        P = d.A @ np.linalg.inv(np.linalg.cholesky(d.H).T)
        norm = np.sqrt(np.sum(P * P, axis=1))
        kept = norm ** 2 >= 1e-11
        assert 0 < kept.sum() < kept.size                         # S3's first soft rows are left out
        np.testing.assert_allclose(M[kept], P[kept] / norm[kept, None], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(M[~kept], P[~kept], rtol=1e-9, atol=1e-15)
        assert d.first_move_rows == (0, d.ms)
    assert scaled_rows(np.diag([1.0, 2.0]), np.ones((1, 2)), 1e-11) is None      # DAQP's diagonal path


@needs_cc
def test_never_allocates(box, tmp_path):
    """A program linked with the library and malloc/calloc/realloc wrapped to abort runs
    init and 20 constrained steps; the header's RAM figure is the struct's size."""
    lib_dir = box[1].path.parent
    build(lib_dir, "all", f"CFLAGS={STRICT}")
    main = tmp_path / "main.c"
    main.write_text(r"""
#include <stdlib.h>
#include "lfjc_mpc.h"
void *__wrap_malloc(size_t n) { (void)n; abort(); }
void *__wrap_calloc(size_t n, size_t m) { (void)n; (void)m; abort(); }
void *__wrap_realloc(void *p, size_t n) { (void)p; (void)n; abort(); }
static lfjc_mpc_t c;
int main(void) {
    double y[2] = {0.0, 0.0}, u;
    int k;
    if (lfjc_mpc_init(&c) != 0) return 1;
    for (k = 0; k < 20; k++) if (lfjc_mpc_step(&c, y, 0.1, &u) != 0) return 2;
    return c.stats.max_iterations > 0 ? 0 : 3;
}
""")
    exe = tmp_path / "main"
    subprocess.run([compiler(), *STRICT.split(), f"-I{lib_dir}", f"-I{lib_dir / 'daqp' / 'include'}", str(main),
                    str(lib_dir / "liblfjc_mpc.a"), "-lm", "-Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc",
                    "-o", str(exe)], check=True)
    assert subprocess.run([str(exe)]).returncode == 0
    kb = float(re.search(r"about (\d+) kB", (lib_dir / "lfjc_mpc.h").read_text()).group(1))
    assert abs(kb - box[1].size / 1024) <= 0.1 * kb + 1


@needs_cc
def test_bad_input_refused(box):
    """A non-finite input returns BAD_INPUT with 0 V and leaves the controller as it was."""
    _, lib = box
    ys = [[0.0, 0.0], [0.001, 0.0002], [0.004, 0.001]]
    lib.reset()
    clean = [lib.step(y, 0.1) for y in ys]
    lib.reset()
    with_bad = [lib.step(ys[0], 0.1)]
    before = lib.stats()
    assert lib.step([math.nan, 0.0], 0.1) == 0.0 and lib.status == -1
    assert lib.step(ys[1], math.inf) == 0.0 and lib.status == -1
    assert lib.step_state([0.0, 0.0, math.inf, 0.0], 0.1) == 0.0 and lib.status == -1
    with_bad += [lib.step(y, 0.1) for y in ys[1:]]
    assert with_bad == clean
    assert lib.stats()["bad_input"] == before["bad_input"] + 3


def test_refuses_what_it_cannot_reproduce(tmp_path):
    with pytest.raises(ExportError, match="DAQP"):
        export_c(MPC(RIG, Ts=Ts, N=10, solver="osqp"), tmp_path)
    with pytest.raises(ExportError, match="name"):
        export_c(controller(), tmp_path, name="Bad-Name")
    with pytest.raises(ExportError, match="rows must be one of const, init"):
        export_c(controller(), tmp_path, rows="flash")
    with pytest.raises(ExportError, match="Ts"):
        export_c(controller(), tmp_path, estimator=KalmanFilter(RIG, 0.02))
    with pytest.raises(ExportError, match="KalmanFilter"):
        export_c(controller(), tmp_path, estimator=object())


@needs_cc
def test_runs_as_the_loop_controller(box):
    """The C controller alone, with its own estimator, drives the simulated rig to the target."""
    py, lib = box
    c = CController(lib, py)
    res = simulate_closed_loop(c, RIG, np.zeros(4), 0.1, 3.0, estimator=c.estimator)
    assert abs(res.x[-1, 1] - 0.1) < 2e-3 and np.all(np.abs(res.u) <= py.u_max)
    with pytest.raises(StepInputError, match="constant target"):
        c.step(np.zeros(4), [0.1, 0.2])


#: Just enough of Simulink's simstruc.h for the wrapper to compile and run outside MATLAB:
#: a stand-in that records what the wrapper sets and hands it its ports and DWork.

SFUNCTION_DRIVER = r"""
#include <stdlib.h>
#include "sfun_lfjc_mpc.c"
static lfjc_mpc_t direct;
int main(void) {
    SimStruct s = {0};
    real_T y[2], r = 0.1, u = 0.0, status = 0.0;
    double u_direct;
    int k;
    mdlInitializeSizes(&s);
    mdlInitializeSampleTimes(&s);
    if (s.nin != 2 || s.in_w[0] != 2 || s.in_w[1] != 1 || s.nout != 2 || s.ts != LFJC_MPC_TS || s.dwork_type != SS_DOUBLE)
        return 1;
    s.dwork = calloc((size_t)s.dwork_w, sizeof(real_T));
    if (s.dwork == NULL || (size_t)s.dwork_w * sizeof(real_T) < sizeof(lfjc_mpc_t)) return 2;
    s.in[0] = y; s.in[1] = &r; s.out[0] = &u; s.out[1] = &status;
    mdlStart(&s);
    mdlInitializeConditions(&s);
    if (s.error != NULL || lfjc_mpc_init(&direct) != 0) return 3;
    for (k = 0; k < 200; k++) {
        y[0] = 0.1 * (1.0 - 1.0 / (1.0 + 0.05 * k)); y[1] = 0.9 * y[0];
        r = k < 100 ? 0.1 : -0.1;
        mdlOutputs(&s, 0);
        if (lfjc_mpc_step(&direct, y, r, &u_direct) != (int)status || u != u_direct) return 4;
    }
    mdlTerminate(&s);
    free(s.dwork);
    return direct.stats.max_iterations > 0 ? 0 : 5;
}
"""


@needs_cc
def test_sfunction_wrapper_steps_the_controller(box, tmp_path):
    """The S-function, compiled against a stand-in of simstruc.h (not Simulink's), sets its
    ports and sample time, sets the controller up in its DWork and gives the library's moves."""
    lib_dir = box[1].path.parent
    (tmp_path / "simstruc.h").write_text(SIMSTRUC)
    (tmp_path / "cg_sfun.h").write_text("/* code generation's trailer: nothing outside Simulink */\n")
    (tmp_path / "driver.c").write_text(SFUNCTION_DRIVER)
    exe = tmp_path / "driver"
    build(lib_dir, "all", f"CFLAGS={STRICT}")
    subprocess.run([compiler(), *STRICT.split(), "-Wno-unused-function", f"-I{tmp_path}", f"-I{lib_dir}",
                    f"-I{lib_dir / 'daqp' / 'include'}", str(tmp_path / "driver.c"), str(lib_dir / "liblfjc_mpc.a"),
                    "-lm", "-o", str(exe)], check=True)
    assert subprocess.run([str(exe)]).returncode == 0


def test_unavailable_sources_name_the_fetch_command(tmp_path, monkeypatch):
    """Offline without the cached sdist: an ExportError that says how to fetch it (not a skip)."""
    monkeypatch.setenv("LFJC_OPT_CACHE", str(tmp_path / "cache"))
    for index in ("PIP_INDEX_URL", "PIP_EXTRA_INDEX_URL"):  # nothing listens there: the index and pip fail
        monkeypatch.setenv(index, "http://127.0.0.1:9/simple")
    monkeypatch.setenv("PIP_FIND_LINKS", str(tmp_path))
    fetch = r"could not be downloaded .*: run `python -m mpc\.export` where PyPI is reachable, or put "
    with pytest.raises(ExportError, match=fetch + r"daqp-\d+\.\d+\.\d+\.tar\.gz \(SHA-256 [0-9a-f]{64}\) into "):
        export_c(controller(), tmp_path / "out")
    assert not list((tmp_path / "cache").iterdir())  # no partial download left


def test_altered_sources_are_refused(tmp_path, monkeypatch):
    monkeypatch.setenv("LFJC_OPT_CACHE", str(tmp_path))
    (tmp_path / f"daqp-{installed_version()}.tar.gz").write_bytes(b"not the sdist")
    with pytest.raises(ExportError, match="SHA-256"):
        export_c(controller(), tmp_path / "out")


def test_export_command(tmp_path, capsys, daqp_sdist):
    """``lfjc-opt export`` with the mpc command's options: the controller it describes, exported."""
    out = tmp_path / "c"
    assert main(["export", "--vmax", "5", "--du-max", "1", "--q", "10,200,0.5,0.5", "--r", "0.05",
                 "--estimator", "none", "--iter-limit", "40", "--name", "rig_mpc", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "exported: N = 50, Ts = 0.01 s, 50 inputs, 100 rows; |u| <= 5 V, |du| <= 1 V/sample; no estimator" in printed
    assert "DAQP iter_limit 40" in printed
    assert "#define RIG_MPC_HAS_ESTIMATOR 0" in (out / "rig_mpc.h").read_text()
    assert "c->settings.iter_limit = 40;" in (out / "rig_mpc.c").read_text()
    assert main(["export", "--estimator", "kf+d", "--out", str(out / "rig_mpc.c")]) == 2
    assert "is not a folder" in capsys.readouterr().err


def _tree(folder) -> dict[str, bytes]:
    """Every file below `folder` (relative path -> content)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_folder_that_is_not_an_export_of_ours_is_refused_untouched(tmp_path, capsys):
    """``export --out .`` in a project folder: its Makefile and README are the project's."""
    project = tmp_path / "project"
    project.mkdir()
    (project / "Makefile").write_text("all:\n\techo mine\n")
    (project / "README.md").write_text("my project\n")
    (project / "daqp").mkdir()
    (project / "daqp" / "notes.txt").write_text("my notes\n")
    before = _tree(project)
    with pytest.raises(ExportError, match=r"not empty and holds no export of ours \(no .lfjc-export.json\)"):
        export_c(controller(), project)
    assert main(["export", "--N", "10", "--out", str(project)]) == 2
    assert "holds no export of ours" in capsys.readouterr().err
    assert _tree(project) == before and sorted(p.name for p in tmp_path.iterdir()) == ["project"]


def test_a_previous_export_is_replaced_and_said_so_but_not_one_with_files_of_others(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["export", "--N", "10", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().err
    (out / "build").mkdir()
    (out / "build" / "lfjc_mpc.o").write_bytes(b"built by its Makefile")
    assert main(["export", "--N", "12", "--out", str(out)]) == 0
    assert f"replaced the previous export in {out}" in capsys.readouterr().err
    assert "#define LFJC_MPC_N 12" in (out / "lfjc_mpc.h").read_text() and not (out / "build").exists()
    (out / "daqp" / "mine.c").write_text("/* mine */\n")
    before = _tree(out)
    assert main(["export", "--N", "14", "--out", str(out)]) == 2
    assert "also holds files it did not write (daqp/mine.c)" in capsys.readouterr().err
    assert _tree(out) == before


def test_a_failed_export_leaves_the_previous_one_whole_and_nothing_beside_it(tmp_path, monkeypatch):
    from mpc.export import render

    out = tmp_path / "c"
    export_c(controller(), out)
    before = _tree(out)
    real, calls = render.atomic_write_text, []

    def failing(path, text):
        calls.append(path)
        if len(calls) == 3:
            raise OSError("disk full")
        real(path, text)

    monkeypatch.setattr(render, "atomic_write_text", failing)   # the third rendered file
    with pytest.raises(OSError, match="disk full"):
        export_c(MPC(RIG, Ts=Ts, N=12, deadline=math.inf), out)
    assert _tree(out) == before and sorted(p.name for p in tmp_path.iterdir()) == ["c"]
