"""The install: its bounds match what the code supports, the step that fetches DAQP's sources
cannot fail it (offline it says how to fetch them later), and the targets it names exist."""

import os
import re
import subprocess
import sys
from pathlib import Path

from mpc.export.sources import FETCH_COMMAND, SUPPORTED

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = (ROOT / "pyproject.toml").read_text()
MAKEFILE = (ROOT / "Makefile").read_text()
#: An address where nothing listens: the index and pip fail at once.
NOWHERE = "http://127.0.0.1:9/simple"


def test_daqp_is_bound_to_the_versions_the_export_supports():
    (daqp,) = re.findall(r'^\s*"(daqp\b[^"]*)",', PYPROJECT, re.M)
    allowed = re.fullmatch(r"daqp==([\d.]+)", daqp)
    assert allowed and {allowed.group(1)} == set(SUPPORTED), (daqp, sorted(SUPPORTED))


def test_the_fetch_step_of_make_succeeds_offline_and_names_the_command(tmp_path):
    """The Makefile's fetch line, run as make runs it with the index unreachable: exit 0, the
    sources absent, and a message naming the command that fetches them."""
    recipe = MAKEFILE.split("\n$(STAMP):", 1)[1].split("\n\n", 1)[0]
    (line,) = [x.strip().lstrip("@") for x in recipe.splitlines() if "-m mpc.export" in x]
    env = dict(os.environ, LFJC_OPT_CACHE=str(tmp_path / "cache"), PIP_INDEX_URL=NOWHERE,
               PIP_EXTRA_INDEX_URL=NOWHERE, PIP_FIND_LINKS=str(tmp_path),
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    done = subprocess.run(["sh", "-c", line.replace("$(BIN)/python", sys.executable)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"run `{FETCH_COMMAND}` where PyPI is reachable" in done.stderr
    assert not list((tmp_path / "cache").glob("daqp-*"))


def test_the_make_targets_the_project_names_exist():
    targets = set(re.findall(r"^([a-z][\w.-]*):", MAKEFILE, re.M))
    named = set(re.findall(r"`make (\w+)`", PYPROJECT + MAKEFILE))
    assert "lint" in named and named <= targets, sorted(named - targets)
