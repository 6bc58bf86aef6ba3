"""The exported controller built and loaded through ctypes, and run as the controller of
:func:`mpc.simulate_closed_loop` (software in the loop).

:func:`build` runs the exported Makefile (:func:`object_sizes`: what its objects take);
:class:`ExportedLibrary` is one controller instance
of the built shared library; :class:`CController` has the interface simulate_closed_loop
drives (``step(x, r, d)``, ``reset()``, ``Ts``, ``u_max``, ``model``). With an exported
estimator the C step works on the measured positions: its `estimator` (a
:class:`MeasurementTap`) is what to pass as simulate_closed_loop's ``estimator``.
"""

from __future__ import annotations

import ctypes
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from mpc.errors import ExportError, StepInputError
from mpc.export.generate import STATS_FIELDS

_CTYPES = {"unsigned long": ctypes.c_ulong, "int": ctypes.c_int}


def compiler() -> str | None:
    """The system C compiler: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on the PATH; None."""
    for name in filter(None, (os.environ.get("CC"), "cc", "gcc", "clang")):
        path = shutil.which(name)
        if path:
            return path
    return None


def build(directory: str | Path, target: str = "shared", *make_args: str) -> Path:
    """``make <target> [make_args]`` in an exported `directory` with the system compiler;
    returns the shared library (target ``shared``) or `directory`.

    Raises
    ------
    ExportError
        No C compiler or make, or the build failed (its last lines in the message).
    """
    cc, make = compiler(), shutil.which("make")
    if cc is None or make is None:
        raise ExportError("building the exported controller needs a C compiler (cc) and make on the PATH")
    done = subprocess.run([make, "-s", f"-j{min(os.cpu_count() or 1, 4)}", target, f"CC={cc}", *make_args],
                          cwd=directory, capture_output=True, text=True)
    if done.returncode:
        raise ExportError(f"make {target} in {directory} failed: {(done.stderr or done.stdout).strip()[-2000:]}")
    if target == "shared":
        return next(Path(directory).glob("lib*.so"))
    return Path(directory)


def struct_size(directory: str | Path, name: str = "lfjc_mpc", struct: str | None = None) -> int:
    """sizeof(`struct`) in bytes (default ``<name>_t``), the RAM of one controller, as the
    system compiler lays the struct out: a probe program compiled against the exported header
    ``<name>.h`` in `directory` (in a temporary folder: nothing is written into the export)
    and run.

    Raises
    ------
    ExportError
        No C compiler, or the probe did not compile or run (its message in the error).
    """
    cc = compiler()
    if cc is None:
        raise ExportError("measuring the controller's RAM needs a C compiler (cc) on the PATH")
    struct = struct or f"{name}_t"
    with tempfile.TemporaryDirectory(prefix="lfjc-size-") as folder:
        probe, program = Path(folder) / "probe.c", Path(folder) / "probe"
        probe.write_text(f'#include <stdio.h>\n#include "{name}.h"\n'
                         f'int main(void) {{ printf("%lu\\n", (unsigned long)sizeof({struct})); return 0; }}\n')
        try:
            subprocess.run([cc, "-std=c99", f"-I{Path(directory).resolve()}", str(probe), "-o", str(program)],
                           check=True, capture_output=True, text=True)
            return int(subprocess.run([str(program)], check=True, capture_output=True, text=True).stdout)
        except (OSError, ValueError, subprocess.CalledProcessError) as exc:
            detail = getattr(exc, "stderr", None) or exc
            raise ExportError(f"the size probe of {struct} failed: {str(detail).strip()[-500:]}") from None


def init_heap_bytes(directory: str | Path) -> int | None:
    """What the init of the nonlinear export in `directory` allocates (bytes: DAQP's workspace,
    RAM besides the instance), as its ``main_loop`` measures it on the recorded trace (glibc's
    heap counters around the init, in a fresh process); None where the C library cannot count it.

    Raises
    ------
    ExportError
        The main loop does not build or run.
    """
    from mpc.export.render import BENCH_INPUT  # noqa: PLC0415

    build(directory, "main_loop")
    done = subprocess.run([str(Path(directory) / "main_loop"), BENCH_INPUT], cwd=directory, capture_output=True,
                          text=True)
    found = re.search(r"allocated at init = (\d+) bytes \((DAQP's workspace|not measured here)\)", done.stderr)
    if done.returncode or found is None:
        raise ExportError(f"./main_loop in {directory} failed: {done.stderr.strip()[-500:]}")
    return int(found.group(1)) if found.group(2) == "DAQP's workspace" else None


