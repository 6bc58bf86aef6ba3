"""MATLAB ``.mat`` logs in the layouts lab software writes, read into (and written from) `Log`.

Layouts, detected per variable:

- ``"vectors"``: plain named vectors (N,) of equal length, time a vector of its own
  (``t``, ``time``, ``t_exp``, ``tout`` are tried when the caller names none);
- ``"structure"``: Simulink scope "structure with time" (fields ``time`` and
  ``signals.values``), e.g. ``ScopeData_x1``;
- ``"columns"``: ``[t, value]`` two-column arrays (N, 2);
- ``"quarc"``: QUARC To-File matrices (1 + k, N) whose first row is time.

A variable holding several signals (``signals.values`` with k columns, a QUARC matrix with
k value rows) is addressed as ``"name:j"`` (j = 1 … k); plain ``"name"`` means its first.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lfjc_opt.checks import uniform_sample_time
from lfjc_opt.errors import LogError
from lfjc_opt.io.files import atomic_open
from lfjc_opt.io.log import (
    SIGNAL_COLUMNS,
    Log,
    apply_scale,
    check_column_map,
    split_input_line,
    stated_description,
    unit_scale,
)
from lfjc_opt.lazy import lazy_import

scipy_io = lazy_import("scipy.io")
scipy_sparse = lazy_import("scipy.sparse")

__all__ = ["load_mat", "save_mat"]

MAT_LAYOUTS = ("vectors", "structure", "columns", "quarc")
#: Most entries of a sparse variable turned into a dense signal.
MAX_SPARSE = 100_000_000
#: Names tried for the time vector of a "vectors" file when the caller names none.
TIME_NAMES = ("t", "time", "t_exp", "tout")


def _read(path: Path) -> dict[str, Any]:
    try:
        data = scipy_io.loadmat(str(path), squeeze_me=False)
    except FileNotFoundError as exc:
        raise LogError(f"no such .mat file: {str(path)!r}") from exc
    except NotImplementedError as exc:
        raise LogError(f"{str(path)!r} is a MATLAB v7.3 (HDF5) file; save it with -v7 to read it here") from exc
    except (ValueError, OSError, IndexError, TypeError) as exc:  # scipy's reader fails variously on junk
        raise LogError(f"{str(path)!r} is not a readable .mat file ({type(exc).__name__}: {exc})") from exc
    # MATLAB objects (strings, tables, ...) load as opaque placeholders that hold no data.
    return {k: v for k, v in data.items() if not k.startswith("__") and not isinstance(v, scipy_io.matlab.MatlabOpaque)}


def _listing(data: dict[str, Any]) -> str:
    return ", ".join(sorted(data)) or "(no variables it can read)"


_HINT = "map our names to the file's with --columns (e.g. --columns vm=u,xc=x1,x2=x2; columns={...} in Python)"


def _split(selector: str) -> tuple[str, int]:
    name, _, index = selector.partition(":")
    if index and (not index.isdigit() or int(index) < 1):
        raise LogError(f"bad signal selector {selector!r}: use 'name' or 'name:j' with j >= 1")
    return name, int(index) - 1 if index else 0


def _signal(data: dict[str, Any], selector: str, path: Path) -> tuple[np.ndarray | None, np.ndarray]:
    """(time or None, values) of one selected signal, whatever the variable's layout."""
    name, j = _split(selector)
    if name not in data:
        raise LogError(f"{path.name} has no variable {name!r}; it has: {_listing(data)}; {_HINT}")
    var = data[name]
    if scipy_sparse.issparse(var):  # MATLAB's sparse matrices: the same numbers, stored sparsely
        if var.shape[0] * var.shape[1] > MAX_SPARSE:
            raise LogError(f"variable {name!r} in {path.name} is a sparse {var.shape[0]} x {var.shape[1]} matrix, "
                           f"too large to be a log's signal")
        var = var.toarray()
    if var.dtype.names and "time" in var.dtype.names and "signals" in var.dtype.names:  # structure with time
        return _scope_signal(var, name, j, selector, path)
    if var.dtype.names or var.dtype == object:
        raise LogError(f"variable {name!r} in {path.name} is a struct/cell of an unknown layout")
    if var.dtype.kind not in "biuf":
        raise LogError(f"variable {name!r} in {path.name} holds {var.dtype.kind == 'U' and 'text' or var.dtype}, "
                       f"not numbers; {_HINT}")
    arr = np.asarray(var, dtype=float)
    if arr.ndim == 2 and 1 in arr.shape:
        if j:
            raise LogError(f"variable {name!r} is a single vector; selector {selector!r} asks for signal {j + 1}")
        return None, arr.reshape(-1)
    if arr.ndim == 2 and arr.shape[1] == 2 and arr.shape[0] > 2:  # [t, value] columns
        return _layout_time(arr[:, 0], name, arr.shape, "[t, value] columns", "column 0", path), \
            _pick(arr[:, 1:], j, selector, axis=1)
    if arr.ndim == 2 and arr.shape[0] >= 2 and arr.shape[1] > arr.shape[0]:  # QUARC: row 0 is time
        return _layout_time(arr[0], name, arr.shape, "a QUARC matrix", "row 0", path), \
            _pick(arr[1:].T, j, selector, axis=1)
    raise LogError(f"variable {name!r} in {path.name} has shape {arr.shape}, which matches no known layout "
                   f"({', '.join(MAT_LAYOUTS)})")


