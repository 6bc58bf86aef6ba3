"""DAQP's C sources, from the source distribution of the installed `daqp` on PyPI.

The exported controller links DAQP's own C solver of the same version as the Python package
the MPC runs on, so host and target run the same algorithm. Its sources are never part of
this repository: :func:`daqp_sources` finds the sdist ``daqp-<version>.tar.gz`` in the
project's cache folder (:func:`lfjc_opt.cache.cache_root`, ``$LFJC_OPT_CACHE``) or downloads it (:func:`sdist_path`:
the file alone, nothing built), checks its SHA-256 for the versions the export was written
against (:data:`SUPPORTED`), and extracts ``csrc/src``, ``csrc/include`` and ``LICENSE`` into
the export folder. ``make`` fills the cache when it installs the package (:func:`fetch`, or
``python -m mpc.export``), and goes on without it offline; the export then stops
with an :class:`mpc.errors.ExportError` naming the command that fetches it.

The sdist (0.11.0) holds ``csrc/src/*.c`` (11 files), ``csrc/include/*.h``, the Cython
binding and ``setup.py``; it does not ship DAQP's ``codegen/``: the generated controller lays
the solver's workspace out itself (see ``templates/controller.c.in``).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import urllib.parse
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from lfjc_opt.cache import CACHE_ENV, cache_root
from mpc.errors import ExportError

#: DAQP versions whose workspace layout the generated set-up code mirrors, with the SHA-256 of
#: their sdist on PyPI. A new version needs its struct layout checked (the tests do) first;
#: pyproject.toml pins daqp to these.
SUPPORTED: dict[str, str] = {
    "0.11.0": "2f27baf18d2acca14186498e651b34e0bed455627e777d3fd8ba655e7e40f920",
}

#: The package index whose JSON project page (PEP 691) lists the sdist; ``$PIP_INDEX_URL``
#: replaces it.
INDEX = "https://pypi.org/simple"

#: The command that puts the installed daqp's sdist into the cache.
FETCH_COMMAND = "python -m mpc.export"

#: Every source DAQP's own setup.py compiles.
SOURCES = ("api.c", "auxiliary.c", "avi.c", "bnb.c", "daqp.c", "daqp_prox.c", "eq_elim.c",
           "factorization.c", "hierarchical.c", "presolve.c", "utils.c")

#: Those of the dense-QP path the controller runs; the others' entry points are stubbed in
#: the generated code when it is built with ``DAQP_FEATURES=dense`` (the default).
DENSE_SOURCES = ("api.c", "auxiliary.c", "daqp.c", "factorization.c", "utils.c")

#: Seconds a download may wait on the network before it gives up (offline: at once).
_TIMEOUT = 20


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


def _pip_download(version: str, folder: Path | str) -> list[str]:
    """``pip download`` of the sdist alone: DAQP from source, its build requirements (which pip
    installs to read the sdist's metadata) as wheels, so nothing is compiled."""
    return ["download", f"daqp=={version}", "--no-deps", "--only-binary", ":all:", "--no-binary", "daqp",
            "-d", str(folder)]


def _from_index(version: str, target: Path) -> None:
    """Download ``daqp-<version>.tar.gz`` as the index's JSON project page lists it into `target`,
    refused unless the index's SHA-256 (when it gives one) and the file's are :data:`SUPPORTED`'s.

    Raises
    ------
    OSError
        The index or the file cannot be read (offline, no such file on the index).
    ExportError
        The hashes differ.
    """
    if os.environ.get("PIP_NO_INDEX", "").lower() in ("1", "true", "yes", "on"):
        raise OSError("PIP_NO_INDEX is set")
    index = os.environ.get("PIP_INDEX_URL") or INDEX
    page_url = f"{index.rstrip('/')}/daqp/"
    request = urllib.request.Request(page_url, headers={"Accept": "application/vnd.pypi.simple.v1+json"})
    try:
        with urllib.request.urlopen(request, timeout=_TIMEOUT) as page:
            files = json.load(page)["files"]
        (entry,) = [f for f in files if f.get("filename") == target.name]
        listed, url = entry.get("hashes", {}).get("sha256"), urllib.parse.urljoin(page_url, entry["url"])
    except (ValueError, KeyError, TypeError, AttributeError) as exc:  # no JSON page, no such file, an odd entry
        raise OSError(f"{index} does not list {target.name} ({type(exc).__name__}: {exc})") from exc
    if listed not in (None, SUPPORTED[version]):
        raise ExportError(f"{index} lists {target.name} with SHA-256 {listed}, expected {SUPPORTED[version]}")
    with urllib.request.urlopen(urllib.request.Request(url), timeout=_TIMEOUT) as body:
        data = body.read()
    digest = _sha256(data)
    if digest != SUPPORTED[version]:
        raise ExportError(f"{url} gave a file with SHA-256 {digest}, expected {SUPPORTED[version]}")
    target.write_bytes(data)


def sdist_path(version: str | None = None) -> Path:
    """The cached ``daqp-<version>.tar.gz`` (the installed version when None), downloaded into the
    cache when it is missing: from the index's JSON project page (``$PIP_INDEX_URL`` or PyPI;
    not with ``$PIP_NO_INDEX``), else by ``pip download`` of the file alone (which honours pip's
    own configuration); neither builds anything. A downloaded file lands in the cache (renamed
    into place, atomic) only when its SHA-256 is :data:`SUPPORTED`'s.

    Raises
    ------
    ExportError
        A version the export does not support, or the file cannot be had (no network, no such
        version on the index, a wrong hash); the message names the command that fetches it and
        the folder it must land in.
    """
    version = version or installed_version()
    if version not in SUPPORTED:
        raise ExportError(f"daqp {version} is installed; the C export supports daqp "
                          f"{', '.join(sorted(SUPPORTED))} (the workspace layout is version-specific)")
    directory = cache_root()
    target = directory / f"daqp-{version}.tar.gz"
    if target.is_file():
        return target
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=directory, prefix=".fetch-") as tmp:
            found = Path(tmp) / target.name
            try:
                _from_index(version, found)
            except OSError as exc:
                failure = f"{exc}"
                done = subprocess.run([sys.executable, "-m", "pip", *_pip_download(version, tmp), "--quiet",
                                       "--retries", "0", "--timeout", str(_TIMEOUT)],
                                      capture_output=True, text=True, timeout=300)
                if not found.is_file():
                    tail = " | ".join((done.stderr or done.stdout).strip().splitlines()[-2:])
                    raise OSError(f"{failure}; pip: {tail or 'no output'}") from None
                digest = _sha256(found.read_bytes())
                if digest != SUPPORTED[version]:
                    raise ExportError(f"pip downloaded a {target.name} with SHA-256 {digest}, "
                                      f"expected {SUPPORTED[version]}")
            os.replace(found, target)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise ExportError(f"DAQP's C sources (the daqp {version} sdist) are not in {directory} and could not be "
                          f"downloaded ({str(exc)[:400]}): run `{FETCH_COMMAND}` where PyPI is reachable, or put "
                          f"{target.name} (SHA-256 {SUPPORTED[version]}) into {directory} "
                          f"(`pip {' '.join(_pip_download(version, directory))}`); "
                          f"{CACHE_ENV} names another folder") from None
    return target


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _check_hash(path: Path, version: str) -> None:
    digest = _sha256(path.read_bytes())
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
    package, and goes on whatever it returns); prints where it is, or why it is not there and
    how to fetch it later. Returns the exit code: 0, or 1 when the sdist could not be had."""
    try:
        print(f"DAQP's C sources for the C export: {sdist_path()}")
    except ExportError as exc:
        print(f"note: the C export (mpc.export_c, lfjc-opt export) will need them: {exc}", file=sys.stderr)
        return 1
    return 0

