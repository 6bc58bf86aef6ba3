"""The layout's rules, checked on the source: packages on their floors, no import circle, no
private name imported from another module, no name that hides a module, thin ``__init__``s."""

from __future__ import annotations

import ast
import importlib
import pkgutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("lfjc_opt", "estimation", "mpc", "workflows")
#: What each package may import of the others: the plant is the floor, estimation and mpc
#: stand beside each other on it, workflows above both.
ALLOWED = {"lfjc_opt": set(), "estimation": {"lfjc_opt"}, "mpc": {"lfjc_opt"},
           "workflows": {"lfjc_opt", "estimation", "mpc"}}


def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            found[name] = path
    return found


MODULES = _modules()


def _imports(name: str, path: Path) -> list[tuple[str, list[str], int]]:
    """(module imported, names taken, line) for every project import in `path`, wherever it stands."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            if base.split(".")[0] in PACKAGES:
                found.append((base, [a.name for a in node.names], node.lineno))
        elif isinstance(node, ast.Import):
            found += [(a.name, [], node.lineno) for a in node.names if a.name.split(".")[0] in PACKAGES]
        elif (isinstance(node, ast.Assign) and [getattr(t, "id", None) for t in node.targets] == ["_EXPORTS"]
              and isinstance(node.value, ast.Dict)):
            # A package's lazy re-exports (lfjc_opt.lazy.attach): {"module": ("name", ...)}, imports all the same.
            found += [(key.value, [e.value for e in value.elts], key.lineno)
                      for key, value in zip(node.value.keys, node.value.values)]
    return found


def _target(base: str, name: str) -> str:
    """The module an import ``from base import name`` depends on: the submodule when it is one."""
    return f"{base}.{name}" if f"{base}.{name}" in MODULES else base


def test_each_package_stands_on_its_floor():
    wrong = [f"{name}:{line} imports {base}" for name, path in MODULES.items()
             for base, _, line in _imports(name, path)
             if base.split(".")[0] != name.split(".")[0] and base.split(".")[0] not in ALLOWED[name.split(".")[0]]]
    assert not wrong, wrong


def test_no_import_circle():
    graph = {name: {_target(base, n) for base, names, _ in _imports(name, path) for n in (names or [""])}
             for name, path in MODULES.items()}
    # Importing a module runs the __init__ of each subpackage above it first (the top-level
    # packages' __init__ re-export, and stand above every module of theirs).
    for name, deps in graph.items():
        deps |= {".".join(d.split(".")[:i]) for d in set(deps) for i in range(2, d.count(".") + 1)}
    graph = {name: {d for d in deps if d in MODULES and d != name} for name, deps in graph.items()}
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for dep in sorted(graph[node]):
            if state.get(dep) == 1:
                cycles.append(stack[stack.index(dep):] + [dep])
            elif dep not in state:
                visit(dep, stack + [dep])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert not cycles, cycles[:3]


def test_no_private_name_crosses_a_module():
    wrong = [f"{name}:{line} takes {n} from {base}" for name, path in MODULES.items()
             for base, names, line in _imports(name, path) for n in names
             if n.startswith("_") and not n.startswith("__") and base != name]
    assert not wrong, wrong


@pytest.mark.parametrize("package", sorted(n for n, p in MODULES.items() if p.name == "__init__.py"))
def test_no_name_hides_a_module(package):
    pkg = importlib.import_module(package)
    hidden = [info.name for info in pkgutil.iter_modules(pkg.__path__)
              if hasattr(pkg, info.name) and not hasattr(getattr(pkg, info.name), "__path__")
              and getattr(getattr(pkg, info.name), "__name__", None) != f"{package}.{info.name}"]
    assert not hidden, f"{package}: {hidden} name both a submodule and something else"


@pytest.mark.parametrize("package", sorted(n for n, p in MODULES.items() if p.name == "__init__.py"))
def test_init_only_says_and_reexports(package):
    tree = ast.parse(MODULES[package].read_text())
    doc = ast.get_docstring(tree)
    assert doc and len(doc) > 40, f"{package}: its __init__ must say in a few lines what is inside"
    body = tree.body[1:]
    allowed = (ast.ImportFrom, ast.Import, ast.Assign, ast.AnnAssign)
    extra = [type(node).__name__ for node in body if not isinstance(node, allowed)]
    assert not extra, f"{package}/__init__.py holds {extra}: code belongs in a module of its own"
