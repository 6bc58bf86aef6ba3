"""Sphinx configuration of the lfjc-opt documentation (``make docs``).

The pages are MyST Markdown; the notebooks (``notebooks/``, linked here as ``docs/notebooks``)
are rendered as stored, without running them; the API reference is read from the docstrings of
each package's ``__all__`` and the CLI reference from its argparse parser.
"""

from __future__ import annotations

import importlib
import inspect
import re
import sys
from pathlib import Path

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.errors import PycodeError
from sphinx.ext.autosummary import Autosummary
from sphinx.pycode import ModuleAnalyzer

import lfjc_opt

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

project = "lfjc-opt"
author = "the lfjc-opt developers"
copyright = "the lfjc-opt developers, MIT licence"
release = version = lfjc_opt.__version__

extensions = [
    "myst_nb",                 # MyST Markdown pages and the notebooks (myst_parser comes with it)
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",                # the numpydoc sections of the docstrings (types as plain text)
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax 3 from the package, copied into _static: equations render offline
    "sphinxarg.ext",           # the CLI reference from lfjc_opt.cli.main.build_parser
]
source_suffix = {".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "labsets", "notebooks/.ipynb_checkpoints"]
root_doc = "index"
# The CLI's help texts write options as --name: no typographic dashes or quotes.
smartquotes = False

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
myst_dmath_double_inline = True

# The notebooks are stored without outputs and are run by `make test` and `make notebooks`, not here.
nb_execution_mode = "off"

autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True, "undoc-members": True}
autosummary_generate = False
# The docstrings write "name : what it is (unit)" on one line: the text after the colon is a
# description, never a type to cross-reference.
numpydoc_xref_param_type = False
numpydoc_show_class_members = False
numpydoc_attributes_as_param_list = True

html_theme = "pydata_sphinx_theme"
html_title = f"lfjc-opt {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "use_edit_page_button": False,
    # The wide tables of the MATLAB page get the page's whole width.
    "secondary_sidebar_items": {"**": ["page-toc", "sourcelink"], "guide/matlab": []},
}
html_static_path: list[str] = []


#: The packages of the reference, in its order: a name two of them export is documented under the first.
API_PACKAGES = ("lfjc_opt", "estimation", "mpc")


def _documented_as(package: str, name: str) -> str:
    """The full name under which `package.name` is documented (the first package exporting the object)."""
    obj = getattr(importlib.import_module(package), name)
    for owner in API_PACKAGES:
        module = importlib.import_module(owner)
        if name in module.__all__ and getattr(module, name) is obj:
            return f"{owner}.{name}"
    return f"{package}.{name}"


class PublicAPI(Autosummary):
    """``{public-api} PACKAGE``: a table of every name in ``PACKAGE.__all__`` and their entries
    from the docstrings, so the reference shows what the package exports and nothing else,
    without a list kept by hand. A name exported before by another package links there."""

    required_arguments = 1
    has_content = False

    def run(self):
        package = self.arguments[0]
        names = importlib.import_module(package).__all__
        targets = [_documented_as(package, name) for name in names]
        self.content = StringList(targets, source=package)
        self.arguments = []
        table = super().run()
        elsewhere = [name for name, target in zip(names, targets) if target != f"{package}.{name}"]
        body = [f".. automodule:: {package}"]
        if elsewhere:
            body.append(f"   :exclude-members: {', '.join(elsewhere)}")
        # autodoc documents a module's constants only where that module defines them with a
        # comment; the packages re-export theirs, so each is named here.
        module = importlib.import_module(package)
        body += [f".. autodata:: {package}.{name}" for name in names if name not in elsewhere
                 and not (inspect.isclass(getattr(module, name)) or callable(getattr(module, name))
                          or inspect.ismodule(getattr(module, name)))]
        container = nodes.container()
        self.state.nested_parse(StringList(body, source=package), self.content_offset, container)
        return table + container.children


#: ``|x|`` outside a literal: the docstrings' absolute value, which reST would read as a substitution.
_MAGNITUDE = re.compile(r"(?<![\\`|])\|([^|`\n]+)\|(?![`|_])")
_LITERAL = re.compile(r"(``.+?``)")


def escape_magnitudes(app, what, name, obj, options, lines):
    """Write the docstrings' ``|x|`` as text: they are plain-text docstrings (read with ``help()``)."""
    for i, line in enumerate(lines):
        parts = _LITERAL.split(line)
        lines[i] = "".join(part if part.startswith("``") else _MAGNITUDE.sub(r"\\|\1\\|", part) for part in parts)


def constant_docs(app, what, name, obj, options, lines):
    """A re-exported constant's ``#:`` comment from the module that defines it, in place of the
    docstring of its type (a tuple's "Built-in immutable sequence.")."""
    if what not in ("data", "attribute") or "." not in name:
        return
    package, short = name.split(".")[0], name.rsplit(".", 1)[1]
    for modname, module in sorted(sys.modules.items()):
        if (modname == package or modname.startswith(package + ".")) and getattr(module, short, None) is obj:
            try:
                comment = ModuleAnalyzer.for_module(modname).find_attr_docs().get(("", short))
            except PycodeError:
                continue
            if comment:
                lines[:] = list(comment)
                return
    type_doc = (inspect.getdoc(type(obj)) or "").strip().splitlines()
    if type_doc and [line.strip() for line in lines if line.strip()][:1] == type_doc[:1]:
        lines.clear()


def setup(app):
    app.add_directive("public-api", PublicAPI)
    app.connect("autodoc-process-docstring", constant_docs)
    app.connect("autodoc-process-docstring", escape_magnitudes)
