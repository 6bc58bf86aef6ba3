"""The methods of the estimation results are documented (tests/test_docs.py covers the
module-level functions and classes of every package)."""

import inspect

import pytest

import estimation


@pytest.mark.parametrize("cls", [estimation.FitResult, estimation.FreeOscillation, estimation.Validation,
                                 estimation.Oscillation])
def test_result_methods_are_documented(cls):
    for name, member in inspect.getmembers(cls, inspect.isfunction):
        if not name.startswith("_"):
            assert inspect.getdoc(member), f"{cls.__name__}.{name} has no docstring"
