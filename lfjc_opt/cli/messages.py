"""What a command says on standard error besides its errors: progress (silenced by ``--quiet``;
counted work as a tqdm bar on a terminal, or anywhere with ``--progress``) and warnings
(``lfjc-opt: warning: …``, never silenced)."""

from __future__ import annotations

import math
import sys
import threading
import time
from typing import Any, TextIO

#: Whether ``--quiet`` was given: progress and "wrote" notes are silenced (warnings and errors are not).
_QUIET = False
#: Whether ``--progress`` was given: counted work shows a bar even where standard error is not a terminal.
_BARS = False


def set_quiet(quiet: bool) -> None:
    """Silence (`quiet` True) or restore the progress messages of this command-line run."""
    global _QUIET  # noqa: PLW0603  (one CLI run per process)
    _QUIET = bool(quiet)


def set_bars(bars: bool) -> None:
    """Show counted work as a progress bar wherever standard error goes (`bars` True, ``--progress``),
    or only on a terminal (False, the default)."""
    global _BARS  # noqa: PLW0603  (one CLI run per process)
    _BARS = bool(bars)


def _is_terminal(stream: TextIO) -> bool:
    return hasattr(stream, "isatty") and stream.isatty()


def progress(message: str) -> None:
    """Report progress of a command: `message` on standard error (nothing under ``--quiet``)."""
    if not _QUIET:
        print(message, file=sys.stderr, flush=True)


def warn(message: str) -> None:
    """Print ``lfjc-opt: warning: <message>`` on standard error (even under ``--quiet``)."""
    print(f"lfjc-opt: warning: {message}", file=sys.stderr, flush=True)


class Progress:
    """One progress display on standard error for a command that may run over a second.

    Nothing shows during the first `delay` seconds (a quick command stays quiet); after that the
    current state shows whether or not the work reports anything: a heartbeat thread writes it
    (with the elapsed time) even while the work sits in one long call. On a terminal it is one
    status line, rewritten; elsewhere (a log file) a line at most every `interval` seconds when
    the state changes, and every ``6 interval`` when it does not. Counted work (`count`) shows as
    a tqdm bar (done/total, rate, time left, the state after it) on a terminal, or anywhere under
    ``--progress``. `close` (or leaving the ``with`` block) stops the heartbeat, ends the line and
    reports the elapsed time. Silent under ``--quiet``.

    Parameters
    ----------
    label
        What runs, e.g. ``"fit"``: the start of every line.
    delay, interval
        Seconds before the first display, and between lines when standard error is not a terminal.
    stream
        Where to write (standard error when None).
    start
        The state shown until the first `update` (e.g. ``"reading 3 logs"``).
    heartbeat
        Run the heartbeat thread (off: lines only from `update`).
    """

    def __init__(self, label: str, *, delay: float = 1.0, interval: float = 5.0, stream: TextIO | None = None,
                 start: str = "running", heartbeat: bool = True) -> None:
        self.label = label
        self.delay, self.interval = float(delay), float(interval)
        self._stream = stream
        self._start = time.monotonic()
        self._last = -math.inf
        self._shown = False
        self._text, self._written = start, ""
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._bar: Any = None
        if heartbeat and not _QUIET:
            self._thread = threading.Thread(target=self._beat, name=f"{label} progress", daemon=True)
            self._thread.start()

    @property
    def elapsed(self) -> float:
        """Seconds since the display was created."""
        return time.monotonic() - self._start

    def _out(self) -> TextIO:
        return self._stream if self._stream is not None else sys.stderr

    def _beat(self) -> None:
        while not self._stop.wait(0.25):
            self._show()

    def _show(self) -> None:
        """Write the current state if it is due (see the class)."""
        with self._lock:
            now = self.elapsed
            if _QUIET or now < self.delay or self._stop.is_set():
                return
            if self._bar is not None:
                self._bar.refresh()          # the bar's elapsed time and rate move on
                return
            stream, text = self._out(), self._text
            tty = _is_terminal(stream)
            since = now - self._last
            if tty and (text != self._written or since >= 1.0):
                stream.write(f"\r\x1b[K{self.label}: {text} ({now:.0f} s)")
            elif not tty and since >= (self.interval if text != self._written else 6.0 * self.interval):
                stream.write(f"{self.label}: {text} ({now:.0f} s)\n")
            else:
                return
            stream.flush()
            self._last, self._shown, self._written = now, True, text

    def update(self, text: str) -> None:
        """Make `text` (e.g. ``"iteration 4: cost 1.2e-3"``) the current state; shown if due."""
        self._text = text
        self._show()

    def __call__(self, text: str) -> None:
        """Same as `update` with `text`, so the display can be passed as a callback."""
        self.update(text)

    def count(self, done: int, total: int, text: str, unit: str = "it") -> None:
        """Show `text` after `done` of `total` pieces of work (each a `unit`, the bar's rate's), with
        the time left at the pace so far (e.g. ``"7/24 done, about 40 s left: ..."``)."""
        if not _QUIET and (_BARS or _is_terminal(self._out())):
            self._count_bar(done, total, text, unit)
            return
        left = f", about {self.elapsed * (total - done) / done:.0f} s left" if 0 < done < total else ""
        self.update(f"{done}/{total} done{left}: {text}")

    def _count_bar(self, done: int, total: int, text: str, unit: str) -> None:
        """`count` as a tqdm bar, made at the first count once `delay` has passed."""
        self._text = f"{done}/{total} done: {text}"            # the status line until the bar shows
        with self._lock:
            if self._bar is None and self.elapsed < self.delay:
                return
            if self._bar is None:
                from tqdm import tqdm  # noqa: PLC0415  (only counted work on a terminal needs it)

                if self._shown and _is_terminal(self._out()):
                    self._out().write("\r\x1b[K")          # the status line gives way to the bar
                self._bar = tqdm(total=total, initial=done, unit=unit, desc=self.label, file=self._out(),
                                 dynamic_ncols=True, leave=True)
            self._bar.total = total
            self._bar.n = done
            self._bar.set_postfix_str(text, refresh=False)
            self._bar.refresh()

    def close(self) -> None:
        """Stop the heartbeat and end the display: on a terminal, finish its line with the elapsed time."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        with self._lock:
            if self._bar is not None:
                self._bar.close()
                self._bar = None
                self._shown = False
            if self._shown and not _QUIET:
                stream = self._out()
                if hasattr(stream, "isatty") and stream.isatty():
                    stream.write(f"\r\x1b[K{self.label}: done in {self.elapsed:.1f} s\n")
                    stream.flush()
            self._shown = False

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
