"""Every command and Python snippet in the README and the documentation pages runs as written,
in order, in one scratch folder, and prints what the page shows.

The pages run in reading order: the README, then ``docs/index.md`` and the pages of its tables of
contents, depth first (a page may use what an earlier one made: ``fitted.json``, ``soft.json``).
A block that one page repeats from an earlier one word for word (the README's example is the
getting-started page's) runs once.

``console`` blocks: lines starting with ``$ `` are commands (run with the shell; a line ending
in ``\\`` goes on on the next), the lines under one are what it prints (standard output and
error, in order). Each shown line must
appear, in order, in what the command prints: the same words, and every number equal within
:data:`REL_TOL` or two units of the last digit the page prints. A ``…`` in place of a number
matches any number (run times, which depend on the machine). ``python`` blocks run in one
shared namespace. The set-up commands (``make demo``, ``make test``) are what CI and
`test_demo` run, so they are skipped here. Commands on the real recordings (paths under
``../shared/data/real/``, beside the checkout) run in ``test_readme_real.py``, skipped with the reason
where the recordings are absent.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"^```(\w+)\n(.*?)^```", re.S | re.M)
SKIP = ("make demo", "make test", "make bench", "make docs", "make notebooks", "git clone", "cd lfjc-opt")
#: Commands that read the real recordings name them by this path (relative to the checkout), or
#: through a lab set of the repository's (whose paths lead there).
REAL = "../shared/data/real/"
LAB_SETS = "docs/labsets/"


def on_real_recordings(command: str) -> bool:
    """Whether `command` reads the real recordings (directly or through a shipped lab set)."""
    return REAL in command or LAB_SETS in command
#: Relative tolerance on a printed number.
REL_TOL = 0.01
NUMBER = re.compile(r"…|[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


#: A MyST table of contents: its entries are page names relative to the page, one per line.
TOCTREE = re.compile(r"^```\{toctree\}\n(.*?)^```", re.S | re.M)


def pages() -> list[Path]:
    """The README, then the documentation pages in reading order (the tables of contents, depth first)."""
    order = [ROOT / "README.md"]

    def walk(page: Path) -> None:
        order.append(page)
        for body in TOCTREE.findall(page.read_text()):
            for entry in (line.strip() for line in body.splitlines()):
                child = page.parent / f"{entry}.md"
                if entry and not entry.startswith(":") and child.is_file():
                    walk(child)

    walk(ROOT / "docs" / "index.md")
    return order


def _blocks(page: Path) -> list[tuple[str, str]]:
    return BLOCK.findall(page.read_text())


def _console_commands(body: str) -> list[tuple[str, list[str]]]:
    """Every ``$ `` command of one console block with the output lines shown under it."""
    found: list[tuple[str, list[str]]] = []
    going_on = False
    for line in body.splitlines():
        if going_on:
            found[-1] = (found[-1][0][:-1] + " " + line.strip(), [])
        elif line.startswith("$ "):
            found.append((line[2:], []))
        elif found and line.strip():
            found[-1][1].append(line)
        going_on = (line.startswith("$ ") or going_on) and line.endswith("\\")
    return found


def _steps() -> list[tuple[str, Path, str | tuple[str, list[str]]]]:
    """What the pages run, in order, each block or command once: ``("python", page, code)`` and
    ``("console", page, (command, shown))``."""
    steps: list = []
    seen: set = set()
    for page in pages():
        for kind, body in _blocks(page):
            items = [body] if kind == "python" else _console_commands(body) if kind == "console" else []
            for item in items:
                key = (kind, item if kind == "python" else item[0])
                if key not in seen:
                    seen.add(key)
                    steps.append((kind, page, item))
    return steps


def page_commands() -> list[tuple[str, list[str]]]:
    """Every ``$ `` command of the pages' console blocks, once, with the output lines shown under it."""
    return [item for kind, _, item in _steps() if kind == "console"]


