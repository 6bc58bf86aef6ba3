"""Shared test settings: a fixed hypothesis profile, the real-data folder, headless plots, and a
header naming the package versions, the CPU and the BLAS the suite ran with."""

from __future__ import annotations

import os
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import matplotlib
import pytest
from hypothesis import HealthCheck, settings

matplotlib.use("Agg")

settings.register_profile("lfjc", derandomize=True, deadline=None, max_examples=40,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("lfjc")

ROOT = Path(__file__).resolve().parents[1]
#: Real two-cart recordings beside the checkout; never copied into the repository.
REAL_DATA = ROOT.parent / "shared" / "data" / "real" / "mte360-two-cart"


@pytest.fixture
def real_data() -> Path:
    """The real-recordings folder, or a skip saying why."""
    if not REAL_DATA.is_dir():
        pytest.skip(f"real recordings not found at {REAL_DATA} (they live beside the checkout in shared/)")
    return REAL_DATA


#: Packages whose versions the header reports: the runtime dependencies and the optional ones.
REPORTED = ("lfjc-opt", "numpy", "scipy", "casadi", "daqp", "osqp", "qpsolvers", "threadpoolctl", "matplotlib",
            "quadprog", "dask", "distributed", "control")


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            model = next((line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")), "")
    except OSError:
        model = ""
    return f"{model or platform.processor() or platform.machine()}, {os.cpu_count()} logical CPUs"


def pytest_report_header(config: pytest.Config) -> list[str]:
    """The versions, CPU and BLAS of this run (for the numbers' tolerances across machines)."""
    from threadpoolctl import threadpool_info  # noqa: PLC0415

    versions = []
    for name in REPORTED:
        try:
            versions.append(f"{name} {version(name)}")
        except PackageNotFoundError:
            versions.append(f"{name} (not installed)")
    blas = [f"{i.get('internal_api')} {i.get('version')} ({i.get('architecture', '?')} kernels, "
            f"{i.get('num_threads')} threads)" for i in threadpool_info() if i.get("user_api") == "blas"]
    return [f"packages: {', '.join(versions)}", f"cpu: {_cpu()} ({platform.machine()})",
            f"blas: {'; '.join(blas) or 'none found'}; OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}"]


@pytest.fixture(autouse=True)
def _close_figures():
    """Every test starts without open figures and leaves none (pyplot keeps them otherwise)."""
    yield
    import matplotlib.pyplot as plt  # noqa: PLC0415

    plt.close("all")
