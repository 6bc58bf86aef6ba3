"""What start-up loads: ``import`` of the packages and the CLI's help load neither SciPy, CasADi
nor matplotlib (benchmarks/startup.py times them), the help none of the toolkit's fits and
controllers (only the small modules of the constants its options show), and every re-exported
name still resolves."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

from lfjc_opt.lazy import attach, lazy_import

HEAVY = ("scipy", "casadi", "matplotlib", "osqp", "qpsolvers")
#: The toolkit's packages of fits, designs and controllers: the help of every command loads none
#: of their modules but those of `HELP_CONSTANTS`.
MACHINERY = ("estimation.fitting", "estimation.selection", "estimation.experiment_design", "estimation.frequency",
             "mpc.control", "mpc.nonlinear", "mpc.qp", "mpc.solvers", "mpc.robustness", "mpc.closedloop",
             "mpc.estimators")
#: What the help may load of `MACHINERY`: each package's ``options`` (the choices, defaults and
#: limits its parsers show) and the default MPC weights.
HELP_CONSTANTS = {f"{package}.options" for package in MACHINERY} | {"mpc.control.weights"}
#: Every help the command line prints: the top level's and each command's.
ALL_HELP = ("from lfjc_opt.cli.main import build_parser\nparser = build_parser()\nparser.format_help()\n"
            "for command in parser._subparsers._group_actions[0].choices.values():\n    command.format_help()")


def _loaded_by(code: str) -> list[str]:
    """The heavy modules a fresh interpreter has loaded after running `code`."""
    probe = f"import sys\n{code}\nprint(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return done.stdout.split()


@pytest.mark.parametrize("code", [
    "import lfjc_opt, estimation, mpc, workflows",
    "from lfjc_opt.cli.main import build_parser; build_parser().format_help()",
    ALL_HELP,
])
def test_start_up_loads_no_heavy_library(code):
    assert _loaded_by(code) == []


def test_help_loads_no_fit_nor_controller():
    probe = (f"import sys\n{ALL_HELP}\nprint(' '.join(sorted(m for m in sys.modules "
             f"if m.startswith(tuple(p + '.' for p in {MACHINERY!r})))))")
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.split()
    assert loaded  # the constants are there: the probe sees what the help imports
    assert sorted(set(loaded) - HELP_CONSTANTS) == []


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
