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
from mpc.export.nonlinear import NMPC_STATS_FIELDS

__all__ = ["NonlinearLibrary", "NMPCStats"]

_CTYPES = {"unsigned long": ctypes.c_ulong, "int": ctypes.c_int}


class NMPCStats(ctypes.Structure):
    """The C statistics struct (its fields from :data:`mpc.export.nonlinear.NMPC_STATS_FIELDS`)."""

    _fields_ = [(name, _CTYPES[ctype]) for name, ctype in NMPC_STATS_FIELDS]

    def as_dict(self) -> dict[str, int]:
        """The fields by name."""
        return {name: int(getattr(self, name)) for name, _ in NMPC_STATS_FIELDS}


class NonlinearLibrary:
    """One initialised controller of the built shared library `path` (C prefix `name`);
    `status` is the latest call's return value (the header's STATUS_ codes).

    Raises
    ------
    ExportError
        The library does not load, or its init refused the problem.
    """

    def __init__(self, path: str | Path, name: str = "lfjc_nmpc") -> None:
        self.path, self.name = Path(path), name
        try:
            lib = ctypes.CDLL(str(self.path))
        except OSError as exc:
            raise ExportError(f"cannot load {self.path}: {exc}") from exc
        dbl, pd, vp = ctypes.c_double, ctypes.POINTER(ctypes.c_double), ctypes.c_void_p
        signatures = {"size": ([], ctypes.c_ulong), "init": ([vp], ctypes.c_int), "reset": ([vp], None),
                      "free": ([vp], None), "prepare": ([vp], ctypes.c_int),
                      "feedback": ([vp, pd, dbl, dbl, pd], ctypes.c_int), "step": ([vp, pd, dbl, dbl, pd], ctypes.c_int),
                      "set_parameters": ([vp, pd], ctypes.c_int), "stats": ([vp], ctypes.POINTER(NMPCStats)),
                      "plan": ([vp], pd)}
        self._fn = {}
        for short, (args, res) in signatures.items():
            fn = getattr(lib, f"{name}_{short}")
            fn.argtypes, fn.restype = args, res
            self._fn[short] = fn
        self._lib = lib
        self._mem = (ctypes.c_double * (int(self._fn["size"]()) // 8 + 1))()   # 8-byte aligned, never moved
        self._c = ctypes.cast(self._mem, ctypes.c_void_p)
        self._x, self._u = (ctypes.c_double * 4)(), ctypes.c_double()
        status = self._fn["init"](self._c)
        if status:
            raise ExportError(f"{name}_init refused the problem (status {status})")
        self.status = 0

    def __del__(self) -> None:
        fn = getattr(self, "_fn", None)
        if fn is not None:
            fn["free"](self._c)

    def step(self, x: Any, r: float = 0.0, d: float = 0.0) -> float:
        """``<name>_step``: the command (V) for state `x` (4,), target `r` (m), offset `d` (V)."""
        return self._call("step", x, r, d)

    def feedback(self, x: Any, r: float = 0.0, d: float = 0.0) -> float:
        """``<name>_feedback``: as :meth:`step`, on the latest preparation."""
        return self._call("feedback", x, r, d)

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
