"""A rig's lab set: every recording of one rig in one TOML file, each with how to read it and
what it is for.

    [rig]
    params = "lab"                       # optional: a preset or a rig file, the fit's start
    free = ["Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2"]   # optional: what a fit frees
    prior = "lab"                        # optional: a preset or a rig file as a Gaussian prior (MAP)

    [[log]]
    path = "2-2/2_2_0-265.mat"           # relative to this file's folder
    columns = {t = "t_exp", vm = "u", xc = "x1", x2 = "x2"}
    units = {xc = "mm", x2 = "mm"}
    role = "train"                       # "train" (fitted, held out in turn) or "test" (scored apart)
    group = "cart-2 loop"                # optional: the folds of a cross-validation hold out whole groups
    name = "2-2"                         # optional: the run's name in tables (default: the file's stem)

A velocity run gives ``columns = {t = "t", vm = "u", dxc = "v1", dx2 = "v2"}`` and
``units = {dxc = "mm/s", dx2 = "mm/s"}``; optional ``start`` and ``stop`` (s) trim a log.
``kind = "sine"`` (default ``"time"``) marks a sine run that enters a fit as frequency-response
points (its gain and phase per output at its frequency, with their variance), never as a time
series: it is a ``"train"`` log, in every fit and never scored.
Logs at another sample rate than the set's first are resampled to it, with a note.
:func:`read_lab_set` checks every entry before anything is read and names the entry at fault.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lfjc_opt.errors import LogError
from lfjc_opt.io.log import SIGNAL_COLUMNS, Log
from lfjc_opt.io.readers import read_log

__all__ = ["LabSet", "LabLog", "LabSetError", "read_lab_set"]

#: What a log of the set is for: fitted (and held out in turn by a cross-validation), or scored apart.
ROLES = ("train", "test")
#: How a log enters a fit: as a time series, or (a sine run) as frequency-response points.
KINDS = ("time", "sine")
_KEYS = {"path", "columns", "units", "role", "group", "name", "start", "stop", "kind"}
_UNIT_OF = {"t": ("s", "ms"), "vm": ("V", "mV"), "xc": ("m", "mm", "cm", "counts"), "x2": ("m", "mm", "cm", "counts"),
            "dxc": ("m/s", "mm/s", "counts/s"), "dx2": ("m/s", "mm/s", "counts/s")}


class LabSetError(LogError):
    """A lab-set file or one of its entries that cannot be read: the message names the entry."""


@dataclass(frozen=True)
class LabLog:
    """One recording of a lab set.

    Attributes
    ----------
    log : Log
        The recording, read from `path`.
    path : pathlib.Path
        Its file.
    role : str
        ``"train"`` (fitted, and held out in turn by a cross-validation) or ``"test"`` (scored apart).
    group : str
        Its group for cross-validation (the run's own name when the set gives none).
    kind : str
        ``"time"`` (fitted as a time series) or ``"sine"`` (a sine run, fitted as
        frequency-response points).
    """

    log: Log
    path: Path
    role: str
    group: str
    kind: str = "time"


@dataclass(frozen=True)
class LabSet:
    """A rig's recordings, as a lab-set file lists them.

    Attributes
    ----------
    logs : tuple of LabLog
        The recordings, in the file's order.
    params : str or None
        The rig named by its ``[rig]`` table: a preset's name or a path resolved against the
        file's folder; None when absent.
    path : pathlib.Path
        The file it came from.
    notes : tuple of str
        The notes made reading it (resampled logs).
    free : tuple of str or None
        The parameters a fit of the set frees; None when the set names none.
    prior : str or None
        The nominal model its fits take as a Gaussian prior: a preset's name or a resolved
        path; None for none.
    """

    logs: tuple[LabLog, ...]
    params: str | None
    path: Path
    notes: tuple[str, ...] = ()
    free: tuple[str, ...] | None = None
    prior: str | None = None

    def role(self, role: str) -> list[Log]:
        """The time-domain logs of `role` (not the sine runs), in the file's order.

        Parameters
        ----------
        role : str
            ``"train"`` or ``"test"``.

        Returns
        -------
        list of Log
            The logs of that role (empty when none).
        """
        return [entry.log for entry in self.logs if entry.role == role and entry.kind == "time"]

    @property
    def train(self) -> list[Log]:
        """The logs fitted (a cross-validation holds out those with positions in turn)."""
        return self.role("train")

    @property
    def sines(self) -> list[Log]:
        """The sine runs (``kind = "sine"``): fitted as frequency-response points, never scored."""
        return [entry.log for entry in self.logs if entry.kind == "sine"]

    @property
    def test(self) -> list[Log]:
        """The logs scored apart, never used to fit or to choose."""
        return self.role("test")

    def groups(self, logs: list[Log]) -> list[str]:
        """The group label of each of `logs`.

        Parameters
        ----------
        logs : list of Log
            Logs of this set (the same objects).

        Returns
        -------
        list of str
            The group of each, in order.
        """
        by_id = {id(entry.log): entry.group for entry in self.logs}
        return [by_id[id(log)] for log in logs]


def _table(value: Any, key: str, where: str) -> dict[str, str]:
    if not isinstance(value, Mapping) or not all(isinstance(v, str) for v in value.values()):
        raise LabSetError(f"{where}: '{key}' must be a table of names, e.g. {{xc = \"x1\"}}, got {value!r}")
    return {str(k): v for k, v in value.items()}


def _entry(raw: Any, index: int, folder: Path) -> tuple[Path, dict[str, Any]]:
    """The checked fields of the `index`-th ``[[log]]`` table `raw` and its resolved path."""
    where = f"[[log]] #{index + 1}"
    if not isinstance(raw, Mapping):
        raise LabSetError(f"{where} must be a table, got {type(raw).__name__}")
    unknown = sorted(set(raw) - _KEYS)
    if unknown:
        raise LabSetError(f"{where}: unknown key(s) {unknown}; valid: {', '.join(sorted(_KEYS))}")
    for key in ("path", "columns", "role"):
        if key not in raw:
            raise LabSetError(f"{where}: missing '{key}'")
    if not isinstance(raw["path"], str) or not raw["path"]:
        raise LabSetError(f"{where}: 'path' must be a file name, got {raw['path']!r}")
    where = f"{where} ({raw['path']})"
    path = (folder / raw["path"]).resolve()
    if not path.is_file():
        raise LabSetError(f"{where}: no such file {str(path)!r}")
    if raw["role"] not in ROLES:
        raise LabSetError(f"{where}: 'role' must be one of {', '.join(ROLES)}, got {raw['role']!r}")
    kind = raw.get("kind", "time")
    if kind not in KINDS:
        raise LabSetError(f"{where}: 'kind' must be one of {', '.join(KINDS)}, got {kind!r}")
    if kind == "sine" and raw["role"] != "train":
        raise LabSetError(f"{where}: a sine run (kind = \"sine\") enters every fit as frequency-response points "
                          f"and is never scored: its role must be \"train\", got {raw['role']!r}")
    columns = _table(raw["columns"], "columns", where)
    units = _table(raw.get("units", {}), "units", where)
    bad = sorted(set(columns) - set(SIGNAL_COLUMNS) - {"t", "vm"})
    if bad:
        raise LabSetError(f"{where}: unknown signal(s) {bad} in 'columns'; ours: t, vm, {', '.join(SIGNAL_COLUMNS)}")
    if "vm" not in columns or not set(columns) & set(SIGNAL_COLUMNS):
        raise LabSetError(f"{where}: 'columns' must name the command vm and at least one of "
                          f"{', '.join(SIGNAL_COLUMNS)} (a log with only a command determines nothing)")
    for signal, unit in units.items():
        if signal not in columns and signal != "t":
            raise LabSetError(f"{where}: 'units' gives {signal!r}, which 'columns' does not name")
        if unit not in _UNIT_OF.get(signal, ()):
            raise LabSetError(f"{where}: unit {unit!r} does not fit {signal!r}; valid: {', '.join(_UNIT_OF[signal])}")
    for key in ("group", "name"):
        if key in raw and (not isinstance(raw[key], str) or not raw[key]):
            raise LabSetError(f"{where}: '{key}' must be a non-empty string, got {raw[key]!r}")
    for key in ("start", "stop"):
        if key in raw and (isinstance(raw[key], bool) or not isinstance(raw[key], (int, float))):
            raise LabSetError(f"{where}: '{key}' must be a time in s, got {raw[key]!r}")
    return path, {**raw, "columns": columns, "units": units, "kind": kind}


def read_lab_set(path: str | Path) -> LabSet:
    """Read the lab-set file `path` (TOML, see the module) and every log it names.

    Parameters
    ----------
    path : str or pathlib.Path
        The lab-set file.

    Returns
    -------
    LabSet
        Its logs, rig and notes.

    Raises
    ------
    LabSetError
        An unreadable file or TOML, no ``[[log]]`` entry, an entry with a missing file, an
        unknown key, column, role or kind, a sine run not for training, a unit that does not fit its column, a log with only a
        command, the same recording twice, no log to fit, or a log that cannot be read (the
        reader's message, with the entry).
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise LabSetError(f"lab set {str(path)!r}: cannot read it ({exc.strerror or exc})") from exc
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise LabSetError(f"lab set {str(path)!r} is not valid TOML: {exc}") from exc
    unknown = sorted(set(data) - {"rig", "log"})
    if unknown:
        raise LabSetError(f"lab set {str(path)!r}: unknown table(s) {unknown}; valid: rig, log")
    entries = data.get("log")
    if not isinstance(entries, list) or not entries:
        raise LabSetError(f"lab set {str(path)!r} names no log: add [[log]] tables")
    folder = path.resolve().parent
    rig = data.get("rig", {})
    if not isinstance(rig, Mapping) or set(rig) - {"params", "free", "prior"} \
            or not all(isinstance(rig.get(k, ""), str) for k in ("params", "prior")):
        raise LabSetError(f"lab set {str(path)!r}: [rig] takes params = a preset's name or a rig file, "
                          "free = a list of parameter names, and prior = a preset's name or a rig file")
    free = rig.get("free")
    if free is not None and (not isinstance(free, list) or not free or not all(isinstance(n, str) and n for n in free)):
        raise LabSetError(f"lab set {str(path)!r}: [rig] free must be a list of parameter names, got {free!r}")
    params, prior = rig.get("params"), rig.get("prior")
    if params is not None and (folder / params).is_file():
        params = str((folder / params).resolve())
    if prior is not None and (folder / prior).is_file():
        prior = str((folder / prior).resolve())
    checked = [_entry(raw, i, folder) for i, raw in enumerate(entries)]
    seen: dict[tuple[Path, tuple[tuple[str, str], ...]], int] = {}
    for i, (file, raw) in enumerate(checked):
        key = (file, tuple(sorted(raw["columns"].items())))
        if key in seen:
            raise LabSetError(f"[[log]] #{i + 1} ({raw['path']}) reads the same recording as [[log]] #{seen[key] + 1}: "
                              "each run counts once")
        seen[key] = i
    if not any(raw["role"] == "train" for _, raw in checked):
        raise LabSetError(f"lab set {str(path)!r} has no log with role = \"train\": nothing to fit")
    if not any(raw["role"] == "train" and raw["kind"] == "time" for _, raw in checked):
        raise LabSetError(f"lab set {str(path)!r} has only sine runs to train on: they add frequency-response "
                          "points to a fit of time-domain logs (kind = \"time\"), and there is none")
    logs: list[LabLog] = []
    notes: list[str] = []
    for i, (file, raw) in enumerate(checked):
        where = f"[[log]] #{i + 1} ({raw['path']})"
        try:
            log = read_log(file, columns=raw["columns"], units=raw["units"] or None)
            if "start" in raw or "stop" in raw:
                log = log.trim(raw.get("start"), raw.get("stop"))
            name = raw.get("name") or log.name or file.stem
            log = dataclasses.replace(log, name=name)
            if logs and abs(log.Ts - logs[0].log.Ts) > 1e-9 * logs[0].log.Ts:
                notes.append(f"{name}: resampled from {log.Ts:g} s to the set's {logs[0].log.Ts:g} s")
                log = log.resample(logs[0].log.Ts)
        except LogError as exc:
            raise LabSetError(f"{where}: {exc}") from exc
        logs.append(LabLog(log, file, raw["role"], raw.get("group") or name, raw["kind"]))
    names = [entry.log.name for entry in logs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise LabSetError(f"lab set {str(path)!r}: the run name(s) {twice} repeat; give each [[log]] a 'name'")
    return LabSet(tuple(logs), params, path, tuple(notes), None if free is None else tuple(free), prior)
