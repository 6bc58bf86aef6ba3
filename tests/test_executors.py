"""Executors: a script that starts the process pool without the ``__main__`` guard gets our error
saying what to do (in the parent and in the workers that import it); an item has its process to
itself, so gathering its warnings with ``warnings.catch_warnings`` sees its own and no other's."""

import os
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

from lfjc_opt.parallel.executors import InProcess

ROOT = Path(__file__).resolve().parents[1]


def test_a_script_without_the_main_guard_is_told_to_add_it(tmp_path):
    script = tmp_path / "unguarded.py"
    script.write_text("import math\nfrom lfjc_opt.parallel.executors import ProcessPool\n"
                      "print(list(ProcessPool(1).map_unordered(math.sqrt, [4.0])))\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 1 and "[2.0]" not in proc.stdout
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("lfjc_opt.errors.ExecutorError: the process pool's workers cannot start: a script that "
                           "uses the process pool") and 'if __name__ == "__main__":' in last and "InProcess" in last
    assert "RuntimeError" not in proc.stderr and "BrokenProcessPool" not in proc.stderr  # in the workers neither


def _gather(item: int) -> tuple[int, list[str]]:
    """Warn `item` twice a few ms apart, gathering the warnings as a worker function does; how
    many items ran at once (the most seen while this one ran) and what it gathered."""
    global _running, _most
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with _count:
            _running += 1
            _most = max(_most, _running)
        for _ in range(2):
            warnings.warn(f"item {item}", UserWarning)
            time.sleep(0.01)
        with _count:
            _running -= 1
    return item, [str(w.message) for w in caught]


_count = threading.Lock()
_running = _most = 0


def test_items_mapped_from_two_threads_take_turns_and_gather_their_own_warnings():
    start, shown = threading.Event(), warnings.showwarning
    outcomes: dict[int, list[str]] = {}

    def run(items: list[int]) -> None:
        start.wait()
        outcomes.update(outcome for _, outcome in InProcess().map_unordered(_gather, items))

    threads = [threading.Thread(target=run, args=(items,)) for items in ([0, 1, 2], [3, 4, 5])]
    for thread in threads:
        thread.start()
    start.set()
    for thread in threads:
        thread.join()
    assert _most == 1
    assert outcomes == {i: [f"item {i}"] * 2 for i in range(6)}
    assert warnings.showwarning is shown  # each recorder restored what it found
