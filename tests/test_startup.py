"""What start-up loads: ``import`` of the packages and the CLI's help load neither SciPy, CasADi
nor matplotlib (benchmarks/startup.py times them), and every re-exported name still resolves."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

from lfjc_opt.lazy import attach, lazy_import

HEAVY = ("scipy", "casadi", "matplotlib", "osqp", "qpsolvers")


def _loaded_by(code: str) -> list[str]:
    """The heavy modules a fresh interpreter has loaded after running `code`."""
    probe = f"import sys\n{code}\nprint(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return done.stdout.split()


@pytest.mark.parametrize("code", [
    "import lfjc_opt, estimation, mpc, workflows",
    "from lfjc_opt.cli.main import build_parser; build_parser().format_help()",
    "from lfjc_opt.cli.main import build_parser\nfor name in ('fit', 'mpc', 'robustness', 'design', 'bode'):\n"
    "    build_parser()._subparsers._group_actions[0].choices[name].format_help()",
])
def test_start_up_loads_no_heavy_library(code):
    assert _loaded_by(code) == []


def test_a_name_imports_its_module_when_used():
    code = "import sys, mpc\nbefore = 'mpc.control.controller' in sys.modules\nfrom mpc import MPC\n" \
           "assert not before and MPC.__module__ in sys.modules and mpc.MPC is MPC"
    subprocess.run([sys.executable, "-c", code], check=True)
    assert "casadi" in _loaded_by("import lfjc_opt\nlfjc_opt.state_space(lfjc_opt.Parameters())")


@pytest.mark.parametrize("package", ["lfjc_opt", "estimation", "mpc"])
def test_every_exported_name_resolves_and_is_listed(package):
    module = importlib.import_module(package)
    assert set(module.__all__) <= set(dir(module))
    for name in module.__all__:
        assert getattr(module, name) is not None
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        module.not_a_name  # noqa: B018


def test_a_name_under_two_modules_is_refused():
    with pytest.raises(ValueError, match="'x' is re-exported from both a and b"):
        attach("pkg", {"a": ("x",), "b": ("x",)})


def test_lazy_module_imports_on_first_attribute():
    code = "from lfjc_opt.lazy import lazy_import\nm = lazy_import('casadi')"
    assert _loaded_by(code) == []
    assert "casadi" in _loaded_by(code + "\nm.MX")
    assert lazy_import("sys") is sys


def test_status_codes_are_osqps():
    osqp = pytest.importorskip("osqp")
    from mpc.solvers.base import MAX_ITER, SOLVED, TIME_LIMIT, UNSOLVED

    status = osqp.SolverStatus
    assert (SOLVED, MAX_ITER, TIME_LIMIT, UNSOLVED) == (
        int(status.OSQP_SOLVED), int(status.OSQP_MAX_ITER_REACHED), int(status.OSQP_TIME_LIMIT_REACHED),
        int(status.OSQP_UNSOLVED))
