"""Safe output files: written atomically, never over an input, checked before the work starts.

Every file the toolkit writes (parameter JSON, CSV and ``.mat`` logs, figures, result JSON)
goes through :func:`atomic_open` (a set of files meant to be read together through
:func:`atomic_folder`): the data is written to a temporary file in the target's
folder, flushed to disk, then renamed over the target with ``os.replace``. A reader sees the
old file or the new one, never a half-written one, and a full disk leaves the old file intact.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import secrets
import shutil
import stat
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

from lfjc_opt.errors import LfjcError, OutputError

#: Suffix of JSON outputs.
JSON_SUFFIXES = (".json",)
#: Significant digits of the numbers in CSV outputs: more than any clock, encoder or converter of
#: the rig resolves (a time of 9999.999 s, a position to 1e-9 of its value), and none of the
#: binary noise 17 digits print (0.0030000000000000001).
CSV_DIGITS = 9


def csv_cell(value: Any) -> Any:
    """`value` as a CSV cell: a float to :data:`CSV_DIGITS` significant digits, never ``-0``;
    anything else unchanged."""
    if isinstance(value, (float, np.floating)):
        return f"{float(value) + 0.0:.{CSV_DIGITS}g}"
    return value


def write_csv_rows(fh: IO, data: Any) -> None:
    """Write the rows of the numbers `data` (N, k) to the open text file `fh`, comma-separated,
    each to :data:`CSV_DIGITS` significant digits, without negative zeros."""
    np.savetxt(fh, np.asarray(data, dtype=float) + 0.0, delimiter=",", fmt=f"%.{CSV_DIGITS}g")


def _create_beside(target: Path) -> tuple[int, Path]:
    """A new, empty file of a unique name in `target`'s folder, opened for writing: its file
    descriptor and path. It is created with mode 0o666 less the process's umask, as ``open``
    would create `target` itself (the umask is applied by the system, never read or changed)."""
    while True:
        tmp = target.parent / f".{target.name}.{secrets.token_hex(6)}.tmp"
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666), tmp
        except FileExistsError:
            continue


def _writable_target(path: str | Path) -> Path:
    """The file a write to `path` must replace: the target of a symbolic link (the link stays),
    else `path`.

    Raises
    ------
    OutputError
        When that file exists and is read-only (no write permission bit): replacing it by a
        rename would bypass the protection.
    """
    target = Path(os.path.realpath(path)) if os.path.islink(path) else Path(path)
    try:
        mode = target.stat().st_mode
    except OSError:
        return target
    if stat.S_ISREG(mode) and not mode & 0o222:
        raise OutputError(f"{str(path)!r} is read-only; refusing to replace it (make it writable first)")
    return target


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "w", *, newline: str | None = None) -> Iterator[IO]:
    """Open a temporary file beside `path` for writing; on a clean exit it replaces `path`.

    The temporary file is flushed and fsync'ed and renamed over `path` (``os.replace``, atomic
    on POSIX and Windows). It gets the permissions of the file it replaces, or those a new file
    gets (0o666 less the umask, which is never changed, so other threads are unaffected). When
    `path` is a symbolic link, its target is written and the link kept. On any error the
    temporary file is removed, `path` is left as it was, and the error propagates; an error
    of the system that names no file is raised again naming `path` (e.g. a full disk).

    Parameters
    ----------
    path
        The file to write.
    mode
        ``"w"`` (text, UTF-8) or ``"wb"`` (binary).
    newline
        As for :func:`open` in text mode.

    Raises
    ------
    OutputError
        When `mode` is not a write mode, or `path` is a read-only file.
    OSError
        When the folder is missing or not writable, or the disk is full.
    """
    if mode not in ("w", "wb"):
        raise OutputError(f"atomic_open writes with mode 'w' or 'wb', got {mode!r}")
    target = _writable_target(path)
    fd, tmp = _create_beside(target)
    try:
        with contextlib.suppress(FileNotFoundError):
            os.chmod(tmp, stat.S_IMODE(target.stat().st_mode))
        if mode == "wb":
            fh: IO = os.fdopen(fd, "wb")
        else:
            fh = os.fdopen(fd, "w", encoding="utf-8", newline=newline)
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.filename is None and exc.errno is not None:
            raise OSError(exc.errno, exc.strerror, str(path)) from exc
        raise


def _new_folder(parent: Path, name: str, suffix: str) -> Path:
    """A new, empty folder of a unique name in `parent`, with the permissions a new folder gets
    (0o777 less the umask, applied by the system)."""
    while True:
        path = parent / f".{name}.{secrets.token_hex(6)}.{suffix}"
        try:
            os.mkdir(path, 0o777)
            return path
        except FileExistsError:
            continue


@contextlib.contextmanager
def atomic_folder(path: str | Path) -> Iterator[Path]:
    """A new folder beside `path` to write a set of files into; on a clean exit it takes the
    place of the folder `path` as a whole (a previous one is moved aside and removed).

    A reader sees the previous set of files or the new one, never a mix of two runs nor a
    file left over from an earlier one. Of two writers that finish together, one set is left
    whole. A symbolic link `path` is followed (its target is replaced, the link kept). On any
    error the new folder is removed and `path` is left as it was.

    Raises
    ------
    OSError
        When the parent folder is missing or not writable.
    """
    target = Path(os.path.realpath(path))
    staging = _new_folder(target.parent, target.name, "tmp")
    try:
        yield staging
        while True:
            try:
                os.rename(staging, target)  # replaces an absent or empty folder
                break
            except OSError as exc:
                if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                    raise
            old = _new_folder(target.parent, target.name, "old")
            try:
                os.rename(target, old)      # onto the empty `old`: the previous set goes aside whole
            except FileNotFoundError:       # another writer moved it meanwhile: try again
                pass
            finally:
                shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write the string `text` (UTF-8) to `path` atomically (see :func:`atomic_open`)."""
    with atomic_open(path, "w") as fh:
        fh.write(text)


