"""Shared test settings: a fixed hypothesis profile, the real-data folder, headless plots, a cache
folder of the suite's own (never the user's), DAQP's C sources or a skip saying how to fetch them,
and a header naming the package versions, the CPU and the BLAS the suite ran with."""

from __future__ import annotations

import os
import platform
import shutil
import tempfile
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import matplotlib
import pytest
from hypothesis import HealthCheck, settings

matplotlib.use("Agg")

from lfjc_opt.cache import CACHE_ENV, cache_root  # noqa: E402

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


#: The run's cache folder and the variable's value before it.
_CACHE = pytest.StashKey[tuple]()


def pytest_configure(config: pytest.Config) -> None:
    """Point ``$LFJC_OPT_CACHE`` (compiled CasADi functions, DAQP's sdist) at a folder of this run,
    removed when it ends, so that no test writes into the user's cache; subprocesses inherit
    it. DAQP's sdist is copied in from the user's cache where ``make`` put it (its SHA-256 is
    checked when it is used), so the export tests need no network. The workers of a parallel
    run share the folder of the run that started them (each function is compiled once a run)."""
    if hasattr(config, "workerinput"):  # a pytest-xdist worker: the controlling run's folder is set
        return
    user = cache_root()
    own = Path(tempfile.mkdtemp(prefix="lfjc-opt-tests-"))
    for sdist in user.glob("daqp-*.tar.gz") if user.is_dir() else ():
        shutil.copyfile(sdist, own / sdist.name)
    config.stash[_CACHE] = (os.environ.get(CACHE_ENV), own)
    os.environ[CACHE_ENV] = str(own)


def pytest_unconfigure(config: pytest.Config) -> None:
    """Remove the run's cache folder and give ``$LFJC_OPT_CACHE`` its value back."""
    if _CACHE not in config.stash:
        return
    before, own = config.stash[_CACHE]
    shutil.rmtree(own, ignore_errors=True)
    if before is None:
        os.environ.pop(CACHE_ENV, None)
    else:
        os.environ[CACHE_ENV] = before


@pytest.fixture(scope="session")
def daqp_sdist() -> Path:
    """The installed daqp's sdist (DAQP's C sources for the C export), fetched into the run's
    cache when it is not there; a skip naming the command that fetches it when it cannot be had."""
    from mpc.errors import ExportError  # noqa: PLC0415
    from mpc.export.sources import sdist_path  # noqa: PLC0415

    try:
        return sdist_path()
    except ExportError as exc:
        pytest.skip(str(exc))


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
