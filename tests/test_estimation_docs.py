"""Every public callable of the estimation package is documented, each parameter by name."""

import inspect

import pytest

import estimation

PUBLIC = [getattr(estimation, n) for n in estimation.__all__ if callable(getattr(estimation, n))
          and not isinstance(getattr(estimation, n), type) or n in ("FitResult", "FreeOscillation")]


@pytest.mark.parametrize("obj", PUBLIC, ids=lambda o: getattr(o, "__name__", str(o)))
def test_public_callables_document_every_parameter(obj):
    doc = inspect.getdoc(obj)
    assert doc, f"{obj.__name__} has no docstring"
    if inspect.isfunction(obj):
        for name in inspect.signature(obj).parameters:
            assert name in doc, f"{obj.__name__}: parameter {name!r} is not documented"


@pytest.mark.parametrize("cls", [estimation.FitResult, estimation.FreeOscillation, estimation.Validation])
def test_result_methods_are_documented(cls):
    for name, member in inspect.getmembers(cls, inspect.isfunction):
        if not name.startswith("_"):
            assert inspect.getdoc(member), f"{cls.__name__}.{name} has no docstring"