def write_figure(fig: Any, path: str | Path, dpi: int = 120) -> None:
    """Save the matplotlib Figure `fig` to `path` atomically, in the format its suffix names,
    at `dpi` dots per inch.

    Raises
    ------
    OutputError
        When the suffix names no format matplotlib writes (the message lists them).
    """
    fmt = Path(path).suffix.lstrip(".").lower()
    if fmt not in figure_formats():
        raise OutputError(f"figure {str(path)!r}: unsupported format {Path(path).suffix or '(no suffix)'!r}; "
                          f"supported: {', '.join('.' + f for f in figure_formats())}")
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format=fmt, dpi=dpi)


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether the paths `a` and `b` name the same file (resolved; links and ``..`` followed)."""
    pa, pb = Path(a), Path(b)
    if pa.exists() and pb.exists():
        return os.path.samefile(pa, pb)
    return pa.resolve() == pb.resolve()


def figure_formats() -> tuple[str, ...]:
    """Suffixes (without the dot) of the figure formats matplotlib can write, e.g. png, pdf, svg."""
    from matplotlib.backend_bases import FigureCanvasBase  # noqa: PLC0415  (matplotlib is slow to import)

    return tuple(sorted(FigureCanvasBase.get_supported_filetypes()))


def check_output(path: str | Path, *, inputs: Iterable[str | Path] = (), suffixes: Iterable[str] | None = None,
                 what: str = "output") -> bool:
    """Check, before any work, that `path` can be written as an output; return whether it exists.

    Parameters
    ----------
    path
        The output file.
    inputs
        Files the command reads: `path` must be none of them.
    suffixes
        The accepted suffixes (with the dot, lower case), or None for any.
    what
        What the file is, for the messages (e.g. ``"--plot"``).

    Raises
    ------
    OutputError
        When `path` is empty, is one of the `inputs`, has an unsupported suffix (the message
        lists the supported ones), is a folder or a read-only file, or its folder does not
        exist or is not writable.
    """
    if not str(path):
        raise OutputError(f"{what} is empty: give a file name")
    target = Path(path)
    for source in inputs:
        if same_file(target, source):
            raise OutputError(f"{what} {str(path)!r} is one of the input files; refusing to write over it")
    if suffixes is not None:
        allowed = tuple(suffixes)
        if target.suffix.lower() not in allowed:
            raise OutputError(f"{what} {str(path)!r}: unsupported format {target.suffix or '(no suffix)'!r}; "
                              f"supported: {', '.join(allowed)}")
    if target.is_dir():
        raise OutputError(f"{what} {str(path)!r} is a folder, not a file")
    try:
        folder = _writable_target(target).parent
    except OutputError as exc:
        raise OutputError(f"{what} {exc}") from None
    if not folder.is_dir():
        raise OutputError(f"{what} {str(path)!r}: folder {str(folder)!r} does not exist")
    if not os.access(folder, os.W_OK):
        raise OutputError(f"{what} {str(path)!r}: folder {str(folder)!r} is not writable")
    return target.exists()


def read_json(path: str | Path, what: str, error: type[LfjcError]) -> Any:
    """The JSON value in the file `path` (UTF-8, a byte-order mark allowed), read strictly; `what`
    names the file in messages ("parameter file", "fit file", …).

    Raises
    ------
    error
        When the file cannot be read, is not UTF-8 text, is not valid JSON, gives a key twice in
        one object (naming it: readers differ on which one counts), holds ``NaN`` or
        ``Infinity`` (not JSON numbers), or nests deeper than Python can read.
    """
    try:
        text = Path(path).read_bytes().decode("utf-8-sig")
    except OSError as exc:
        raise error(f"cannot read {what} {str(path)!r}: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise error(f"{what} {str(path)!r} is not UTF-8 text (byte {exc.start}: "
                    f"{exc.object[exc.start:exc.start + 1]!r}); is it a JSON file?") from exc

    def unique(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        obj: dict[str, Any] = {}
        for key, value in pairs:
            if key in obj:
                raise error(f"{what} {str(path)!r} gives the key {key!r} twice in one object; give it once")
            obj[key] = value
        return obj

    def constant(name: str) -> float:
        raise error(f"{what} {str(path)!r} holds {name}, which is not a JSON number; give a number "
                    "(or null where the file allows none)")

    try:
        return json.loads(text, object_pairs_hook=unique, parse_constant=constant)
    except json.JSONDecodeError as exc:
        raise error(f"{what} {str(path)!r} is not valid JSON: {exc}") from exc
    except RecursionError:
        raise error(f"{what} {str(path)!r} nests its values too deeply to read (over "
                    f"{sys.getrecursionlimit()} levels)") from None
