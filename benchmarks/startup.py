"""Start-up time of the command line and of ``import lfjc_opt``, beside ``python -c "import numpy"``.

Each command runs in a fresh interpreter (this one, ``sys.executable``), several times in turn
(the commands interleaved, so a change in the machine's load falls on all of them alike); the
median wall time of each is printed with its ratio to the numpy import, the floor any command
of this toolkit pays. Also prints which of SciPy, CasADi and matplotlib each command loaded
(``--help`` should load none). The target: ``lfjc-opt --help`` and ``lfjc-opt <command> --help``
within 0.5 s. Writes ``benchmarks/results/startup.txt`` (atomically).

``--also DIR`` times the same commands on a second source tree in the same runs (a before/after:
``git archive <commit> | tar -x -C DIR`` exports an earlier commit), its lines marked ``[DIR]``.

Run: ``python benchmarks/startup.py [--repeats N] [--also DIR]``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from lfjc_opt.io.files import atomic_write_text  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
#: The heavy libraries a command should load only when it needs them.
HEAVY = ("scipy", "casadi", "matplotlib")
#: What is timed: a label and the Python code a fresh interpreter runs (the CLI as its entry point does).
CASES = {
    'python -c "import numpy"': "import numpy",
    "import lfjc_opt": "import lfjc_opt",
    "lfjc-opt --help": "from lfjc_opt.cli.main import main; main(['--help'])",
    "lfjc-opt fit --help": "from lfjc_opt.cli.main import main; main(['fit', '--help'])",
    "lfjc-opt mpc --help": "from lfjc_opt.cli.main import main; main(['mpc', '--help'])",
}
#: Printed after the case's code runs (at exit, also after ``--help``'s SystemExit): the heavy modules loaded.
_REPORT = f"import atexit, sys; atexit.register(lambda: print([m for m in {HEAVY!r} if m in sys.modules], file=sys.stderr))"


def _run(code: str, root: Path) -> tuple[float, str]:
    """Wall time (s) of a fresh interpreter running `code` in the source tree `root` (its packages
    come first on the path), and the heavy modules it loaded."""
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", f"{_REPORT}\n{code}"], cwd=root, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{code!r} failed:\n{done.stderr}")
    return elapsed, done.stderr.strip().splitlines()[-1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--repeats", type=int, default=9, help="runs of each command (the median is printed)")
    parser.add_argument("--also", metavar="DIR", type=Path, default=None,
                        help="a second source tree timed in the same runs (e.g. an earlier commit's)")
    args = parser.parse_args()
    trees = [("", ROOT)] + ([(f" [{args.also.name}]", args.also.resolve())] if args.also else [])
    cases = {label + mark: (code, root) for mark, root in trees for label, code in CASES.items()
             if not (mark and label == 'python -c "import numpy"')}
    times: dict[str, list[float]] = {label: [] for label in cases}
    loaded: dict[str, str] = {}
    for _ in range(args.repeats):
        for label, (code, root) in cases.items():
            elapsed, loaded[label] = _run(code, root)
            times[label].append(elapsed)
    base = statistics.median(times['python -c "import numpy"'])
    lines = [f"Start-up, median of {args.repeats} runs each (interleaved), {sys.executable}",
             f"{'command':<36} {'median (s)':>10} {'min (s)':>8} {'x numpy':>8}  heavy modules loaded"]
    for label, runs in times.items():
        median = statistics.median(runs)
        lines.append(f"{label:<36} {median:>10.3f} {min(runs):>8.3f} {median / base:>8.2f}  {loaded[label]}")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    RESULTS.mkdir(exist_ok=True)
    atomic_write_text(RESULTS / "startup.txt", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