def _layout_time(time: np.ndarray, name: str, shape: tuple[int, ...], layout: str, where: str,
                 path: Path) -> np.ndarray:
    """The time vector `time` of the variable `name` (of `shape`) read as `layout`, checked to
    increase uniformly: otherwise the variable is not that layout (several signals in rows, most
    likely), which the message says."""
    try:
        uniform_sample_time(time, LogError)
    except LogError as exc:
        raise LogError(f"variable {name!r} in {path.name} has shape {shape}: read as {layout}, its {where} is the "
                       f"time, but {exc}; if it holds several signals, store each as a vector (N,)") from None
    return time


def _scope_signal(var: np.ndarray, name: str, j: int, selector: str, path: Path) -> tuple[np.ndarray | None, np.ndarray]:
    """(time or None, values) of a Simulink scope "structure with time"."""
    signals = var["signals"][0, 0]
    if not signals.dtype.names or "values" not in signals.dtype.names:
        raise LogError(f"scope structure {name!r} in {path.name} has no signals.values field "
                       f"(signals has: {', '.join(signals.dtype.names or ()) or 'no fields'})")
    try:
        time = np.asarray(var["time"][0, 0], dtype=float).reshape(-1)
        values = np.asarray(signals["values"][0, 0], dtype=float)
    except (TypeError, ValueError) as exc:
        raise LogError(f"scope structure {name!r} in {path.name} holds non-numeric time or values") from exc
    if values.ndim == 0 or values.size == 0:
        raise LogError(f"scope structure {name!r} in {path.name} has empty signals.values")
    values = values.reshape(values.shape[0], -1)
    return (time if time.size else None), _pick(values, j, selector, axis=1)


def _pick(values: np.ndarray, j: int, selector: str, axis: int) -> np.ndarray:
    if j >= values.shape[axis]:
        raise LogError(f"selector {selector!r} asks for signal {j + 1}, but the variable holds {values.shape[axis]}")
    return values[:, j]


