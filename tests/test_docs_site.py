"""The documentation site: every page is in the contents (so `test_readme` runs its blocks), the
names and options the pages cite exist, and the site builds with Sphinx without a warning.

The build needs the ``docs`` extra (``make docs`` installs it); where Sphinx or one of its
extensions is missing, that test is skipped and says which.
"""

from __future__ import annotations

import importlib
import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest
from test_public_api import PUBLIC
from test_readme import ROOT, pages

from lfjc_opt.cli.main import build_parser

DOCS = ROOT / "docs"
#: The modules the build imports: Sphinx and the extensions of docs/conf.py.
BUILD_MODULES = ("sphinx", "myst_parser", "myst_nb", "pydata_sphinx_theme", "sphinxarg", "numpydoc",
                 "sphinx-mathjax-offline")
#: A dotted name of ours in inline code: ``lfjc_opt.preset``, ``mpc.export_c(...)``.
DOTTED = re.compile(r"`[^`\n]*?\b((?:lfjc_opt|estimation|mpc)(?:\.\w+)+)")
#: A subcommand with its options in inline code: ``lfjc-opt fit LOG --free Ks``.
COMMAND = re.compile(r"`lfjc-opt ([a-z][\w-]*)([^`\n]*)`")


def _doc_pages() -> list[Path]:
    return sorted(p for p in DOCS.rglob("*.md") if "_build" not in p.parts)


def _resolve(name: str) -> object:
    """The object a dotted name of ours names: a module, or an attribute down from one."""
    parts = name.split(".")
    for split in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:split]))
        except ModuleNotFoundError:
            continue
        for attr in parts[split:]:
            obj = getattr(obj, attr)
        return obj
    raise ModuleNotFoundError(name)


def test_every_page_is_in_the_contents():
    listed = set(pages())
    assert ROOT / "docs" / "guide" / "matlab.md" in listed
    assert [p for p in _doc_pages() if p not in listed] == []


def test_the_readmes_links_lead_to_files():
    """The README's relative links (into docs/) work on a repository host, where no site is built."""
    links = re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", (ROOT / "README.md").read_text())
    assert "docs/guide/matlab.md" in links and "docs/figures/mpc_vs_lqr.png" in links
    assert [link for link in links if not (ROOT / link).is_file()] == []


def test_the_names_the_pages_cite_exist():
    names = {name for page in [ROOT / "README.md", *_doc_pages()] for name in DOTTED.findall(page.read_text())}
    assert {"estimation.fit", "mpc.export_c", "lfjc_opt.c2d_zoh"} <= names
    missing = []
    for name in sorted(names):
        try:
            _resolve(name)
        except (ImportError, AttributeError):
            missing.append(name)
    assert missing == []


def test_the_options_the_pages_cite_exist():
    subcommands = next(a for a in build_parser()._actions if a.dest == "command").choices
    cited = [(command, option) for page in [ROOT / "README.md", *_doc_pages()]
             for command, rest in COMMAND.findall(page.read_text())
             for option in re.findall(r"(?<!\S)(--[a-z][\w-]*)", rest)]
    assert ("fit", "--objective") in cited and ("export", "--out") in cited
    unknown = sorted({f"lfjc-opt {c} {o}" for c, o in cited
                      if c not in subcommands or o not in subcommands[c]._option_string_actions})
    assert unknown == []


def test_the_site_builds_without_warnings(tmp_path):
    missing = [m for m in BUILD_MODULES if importlib.util.find_spec(m) is None]
    if missing:
        pytest.skip(f"the docs extra is not installed here (no {', '.join(missing)}): `make docs` installs it")
    out = tmp_path / "html"
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-b", "html", "-W", "--keep-going", "-q",
                           "-d", str(tmp_path / "doctrees"), str(DOCS), str(out)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    api = (out / "api" / "estimation.html").read_text()
    assert 'id="estimation.fit"' in api and 'id="estimation.cross_validate"' in api
    # Every public name has its entry in the reference (under the first package that exports it).
    reference = "".join(page.read_text() for page in (out / "api").glob("*.html"))
    aliases: dict[int, set[str]] = {}
    for name, obj in PUBLIC.items():
        aliases.setdefault(id(obj), set()).add(name)
    assert sorted(name for name, obj in PUBLIC.items()
                  if not any(f'id="{alias}"' in reference for alias in aliases[id(obj)])) == []
    assert "--free" in (out / "api" / "cli.html").read_text()
    model = (out / "guide" / "model.html").read_text()
    assert "math notranslate" in model                                              # the equations
    # MathJax is the site's own copy (equations render offline), not a CDN's.
    assert 'src="../_static/mathjax/tex-chtml.js"' in model and (out / "_static" / "mathjax" / "tex-chtml.js").is_file()
    assert "cdn.jsdelivr.net/npm/mathjax" not in model
    assert (out / "notebooks" / "01_model.html").is_file()
