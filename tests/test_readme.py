"""Every command and Python snippet in the README runs, in order, in one scratch folder.

``console`` blocks: lines starting with ``$ `` are commands (run with the shell; the rest is
pasted output). ``python`` blocks run in one shared namespace. The two set-up commands
(``make demo``, ``make test``) are what CI and `test_demo` run, so they are skipped here.
"""

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"^```(\w+)\n(.*?)^```", re.S | re.M)
SKIP = ("make demo", "make test", "make bench", "git clone", "cd lfjc-opt")


def _blocks() -> list[tuple[str, str]]:
    return BLOCK.findall((ROOT / "README.md").read_text())


def test_readme_has_examples():
    kinds = [kind for kind, _ in _blocks()]
    assert "console" in kinds and "python" in kinds


def test_readme_examples_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
               MPLBACKEND="Agg", LFJC_REPO=str(ROOT))
    namespace: dict = {}
    for kind, body in _blocks():
        if kind == "python":
            exec(compile(body, "README.md", "exec"), namespace)  # noqa: S102
        elif kind == "console":
            for line in body.splitlines():
                if not line.startswith("$ ") or line[2:].startswith(SKIP):
                    continue
                proc = subprocess.run(line[2:], shell=True, capture_output=True, text=True, env=env, cwd=tmp_path)
                assert proc.returncode == 0, f"README command failed: {line}\n{proc.stdout}\n{proc.stderr}"
