"""The public API: the names a user calls, each with a numpydoc docstring the reference renders.

The public names are those of each package's ``__all__`` and of the documented namespaces (the
``public-api`` directives of ``docs/api``); a submodule's ``__all__`` holds only names it gives
to that set. Each public function says its Parameters, Returns and (where it raises) Raises; each
class its Parameters (or Attributes); each constant has a ``#:`` comment; the main entry points
carry an Examples section, and those examples run.

The public methods of the public classes are held to the same bar. A public method is an
attribute of a public class (or of a base class defined in the packages) whose name has no
leading underscore and whose function is defined in the packages (not inherited from Python or a
dependency); it is checked once, under the first public class that carries it. A method (plain,
class or static) is checked as a function: a summary, Parameters listing every parameter, Returns
when it returns a value, Raises when its body raises. A property reads as an attribute in the
reference, so it needs a summary line saying what the value is (with its unit and shape), and no
Parameters section.
"""

from __future__ import annotations

import ast
import doctest
import importlib
import inspect
import pkgutil
import re
import tempfile
import textwrap
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("lfjc_opt", "estimation", "mpc")
#: How many public names the toolkit may carry in all.
MAX_PUBLIC = 250
#: The entry points a user starts from: their docstrings show an example.
ENTRY_POINTS = (
    "lfjc_opt.Parameters", "lfjc_opt.preset", "lfjc_opt.load_model", "lfjc_opt.state_space", "lfjc_opt.simulate",
    "lfjc_opt.synthesize", "lfjc_opt.Log", "lfjc_opt.read_log", "lfjc_opt.frequency_response",
    "lfjc_opt.step_response", "lfjc_opt.poles",
    "estimation.identify", "estimation.fit", "estimation.validate", "estimation.compare_models",
    "estimation.cross_validate", "estimation.measure", "estimation.frequency_fit", "estimation.design",
    "mpc.MPC", "mpc.NMPC", "mpc.MHE", "mpc.KalmanFilter", "mpc.LQRController", "mpc.lqr",
    "mpc.simulate_closed_loop", "mpc.run_robustness", "mpc.export_c",
)
#: The numpydoc section headers: a title line over a line of dashes.
SECTION = re.compile(r"^(\w[\w ]*)\n-{3,}\n", re.M)
#: An entry's name in a Parameters-like section: ``name : ...``, ``a, b : ...`` or a bare ``name``.
ENTRY = re.compile(r"^(\*{0,2}\w+(?:\s*,\s*\*{0,2}\w+)*)\s*(?::|$)")
DIRECTIVE = re.compile(r"^\.\. public-api:: (\S+)", re.M)


def documented_namespaces() -> list[str]:
    """The modules whose ``__all__`` the reference renders, in the pages' order."""
    return [m for page in sorted((ROOT / "docs" / "api").glob("*.md")) for m in DIRECTIVE.findall(page.read_text())]


def public_names() -> dict[str, object]:
    """Every public name, as ``module.name``, with its object (a name two packages export is
    listed under each)."""
    found = {}
    for namespace in documented_namespaces():
        module = importlib.import_module(namespace)
        found.update({f"{namespace}.{name}": getattr(module, name) for name in module.__all__})
    return found


def sections(doc: str) -> dict[str, str]:
    """The numpydoc sections of `doc`, title to body (the summary and text before the first
    section under ``""``)."""
    parts = SECTION.split(doc)
    found = {"": parts[0]}
    for title, body in zip(parts[1::2], parts[2::2]):
        found[title.strip()] = body
    return found


def entries(body: str) -> set[str]:
    """The names a Parameters-like section documents (its unindented entry lines)."""
    names = set()
    for line in body.splitlines():
        if line and not line[0].isspace() and (m := ENTRY.match(line)):
            names |= {n.strip().lstrip("*") for n in m.group(1).split(",")}
    return names


