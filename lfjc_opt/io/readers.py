"""One entry point for log files of any supported format, chosen by the file's suffix."""

from __future__ import annotations

from pathlib import Path

from lfjc_opt.errors import LogError
from lfjc_opt.io.log import Log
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
