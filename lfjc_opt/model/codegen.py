"""CasADi functions compiled to C once and cached, and called through preallocated buffers.

A fit evaluates one small CasADi Function per sample (the model's step with its
sensitivities) hundreds of thousands of times per iteration; the controllers and estimators
evaluate one per control step. Generated as C and compiled with the system's C compiler such
a function runs 5–10 times faster than in CasADi's virtual machine. The shared library is
cached in ``casadi/`` of the project's cache folder (:func:`cache_folder`,
:func:`lfjc_opt.cache.cache_root`) under the hash of its source, the compiler's path and
identity (its ``--version`` output), the machine's architecture, the flags and the CasADi
version, followed by the hash of the library's own bytes; built in a temporary folder beside
it and renamed into place (atomic: processes compiling the same function at once both
succeed), so a second build of the same model loads it in milliseconds. Nothing is written
into the working folder. A cached library whose bytes do not match its name (truncated,
emptied, corrupt: the loader is never handed it) or that does not load is rebuilt the same
way, with a warning. Without a compiler,
or when compiling or loading fails, the function runs interpreted (the same results, slower)
and a :class:`lfjc_opt.errors.CompilationWarning` says so.
"""

from __future__ import annotations

import functools
import glob
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lfjc_opt.cache import cache_root
from lfjc_opt.errors import CompilationWarning
from lfjc_opt.lazy import lazy_import

ca = lazy_import("casadi")

#: Flags of the compiled code: -O1 compiles fastest; no -march=native or -ffast-math, and no
#: contraction into fused multiply-adds (-ffp-contract=off), whose results would change with
#: the processor: the compiled code rounds as CasADi's virtual machine does.
COMPILER_FLAGS: tuple[str, ...] = ("-O1", "-ffp-contract=off")
#: Flags of the per-sample functions of the controllers and estimators (loops of small steps
#: that compile in seconds at any level): -O3 runs the NMPC's condensing 0.88x, its prediction
#: 0.35x, the MHE's window pass 0.85x and its smoother 0.7x the time of -O1 (N = M = 50, side by
#: side; -O2 0.95-1.0x), with the same results bit for bit (the same IEEE operations in the same
#: order), for about 1.5x the compile time of -O1 (once: the libraries are cached).
LOOP_FLAGS: tuple[str, ...] = ("-O3", "-ffp-contract=off")

_SLOWER = "runs in CasADi's virtual machine, several times slower"


def cache_folder() -> Path:
    """Where compiled functions are kept: ``casadi/`` in :func:`lfjc_opt.cache.cache_root`."""
    return cache_root() / "casadi"


def c_compiler() -> str | None:
    """The C compiler to use: ``$CC`` when set (None when it is not found), else the first of
    gcc, cc, clang on the PATH; None when there is none."""
    named = os.environ.get("CC")
    if named:
        return shutil.which(named)
    for name in ("gcc", "cc", "clang"):
        found = shutil.which(name)
        if found:
            return found
    return None


def _missing_compiler() -> str:
    """Why :func:`c_compiler` found none: a ``CC`` that names no program, or none on the PATH."""
    named = os.environ.get("CC")
    if named:
        return f"CC={named}: no such compiler (no C compiler for the CasADi functions)"
    return "no C compiler found (gcc, cc or clang on the PATH; or set CC)"


@functools.lru_cache(maxsize=None)
def _identity(cc: str, stamp: tuple[int, int]) -> str:
    """What ``cc --version`` prints (name, version, target) for the compiler whose file has
    `stamp` (size, mtime): an upgraded compiler gets another key."""
    try:
        done = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError) as exc:
        return f"{cc} --version failed: {exc}"
    return f"{done.returncode}\n{done.stdout}\n{done.stderr}"


def _key(source: str, cc: str, flags: Sequence[str]) -> str:
    """The cache key of `source` compiled by `cc` with `flags` on this machine."""
    try:
        st = os.stat(cc)
        identity = _identity(cc, (st.st_size, st.st_mtime_ns))
    except OSError as exc:
        identity = f"unreadable: {exc}"
    parts = [source, cc, identity, platform.machine(), *flags, ca.__version__]
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:20]


def compiled(fun: ca.Function, compile: bool | None = None, flags: Sequence[str] = COMPILER_FLAGS) -> ca.Function:
    """`fun` as C compiled with `flags` and loaded back (cached, see the module docstring).

    `compile` False returns `fun` itself (CasADi's virtual machine); None or True compile
    when a C compiler is found (:func:`c_compiler`), and warn (:class:`CompilationWarning`)
    and return `fun` when there is none, or compiling or loading fails. A cached library that
    is damaged or does not load is rebuilt, with a warning. The compiled Function has the
    inputs and outputs of `fun` and evaluates it (no derivatives).
    """
    if compile is False:
        return fun
    name = fun.name()
    cc = c_compiler()
    if cc is None:
        # one message for every function (callers show it once)
        warnings.warn(f"{_missing_compiler()}: they run in CasADi's virtual machine, several times slower",
                      CompilationWarning, stacklevel=2)
        return fun
    generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    generator.add(fun)
    source = generator.dump()
    stem = f"{name}_{_key(source, cc, flags)}"
    folder = cache_folder()
    for library in sorted(folder.glob(f"{glob.escape(stem)}_*.so")) if folder.is_dir() else ():
        loaded = _load(name, library)
        if isinstance(loaded, ca.Function):
            return loaded
        warnings.warn(f"the cached {library} {loaded}: rebuilding it", CompilationWarning, stacklevel=2)
    try:
        library = _build(source, cc, flags, folder, stem)
    except (OSError, subprocess.CalledProcessError) as exc:
        detail = getattr(exc, "stderr", None) or exc
        warnings.warn(f"compiling {name} with {cc} failed ({str(detail).strip()[:300]}): it {_SLOWER}",
                      CompilationWarning, stacklevel=2)
        return fun
    loaded = _load(name, library)
    if isinstance(loaded, ca.Function):
        return loaded
    warnings.warn(f"{name} compiled with {cc} into {library} {loaded}: it {_SLOWER}", CompilationWarning,
                  stacklevel=2)
    return fun