def load_library(path: Path) -> ctypes.CDLL:
    """The shared library at `path`, loaded; ExportError naming it when it cannot be."""
    try:
        return ctypes.CDLL(str(path))
    except OSError as exc:
        raise ExportError(f"cannot load {path}: {exc}") from exc


def bind(lib: ctypes.CDLL, name: str, signatures: dict[str, tuple[list[Any], Any]]) -> dict[str, Any]:
    """`lib`'s functions ``<name>_<short>`` given their ctypes (argument types, result type)
    per short name: short name -> the function, its signature set."""
    functions = {}
    for short, (args, res) in signatures.items():
        fn = getattr(lib, f"{name}_{short}")
        fn.argtypes, fn.restype = args, res
        functions[short] = fn
    return functions


class Stats(ctypes.Structure):
    """The C statistics struct (its fields from :data:`mpc.export.generate.STATS_FIELDS`)."""

    _fields_ = [(name, _CTYPES[ctype]) for name, ctype, _ in STATS_FIELDS]

    def as_dict(self) -> dict[str, int]:
        """The fields by name."""
        return {name: int(getattr(self, name)) for name, _, _ in STATS_FIELDS}


def header_defines(path: str | Path, name: str) -> dict[str, int]:
    """The integer macros ``#define <NAME>_X <int>`` of the exported header `path`, by X
    (``N``, ``NC``, ``M``, ``MS``, ``NS``, ``NZ``, ...)."""
    pattern = rf"#define {name.upper()}_([A-Z0-9_]+) \(?(-?\d+)\)?(?:\s|$)"
    return {k: int(v) for k, v in re.findall(pattern, Path(path).read_text())}


