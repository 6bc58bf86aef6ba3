"""CasADi functions compiled to C once and cached, and called through preallocated buffers.

A fit evaluates one small CasADi Function per sample (the model's step with its
sensitivities) hundreds of thousands of times per iteration; the controllers and estimators
evaluate one per control step. Generated as C and compiled with the system's C compiler such
a function runs 5–10 times faster than in CasADi's virtual machine. The shared library is
cached in the user's cache folder (:func:`cache_folder`) under the hash of its source, the
compiler, its flags and the CasADi version, built in a temporary folder beside it and renamed
into place (atomic: processes compiling the same function at once do not clash), so a second
build of the same model loads it in milliseconds. Nothing is written into the working folder.
Without a compiler, or when compiling fails, the function runs interpreted (the same results,
slower) and a :class:`lfjc_opt.errors.CompilationWarning` says so.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import numpy as np

from lfjc_opt.errors import CompilationWarning

__all__ = ["cache_folder", "c_compiler", "compiled", "Evaluator", "COMPILER_FLAGS"]

#: Flags of the compiled code: -O1 runs these functions as fast as -O2 and -O3 and compiles
#: faster; no -march=native or -ffast-math, and no contraction into fused multiply-adds
#: (-ffp-contract=off), whose results would change with the processor: the compiled code
#: rounds as CasADi's virtual machine does.
COMPILER_FLAGS: tuple[str, ...] = ("-O1", "-ffp-contract=off")


def cache_folder() -> Path:
    """Where compiled functions are kept: ``$LFJC_OPT_CACHE``, else the user's cache folder
    (``$XDG_CACHE_HOME`` or ``~/.cache``; ``%LOCALAPPDATA%`` on Windows) under ``lfjc-opt/casadi``."""
    own = os.environ.get("LFJC_OPT_CACHE")
    if own:
        return Path(own)
    if sys.platform == "win32" and os.environ.get("LOCALAPPDATA"):
        base = Path(os.environ["LOCALAPPDATA"])
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "lfjc-opt" / "casadi"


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


def compiled(fun: ca.Function, compile: bool | None = None, flags: Sequence[str] = COMPILER_FLAGS) -> ca.Function:
    """`fun` as C compiled with `flags` and loaded back (cached, see the module docstring).

    `compile` False returns `fun` itself (CasADi's virtual machine); None or True compile
    when a C compiler is found (:func:`c_compiler`), and warn (:class:`CompilationWarning`)
    and return `fun` when there is none or compiling fails. The compiled Function has the
    inputs and outputs of `fun` and evaluates it (no derivatives).
    """
    if compile is False:
        return fun
    cc = c_compiler()
    if cc is None:
        warnings.warn("no C compiler found (set CC): the CasADi functions run in its virtual machine, "
                      "several times slower", CompilationWarning, stacklevel=2)
        return fun
    generator = ca.CodeGenerator(f"{fun.name()}.c", {"with_header": False})
    generator.add(fun)
    source = generator.dump()
    key = hashlib.sha256("\n".join([source, cc, *flags, ca.__version__]).encode()).hexdigest()[:20]
    library = cache_folder() / f"{fun.name()}_{key}.so"
    if not library.exists():
        try:
            _build(source, cc, flags, library)
        except (OSError, subprocess.CalledProcessError) as exc:
            detail = getattr(exc, "stderr", None) or exc
            warnings.warn(f"compiling {fun.name()} failed ({str(detail).strip()[:300]}): it runs in CasADi's "
                          "virtual machine, several times slower", CompilationWarning, stacklevel=2)
            return fun
    return ca.external(fun.name(), str(library))


def _build(source: str, cc: str, flags: Sequence[str], library: Path) -> None:
    """Compile `source` into `library`, atomically: in a temporary folder beside it, then renamed."""
    library.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=library.parent, prefix=".build-") as folder:
        c_file = Path(folder) / "source.c"
        c_file.write_text(source)
        out = Path(folder) / library.name
        subprocess.run([cc, "-fPIC", "-shared", *flags, str(c_file), "-o", str(out), "-lm"],
                       check=True, capture_output=True, text=True)
        os.replace(out, library)


class Evaluator:
    """A CasADi Function called through preallocated numpy buffers: no conversion per call.

    Attributes
    ----------
    fun : the Function.
    inputs, outputs : one array per argument and result, of its shape, in Fortran order (as
        CasADi stores matrices). Write into ``inputs[i][...]``, call, read ``outputs[j]``
        (overwritten by the next call: copy what must outlive it).

    Raises
    ------
    TypeError
        A Function with a sparse argument or result (the buffers hold dense arrays).
    """

    def __init__(self, fun: ca.Function) -> None:
        sparse = [fun.name_in(i) for i in range(fun.n_in()) if not fun.sparsity_in(i).is_dense()]
        sparse += [fun.name_out(i) for i in range(fun.n_out()) if not fun.sparsity_out(i).is_dense()]
        if sparse:
            raise TypeError(f"{fun.name()}: the buffers need dense arguments and results; sparse: {sparse}")
        self.fun = fun
        self.inputs = [np.zeros(fun.size_in(i), order="F") for i in range(fun.n_in())]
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
