"""Where lfjc-opt keeps what it builds or fetches once, outside any working folder.

One folder, ``$LFJC_OPT_CACHE`` when set, else the user's cache folder (``$XDG_CACHE_HOME`` or
``~/.cache``; ``%LOCALAPPDATA%`` on Windows) under ``lfjc-opt``: compiled CasADi functions in its
``casadi/`` (:mod:`lfjc_opt.model.codegen`), DAQP's source distributions in it directly
(:mod:`mpc.export.sources`). The test suite points the variable at a temporary folder of its own.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

#: Environment variable naming the cache folder.
CACHE_ENV = "LFJC_OPT_CACHE"


def cache_root() -> Path:
    """``$LFJC_OPT_CACHE``, else ``<user cache folder>/lfjc-opt`` (the folder need not exist yet)."""
    own = os.environ.get(CACHE_ENV)
    if own:
        return Path(own)
    if sys.platform == "win32" and os.environ.get("LOCALAPPDATA"):
        base = Path(os.environ["LOCALAPPDATA"])
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "lfjc-opt"
