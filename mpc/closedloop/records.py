"""Closed-loop runs as tables of columns, written as CSV, MATLAB ``.mat`` or JSON.

One run's columns: ``t`` (s), the target ``r`` (m), the input ``disturbance`` (V), the command
``vm`` (V, as the amplifier passes it), the true states ``xc, x2`` (m) and ``dxc, dx2`` (m/s),
the encoder readings ``xc_meas, x2_meas`` (m), the controller's estimates ``xc_hat, x2_hat,
dxc_hat, dx2_hat`` and ``d_hat`` (V), and its time per step ``step_time`` (s). A second
controller's columns carry a prefix (``lqr_vm``, …). Named as a log's columns, so the file
reads back as a `Log` (``read_log``: the true states, sampled at the controller's Ts).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lfjc_opt.io.files import atomic_open, write_csv_rows
from lfjc_opt.lazy import lazy_import
from mpc.closedloop.loop import ClosedLoopResult
from mpc.closedloop.options import RUN_SUFFIXES
from mpc.errors import MPCError

scipy_io = lazy_import("scipy.io")

#: Unit of each column (without a controller's prefix).
COLUMN_UNITS = {
    "t": "s", "r": "m", "disturbance": "V", "vm": "V", "xc": "m", "x2": "m", "dxc": "m/s", "dx2": "m/s",
    "xc_meas": "m", "x2_meas": "m", "xc_hat": "m", "x2_hat": "m", "dxc_hat": "m/s", "dx2_hat": "m/s",
    "d_hat": "V", "step_time": "s",
}
_SHARED = ("t", "r", "disturbance")


def run_columns(runs: Sequence[tuple[str, ClosedLoopResult]]) -> dict[str, np.ndarray]:
    """The columns (n,) of `runs` ``[(prefix, run), …]`` on one time grid: the shared ``t``,
    ``r`` and ``disturbance`` of the first run, then each run's own columns after its prefix
    (``""`` for the first, e.g. ``"lqr_"`` for a second controller)."""
    if not runs:
        raise MPCError("no closed-loop runs to tabulate")
    first = runs[0][1]
    disturbance = first.disturbance if first.disturbance is not None else np.zeros(first.t.size)
    columns = {"t": first.t, "r": first.r, "disturbance": disturbance}
    for prefix, run in runs:
        if run.t.shape != first.t.shape:
            raise MPCError(f"runs to tabulate must share a time grid; {prefix or 'the first'} has {run.t.size} samples, "
                           f"not {first.t.size}")
        own = {"vm": run.u, "xc": run.x[:, 0], "x2": run.x[:, 1], "dxc": run.x[:, 2], "dx2": run.x[:, 3],
               "xc_meas": run.y[:, 0], "x2_meas": run.y[:, 1], "xc_hat": run.x_hat[:, 0], "x2_hat": run.x_hat[:, 1],
               "dxc_hat": run.x_hat[:, 2], "dx2_hat": run.x_hat[:, 3], "d_hat": run.d_hat, "step_time": run.step_time}
        columns.update({prefix + name: np.asarray(values, dtype=float) for name, values in own.items()})
    return columns


def _unit(name: str) -> str:
    return COLUMN_UNITS.get(name, COLUMN_UNITS.get(name.split("_", 1)[-1], ""))


def write_runs(runs: Sequence[tuple[str, ClosedLoopResult]], path: str | Path, description: str = "") -> None:
    """Write the columns of `runs` (see :func:`run_columns`) to `path`, atomically, by its suffix.

    ``.csv``: `description` and the units as ``#`` comment lines, a header, then rows of
    :data:`lfjc_opt.io.files.CSV_DIGITS` significant digits. ``.mat``: one vector per column (the "vectors"
    layout `load_mat` reads) and ``description``. ``.json``: ``{"description", "units",
    "columns": {name: [values]}}``.

    Raises
    ------
    MPCError
        An unsupported suffix.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in RUN_SUFFIXES:
        raise MPCError(f"unsupported run file {str(path)!r}; supported: {', '.join(RUN_SUFFIXES)}")
    columns = {name: values + 0.0 for name, values in run_columns(runs).items()}   # + 0.0: no -0 in the file
    units = {name: _unit(name) for name in columns}
    if suffix == ".csv":
        with atomic_open(path, "w", newline="") as fh:
            fh.writelines(f"# {line}\n" for line in description.splitlines())
            fh.write("# units: " + ", ".join(f"{n} {u}" for n, u in units.items()) + "\n")
            fh.write(",".join(columns) + "\n")
            write_csv_rows(fh, np.column_stack(list(columns.values())))
    elif suffix == ".mat":
        with atomic_open(path, "wb") as fh:
            scipy_io.savemat(fh, {**columns, "description": description}, oned_as="column")
    else:
        text = json.dumps({"description": description, "units": units,
                           "columns": {n: v.tolist() for n, v in columns.items()}}, allow_nan=False)
        with atomic_open(path, "w") as fh:
            fh.write(text + "\n")