def load_mat(path: str | Path, *, columns: dict[str, str] | None = None,
             units: dict[str, str] | None = None, scale: dict[str, float] | None = None) -> Log:
    """Read a MATLAB ``.mat`` log into a `Log` (SI units).

    Parameters
    ----------
    path
        The ``.mat`` file (MATLAB v4–v7).
    columns
        Map from our names (``t, vm, xc, x2, dxc, dx2``) to the file's variables (``"name"``
        or ``"name:j"``); unmapped signals are looked up under our own names, and are left out
        when absent. Time comes with structure/column/QUARC signals; for plain vectors it is
        ``columns["t"]`` or the first of ``TIME_NAMES`` of the signals' length.
    units, scale
        Units (``{"xc": "mm"}``, counts allowed) or factors to SI, as in `Log.from_csv`.

    Returns
    -------
    Log
        The log, in SI units.

    Raises
    ------
    LogError
        When a named variable is missing (listing what the file has), the layout is unknown,
        the signals' times disagree, or the result is not a valid log.
    """
    path = Path(path)
    data = _read(path)
    columns = check_column_map(columns)
    wanted = {"vm": columns.get("vm", "vm")}
    for ours in SIGNAL_COLUMNS:
        if ours in columns or _split(columns.get(ours, ours))[0] in data:
            wanted[ours] = columns.get(ours, ours)
    if not set(wanted) & set(SIGNAL_COLUMNS):
        raise LogError(f"{path.name} has none of the signals {', '.join(SIGNAL_COLUMNS)} under those names; "
                       f"it has: {_listing(data)}; {_HINT}")
    fields: dict[str, Any] = {}
    times: dict[str, np.ndarray] = {}
    for ours, selector in wanted.items():
        time, fields[ours] = _signal(data, selector, path)
        if time is not None:
            times[ours] = time
    fields["t"] = _time(data, columns.get("t"), times, fields, path)
    factors = unit_scale(units, scale)
    note = data.get("description")
    description = str(note.reshape(-1)[0]) if note is not None and note.dtype.kind == "U" and note.size else ""
    kind, description = split_input_line(description)
    return Log(**apply_scale(fields, factors), name=path.stem, description=description, input=kind)


def _time(data: dict[str, Any], selector: str | None, times: dict[str, np.ndarray],
          fields: dict[str, Any], path: Path) -> np.ndarray:
    n = {k: np.size(v) for k, v in fields.items()}
    if selector is not None:
        own, values = _signal(data, selector, path)
        if own is not None:
            raise LogError(f"t={selector} names a signal of {_split(selector)[0]!r} in {path.name}, a variable that "
                           "carries its own time (a QUARC matrix's row 0, a [t, value] column, a scope's time "
                           "field): leave t unmapped, the time comes with its signals")
        return values
    if times:
        ref_name, ref = next(iter(times.items()))
        for name, time in times.items():
            if time.shape != ref.shape or not np.allclose(time, ref, rtol=0, atol=1e-9 * max(1.0, abs(ref[-1]))):
                raise LogError(f"signals {ref_name!r} and {name!r} in {path.name} have different time vectors")
        return ref
    length = next(iter(n.values()))
    for candidate in TIME_NAMES:
        if candidate in data and np.size(data[candidate]) == length and not data[candidate].dtype.names:
            return np.asarray(data[candidate], dtype=float).reshape(-1)
    raise LogError(f"{path.name}: no time vector of length {length} found among {', '.join(TIME_NAMES)}; "
                   f"name it with --columns t=NAME (columns={{'t': ...}}); the file has: {_listing(data)}")


def save_mat(log: Log, path: str | Path, layout: str = "vectors") -> None:
    """Write `log` (SI units) to the ``.mat`` file `path`, atomically.

    Variables are named as our columns (``vm, xc, x2, dxc, dx2``), plus ``t`` for "vectors";
    :func:`load_mat` reads each layout back unchanged, and the log's description (after a line
    ``input: KIND`` when its input kind is known) as the text variable ``description``.

    Parameters
    ----------
    log : Log
        The log.
    path : str or pathlib.Path
        The ``.mat`` file.
    layout : str
        ``"vectors"`` (one variable per signal, and ``t``), ``"structure"`` (Simulink's
        structure with time), ``"columns"`` ([t, v] per signal) or ``"quarc"`` (QUARC's [t; v] rows).

    Raises
    ------
    LogError
        An unknown layout.
    """
    if layout not in MAT_LAYOUTS:
        raise LogError(f"unknown .mat layout {layout!r}; valid: {', '.join(MAT_LAYOUTS)}")
    t = log.t.reshape(-1, 1)
    out: dict[str, Any] = {"t": t} if layout == "vectors" else {}
    for name in log.columns[1:]:
        v = getattr(log, name).reshape(-1, 1)
        if layout == "vectors":
            out[name] = v
        elif layout == "structure":
            out[name] = {"time": t, "signals": {"values": v, "dimensions": 1, "label": name}, "blockName": name}
        elif layout == "columns":
            out[name] = np.hstack([t, v])
        else:
            out[name] = np.vstack([t.T, v.T])
    if stated_description(log):
        out["description"] = stated_description(log)
    with atomic_open(path, "wb") as fh:
        scipy_io.savemat(fh, out)