def _raises_directly(func) -> bool:
    """Whether the body of `func` (not of a function nested in it) holds a ``raise``."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(func)))
    except (OSError, TypeError):
        return False
    body = tree.body[0]

    def visit(node) -> bool:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Lambda)):
                continue
            if isinstance(child, ast.Raise) and child.exc is not None or visit(child):
                return True
        return False

    return visit(body)


def _parameters(func) -> list[str]:
    return [p for p in inspect.signature(func).parameters if p not in ("self", "cls")]


def _is_constant(obj) -> bool:
    return not (inspect.isclass(obj) or callable(obj) or inspect.ismodule(obj))


def _defining_module(qualname: str, obj) -> str:
    if hasattr(obj, "__module__") and not _is_constant(obj):
        return obj.__module__
    short = qualname.rsplit(".", 1)[1]
    package = qualname.split(".")[0]
    for info in pkgutil.walk_packages(importlib.import_module(package).__path__, prefix=f"{package}."):
        if info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        if getattr(module, short, None) is obj and re.search(rf"^{short}\b\s*[:=]", inspect.getsource(module), re.M):
            return info.name
    return package


def problems(qualname: str, obj) -> list[str]:
    """What the docstring of the public `obj` lacks (empty when nothing)."""
    if _is_constant(obj):
        module = _defining_module(qualname, obj)
        short = qualname.rsplit(".", 1)[1]
        source = inspect.getsource(importlib.import_module(module))
        commented = re.search(rf"^#:.*\n(?:#:.*\n)*{short}\b\s*[:=]", source, re.M)
        return [] if commented else [f"no #: comment in {module}"]
    doc = inspect.getdoc(obj) or ""
    if not doc.strip():
        return ["no docstring"]
    found = sections(doc)
    missing = []
    if not found[""].strip():
        missing.append("no summary")
    if qualname in ENTRY_POINTS and "Examples" not in found:
        missing.append("no Examples")
    if inspect.isclass(obj):
        if issubclass(obj, BaseException) or getattr(obj, "_is_protocol", False):
            return missing
        fields = getattr(obj, "__dataclass_fields__", None)
        if fields is not None:
            inherited = {name for base in obj.__mro__[1:] for name in getattr(base, "__dataclass_fields__", {})}
            wanted = [name for name, f in fields.items() if f.init and not name.startswith("_") and name not in inherited]
        elif "__init__" in vars(obj):
            wanted = _parameters(obj.__init__)
        else:
            wanted = []
        listed = entries(found.get("Parameters", "")) | entries(found.get("Attributes", ""))
        if wanted and not listed:
            missing.append("no Parameters or Attributes")
        missing += [f"does not list {name}" for name in wanted if name not in listed and listed]
        init = vars(obj).get("__init__")
        if init is not None and _raises_directly(init) and "Raises" not in found:
            missing.append("no Raises")
        return missing
    wanted = [p for p in _parameters(obj) if p not in ("args", "kwargs")]
    if wanted and "Parameters" not in found:
        missing.append("no Parameters")
    elif wanted:
        listed = entries(found["Parameters"])
        missing += [f"does not list {name}" for name in wanted if name not in listed]
    returns = inspect.signature(obj).return_annotation
    if returns not in (None, "None", inspect.Signature.empty) and not ({"Returns", "Yields"} & set(found)):
        missing.append("no Returns")
    if _raises_directly(obj) and "Raises" not in found:
        missing.append("no Raises")
    return missing


def _ours(obj) -> bool:
    return (getattr(obj, "__module__", None) or "").split(".")[0] in PACKAGES


def _home(qualname: str, obj) -> bool:
    """Whether `qualname` names `obj` in the package that defines it."""
    return qualname.split(".")[0] == (getattr(obj, "__module__", None) or "").split(".")[0]


def public_methods() -> dict[str, object]:
    """Every public method and property of the public classes, as ``module.Class.name`` (the
    class under its own package where it is public there), with the attribute as the class holds it (a function, ``classmethod``, ``staticmethod`` or
    ``property``)."""
    found: dict[str, object] = {}
    seen: set[int] = set()
    classes = sorted(public_names().items(), key=lambda item: (not _home(*item), item[0]))
    for qualname, cls in classes:
        if not inspect.isclass(cls) or not _ours(cls) or issubclass(cls, BaseException):
            continue
        for name in dir(cls):
            attr = inspect.getattr_static(cls, name)
            func = attr.fget if isinstance(attr, property) else getattr(attr, "__func__", attr)
            if name.startswith("_") or not inspect.isfunction(func) or not _ours(func) or id(func) in seen:
                continue
            seen.add(id(func))
            found[f"{qualname}.{name}"] = attr
    return found


def method_problems(attr) -> list[str]:
    """What the docstring of the public method or property `attr` lacks (empty when nothing)."""
    if not isinstance(attr, property):
        return problems("", getattr(attr, "__func__", attr))
    found = sections(inspect.getdoc(attr) or "")
    missing = [] if found[""].strip() else ["no summary"]
    return missing + (["a property takes no Parameters"] if "Parameters" in found else [])


PUBLIC = public_names()
METHODS = public_methods()


def test_every_package_is_in_the_reference():
    namespaces = documented_namespaces()
    assert [n for n in PACKAGES if n not in namespaces] == []
    assert len(set(namespaces)) == len(namespaces)


def test_the_public_api_stays_small():
    unique = {name.rsplit(".", 1)[1] for name in PUBLIC}
    assert 50 < len(unique) <= MAX_PUBLIC


def test_submodules_export_only_public_names():
    public = {name.rsplit(".", 1)[1] for name in PUBLIC}
    namespaces = set(documented_namespaces())
    extra = []
    for package in PACKAGES:
        for info in pkgutil.walk_packages(importlib.import_module(package).__path__, prefix=f"{package}."):
            if info.name in namespaces or info.name.endswith("__main__"):
                continue
            module = importlib.import_module(info.name)
            extra += [f"{info.name}.{n}" for n in getattr(module, "__all__", ()) if n not in public]
    assert extra == []


def test_entry_points_are_public():
    assert [name for name in ENTRY_POINTS if name not in PUBLIC] == []


@pytest.mark.parametrize("qualname", sorted(PUBLIC))
def test_public_name_is_documented(qualname):
    assert problems(qualname, PUBLIC[qualname]) == []


def test_the_public_classes_have_methods_to_check():
    assert len(METHODS) > 100
    assert "mpc.MPC.step" in METHODS and "lfjc_opt.Log.window" in METHODS


@pytest.mark.parametrize("qualname", sorted(METHODS))
def test_public_method_is_documented(qualname):
    assert method_problems(METHODS[qualname]) == []


@pytest.mark.parametrize("qualname", ENTRY_POINTS)
def test_the_examples_run(qualname, tmp_path, monkeypatch):
    """The Examples of an entry point run as written and print what they show (the files an
    example writes go to a temporary folder of the test's)."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    obj = PUBLIC[qualname]
    example = sections(inspect.getdoc(obj) or "").get("Examples", "")
    test = doctest.DocTestParser().get_doctest(example, {}, qualname, None, 0)
    assert test.examples, f"{qualname}: its Examples hold no >>> line"
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    report: list[str] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = runner.run(test, out=report.append)
    assert result.failed == 0, "".join(report)
