"""How long a fresh install takes: ``make .venv/.installed`` in a fresh clone of this checkout.

The clone (of the committed HEAD) is made in a temporary folder, with its own cache folder
(``LFJC_OPT_CACHE``) so that DAQP's sdist is really downloaded, and ``--no-pip-cache`` also
keeps pip from its download cache (a machine that never installed these packages). Prints
the wall time of the whole target and of its steps as make runs them (their output lines
stamped with the seconds since the start), and exits with make's status. The target is held
to 90 s on this project's 2-core machine (the issue "Reliability round three").

Run: ``python benchmarks/install.py [--no-pip-cache] [--keep]``. Nothing is written into this
checkout. (That the install goes on when the sdist cannot be downloaded is tested by
tests/test_install.py.)
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--no-pip-cache", action="store_true", help="install without pip's download cache")
    parser.add_argument("--keep", action="store_true", help="keep the clone (its path is printed)")
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="lfjc-opt-install-"))
    clone = folder / "clone"
    subprocess.run(["git", "clone", "--quiet", str(ROOT), str(clone)], check=True)
    env = dict(os.environ, LFJC_OPT_CACHE=str(folder / "cache"))
    if args.no_pip_cache:
        env["PIP_NO_CACHE_DIR"] = "1"
    start = time.perf_counter()
    make = subprocess.Popen(["make", ".venv/.installed"], cwd=clone, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    for line in make.stdout:
        print(f"{time.perf_counter() - start:7.1f} s  {line}", end="")
    status = make.wait()
    total = time.perf_counter() - start
    print(f"make .venv/.installed: {total:.1f} s, exit status {status}"
          f"{' (pip cache off)' if args.no_pip_cache else ''}; sdist cached: "
          f"{sorted(p.name for p in (folder / 'cache').glob('daqp-*.tar.gz'))}")
    if args.keep:
        print(f"the clone: {clone}")
    else:
        shutil.rmtree(folder, ignore_errors=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
