"""Sphinx configuration of the lfjc-opt documentation (``make docs``).

The pages are MyST Markdown; the notebooks (``notebooks/``, linked here as ``docs/notebooks``)
are rendered as stored, without running them; the API reference is read from the docstrings of
each package's ``__all__`` and the CLI reference from its argparse parser.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import re
import sys
from pathlib import Path
from typing import ForwardRef, TypeVar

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
# Every cross-reference must resolve: to a public name of the reference, or to a third-party
# type below (no inventory is fetched: the build works offline).
nitpicky = True
nitpick_ignore_regex = [
    # Types of numpy, CasADi, matplotlib and the standard library in the signatures: their
    # inventories are online, and the build reads none.
    (r"py:(class|obj|data|func)", r"(numpy|np|casadi|matplotlib|collections\.abc|pathlib|typing|time)(\..+)?"),
]
# The CLI's help texts write options as --name: no typographic dashes or quotes.
smartquotes = False

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
myst_dmath_double_inline = True

# The notebooks are stored without outputs and are run by `make test` and `make notebooks`, not here.
nb_execution_mode = "off"

autodoc_member_order = "bysource"
autodoc_typehints = "signature"
# Defaults as written in the source (``clock=time.perf_counter``, not the function's repr).
autodoc_preserve_defaults = True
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


def _is_value(obj) -> bool:
    """Whether `obj` is a constant (not a class, function or module)."""
    return not (inspect.isclass(obj) or callable(obj) or inspect.ismodule(obj))


class PublicAPI(Autosummary):
    """``{public-api} PACKAGE``: a table of every name in ``PACKAGE.__all__`` and their entries
    from the docstrings, so the reference shows what the package exports and nothing else,
    without a list kept by hand. A name exported before by another package links there."""

    required_arguments = 1
    has_content = False

    def run(self):
        package = self.arguments[0]
        module = importlib.import_module(package)
        names = module.__all__
        targets = [_documented_as(package, name) for name in names]
        elsewhere = [name for name, target in zip(names, targets) if target != f"{package}.{name}"]
        # The table's entries are read in the package (a summary's short references resolve there).
        self.env.ref_context["py:module"] = package
        self.content = StringList([name if name not in elsewhere else target for name, target in zip(names, targets)],
                                  source=package)
        self.arguments = []
        table = super().run()
        body = [f".. automodule:: {package}"]
        if elsewhere:
            body.append(f"   :exclude-members: {', '.join(elsewhere)}")
        # autodoc documents a module's constants only where that module defines them with a
        # comment; the packages re-export theirs, so each is named here.
        if hasattr(module, "__path__"):
            body += [f".. autodata:: {package}.{name}" for name in names
                     if name not in elsewhere and _is_value(getattr(module, name))]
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


#: A default's repr that no signature parser reads: a dataclass's ``<factory>``, a function's.
_OPAQUE_DEFAULT = re.compile(r"<[^<>]*(?:<[^<>]*>[^<>]*)*>")


def readable_signature(app, what, name, obj, options, signature, return_annotation):
    """A signature with ``...`` for a default that has no source form (a dataclass's factory),
    and a type variable's bound for the type variable (a `Log` method returns a `Log`)."""
    if not signature:
        return None
    short = (return_annotation or "").lstrip("~").rsplit(".", 1)[-1]
    variable = getattr(sys.modules.get(getattr(obj, "__module__", "")), short, None) if short else None
    if isinstance(variable, TypeVar) and variable.__bound__ is not None:
        return_annotation = variable.__bound__.__forward_arg__ if isinstance(variable.__bound__, ForwardRef) \
            else variable.__bound__.__name__
    return _OPAQUE_DEFAULT.sub("...", signature), return_annotation


@functools.cache
def _public_names() -> dict[int, str]:
    """Each public object's id -> the full name it is documented under."""
    names = {}
    for package in reversed(API_PACKAGES):
        module = importlib.import_module(package)
        names.update({id(getattr(module, name)): f"{package}.{name}" for name in module.__all__
                      if not _is_value(getattr(module, name))})
    return names


def _public_target(target: str, module: str | None) -> str | None:
    """The documented name of what `target` names, read from `module` (the reference's
    context) up to the top level: ``lfjc_opt.simulation.plant.simulate`` is documented as
    ``lfjc_opt.simulate``, a method of a public class under that class's name."""
    public = _public_names()
    target = target.lstrip("~.")
    contexts = [module.rsplit(".", i)[0] for i in range(module.count(".") + 1)] if module else []
    for candidate in [target] + [f"{context}.{target}" for context in contexts]:
        parts = candidate.split(".")
        for split in range(len(parts), 0, -1):
            try:
                obj = importlib.import_module(".".join(parts[:split]))
            except ImportError:
                continue
            rest = parts[split:]
            for i, attr in enumerate(rest):
                if id(obj) in public and obj is not None and not inspect.ismodule(obj):
                    return ".".join([public[id(obj)], *rest[i:]])
                obj = getattr(obj, attr, None)
            if obj is not None and id(obj) in public:
                return public[id(obj)]
            break
    return None


def public_reference(app, env, node, contnode):
    """Resolve a reference to a public object by another of its names (its defining module's,
    or a short name read in another package) to the page that documents it."""
    if node.get("refdomain") != "py":
        return None
    target = _public_target(node["reftarget"], node.get("py:module"))
    if target is None or target == node["reftarget"]:
        return None
    domain = env.get_domain("py")
    for role in ("obj", node["reftype"]):
        found = domain.resolve_xref(env, node["refdoc"], app.builder, role, target, node, contnode)
        if found is not None:
            return found
    return None


def setup(app):
    app.add_directive("public-api", PublicAPI)
    app.connect("autodoc-process-signature", readable_signature)
    app.connect("missing-reference", public_reference)
    app.connect("autodoc-process-docstring", constant_docs)
    app.connect("autodoc-process-docstring", escape_magnitudes)
