"""The `Log` type: one experiment's samples in SI units, with CSV read/write."""

from __future__ import annotations

import csv
import dataclasses
import io
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lfjc_opt.checks import require_finite, require_sample_time, uniform_sample_time
from lfjc_opt.errors import InputKindWarning, LogError
from lfjc_opt.io.files import atomic_open, write_csv_rows
from lfjc_opt.io.operations import LogOperations
from lfjc_opt.rig.parameters import ENCODER_RESOLUTION

__all__ = ["Log"]

REQUIRED_COLUMNS = ("t", "vm")
#: What a log's command can drive (:data:`lfjc_opt.model.eom.INPUT_KINDS`, kept here so that
#: reading a log needs no CasADi).
INPUT_KINDS = ("voltage", "force")
#: The comment line that states a CSV log's input kind (``# input: force``).
_INPUT_LINE = re.compile(r"input: (voltage|force)$")
#: Measured signals: a log holds at least one of them (the encoders give xc and x2).
SIGNAL_COLUMNS = ("xc", "x2", "dxc", "dx2")


def _column(name: str, value: Any) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise LogError(f"log column {name!r} is not numeric") from exc
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise LogError(f"log column {name!r} has {bad.size} NaN/inf value(s), the first at sample {bad[0]}")
    return arr