def _digest(data: bytes) -> str:
    """The part of a library's file name that its contents must match (their SHA-256)."""
    return hashlib.sha256(data).hexdigest()[:16]


def _load(name: str, library: Path) -> ca.Function | str:
    """The Function `name` of `library`, or what is wrong with the file: contents that do not
    match the digest in its name (truncated, emptied, altered; never handed to the loader, which
    may crash on them), or the loader's complaint."""
    try:
        data = library.read_bytes()
    except OSError as exc:
        return f"cannot be read ({exc})"
    if not library.stem.endswith(f"_{_digest(data)}"):
        return f"is damaged ({len(data)} bytes whose SHA-256 does not match its name)"
    try:
        return ca.external(name, str(library))
    except RuntimeError as exc:
        # CasADi lists every folder it tried; the library's own line says what is wrong with it
        lines = [line.strip() for line in str(exc).splitlines() if line.strip()] or [type(exc).__name__]
        own = [line for line in lines if line.startswith(f"Error code: {library}:")]
        return f"does not load ({(own[0].removeprefix('Error code: ') if own else lines[-1])[:300]})"


def _build(source: str, cc: str, flags: Sequence[str], folder: Path, stem: str) -> Path:
    """Compile `source` into ``folder/<stem>_<digest of the library>.so`` and return its path,
    atomically: in a temporary folder inside `folder`, then renamed over whatever is there
    (a compiler gives the same bytes for the same source: processes that build at once write
    the same file).

    Raises
    ------
    OSError
        The folder cannot be written, or the compiler exited 0 without writing the library.
    subprocess.CalledProcessError
        The compiler failed (its stderr attached).
    """
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder, prefix=".build-") as tmp:
        (Path(tmp) / "source.c").write_text(source)
        out = Path(tmp) / "library.so"
        subprocess.run([cc, "-fPIC", "-shared", *flags, "source.c", "-o", out.name, "-lm"], cwd=tmp,
                       check=True, capture_output=True, text=True)
        if not out.is_file() or out.stat().st_size == 0:
            raise OSError(f"{cc} exited 0 but wrote no library")
        library = folder / f"{stem}_{_digest(out.read_bytes())}.so"
        os.replace(out, library)
    return library


class Evaluator:
    """A CasADi Function called through preallocated numpy buffers: no conversion per call.

    Attributes
    ----------
    fun : the Function.
    inputs, outputs : one array per argument and result, of its shape, in Fortran order (as
        CasADi stores matrices). Write into ``inputs[i][...]``, call, read ``outputs[j]``
        (overwritten by the next call: copy what must outlive it).

    `shared` maps argument positions to arrays to use as those arguments' buffers (e.g. another
    Evaluator's outputs: this one then reads them where they are, no copy); each must have the
    argument's shape, float64, Fortran order.

    Raises
    ------
    TypeError
        A Function with a sparse argument or result (the buffers hold dense arrays), or a shared
        array of another shape, type or order.
    """

    def __init__(self, fun: ca.Function, shared: dict[int, np.ndarray] | None = None) -> None:
        sparse = [fun.name_in(i) for i in range(fun.n_in()) if not fun.sparsity_in(i).is_dense()]
        sparse += [fun.name_out(i) for i in range(fun.n_out()) if not fun.sparsity_out(i).is_dense()]
        if sparse:
            raise TypeError(f"{fun.name()}: the buffers need dense arguments and results; sparse: {sparse}")
        self.fun = fun
        shared = shared or {}
        for i, array in shared.items():
            if array.shape != fun.size_in(i) or array.dtype != np.float64 or not array.flags.f_contiguous:
                raise TypeError(f"{fun.name()}: argument {fun.name_in(i)} needs a float64 Fortran-order array of shape "
                                f"{fun.size_in(i)}, got {array.dtype} {array.shape}")
        self.inputs = [shared[i] if i in shared else np.zeros(fun.size_in(i), order="F") for i in range(fun.n_in())]
        self.outputs = [np.zeros(fun.size_out(i), order="F") for i in range(fun.n_out())]
        # the buffer holds raw pointers into these arrays: they live as long as it does
        self._buffer, self._call = fun.buffer()
        for i, array in enumerate(self.inputs):
            self._buffer.set_arg(i, memoryview(array.reshape(-1, order="F")))
        for i, array in enumerate(self.outputs):
            self._buffer.set_res(i, memoryview(array.reshape(-1, order="F")))

    def __call__(self) -> None:
        """Evaluate with the current inputs into the outputs."""
        self._call()
