"""Shared test settings: a fixed hypothesis profile, the real-data folder, headless plots."""

from __future__ import annotations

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
