"""Every public function, class and public method has a docstring that mentions each of its
parameters (python-control's check, without numpydoc)."""

import importlib
import inspect
import pkgutil

import pytest

PACKAGES = ("lfjc_opt", "estimation", "mpc", "workflows")


def _public_objects():
    for package in PACKAGES:
        pkg = importlib.import_module(package)
        for info in pkgutil.walk_packages(pkg.__path__, prefix=f"{package}."):
            if info.name.endswith("__main__"):
                continue
            module = importlib.import_module(info.name)
            for name in getattr(module, "__all__", []):
                obj = getattr(module, name)
                if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == module.__name__:
                    yield f"{module.__name__}.{name}", obj
                    if inspect.isclass(obj) and not issubclass(obj, Exception):
                        for attr, member in vars(obj).items():
                            if not attr.startswith("_") and (inspect.isfunction(member) or isinstance(member, property)):
                                yield f"{module.__name__}.{name}.{attr}", member


def _undocumented(obj) -> list[str]:
    if isinstance(obj, property):
        return [] if (inspect.getdoc(obj) or "").strip() else ["<docstring>"]
    doc = inspect.getdoc(obj) or ""
    if inspect.isclass(obj):
        init = obj.__dict__.get("__init__")
        doc += "\n" + (inspect.getdoc(init) or "") if init else ""
        target = init if init and not getattr(obj, "__dataclass_fields__", None) else None
    else:
        target = obj
    if not doc.strip():
        return ["<docstring>"]
    if target is None:
        return []
    names = [p for p in inspect.signature(target).parameters if p not in ("self", "cls", "args", "kwargs")]
    return [p for p in names if p not in doc]


@pytest.mark.parametrize("qualname, obj", list(_public_objects()), ids=lambda v: v if isinstance(v, str) else "")
def test_public_api_is_documented(qualname, obj):
    missing = _undocumented(obj)
    assert not missing, f"{qualname}: docstring does not mention {missing}"
