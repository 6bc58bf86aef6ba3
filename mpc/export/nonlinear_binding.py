"""The exported nonlinear controller (:func:`mpc.export.nonlinear.export_nmpc_c`) loaded
through ctypes: :class:`NonlinearLibrary`, one controller instance with the interface of
:class:`mpc.NMPC`'s run time (``step``, ``prepare``, ``feedback``, ``set_parameters``,
``reset``), for running it beside the Python NMPC."""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any

import numpy as np

from mpc.errors import ExportError
from mpc.export.binding import bind, load_library
from mpc.export.nonlinear import NMPC_STATS_FIELDS

_CTYPES = {"unsigned long": ctypes.c_ulong, "int": ctypes.c_int}


class NMPCStats(ctypes.Structure):
    """The C statistics struct (its fields from :data:`mpc.export.nonlinear.NMPC_STATS_FIELDS`)."""

    _fields_ = [(name, _CTYPES[ctype]) for name, ctype in NMPC_STATS_FIELDS]

    def as_dict(self) -> dict[str, int]:
        """The fields by name."""
        return {name: int(getattr(self, name)) for name, _ in NMPC_STATS_FIELDS}


class NonlinearLibrary:
    """One initialised controller of the built shared library `path` (C prefix `name`);
    `status` is the latest call's return value (the header's STATUS_ codes), `struct_bytes`
    the instance's size. With `loop` (an
    export with its MHE) the instance is ``<name>_loop_t``: the controller and its estimator,
    driven by the measurements (:meth:`loop_step`, :meth:`loop_feedback`, :meth:`loop_prepare`);
    the controller's own calls act on its NMPC.

    Raises
    ------
    ExportError
        The library does not load, or its init refused the problem.
    """

    def __init__(self, path: str | Path, name: str = "lfjc_nmpc", loop: bool = False) -> None:
        self.path, self.name = Path(path), name
        lib = load_library(self.path)
        dbl, pd, vp = ctypes.c_double, ctypes.POINTER(ctypes.c_double), ctypes.c_void_p
        signatures = {"size": ([], ctypes.c_ulong), "init": ([vp], ctypes.c_int), "reset": ([vp], None),
                      "free": ([vp], None), "prepare": ([vp], ctypes.c_int),
                      "feedback": ([vp, pd, dbl, dbl, pd], ctypes.c_int), "step": ([vp, pd, dbl, dbl, pd], ctypes.c_int),
                      "set_parameters": ([vp, pd], ctypes.c_int), "stats": ([vp], ctypes.POINTER(NMPCStats)),
                      "plan": ([vp], pd)}
        if loop:
            signatures |= {"loop_size": ([], ctypes.c_ulong), "loop_init": ([vp], ctypes.c_int),
                           "loop_free": ([vp], None), "loop_step": ([vp, pd, dbl, pd], ctypes.c_int),
                           "loop_feedback": ([vp, pd, dbl, pd], ctypes.c_int), "loop_prepare": ([vp], ctypes.c_int)}
        self._fn = bind(lib, name, signatures)
        self._lib = lib
        self.loop = loop
        size = self._fn["loop_size" if loop else "size"]()
        #: sizeof the instance (bytes): the RAM of one controller (and estimator)
        self.struct_bytes = int(size)
        self._mem = (ctypes.c_double * (int(size) // 8 + 1))()   # 8-byte aligned, never moved
        self._c = ctypes.cast(self._mem, ctypes.c_void_p)         # a loop's first member is its NMPC
        self._x, self._y, self._u = (ctypes.c_double * 4)(), (ctypes.c_double * 2)(), ctypes.c_double()
        status = self._fn["loop_init" if loop else "init"](self._c)
        if status:
            raise ExportError(f"{name}_init refused the problem (status {status})")
        self.status = 0

    def __del__(self) -> None:
        fn = getattr(self, "_fn", None)
        if fn is not None:
            fn["loop_free" if self.loop else "free"](self._c)

    def step(self, x: Any, r: float = 0.0, d: float = 0.0) -> float:
        """``<name>_step``: the command (V) for state `x` (4,), target `r` (m), offset `d` (V)."""
        return self._call("step", x, r, d)

    def feedback(self, x: Any, r: float = 0.0, d: float = 0.0) -> float:
        """``<name>_feedback``: the command (V) for state `x` (4,), target `r` (m), offset `d` (V)
        on the latest preparation."""
        return self._call("feedback", x, r, d)

    def loop_step(self, y: Any, r: float = 0.0) -> float:
        """``<name>_loop_step``: the command (V) for the measured positions `y` (2,) in m and the
        target `r` (m)."""
        self._y[:] = [float(v) for v in np.asarray(y, dtype=float).reshape(2)]
        self.status = int(self._fn["loop_step"](self._c, self._y, float(r), ctypes.byref(self._u)))
        return float(self._u.value)

    def loop_feedback(self, y: Any, r: float = 0.0) -> float:
        """``<name>_loop_feedback``: MHE correct of the positions `y` (2,, m) and the NMPC's
        feedback to the target `r` (m); the command (V)."""
        self._y[:] = [float(v) for v in np.asarray(y, dtype=float).reshape(2)]
        self.status = int(self._fn["loop_feedback"](self._c, self._y, float(r), ctypes.byref(self._u)))
        return float(self._u.value)

    def loop_prepare(self) -> None:
        """``<name>_loop_prepare``: MHE predict, its parameters to the NMPC, prepare."""
        self._fn["loop_prepare"](self._c)

    def prepare(self) -> None:
        """``<name>_prepare``."""
        self._fn["prepare"](self._c)

    def reset(self) -> None:
        """``<name>_reset``."""
        self._fn["reset"](self._c)

    def set_parameters(self, p: Any) -> int:
        """``<name>_set_parameters`` with `p` (the model's parameters); its status."""
        arr = np.ascontiguousarray(p, dtype=float)
        return int(self._fn["set_parameters"](self._c, arr.ctypes.data_as(ctypes.POINTER(ctypes.c_double))))

    @property
    def stats(self) -> dict[str, int]:
        """The C statistics by field."""
        return self._fn["stats"](self._c).contents.as_dict()

    def _call(self, which: str, x: Any, r: float, d: float) -> float:
        self._x[:] = [float(v) for v in np.asarray(x, dtype=float).reshape(4)]
        self.status = int(self._fn[which](self._c, self._x, float(r), float(d), ctypes.byref(self._u)))
        return float(self._u.value)
