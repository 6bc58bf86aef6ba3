"""Every public name of `mpc` is documented, and every parameter of its signature is named in
its docstring (python-control's check, without numpydoc)."""

import inspect

import pytest

import mpc


def _public():
    for name in mpc.__all__:
        obj = getattr(mpc, name)
        if inspect.isclass(obj) and not issubclass(obj, Exception):
            yield name, obj
            for attr, member in vars(obj).items():
                if not attr.startswith("_") and (inspect.isfunction(member) or isinstance(member, property)):
                    yield f"{name}.{attr}", member
        elif inspect.isfunction(obj):
            yield name, obj


@pytest.mark.parametrize("name, obj", list(_public()), ids=lambda v: v if isinstance(v, str) else "")
def test_documented(name, obj):
    doc = inspect.getdoc(obj)
    assert doc, f"{name} has no docstring"
    target = obj.__init__ if inspect.isclass(obj) and "__init__" in vars(obj) else obj
    if isinstance(target, property) or not callable(target):
        return
    if inspect.isclass(obj) and "__init__" not in vars(obj):
        return                                           # dataclasses: fields in Attributes
    for param, spec in inspect.signature(target).parameters.items():
        if param not in ("self", "cls") and spec.kind not in (spec.VAR_POSITIONAL, spec.VAR_KEYWORD):
            assert param in doc, f"{name}: parameter {param!r} is not documented"
