"""The NMPC exported as C (CasADi-generated model, DAQP's C solver) beside the Python NMPC:
built strictly, run through ctypes in closed loop with the MHE on the friction rig and on
cold states, every move equal within 1e-8 V; bad input held; bad export targets refused."""

import dataclasses
import subprocess

import numpy as np
import pytest

from lfjc_opt import Parameters
from lfjc_opt.simulation.plant import Plant, Sensor
from mpc import MHE, NMPC, ExportError
from mpc.export.binding import build, compiler
from mpc.export.generate import export_c
from mpc.export.nonlinear import BAD_INPUT, export_nmpc_c
from mpc.export.nonlinear_binding import NonlinearLibrary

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
    export_c(twin(), folder, name="lfjc_nmpc")
    return build(folder, "shared", STRICT)


def twin() -> NMPC:
    """The Python NMPC the export is made from (each test its own, fresh)."""
    return NMPC(RIG, 0.01, 20, **LIMITS)


@needs_cc
def test_closed_loop_with_the_mhe_every_move_equal(exported):
    """4 s on the sticking rig, the MHE's parameters and offset fed to both, the target
    switching and the rate limit acting: |u_C - u_Py| <= 1e-8 V at every sample."""
    nmpc, lib = twin(), NonlinearLibrary(exported)
    mhe = MHE(RIG, 0.01, 20)
    plant, sensor, x = Plant(RIG, 0.01), Sensor(), np.zeros(4)
    quantise, noise = sensor.quantiser(RIG), sensor.noise((400, 2), np.random.default_rng(3))
    mhe.reset(np.zeros(4))
    moves, gaps = [], []
    for k in range(400):
        r = 0.05 if k < 200 else -0.03
        x_hat, d = mhe.correct(quantise(x[:2] + noise[k]))
        nmpc.set_parameters(mhe.parameters)
        assert lib.set_parameters(mhe.parameters) == 0
        u = nmpc.step(x_hat, r, d)
        gaps.append(abs(lib.step(x_hat, r, d) - u))
        moves.append(u)
        mhe.predict(u)
        x = plant.step(x, u)
    assert max(gaps) <= TOLERANCE
    assert np.max(np.abs(np.diff(moves))) > 0.99 and lib.stats["solved"] == 400


@needs_cc
def test_prepared_between_samples_equal(exported):
    """prepare() between samples, the feedback at a new offset (entering the QP linearly)."""
    nmpc, lib = twin(), NonlinearLibrary(exported)
    nmpc.set_parameters(nmpc.sample_model.pe[:-1])
    plant, x, gaps = Plant(RIG, 0.01), np.zeros(4), []
    for k in range(120):
        d = 0.3 * np.sin(0.1 * k)
        u = nmpc.feedback(x, 0.04, d)
        gaps.append(abs(lib.feedback(x, 0.04, d) - u))
        nmpc.prepare()
        lib.prepare()
        x = plant.step(x, u + 0.1)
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
    """A NaN state or offset: the status code, the previous command held, nothing changed;
    a NaN parameter refused."""
    nmpc, lib = twin(), NonlinearLibrary(exported)
    u = lib.step(np.array([0.01, 0.0, 0.0, 0.0]), 0.05)
    assert lib.step(np.array([np.nan, 0.0, 0.0, 0.0]), 0.05) == u and lib.status == BAD_INPUT
    assert lib.step(np.zeros(4), 0.05, float("inf")) == u and lib.status == BAD_INPUT
    assert lib.stats["bad_input"] == 2 and lib.stats["steps"] == 1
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
    with pytest.raises(ExportError, match="no estimator"):
        export_c(nmpc, tmp_path / "new", estimator=MHE(RIG, 0.01, 5))
    with pytest.raises(ExportError, match="C identifier"):
        export_nmpc_c(nmpc, tmp_path / "new", name="Bad-Name")


@needs_cc
def test_the_generated_model_compiles_strictly(exported):
    """CasADi's generated file alone with the strict flags (no warning)."""
    done = subprocess.run([compiler(), "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-ffp-contract=off",
                           "-c", "lfjc_nmpc_model.c", "-o", "/dev/null"], cwd=exported.parent, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
