"""CasADi functions compiled to C: the same numbers as CasADi's virtual machine, cached by
source, compiler, architecture and flags, built outside the working folder, a broken cache
rebuilt, concurrent builds, and the interpreted fallback with its warning."""

import os
import platform
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from test_estimation_common import HANDOUT, driven

from estimation.fitting.least_squares import fit
from lfjc_opt.cache import cache_root
from lfjc_opt.errors import CompilationWarning
from lfjc_opt.model import codegen

needs_cc = pytest.mark.skipif(codegen.c_compiler() is None, reason="no C compiler on this machine")
ROOT = Path(__file__).resolve().parents[1]


def _function(name: str = "f", power: int = 3) -> ca.Function:
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 2, 2)
    return ca.Function(name, [x, y], [ca.sin(x) ** power + ca.sum1(ca.vec(y)), y @ y.T])


ARGS = [np.array([0.3, -0.2, 1.1]), np.array([[1.0, 2.0], [3.0, 4.0]])]


def _same(f: ca.Function, g: ca.Function) -> bool:
    """`f` and `g` give the same bits on ARGS."""
    return all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(f(*ARGS), g(*ARGS)))


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """The folder of the compiled libraries (``casadi/`` of a fresh cache); the working folder
    is tmp_path/work."""
    monkeypatch.setenv("LFJC_OPT_CACHE", str(tmp_path / "cache"))
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    return tmp_path / "cache" / "casadi"


def _script(path: Path, body: str) -> str:
    """An executable shell script at `path`; returns its path."""
    path.write_text("#!/bin/sh\n" + textwrap.dedent(body))
    path.chmod(0o755)
    return str(path)


def test_the_suite_caches_in_a_folder_of_its_own():
    """conftest points the cache at a temporary folder: no test writes into the user's."""
    assert Path(os.environ["LFJC_OPT_CACHE"]) == cache_root()
    assert cache_root().name.startswith("lfjc-opt-tests-")
    assert Path.home() not in cache_root().parents


@needs_cc
def test_compiled_function_gives_the_virtual_machines_numbers_and_is_built_once(cache, tmp_path):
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
    assert not any((tmp_path / "work").iterdir())  # nothing written into the working folder


@needs_cc
def test_functions_of_the_same_name_keep_their_own_code(cache):
    cubes, squares = codegen.compiled(_function("g", 3)), codegen.compiled(_function("g", 2))
    x, y = np.array([0.3, -0.2, 1.1]), np.zeros((2, 2))
    assert np.allclose(np.asarray(cubes(x, y)[0]).ravel(), np.sin(x) ** 3)
    assert np.allclose(np.asarray(squares(x, y)[0]).ravel(), np.sin(x) ** 2)
    assert len(list(cache.glob("g_*.so"))) == 2


@needs_cc
def test_the_key_holds_the_compilers_identity_the_architecture_and_the_flags(cache, tmp_path, monkeypatch):
    """The same source gets another library from a compiler that says it is another (a wrapper
    of the same one with its own --version), on another architecture, and with other flags."""
    codegen.compiled(_function("k"))
    real = codegen.c_compiler()
    wrapper = _script(tmp_path / "cc-wrapper", f"""\
        [ "$1" = --version ] && {{ echo "other-cc 99.1"; exit 0; }}
        exec {real} "$@"
        """)
    monkeypatch.setenv("CC", wrapper)
    assert _same(codegen.compiled(_function("k")), _function("k"))
    monkeypatch.delenv("CC")
    monkeypatch.setattr(platform, "machine", lambda: "riscv64")
    codegen.compiled(_function("k"))
    monkeypatch.undo()
    monkeypatch.setenv("LFJC_OPT_CACHE", str(cache.parent))
    codegen.compiled(_function("k"), flags=("-O2", "-ffp-contract=off"))
    assert len(list(cache.glob("k_*.so"))) == 4