class ExportedLibrary:
    """One controller instance of the built shared library `path` with C prefix `name`,
    initialised; `dims` holds the header's sizes (``N``, ``NC``, ``M``, ``MS``, ``NS``, ``NZ``)
    and `status` the latest step's return value (0 solved, 1 shifted plan, 2 LQR, -1 bad input).

    Raises
    ------
    ExportError
        The library does not load, or its init refused the problem.
    """

    def __init__(self, path: str | Path, name: str = "lfjc_mpc") -> None:
        self.path, self.name = Path(path), name
        self.dims = header_defines(self.path.parent / f"{name}.h", name)
        lib = load_library(self.path)
        dbl, pd, vp = ctypes.c_double, ctypes.POINTER(ctypes.c_double), ctypes.c_void_p
        signatures = {"size": ([], ctypes.c_ulong), "init": ([vp], ctypes.c_int), "reset": ([vp], None),
                      "step_state": ([vp, pd, dbl, dbl, pd], ctypes.c_int), "plan": ([vp, pd], ctypes.c_int),
                      "stats": ([vp], ctypes.POINTER(Stats)), "duals": ([vp], pd)}
        self.has_estimator = hasattr(lib, f"{name}_step")
        if self.has_estimator:
            signatures |= {"step": ([vp, pd, dbl, pd], ctypes.c_int), "estimate": ([vp, pd, pd], None)}
        self._fn = bind(lib, name, signatures)
        self._lib = lib
        self._mem = (ctypes.c_double * (int(self._fn["size"]()) // 8 + 1))()   # 8-byte aligned, never moved
        self._c = ctypes.cast(self._mem, ctypes.c_void_p)
        self._x, self._y = (ctypes.c_double * 4)(), (ctypes.c_double * 2)()
        self._u, self._d = ctypes.c_double(), ctypes.c_double()
        self.status = 0
        if self._fn["init"](self._c) != 0:
            raise ExportError(f"{name}_init failed: DAQP exit flag {self.stats()['last_exitflag']}")

    @property
    def size(self) -> int:
        """sizeof the controller struct (bytes): the RAM one instance takes."""
        return int(self._fn["size"]())

    def reset(self) -> None:
        """Forget the previous command, the plan, the active set and the estimate."""
        self._fn["reset"](self._c)

    def step_state(self, x: Any, r: float, d: float = 0.0) -> float:
        """The move (V) for state `x` (4,) in m, m/s, target `r` (m), disturbance `d` (V)."""
        for i in range(4):
            self._x[i] = float(x[i])
        self.status = self._fn["step_state"](self._c, self._x, float(r), float(d), ctypes.byref(self._u))
        return self._u.value

    def step(self, y: Any, r: float) -> float:
        """The move (V) for the measured positions `y` (2,) in m and target `r` (m), through the
        exported estimator."""
        if not self.has_estimator:
            raise ExportError(f"{self.path.name} was exported without an estimator: use step_state")
        self._y[0], self._y[1] = float(y[0]), float(y[1])
        self.status = self._fn["step"](self._c, self._y, float(r), ctypes.byref(self._u))
        return self._u.value

    def estimate(self) -> tuple[np.ndarray, float]:
        """The exported estimator's state (4,) and disturbance (V)."""
        self._fn["estimate"](self._c, self._x, ctypes.byref(self._d))
        return np.array(self._x[:]), self._d.value

    def stats(self) -> dict[str, int]:
        """The C statistics (see :data:`mpc.export.generate.STATS_FIELDS`)."""
        return self._fn["stats"](self._c).contents.as_dict()

    def duals(self) -> np.ndarray:
        """DAQP's multipliers (M,) at the latest solve (all 0 after a shortcut step)."""
        return np.ctypeslib.as_array(self._fn["duals"](self._c), shape=(self.dims["M"],)).copy()

    def plan(self) -> np.ndarray | None:
        """The latest plan (N,) in V, or None before a solve."""
        out = (ctypes.c_double * self.dims["N"])()
        return np.array(out[:]) if self._fn["plan"](self._c, out) else None


class MeasurementTap:
    """The ``estimator`` argument of :func:`mpc.simulate_closed_loop` for a controller that
    estimates inside: keeps each sample's measured positions `y` (2,) for it, and runs
    `reference` (a Python :class:`mpc.KalmanFilter`, or None) on the same data beside it."""

    def __init__(self, reference: Any = None) -> None:
        self.reference, self.y = reference, np.zeros(2)

    def reset(self, x0: Any = None) -> None:
        """Start of a run (the reference filter restarts at `x0`)."""
        if self.reference is not None:
            self.reference.reset(x0)

    def correct(self, y: Any) -> tuple[np.ndarray, float]:
        """Keep `y`; the reference's estimate, or zeros."""
        self.y = np.array(y, dtype=float)
        if self.reference is not None:
            return self.reference.correct(y)
        return np.zeros(4), 0.0

    def predict(self, u: float) -> None:
        """Propagate the reference with the applied voltage `u` (V)."""
        if self.reference is not None:
            self.reference.predict(u)


class CController:
    """The exported `library` as a :class:`mpc.Controller`, with the sample time, voltage
    limit and model of `controller` (the MPC it was exported from). With an exported
    estimator each step runs on the positions its `estimator` tap holds (pass it to
    simulate_closed_loop); without, on the state it is given."""

    def __init__(self, library: ExportedLibrary, controller: Any) -> None:
        self.library = library
        self.Ts, self.u_max, self.model = controller.Ts, controller.u_max, controller.model
        self.estimator = MeasurementTap() if library.has_estimator else None

    def step(self, x: Any, r: Any = 0.0, d: float = 0.0) -> float:
        """The C move (V) for the constant target `r` (m); `x` and `d` are ignored when the C
        estimator runs.

        Raises
        ------
        StepInputError
            `r` not a number (the exported step tracks a constant target, no trajectory).
        """
        if np.ndim(r) != 0:
            raise StepInputError(f"the exported controller tracks a constant target r (m), got {np.shape(r)} values")
        if self.estimator is not None:
            return self.library.step(self.estimator.y, float(r))
        return self.library.step_state(x, float(r), d)

    def reset(self) -> None:
        """Reset the C controller (and its estimator)."""
        self.library.reset()


def object_sizes(directory: str | Path) -> dict[str, int]:
    """Code + data (bytes, ``size``'s dec column: text + data + bss) of each object of the static
    library (``make all``) in ``directory/build``, by file name.

    Raises
    ------
    ExportError
        No ``size`` tool, or no objects (build first).
    """
    tool = shutil.which("size")
    objects = sorted(str(p) for p in Path(directory, "build").glob("*.o") if not p.name.endswith(".pic.o"))
    if tool is None or not objects:
        raise ExportError(f"measuring the code size needs the `size` tool and a build in {directory}")
    lines = subprocess.run([tool, *objects], capture_output=True, text=True, check=True).stdout.splitlines()[1:]
    return {Path(line.split()[-1]).name: int(line.split()[3]) for line in lines}