def run_shown(command: str, shown: list[str], cwd: Path) -> str | None:
    """Run `command` in `cwd`; what is wrong with its output (None when it prints `shown`)."""
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
               MPLBACKEND="Agg", PYTHONUNBUFFERED="1", LFJC_REPO=str(ROOT))
    proc = subprocess.run(command, shell=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, env=env, cwd=cwd)
    if proc.returncode != 0:
        pytest.fail(f"documented command failed ({proc.returncode}): {command}\n{proc.stdout}")
    missing = missing_lines(shown, proc.stdout.splitlines())
    if not missing:
        return None
    return (f"$ {command}\n  shown but not printed:\n    " + "\n    ".join(missing)
            + "\n  printed:\n    " + "\n    ".join(proc.stdout.splitlines()))


def _skeleton(line: str) -> tuple[str, list[str]]:
    """`line` with its numbers replaced by ``#`` and blanks collapsed, and the numbers."""
    numbers = NUMBER.findall(line)
    return " ".join(NUMBER.sub("#", line).split()), numbers


def _close(shown: str, printed: str) -> bool:
    if shown == "…":
        return True
    a, b = float(shown), float(printed)
    digits = shown.lower().split("e")[0]
    exponent = int(shown.lower().split("e")[1]) if "e" in shown.lower() else 0
    last = 10.0 ** (exponent - (len(digits.split(".")[1]) if "." in digits else 0))
    return math.isclose(a, b, rel_tol=REL_TOL) or abs(a - b) <= 2 * last


def _matches(shown: str, printed: str) -> bool:
    s_text, s_numbers = _skeleton(shown)
    p_text, p_numbers = _skeleton(printed)
    return s_text == p_text and len(s_numbers) == len(p_numbers) and all(map(_close, s_numbers, p_numbers))


def missing_lines(shown: list[str], printed: list[str]) -> list[str]:
    """The lines of `shown` that do not appear, in order, in `printed` (see the module docstring)."""
    missing, at = [], 0
    for line in shown:
        hit = next((i for i in range(at, len(printed)) if _matches(line, printed[i])), None)
        if hit is None:
            missing.append(line)
        else:
            at = hit + 1
    return missing


def test_the_comparison_catches_a_changed_figure():
    printed = ["Ks = 160.18 N/m, Beq2 = 1.10251 N·s/m", "fit: 2 iterations, 0.0213 s"]
    assert missing_lines(["Ks = 160.18 N/m, Beq2 = 1.1025 N·s/m", "fit: 2 iterations, … s"], printed) == []
    assert missing_lines(["Ks = 158.0 N/m, Beq2 = 1.10251 N·s/m"], printed)          # a different number
    assert missing_lines(["Ks = 160.18 N/m, Beq2 = 1.10251 N·s/m (clamped)"], printed)   # different words
    assert missing_lines(["fit: 2 iterations, … s", "Ks = 160.18 N/m, Beq2 = 1.10251 N·s/m"], printed)  # order


def test_the_pages_show_commands_with_their_output():
    commands = page_commands()
    assert len(commands) >= 10 and sum(bool(out) for _, out in commands) >= 8
    assert {kind for page in pages() for kind, _ in _blocks(page)} >= {"console", "python"}
    assert {kind for kind, _ in _blocks(ROOT / "README.md")} >= {"console", "python"}


def test_a_block_repeated_from_an_earlier_page_runs_once():
    readme = [body for kind, body in _blocks(ROOT / "README.md") if kind == "python"]
    first_page = [body for kind, body in _blocks(ROOT / "docs" / "getting-started.md") if kind == "python"]
    assert readme and set(readme) <= set(first_page)       # the README's example is the first page's
    steps = [(page.name, item) for kind, page, item in _steps() if kind == "python"]
    assert [item for name, item in steps if name == "getting-started.md"] == [b for b in first_page if b not in readme]
    assert len({item for _, item in steps}) == len(steps)


def test_the_pages_examples_run_and_print_what_they_show(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    failures = []
    for kind, page, item in _steps():
        if kind == "python":
            exec(compile(item, str(page.relative_to(ROOT)), "exec"), namespace)  # noqa: S102
        else:
            command, shown = item
            if command.startswith(SKIP) or on_real_recordings(command):
                continue
            failures.append(run_shown(command, shown, tmp_path))
    failures = [f for f in failures if f]
    assert not failures, "\n\n".join(failures)
