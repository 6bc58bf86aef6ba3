"""One entry point for log files of any supported format, chosen by the file's suffix."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lfjc_opt.errors import LogError
from lfjc_opt.io.log import Log, apply_scale, check_column_map, read_csv_table, split_input_line, unit_scale
from lfjc_opt.io.matlog import load_mat, save_mat

__all__ = ["read_log", "write_log"]

LOG_SUFFIXES = (".csv", ".mat")


def _format(path: str | Path) -> str:
    """The suffix of the log file `path` (lower case), one of :data:`LOG_SUFFIXES`."""
    suffix = Path(path).suffix.lower()
    if suffix not in LOG_SUFFIXES:
        raise LogError(f"unknown log format {suffix or '(no suffix)'!r} of {str(path)!r}; "
                       f"supported: {', '.join(LOG_SUFFIXES)}")
    return suffix


def read_log(path: str | Path, *, columns: dict[str, str] | None = None,
             units: dict[str, str] | None = None, scale: dict[str, float] | None = None) -> Log:
    """Read a CSV (`Log.from_csv`) or MATLAB ``.mat`` (:func:`load_mat`) log at `path`, by its suffix.

    Parameters
    ----------
    path : str or pathlib.Path
        The file (``.csv`` or ``.mat``).
    columns, units, scale : dict or None
        Map the file's names and units to ours (see those readers).

    Returns
    -------
    Log
        The log, in SI units.

    Raises
    ------
    LogError
        An unknown suffix, or a file the reader cannot read (its message).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from lfjc_opt import read_log, synthesize, write_log
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "run.csv"
    >>> write_log(synthesize("step", duration=1.0), path)
    >>> read_log(path).t.size
    1001
    """
    if _format(path) == ".csv":
        return Log.from_csv(path, columns=columns, units=units, scale=scale)
    return load_mat(path, columns=columns, units=units, scale=scale)


def write_log(log: Log, path: str | Path) -> None:
    """Write `log` to `path` as CSV (`Log.to_csv`) or ``.mat`` (:func:`save_mat`, "vectors"
    layout) by its suffix, atomically.

    Parameters
    ----------
    log : Log
        The log.
    path : str or pathlib.Path
        The file (``.csv`` or ``.mat``).

    Raises
    ------
    LogError, OutputError
        An unknown suffix; a file that cannot be written.
    """
    if _format(path) == ".csv":
        log.to_csv(path)
    else:
        save_mat(log, path)


def read_command(path: str | Path, *, columns: dict[str, str] | None = None,
                 units: dict[str, str] | None = None) -> tuple[np.ndarray, np.ndarray, str | None]:
    """The time and command of the file `path` (what ``lfjc-opt simulate --input`` drives a model with).

    A CSV needs only its time and command columns (``t`` and ``vm``, or the names `columns`
    maps them to; no measured signal); a ``.mat`` file is read as a log (:func:`read_log`).

    Parameters
    ----------
    path
        A CSV or ``.mat`` file.
    columns, units
        Our names to the file's (e.g. ``{"vm": "u"}``) and units when not SI, as for :func:`read_log`.

    Returns
    -------
    tuple
        ``(t (N,) s, command (N,) V or the force's units, input kind the file states or None)``.

    Raises
    ------
    LogError
        When the file cannot be read, or has no time or no command column (naming the file,
        the column looked for and the columns it has).
    """
    if _format(path) == ".mat":
        log = read_log(path, columns=columns, units=units)
        return log.t, log.vm, log.input
    names = check_column_map(columns)
    factors = unit_scale({k: v for k, v in (units or {}).items() if k in ("t", "vm")})
    header, data, description = read_csv_table(Path(path))
    fields = {}
    for ours, what in (("t", "time"), ("vm", "command")):
        theirs = names.get(ours, ours)
        if theirs not in header:
            mapped = f" (for {ours})" if theirs != ours else ""
            raise LogError(f"{str(path)!r} has no {what} column {theirs!r}{mapped}; it has {', '.join(header)}"
                           + ("; name it with --columns vm=NAME (columns={'vm': NAME})" if ours == "vm" else ""))
        fields[ours] = data[:, header.index(theirs)]
    fields = apply_scale(fields, factors)
    return np.asarray(fields["t"], dtype=float), np.asarray(fields["vm"], dtype=float), split_input_line(description)[0]
