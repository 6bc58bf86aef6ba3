"""Imports deferred to first use, so that ``import lfjc_opt`` and the CLI's ``--help`` do not load
SciPy, CasADi or matplotlib (a second and more) before a command needs them.

- `attach`: a package's ``__init__`` re-exports names lazily (PEP 562 ``__getattr__``/``__dir__``).
- `lazy_import`: a module-level ``ca = lazy_import("casadi")`` in place of ``import casadi as ca``;
  the module is imported when one of its attributes is first read.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Iterable, Mapping
from typing import Any


def attach(package: str, exports: Mapping[str, Iterable[str]]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of `package` that import its re-exported names on first use.

    Parameters
    ----------
    package : str
        The package's name (its ``__name__``).
    exports : mapping of str to iterable of str
        Each module (a full dotted name) with the names the package re-exports from it, as the
        ``from module import names`` lines they replace.

    Returns
    -------
    getattr, dir : callable
        To assign to the package's ``__getattr__`` and ``__dir__``: ``from package import name``
        and ``package.name`` import `name`'s module once (the value is then kept in the package);
        ``dir(package)`` lists the names before they are imported.

    Raises
    ------
    ValueError
        When a name is given under two modules.

    Examples
    --------
    >>> __getattr__, __dir__ = attach(__name__, {"lfjc_opt.io.log": ("Log",)})  # doctest: +SKIP
    """
    where: dict[str, str] = {}
    for module, names in exports.items():
        for name in names:
            if where.setdefault(name, module) != module:
                raise ValueError(f"{package}: {name!r} is re-exported from both {where[name]} and {module}")

    def __getattr__(name: str) -> Any:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(where))

    return __getattr__, __dir__


class LazyModule:
    """A stand-in for the module `name`, imported when one of its attributes is first read (each
    attribute is then kept on the stand-in, so later reads cost a plain attribute lookup).

    Parameters
    ----------
    name : str
        The module's full dotted name (``"casadi"``, ``"scipy.linalg"``).
    """

    def __init__(self, name: str) -> None:
        self.__name = name

    def __getattr__(self, attribute: str) -> Any:
        value = getattr(importlib.import_module(self.__name), attribute)
        setattr(self, attribute, value)
        return value

    def __repr__(self) -> str:
        return f"<lazily imported module {self.__name!r}>"


def lazy_import(name: str) -> Any:
    """The module `name` when it is imported already, else a `LazyModule` that imports it on first use.

    Parameters
    ----------
    name : str
        The module's full dotted name.

    Returns
    -------
    module or LazyModule
        Used as the module: ``ca = lazy_import("casadi")``, then ``ca.MX``.
    """
    return sys.modules.get(name) or LazyModule(name)
