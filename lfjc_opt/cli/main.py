"""The ``lfjc-opt`` command line: each package registers its own subcommands."""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
import sys
import warnings
from collections.abc import Iterator
from importlib.metadata import entry_points
from typing import Any

from lfjc_opt import __version__
from lfjc_opt.cli.messages import set_bars, set_quiet, warn
from lfjc_opt.cli.outputs import check_output_files, note_replaced
from lfjc_opt.errors import LfjcError

#: Entry-point group whose ``register(subparsers)`` functions add the subcommands, in the
#: order of their names; each package declares its own in ``pyproject.toml``, so this module
#: names none of them.
COMMAND_GROUP = "lfjc_opt.commands"


class _DefaultsFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Help that shows each option's default, unless it is None/False or the help names it."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default in (None, False, argparse.SUPPRESS) or "default" in (action.help or ""):
            return action.help
        return super()._get_help_string(action)


class CommandParser(argparse.ArgumentParser):
    """A subcommand's parser: defaults shown in ``--help``, an option given by its full name only
    (``--fre`` is not taken for ``--free``), and an argument it does not know is an error printed
    with this subcommand's usage (not the top level's).

    Parameters
    ----------
    *args, **kwargs
        As for `argparse.ArgumentParser`; the help formatter defaults to one showing defaults.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _DefaultsFormatter)
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> tuple[argparse.Namespace, list[str]]:
        """Parse `args` into `namespace` as argparse does; leftovers are this subcommand's error."""
        parsed, extras = super().parse_known_args(args, namespace)
        if extras:
            self.error(f"unrecognized arguments: {' '.join(extras)}")
        return parsed, extras


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every package's subcommands, each with ``--quiet`` and ``--progress``."""
    parser = argparse.ArgumentParser(
        prog="lfjc-opt", allow_abbrev=False,
        description="Parameter estimation and MPC for the Quanser IP02 + LFJC-E flexible joint cart.",
        epilog="Logs are CSV (header t,vm,xc,x2,...) or MATLAB .mat files; all values in SI units "
               "(m, s, V, N/m, N·s/m, kg) unless --units says otherwise. Outputs are written atomically, "
               "never over an input; an existing file is replaced with a note on stderr.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=CommandParser)
    commands = entry_points(group=COMMAND_GROUP)
    if not commands:
        raise LfjcError(f"no subcommands are registered under the entry-point group {COMMAND_GROUP!r}: "
                        "install the package (pip install -e .) rather than running it from a source tree")
    for command in sorted(commands, key=lambda entry: entry.name):
        command.load()(sub)
    for command in sub.choices.values():
        command.add_argument("-q", "--quiet", action="store_true", help="no progress messages on stderr")
        command.add_argument("--progress", action="store_true",
                             help="progress bars of counted work (cross-validation folds, robustness rigs) on stderr "
                             "even when it is not a terminal (on a terminal they always show)")
    return parser


#: A value that starts like a negative number (``-1``, ``-1,0``, ``-.5:2``, ``-1e-3``), which
#: argparse would take for an option.
_NEGATIVE_VALUE = re.compile(r"^-\.?\d[\d.eE+\-,:%]*$")


def join_negative_values(argv: list[str]) -> list[str]:
    """`argv` with each long option followed by a value that looks like a negative number
    (or a list of them, ``--coulomb -1,0``) joined into one item (``--coulomb=-1,0``), so that
    argparse reads it as the option's value and the option's own check judges it."""
    out: list[str] = []
    for item in argv:
        previous = out[-1] if out else ""
        if _NEGATIVE_VALUE.match(item) and previous.startswith("--") and "=" not in previous and previous != "--":
            out[-1] = f"{previous}={item}"
        else:
            out.append(item)
    return out


class _OnceEach:
    """``warnings.showwarning`` for the CLI: each distinct message once, as ``lfjc-opt: warning: …``
    (without the file and line of the code that raised it)."""

    def __init__(self) -> None:
        self.shown: set[str] = set()

    def __call__(self, message: Warning | str, category: type[Warning], filename: str, lineno: int,
                 file: Any = None, line: str | None = None) -> None:
        text = str(message)
        if text not in self.shown:
            self.shown.add(text)
            warn(text)


class _ClosedOutput(io.TextIOBase):
    """Standard output of a process started without one (its descriptor closed, so Python has
    none): counts the characters a command prints, which go nowhere."""

    def __init__(self) -> None:
        super().__init__()
        self.lost = 0

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        self.lost += len(text)
        return len(text)


@contextlib.contextmanager
def _console() -> Iterator[_ClosedOutput | None]:
    """Standard output and error as a command writes them: a character their encoding lacks
    (``V·s²/m`` under ``PYTHONIOENCODING=ascii``) written as a backslash escape, not an error;
    a closed standard output replaced by a :class:`_ClosedOutput` (yielded; None otherwise).
    Both are restored afterwards."""
    closed = _ClosedOutput() if sys.stdout is None else None
    if closed is not None:
        sys.stdout = closed
    handlers = []
    for stream in (sys.stdout, sys.stderr):
        if isinstance(stream, io.TextIOWrapper) and stream.errors == "strict":
            stream.reconfigure(errors="backslashreplace")
            handlers.append(stream)
    try:
        yield closed
    finally:
        for stream in handlers:
            with contextlib.suppress(ValueError, OSError):  # closed meanwhile, or a reader gone
                stream.reconfigure(errors="strict")
        if closed is not None:
            sys.stdout = None


def main(argv: list[str] | None = None) -> int:
    """Run the CLI on `argv` (sys.argv when None); bad input prints ``lfjc-opt: error: …`` on stderr and returns 2.

    Output paths are checked before the command starts; warnings print as ``lfjc-opt: warning: …``,
    each distinct one once. What the terminal's encoding cannot show is printed as backslash
    escapes; a command whose standard output is closed and that printed something returns 2
    saying its output was lost.
    """
    with _console() as closed:
        code = _run(argv)
        if closed is not None and closed.lost:
            print(f"lfjc-opt: error: standard output is closed: what the command printed ({closed.lost} characters) "
                  "was lost; redirect it to a file (> out.txt) or to /dev/null", file=sys.stderr)
            return 2
        return code


def _run(argv: list[str] | None) -> int:
    """`main` within the console it sets up."""
    args = build_parser().parse_args(join_negative_values(sys.argv[1:] if argv is None else list(argv)))
    set_quiet(args.quiet)
    set_bars(args.progress)
    existing: dict[str, tuple[int, int]] = {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            warnings.showwarning = _OnceEach()
            existing = check_output_files(args)
            return int(args.func(args) or 0)
    except BrokenPipeError:  # the reader (e.g. `head`) left: no error message, no traceback at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except (LfjcError, OSError) as exc:
        print(f"lfjc-opt: error: {exc}", file=sys.stderr)
        return 2
    finally:
        note_replaced(existing)
        set_quiet(False)
        set_bars(False)


if __name__ == "__main__":
    sys.exit(main())
