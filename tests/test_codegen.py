"""CasADi functions compiled to C: the same numbers as CasADi's virtual machine, cached by
source, built outside the working folder, and the interpreted fallback with its warning."""

import casadi as ca
import numpy as np
import pytest
from test_estimation_common import HANDOUT, driven

from estimation.fitting.least_squares import fit
from lfjc_opt.errors import CompilationWarning
from lfjc_opt.model import codegen

needs_cc = pytest.mark.skipif(codegen.c_compiler() is None, reason="no C compiler on this machine")


def _function(name: str = "f", power: int = 3) -> ca.Function:
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 2, 2)
    return ca.Function(name, [x, y], [ca.sin(x) ** power + ca.sum1(ca.vec(y)), y @ y.T])


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("LFJC_OPT_CACHE", str(folder))
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    return folder


@needs_cc
def test_compiled_function_gives_the_virtual_machines_numbers_and_is_built_once(cache):
    f = _function()
    fast = codegen.compiled(f)
    assert fast is not f
    rng = np.random.default_rng(0)
    for _ in range(5):
        args = [rng.normal(size=3), rng.normal(size=(2, 2))]
        assert all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(f(*args), fast(*args)))
    (library,) = cache.glob("*.so")
    built = library.stat().st_mtime_ns
    codegen.compiled(_function())  # the same source: loaded from the cache
    assert [p.name for p in cache.iterdir()] == [library.name] and library.stat().st_mtime_ns == built
    assert not any((cache.parent / "work").iterdir())  # nothing written into the working folder


@needs_cc
def test_functions_of_the_same_name_keep_their_own_code(cache):
    cubes, squares = codegen.compiled(_function("g", 3)), codegen.compiled(_function("g", 2))
    x, y = np.array([0.3, -0.2, 1.1]), np.zeros((2, 2))
    assert np.allclose(np.asarray(cubes(x, y)[0]).ravel(), np.sin(x) ** 3)
    assert np.allclose(np.asarray(squares(x, y)[0]).ravel(), np.sin(x) ** 2)
    assert len(list(cache.glob("g_*.so"))) == 2


@pytest.mark.parametrize("cc", ["no-such-compiler", "false"])
def test_without_a_working_compiler_the_function_runs_interpreted_with_a_warning(cache, monkeypatch, cc):
    monkeypatch.setenv("CC", cc)
    f = _function("h")
    with pytest.warns(CompilationWarning, match="virtual machine"):
        assert codegen.compiled(f) is f
    assert not cache.exists() or not list(cache.glob("*.so"))


def test_compile_false_keeps_the_function():
    f = _function()
    assert codegen.compiled(f, compile=False) is f


def test_evaluator_writes_into_its_buffers_and_refuses_sparse_functions():
    f = _function()
    ev = codegen.Evaluator(f)
    ev.inputs[0][:, 0] = [0.1, 0.2, 0.3]
    ev.inputs[1][...] = [[1.0, 2.0], [3.0, 4.0]]
    ev()
    expected = f([0.1, 0.2, 0.3], np.array([[1.0, 2.0], [3.0, 4.0]]))
    assert np.allclose(ev.outputs[0], np.asarray(expected[0])) and np.allclose(ev.outputs[1], np.asarray(expected[1]))
    x = ca.SX.sym("x", 2)
    with pytest.raises(TypeError, match="dense"):
        codegen.Evaluator(ca.Function("sparse", [x], [ca.diag(x)]))


@needs_cc
def test_a_fit_with_the_compiled_step_has_the_interpreted_fits_numbers(cache):
    kw = dict(objective="prediction", horizon=0.1, spacing=0.1)
    a = fit(driven(3, duration=1.0), HANDOUT, ("Ks", "Beq2"), jit=False, **kw)
    b = fit(driven(3, duration=1.0), HANDOUT, ("Ks", "Beq2"), jit=True, **kw)
    assert a.estimates == b.estimates and a.cost == b.cost and a.iterations == b.iterations
    assert {p.name.split("_")[0] for p in cache.glob("*.so")} == {"sample"}  # the per-sample steps