@needs_cc
@pytest.mark.parametrize("damage", ["emptied", "truncated", "corrupt"])
def test_a_damaged_cached_library_is_rebuilt_with_a_warning(cache, tmp_path, monkeypatch, damage):
    """The library lies damaged under its name (laid there before this process loads it): the
    next build warns, rebuilds it in place and gives the compiled function's numbers."""
    monkeypatch.setenv("LFJC_OPT_CACHE", str(tmp_path / "first"))
    codegen.compiled(_function("d"))
    (good,) = (tmp_path / "first" / "casadi").glob("d_*.so")
    data = good.read_bytes()
    cache.mkdir(parents=True)
    damaged = cache / good.name
    damaged.write_bytes({"emptied": b"", "truncated": data[: len(data) // 2],
                         "corrupt": data[:1000] + bytes(200) + data[1200:]}[damage])
    monkeypatch.setenv("LFJC_OPT_CACHE", str(cache.parent))
    f = _function("d")
    with pytest.warns(CompilationWarning, match=rf"the cached .*{good.name} is damaged .*: rebuilding it"):
        fast = codegen.compiled(f)
    assert fast is not f and _same(fast, f)
    assert damaged.read_bytes() == data and [p.name for p in cache.iterdir()] == [good.name]


def test_a_compiler_that_writes_nothing_leaves_the_function_interpreted(cache, tmp_path, monkeypatch):
    """A compiler that exits 0 without writing the library: interpreted, with the warning."""
    monkeypatch.setenv("CC", _script(tmp_path / "silent-cc", "exit 0\n"))
    f = _function("s")
    with pytest.warns(CompilationWarning, match="exited 0 but wrote no library.*virtual machine"):
        assert codegen.compiled(f) is f
    assert not list(cache.glob("*.so"))


def test_when_the_rebuild_fails_too_the_function_runs_interpreted(cache, tmp_path, monkeypatch):
    """A compiler that writes garbage: the library it wrote does not load (interpreted, warned);
    the next build finds it cached, rebuilds it, and falls back again with both warnings."""
    cc = _script(tmp_path / "garbage-cc", """\
        while [ $# -gt 0 ]; do [ "$1" = -o ] && printf 'not a library' > "$2"; shift; done
        exit 0
        """)
    monkeypatch.setenv("CC", cc)
    f = _function("b")
    with pytest.warns(CompilationWarning, match=r"b compiled with .* does not load \(.*\): it runs in CasADi's virt"):
        assert codegen.compiled(f) is f
    (library,) = cache.glob("b_*.so")
    with pytest.warns(CompilationWarning) as said:
        assert codegen.compiled(f) is f
    assert [str(w.message).split(" (")[0] for w in said] == [f"the cached {library} does not load",
                                                             f"b compiled with {cc} into {library} does not load"]


RACER = """\
import sys, time
from pathlib import Path
import casadi as ca
import numpy as np
from lfjc_opt.model import codegen
x = ca.SX.sym("x", 3)
f = ca.Function("race", [x], [ca.sin(x) ** 3])
Path(sys.argv[1]).touch()
while not Path(sys.argv[2]).exists():
    time.sleep(0.005)
fast = codegen.compiled(f)
assert fast is not f, "not compiled"
print(float(np.asarray(fast([0.3, -0.2, 1.1])).sum()))
"""


@needs_cc
def test_two_processes_building_the_same_function_at_once_both_succeed(cache, tmp_path, monkeypatch):
    """Two processes, released together, build one function into an empty cache with a compiler
    that takes 0.5 s (both build at once): both load it, one library remains, no build folder."""
    real = codegen.c_compiler()
    monkeypatch.setenv("CC", _script(tmp_path / "slow-cc", f"""\
        [ "$1" = --version ] || sleep 0.5
        exec {real} "$@"
        """))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    go = tmp_path / "go"
    racers = [subprocess.Popen([sys.executable, "-c", RACER, str(tmp_path / f"ready{i}"), str(go)], env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for i in range(2)]
    try:
        while not all((tmp_path / f"ready{i}").exists() for i in range(2)) and all(r.poll() is None for r in racers):
            pass
        go.touch()
        outs = [r.communicate(timeout=120) for r in racers]
    finally:
        for r in racers:
            r.kill()
    assert [r.returncode for r in racers] == [0, 0], [err[-2000:] for _, err in outs]
    assert outs[0][0] == outs[1][0] and float(outs[0][0]) == pytest.approx(np.sum(np.sin([0.3, -0.2, 1.1]) ** 3))
    assert [p.suffix for p in cache.iterdir()] == [".so"]


@pytest.mark.parametrize("cc", ["no-such-compiler", "/x/y"])
def test_a_cc_that_names_no_program_is_reported_as_such(cache, monkeypatch, cc):
    monkeypatch.setenv("CC", cc)
    f = _function("h")
    with pytest.warns(CompilationWarning, match=f"^CC={cc}: no such compiler.*virtual machine") as said:
        assert codegen.compiled(f) is f
    assert not any("no C compiler found" in str(w.message) for w in said)
    assert not cache.exists()


def test_without_any_compiler_on_the_path_it_says_so(cache, tmp_path, monkeypatch):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    f = _function("h")
    with pytest.warns(CompilationWarning, match="no C compiler found.*set CC.*virtual machine"):
        assert codegen.compiled(f) is f


def test_a_failing_compiler_leaves_the_function_interpreted_with_its_error(cache, tmp_path, monkeypatch):
    monkeypatch.setenv("CC", _script(tmp_path / "bad-cc", "echo 'error: no space left' >&2; exit 1\n"))
    f = _function("h")
    with pytest.warns(CompilationWarning, match="compiling h with .* failed .*no space left.*virtual machine"):
        assert codegen.compiled(f) is f
    assert not list(cache.glob("*.so")) and not list(cache.glob(".build-*"))


@pytest.mark.parametrize("cc", [None, "/x/y"])
def test_compile_false_neither_compiles_nor_looks_for_a_compiler(cache, monkeypatch, cc):
    """compile=False: `fun` itself, no file, no warning, with a working compiler (where the
    default compiles, below) and with a CC that names none (where the default warns)."""
    if cc:
        monkeypatch.setenv("CC", cc)
    elif codegen.c_compiler() is None:
        pytest.skip("no C compiler on this machine")
    f = _function("kept")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert codegen.compiled(f, compile=False) is f
    assert not cache.parent.exists()
    if cc:
        with pytest.warns(CompilationWarning, match="no such compiler"):
            assert codegen.compiled(f) is f
    else:
        assert codegen.compiled(f) is not f and list(cache.glob("kept_*.so"))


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