@dataclass(frozen=True, eq=False, repr=False)
class Log(LogOperations):
    """One experiment, uniformly sampled, in SI units (MATLAB's ``iddata``).

    At least one of the four signals is present. The ``iddata`` operations (`detrend`,
    `filter`, `decimate`, `resample`, `merge`, `plot`) come from :class:`LogOperations`.

    Attributes
    ----------
    t : numpy.ndarray
        (N,) time (s), strictly increasing and uniformly sampled (within `UNIFORM_RTOL`).
    vm : numpy.ndarray
        (N,) motor voltage command (V), held from t[k] to t[k+1].
    xc, x2 : numpy.ndarray or None
        (N,) IP02 cart and load cart positions (m), or None when not logged.
    dxc, dx2 : numpy.ndarray or None
        (N,) velocities (m/s), or None when not logged.
    name : str
        A label (file name, experiment kind).
    description : str
        What the experiment was (kind, amplitude, band, duration, warnings), one line or more;
        a CSV keeps it in ``#`` comment lines above the header.
    input : str or None
        What the command `vm` drives, when known: ``"voltage"`` (the motor voltage, V) or
        ``"force"`` (the cart force, in the force model's units); None when the log does not say.
        A CSV keeps it in a first comment line ``# input: force``; a model of the other kind
        compared with the log gets an :class:`lfjc_opt.errors.InputKindWarning`.

    Raises
    ------
    LogError
        Signals of other lengths than `t`, not finite, a time that is not uniform, or no signal.

    Examples
    --------
    >>> import numpy as np
    >>> from lfjc_opt import Log
    >>> t = np.arange(0.0, 2.0, 0.001)
    >>> log = Log(t, vm=np.where(t > 0.5, 1.0, 0.0), xc=np.zeros_like(t))
    >>> log.columns, log.Ts
    (('t', 'vm', 'xc'), 0.001)
    """

    t: np.ndarray
    vm: np.ndarray
    xc: np.ndarray | None = None
    x2: np.ndarray | None = None
    dxc: np.ndarray | None = None
    dx2: np.ndarray | None = None
    name: str = ""
    description: str = ""
    input: str | None = None

    def __post_init__(self) -> None:
        if self.input is not None and self.input not in INPUT_KINDS:
            raise LogError(f"log {self.name!r}: unknown input kind {self.input!r}; valid kinds: {', '.join(INPUT_KINDS)}")
        for name in REQUIRED_COLUMNS + SIGNAL_COLUMNS:
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _column(name, value))
        if all(getattr(self, n) is None for n in SIGNAL_COLUMNS):
            raise LogError(f"a log needs at least one of {', '.join(SIGNAL_COLUMNS)}; got none")
        lengths = {n: getattr(self, n).size for n in self.columns}
        if len(set(lengths.values())) != 1:
            raise LogError(f"log columns have different lengths: {lengths}")
        require_sample_time(uniform_sample_time(self.t, LogError), LogError, name=f"sample time of log {self.name!r}")

    def __repr__(self) -> str:
        what = self.description.splitlines()[0] if self.description else ""
        return (f"<Log {self.name!r}: {self.n} samples at {1.0 / self.Ts:.6g} Hz over {self.t[-1] - self.t[0]:.6g} s, "
                f"columns {', '.join(self.columns)}{'; ' + what if what else ''}>")

    # ------------------------------------------------------------------ views
    @property
    def columns(self) -> tuple[str, ...]:
        """Names of the columns present, in CSV order."""
        return REQUIRED_COLUMNS + tuple(n for n in SIGNAL_COLUMNS if getattr(self, n) is not None)

    @property
    def Ts(self) -> float:
        """Sample time (s): the mean interval (uniformity is checked at construction)."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    @property
    def signals(self) -> tuple[str, ...]:
        """Names of the measured signals present (a subset of ``xc, x2, dxc, dx2``)."""
        return tuple(n for n in SIGNAL_COLUMNS if getattr(self, n) is not None)

    def states(self) -> np.ndarray:
        """The logged state ``[xc, x2, dxc, dx2]`` (N, 4); needs all four signals.

        Returns
        -------
        numpy.ndarray
            (N, 4) the state (m, m, m/s, m/s).

        Raises
        ------
        LogError
            A signal the log lacks.
        """
        missing = [n for n in SIGNAL_COLUMNS if getattr(self, n) is None]
        if missing:
            raise LogError(f"log {self.name!r} lacks {', '.join(missing)}, so has no full state")
        return np.column_stack([getattr(self, n) for n in SIGNAL_COLUMNS])

    def signal(self, name: str) -> np.ndarray:
        """One column by name (``t, vm, xc, x2, dxc, dx2``).

        Parameters
        ----------
        name : str
            One of ``t, vm, xc, x2, dxc, dx2``.

        Returns
        -------
        numpy.ndarray
            (N,) the column (SI units).

        Raises
        ------
        LogError
            An unknown name, or a signal the log lacks.
        """
        if name not in self.columns:
            raise LogError(f"log {self.name!r} has no column {name!r}; it has {', '.join(self.columns)}")
        return getattr(self, name)

    def window(self, t0: float, t1: float) -> "Log":
        """The samples with ``t0 <= t <= t1`` (s), time kept as is.

        Parameters
        ----------
        t0, t1 : float
            The window's first and last times (s).

        Returns
        -------
        Log
            The samples within.

        Raises
        ------
        LogError
            Fewer than 2 samples within.
        """
        keep = (self.t >= t0) & (self.t <= t1)
        if keep.sum() < 2:
            raise LogError(f"window [{t0}, {t1}] s holds fewer than 2 samples of log {self.name!r}")
        return dataclasses.replace(self, **{n: getattr(self, n)[keep] for n in self.columns})

    def trim(self, start: float | None = None, stop: float | None = None) -> "Log":
        """The part of the log from `start` to `stop` (s, on the log's own clock, both kept;
        None: from the first / to the last sample), time kept as is.

        Parameters
        ----------
        start, stop : float or None
            The first and last times kept (s).

        Returns
        -------
        Log
            The part kept.

        Raises
        ------
        LogError
            When a bound is not finite, ``start >= stop``, or fewer than 2 samples remain.
        """
        t0 = self.t[0] if start is None else require_finite("start", start, LogError)
        t1 = self.t[-1] if stop is None else require_finite("stop", stop, LogError)
        if t0 > self.t[-1] or t1 < self.t[0]:
            raise LogError(f"[{t0:g}, {t1:g}] s lies outside log {self.name!r}, which spans "
                           f"[{self.t[0]:g}, {self.t[-1]:g}] s")
        if t0 >= t1:
            raise LogError(f"start ({t0:g} s) must come before stop ({t1:g} s)")
        return self.window(t0, t1)

    # ------------------------------------------------------------------ CSV
    def to_csv(self, path: str | Path) -> None:
        """Write a CSV file at `path` with header ``t,vm`` and the signals present, e.g. ``t,vm,xc,x2[,dxc,dx2]``
        (SI units, to ``lfjc_opt.io.files.CSV_DIGITS`` significant digits), atomically (the old file stays whole on failure).
        The `description`, if any, goes above the header as comment lines starting ``#``, after
        a line ``# input: KIND`` when the `input` kind is known.

        Parameters
        ----------
        path : str or pathlib.Path
            The CSV file.
        """
        data = np.column_stack([getattr(self, n) for n in self.columns])
        with atomic_open(path, "w", newline="") as fh:
            fh.writelines(f"# {line}\n" for line in stated_description(self).splitlines())
            fh.write(",".join(self.columns) + "\n")
            write_csv_rows(fh, data)

    @classmethod
    def from_csv(cls, path: str | Path, *, columns: dict[str, str] | None = None,
                 units: dict[str, str] | None = None, scale: dict[str, float] | None = None) -> "Log":
        """Read a CSV with a header row.

        Parameters
        ----------
        path
            The CSV file: a header row, then one row per sample; ``t`` and ``vm`` are required.
        columns
            Map from our names (``t, vm, xc, x2, dxc, dx2``) to the file's header names, for
            files with other headers; unmapped names are looked up as they are.
        units
            Unit per our name when not SI, e.g. ``{"xc": "mm", "x2": "counts"}`` (see
            ``UNIT_FACTORS``; counts use the default encoder resolution).
        scale
            Or an explicit factor per our name to reach SI units, e.g. ``{"xc": 1e-3}``.

        Returns
        -------
        Log
            The log, in SI units.

        Raises
        ------
        LogError
            When the file is unreadable, not UTF-8 text, empty, has no data rows, a duplicate
            or missing header, a ragged row or a non-numeric cell (named by line, column and
            text), or a `columns` key that is not one of our names.
        """
        factors = unit_scale(units, scale)
        columns = check_column_map(columns)
        header, data, description = read_csv_table(Path(path))
        fields: dict[str, Any] = {}
        for ours in REQUIRED_COLUMNS + SIGNAL_COLUMNS:
            theirs = columns.get(ours, ours)
            if theirs in header:
                fields[ours] = data[:, header.index(theirs)]
            elif ours in REQUIRED_COLUMNS or ours in columns:
                raise LogError(f"CSV log {str(path)!r} has no column {theirs!r} (for {ours}); it has {', '.join(header)}")
        kind, description = split_input_line(description)
        return cls(**apply_scale(fields, factors), name=Path(path).stem, description=description, input=kind)


def warn_input_kind(logged: str | None, kind: str, model: str, source: str) -> None:
    """Warn (:class:`lfjc_opt.errors.InputKindWarning`) when a log's command is known to drive
    `logged` (``"voltage"`` or ``"force"``; None: unknown, no warning) and the model named
    `model` takes the other input `kind`: simulating it under that command, or comparing it
    with the log, reads a force in volt units as a motor voltage (or the reverse). `source`
    names the log in the message (``"log 'chirp'"``)."""
    if logged is not None and kind != logged:
        warnings.warn(f"model {model!r} takes a {kind} input, but {source} records a {logged} command: driving or "
                      f"comparing the one with the other mixes their units (give a {logged}-input model)",
                      InputKindWarning, stacklevel=3)


def stated_description(log: Log) -> str:
    """The description `log` is stored with: a first line ``input: KIND`` when its input kind is
    known, then its `description`."""
    return "\n".join(([f"input: {log.input}"] if log.input is not None else []) + log.description.splitlines())


def split_input_line(description: str) -> tuple[str | None, str]:
    """The input kind a stored `description` states in its first line (None when it states
    none) and the description without that line: the inverse of :func:`stated_description`."""
    lines = description.splitlines()
    kind = _INPUT_LINE.match(lines[0]) if lines else None
    return (kind.group(1), "\n".join(lines[1:])) if kind else (None, description)


def check_column_map(columns: dict[str, str] | None) -> dict[str, str]:
    """A copy of the name map `columns` (our name -> the file's), checked to use only our names."""
    columns = dict(columns or {})
    valid = REQUIRED_COLUMNS + SIGNAL_COLUMNS
    unknown = sorted(set(columns) - set(valid))
    if unknown:
        raise LogError(f"unknown column name(s) {unknown} to map; ours are {', '.join(valid)} "
                       f"(the file's names go on the right: e.g. x2=pos2)")
    return columns


def read_csv_table(path: Path) -> tuple[list[str], np.ndarray, str]:
    """Header, (rows, columns) values and the leading ``#`` comment lines of the CSV file at
    `path` (a log, or any numeric table such as a reference trajectory), every failure a
    LogError that says why."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise LogError(f"cannot read CSV log {str(path)!r}: {exc.strerror or exc}") from exc
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise LogError(f"CSV log {str(path)!r} is not UTF-8 text (byte {exc.start}: "
                       f"{raw[exc.start:exc.start + 1]!r}); is it a binary file?") from exc
    if "\x00" in text:
        line = text.count("\n", 0, text.index("\x00")) + 1
        raise LogError(f"CSV log {str(path)!r} holds NUL bytes (line {line}); is it a binary file?")
    all_lines = text.splitlines()
    n_comments = next((k for k, line in enumerate(all_lines) if not line.startswith("#")), len(all_lines))
    description = "\n".join(line[1:].strip() for line in all_lines[:n_comments])
    body = io.StringIO("\n" * n_comments + "\n".join(all_lines[n_comments:]), newline="")
    try:
        lines = [(k, row) for k, row in enumerate(csv.reader(body), start=1) if row]
    except csv.Error as exc:
        raise LogError(f"CSV log {str(path)!r} is not valid CSV: {exc}") from exc
    if not lines:
        raise LogError(f"CSV log {str(path)!r} is empty: it needs a header row (e.g. t,vm,xc,x2) and data rows")
    header = [h.strip() for h in lines[0][1]]
    duplicates = sorted({h for h in header if header.count(h) > 1})
    if duplicates:
        raise LogError(f"CSV log {str(path)!r} has duplicate column(s) {', '.join(duplicates)} in its header")
    if "" in header:
        raise LogError(f"CSV log {str(path)!r} has an empty name in its header (column {header.index('') + 1})")
    rows = lines[1:]
    if not rows:
        raise LogError(f"CSV log {str(path)!r} has a header ({', '.join(header)}) but no data rows")
    for line, row in rows:
        if len(row) != len(header):
            raise LogError(f"CSV log {str(path)!r}, line {line}: {len(row)} cells, but the header has {len(header)}")
    try:
        data = np.array([row for _, row in rows], dtype=float)
    except ValueError:
        line, row, j = next((line, row, j) for line, row in rows for j, cell in enumerate(row) if not _is_number(cell))
        raise LogError(f"CSV log {str(path)!r}, line {line}, column {header[j]!r}: {row[j]!r} is not a number") from None
    return header, data, description


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


#: Factors from a unit to SI, per kind of column; "counts" uses the encoder resolution.
UNIT_FACTORS = {
    "position": {"m": 1.0, "mm": 1e-3, "cm": 1e-2},
    "velocity": {"m/s": 1.0, "mm/s": 1e-3, "cm/s": 1e-2},
    "time": {"s": 1.0, "ms": 1e-3},
    "voltage": {"V": 1.0, "mV": 1e-3},
}
_KIND = {"t": "time", "vm": "voltage", "xc": "position", "x2": "position", "dxc": "velocity", "dx2": "velocity"}
_COUNTS = {"position": "counts", "velocity": "counts/s"}


def unit_scale(units: dict[str, str] | None, scale: dict[str, float] | None = None,
               resolution: float = ENCODER_RESOLUTION) -> dict[str, float]:
    """Factors to SI per column from `units`, unit names (e.g. ``{"xc": "mm", "x2": "counts"}``) and
    explicit factors (`scale`); naming a column in both is an error. `resolution` is m/count."""
    scale = dict(scale or {})
    valid = REQUIRED_COLUMNS + SIGNAL_COLUMNS
    for name in list(scale) + list(units or {}):
        if name not in valid:
            raise LogError(f"unknown column {name!r} in units/scale; valid: {', '.join(valid)}")
    for name, unit in (units or {}).items():
        if name in scale:
            raise LogError(f"column {name!r} is given both a unit and a scale factor; give one")
        kind = _KIND[name]
        factors = dict(UNIT_FACTORS[kind])
        if kind in _COUNTS:
            factors[_COUNTS[kind]] = resolution
        if unit not in factors:
            raise LogError(f"unknown unit {unit!r} for {name} ({kind}); valid: {', '.join(factors)}")
        scale[name] = factors[unit]
    return scale


def apply_scale(fields: dict[str, Any], scale: dict[str, float]) -> dict[str, Any]:
    """`fields` (column name -> array) with the columns named in `scale` multiplied by their factors."""
    return {k: (np.asarray(v, dtype=float) * scale[k] if k in scale else v) for k, v in fields.items()}
