"""DAQP's C sources, from the source distribution of the installed `daqp` on PyPI.

The exported controller links DAQP's own C solver of the same version as the Python package
the MPC runs on, so host and target run the same algorithm. Its sources are never part of
this repository: :func:`daqp_sources` finds the sdist ``daqp-<version>.tar.gz`` in a cache
folder (:func:`cache_dir`) or fetches it with ``pip download``, checks its SHA-256 for the
versions the export was written against (:data:`SUPPORTED`), and extracts ``csrc/src``,
``csrc/include`` and ``LICENSE`` into the export folder. ``make`` fills the cache when it
installs the package (:func:`fetch`); offline without the file, the
export stops with an :class:`mpc.errors.ExportError` naming the command that fetches it.

The sdist (0.11.0) holds ``csrc/src/*.c`` (11 files), ``csrc/include/*.h``, the Cython
binding and ``setup.py``; it does not ship DAQP's ``codegen/``: the generated controller lays
the solver's workspace out itself (see ``templates/controller.c.in``).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from dataclasses import dataclass
from pathlib import Path

from mpc.errors import ExportError

__all__ = ["DAQPSources", "daqp_sources", "sdist_path", "cache_dir", "installed_version", "SUPPORTED",
           "CACHE_ENV", "SOURCES", "DENSE_SOURCES", "fetch"]

#: DAQP versions whose workspace layout the generated set-up code mirrors, with the SHA-256 of
#: their sdist on PyPI. A new version needs its struct layout checked (the tests do) first.
SUPPORTED: dict[str, str] = {
    "0.11.0": "2f27baf18d2acca14186498e651b34e0bed455627e777d3fd8ba655e7e40f920",
}

#: Environment variable naming a folder that holds (or is to hold) ``daqp-<version>.tar.gz``.
CACHE_ENV = "LFJC_DAQP_SDIST_DIR"

#: Every source DAQP's own setup.py compiles.
SOURCES = ("api.c", "auxiliary.c", "avi.c", "bnb.c", "daqp.c", "daqp_prox.c", "eq_elim.c",
           "factorization.c", "hierarchical.c", "presolve.c", "utils.c")

#: Those of the dense-QP path the controller runs; the others' entry points are stubbed in
#: the generated code when it is built with ``DAQP_FEATURES=dense`` (the default).
DENSE_SOURCES = ("api.c", "auxiliary.c", "daqp.c", "factorization.c", "utils.c")


@dataclass(frozen=True)
class DAQPSources:
    """Where the extracted sources lie: `root` holds ``src/`` (.c), ``include/`` (.h) and the
    ``LICENSE`` of DAQP `version`."""

    version: str
    root: Path

    @property
    def license(self) -> Path:
        """DAQP's licence file (MIT)."""
        return self.root / "LICENSE"

    def c_files(self) -> list[Path]:
        """The .c files, in DAQP's setup.py order."""
        return [self.root / "src" / name for name in SOURCES]


def installed_version() -> str:
    """The version of the installed `daqp` Python package (the one the MPC solves with)."""
    try:
        return importlib.metadata.version("daqp")
    except importlib.metadata.PackageNotFoundError as exc:
        raise ExportError("the daqp package is not installed: pip install daqp") from exc


def cache_dir() -> Path:
    """``$LFJC_DAQP_SDIST_DIR``, else ``$XDG_CACHE_HOME/lfjc-opt`` (``~/.cache/lfjc-opt``)."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "lfjc-opt"


def _pip_command(version: str, folder: Path | str) -> list[str]:
    return [sys.executable, "-m", "pip", "download", f"daqp=={version}", "--no-binary", ":all:", "--no-deps",
            "--quiet", "-d", str(folder)]


def sdist_path(version: str | None = None) -> Path:
    """The cached ``daqp-<version>.tar.gz`` (the installed version when None), fetched with
    ``pip download daqp==<version> --no-binary :all: --no-deps`` when it is missing.

    Raises
    ------
    ExportError
        pip could not fetch it (no network, no such version on the index); the message names
        the command that fetches it and the folder it must land in.
    """
    version = version or installed_version()
    directory = cache_dir()
    target = directory / f"daqp-{version}.tar.gz"
    if target.is_file():
        return target
    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=directory) as tmp:
        # pip reads the sdist's metadata in an isolated build environment (setuptools, Cython
        # from the index: about 10 s, once); the file stays in the cache afterwards.
        done = subprocess.run(_pip_command(version, tmp), capture_output=True, text=True)
        found = Path(tmp) / target.name
        if not found.is_file():
            tail = " | ".join((done.stderr or done.stdout).strip().splitlines()[-2:])
            command = " ".join(_pip_command(version, directory)[1:]).replace("--quiet ", "")
            raise ExportError(f"DAQP's C sources (the daqp {version} sdist) are not in {directory} and pip could "
                              f"not download them ({tail or 'no output'}); run `python {command}` where PyPI "
                              f"is reachable, or set {CACHE_ENV} to a folder holding {target.name}")
        os.replace(found, target)
    return target


def _check_hash(path: Path, version: str) -> None:
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    if digest != SUPPORTED[version]:
        raise ExportError(f"{path} has SHA-256 {digest}, expected {SUPPORTED[version]} for daqp {version}: "
                          "delete it and export again to download it afresh")


def daqp_sources(destination: str | Path, version: str | None = None) -> DAQPSources:
    """Extract DAQP's C sources of `version` (the installed one when None) into
    ``destination/daqp`` (``src/``, ``include/``, ``LICENSE``), replacing what is there.

    Raises
    ------
    ExportError
        A version the generated workspace set-up was not written for (its structs differ),
        or the sdist unavailable, altered, or without the expected files.
    """
    version = version or installed_version()
    if version not in SUPPORTED:
        raise ExportError(f"daqp {version} is installed; the C export supports daqp "
                          f"{', '.join(sorted(SUPPORTED))} (the workspace layout is version-specific)")
    path = sdist_path(version)
    _check_hash(path, version)
    root = Path(destination) / "daqp"
    prefix = f"daqp-{version}/"
    with tarfile.open(path, "r:gz") as tar:
        members = [m for m in tar.getmembers() if m.isfile() and (
            m.name.startswith((f"{prefix}csrc/src/", f"{prefix}csrc/include/")) or m.name == f"{prefix}LICENSE")]
        if root.exists():
            shutil.rmtree(root)
        for member in members:
            rel = Path(member.name[len(prefix):].replace("csrc/", "", 1))
            if ".." in rel.parts:
                raise ExportError(f"unexpected path {member.name!r} in {path}")
            (root / rel).parent.mkdir(parents=True, exist_ok=True)
            with tar.extractfile(member) as src, open(root / rel, "wb") as dst:
                shutil.copyfileobj(src, dst)
    sources = DAQPSources(version, root)
    missing = [p.name for p in sources.c_files() + [sources.license] if not p.is_file()]
    if missing:
        raise ExportError(f"{path} lacks {', '.join(missing)}")
    return sources


def fetch() -> int:
    """Put the installed daqp's sdist into the cache (``make`` runs this after installing the
    package); prints where it is, or the error. Returns the exit code: 0, or 1 on failure."""
    try:
        print(f"DAQP's C sources for the C export: {sdist_path()}")
    except ExportError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0
