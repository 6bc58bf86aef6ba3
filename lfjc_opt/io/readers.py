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
    """Read a CSV (`Log.from_csv`) or MATLAB ``.mat`` (`load_mat`) log at `path`.

    `columns`, `units` and `scale` map the file's names and units to ours (see those readers).
    """
    if _format(path) == ".csv":
        return Log.from_csv(path, columns=columns, units=units, scale=scale)
    return load_mat(path, columns=columns, units=units, scale=scale)


def write_log(log: Log, path: str | Path) -> None:
    """Write `log` to `path` as CSV (`Log.to_csv`) or ``.mat`` (`save_mat`, "vectors" layout) by
    its suffix, atomically."""
    if _format(path) == ".csv":
        log.to_csv(path)
    else:
        save_mat(log, path)
