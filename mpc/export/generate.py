"""``export_c``: an MPC (and its Kalman filter) as a C99 library linked with DAQP's C solver.

The folder it writes holds ``<name>.c`` and ``<name>.h`` (the controller, its constants as
exact hexadecimal floats, the step), a ``Makefile``, a ``README.md``, the timing harness
``<name>_bench.c`` and its input ``bench_input.bin`` (a recorded closed-loop trace), the
plain C main loop example ``main_loop.c``, the Simulink S-function wrapper ``sfun_<name>.c``
and ``daqp/`` (DAQP's sources and licence from the sdist of the installed daqp,
:mod:`mpc.export.sources`). The
code is rendered from the templates in ``templates/`` (``string.Template``, ``${field}``).
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lfjc_opt.io.files import atomic_folder, atomic_write_text
from lfjc_opt.lazy import lazy_import
from mpc.errors import ExportError
from mpc.export.cformat import c_array, c_double, c_int_array
from mpc.export.data import (
    TRACE_SECONDS,
    ControllerData,
    EstimatorData,
    RowSegments,
    SparseMap,
    bench_trace,
    controller_data,
    estimator_data,
)
from mpc.export.ldp import scaled_rows
from mpc.export.nonlinear import NonlinearExport, export_nmpc_c
from mpc.export.options import ROWS
from mpc.export.render import write_bench_input, write_rendered
from mpc.export.sources import DENSE_SOURCES, SOURCES, daqp_sources
from mpc.nonlinear.rti import NMPC
from mpc.solvers.base import BACKEND_ERROR, MAX_ITER, SOLVED, UNSOLVED

daqp = lazy_import("daqp")

__all__ = ["export_c", "ExportedFiles"]


#: The statistics struct: (field, C type, meaning). The ctypes binding is built from it.
STATS_FIELDS = (
    ("steps", "unsigned long", "steps that returned a command"),
    ("solved", "unsigned long", "steps solved exactly (shortcut or solver)"),
    ("shortcut", "unsigned long", "of which by the unconstrained minimiser, no solver call"),
    ("fallback_shifted", "unsigned long", "steps that applied the previous plan, shifted"),
    ("fallback_lqr", "unsigned long", "steps that applied the saturated LQR"),
    ("solver_failures", "unsigned long", "solves that ended without an optimum (iteration cap, ...)"),
    ("backend_errors", "unsigned long", "solves that returned a non-finite solution"),
    ("bad_input", "unsigned long", "calls refused for a non-finite input"),
    ("last_status", "int", "status of the latest step (the STATUS_ codes)"),
    ("last_exitflag", "int", "DAQP's exit flag at the latest solve (0: no solve)"),
    ("last_iterations", "int", "solver iterations of the latest step (0: shortcut)"),
    ("max_iterations", "int", "most solver iterations of any step"),
    ("ldp_differs", "int", "1: DAQP formed its scaled rows at init otherwise than the exported constants it reads"),
)

_NAME = re.compile(r"[a-z][a-z0-9_]{0,30}\Z")


#: (role, template, file name with {name} for the C prefix) of every rendered file.
_FILES = (("c", "controller.c.in", "{name}.c"), ("h", "controller.h.in", "{name}.h"),
          ("makefile", "Makefile.in", "Makefile"), ("readme", "README.md.in", "README.md"),
          ("bench", "bench.c.in", "{name}_bench.c"), ("sfunction", "sfunction.c.in", "sfun_{name}.c"),
          ("main_loop", "main_loop.c.in", "main_loop.c"))
#: The floating-point flags DAQP's own setup.py compiles its sources with (its Python wheel's):
#: reassociated sums, which the exported Makefile leaves out unless DAQP_CFLAGS names them.
WHEEL_FLAGS = "-O3 -fassociative-math -fno-signed-zeros -fno-trapping-math"


#: The file an export writes last, naming every file it wrote: what marks a folder as an
#: export of ours, which a later export may replace.
MARKER = ".lfjc-export.json"
#: What the exported Makefile builds (its ``clean`` target's list), {name} the C prefix: a later
#: export replaces them with the rest.
_PRODUCTS = ("build", "lib{name}.a", "lib{name}.so", "{name}_bench", "main_loop", "bench_output.bin")


@dataclass(frozen=True)
class ExportedFiles:
    """The paths :func:`export_c` wrote.

    Attributes
    ----------
    c, h : pathlib.Path
        The controller's source and header.
    makefile, readme : pathlib.Path
        How to build it, and what it holds.
    bench, bench_input : pathlib.Path
        The timing harness and its input (the recorded closed-loop trace).
    sfunction : pathlib.Path
        The Simulink wrapper.
    main_loop : pathlib.Path
        The plain C example of a control loop.
    daqp : pathlib.Path
        The folder of DAQP's sources.
    summary : str
        One line on what was exported.
    ram_estimate : int
        About ``sizeof(<name>_t)`` in bytes, from the sizes of its arrays.
    replaced : bool
        Whether it took the place of a previous export.
    """

    c: Path
    h: Path
    makefile: Path
    readme: Path
    bench: Path
    sfunction: Path
    main_loop: Path
    bench_input: Path
    daqp: Path
    summary: str
    ram_estimate: int
    replaced: bool = False


def _map_code(tag: str, sm: SparseMap) -> str:
    return (c_int_array(f"{tag}_COLS", sm.cols) + f"#define {tag}_NCOLS {len(sm.cols)}\n"
            + c_array(tag, sm.values))


def _rows_code(d: ControllerData, in_ram: bool) -> str:
    seg = RowSegments.of(d.A)
    spans = (c_int_array("A_START", seg.start, comment="each general row's span: its first nonzero column")
             + c_int_array("A_LEN", seg.length, comment="and its length to the last nonzero one"))
    if not in_ram:
        return c_array("A", d.A, comment=f"general rows ({d.m - d.ms} x {d.nc}): rate and soft rows") + spans
    return (c_array("A_POOL", seg.pool, comment=f"general rows ({d.m - d.ms} x {d.nc}) as segments of these values: "
                    "see build_rows") + spans + c_int_array("A_OFF", seg.offset))


def ldp_rows(d: ControllerData, rows_in_ram: bool) -> np.ndarray | None:
    """DAQP's scaled LDP rows of `d` as its set-up forms them (``mpc.export.ldp``), kept as
    constant data beside the general rows; None where they are formed into the struct: the
    general rows built at init (`rows_in_ram`) or none of them, rows ``mpc.export.ldp`` does
    not reproduce, or more of them than the LDL factor's memory holds (the C set-up forms
    them there for its check)."""
    nt = d.nc + d.ns
    if rows_in_ram or d.m == d.ms or (d.m - d.ms) * d.nc > (nt + 1) * (nt + 2) // 2:
        return None
    return scaled_rows(d.H, d.A, float(daqp.Model().settings["zero_tol"]))


def _constants(d: ControllerData, kf: EstimatorData | None, rows_in_ram: bool, M: np.ndarray | None) -> str:
    same_bounds = d.Bu.cols == d.Bl.cols and np.array_equal(d.Bu.values, d.Bl.values)
    parts = [
        c_array("H", d.H, comment=f"Hessian over the inputs ({d.nc} x {d.nc}, row-major)"),
        _rows_code(d, rows_in_ram),
        c_int_array("SENSE", d.sense, comment="DAQP's constraint flags, cold start"),
        c_array("BU0", d.bu0, comment="row bounds: bupper = BU0 + BU p, blower = BL0 + BL p"),
        _map_code("BU", d.Bu), c_array("BL0", d.bl0),
        ("/* the lower bounds move with the upper ones (the same rows of the p-map): one sum for both */\n"
         "#define SAME_BOUNDS_MAP 1\n") if same_bounds
        else "#define SAME_BOUNDS_MAP 0\n" + _map_code("BL", d.Bl),
        "/* linear cost f = QF p */\n" + _map_code("QF", d.Qf),
        c_array("OUT_Z0", d.out_z[0], comment="first move u0 = OUT_Z0 c + OUT_S[0] p"),
        c_array("OUT_S", d.out_s, comment=f"plan rows over p ({d.N} x 7)"),
        c_array("K", d.K, comment="LQR gain (V/m, V s/m)"),
    ]
    rows = d.first_move_rows
    parts.append(c_int_array("U0_ROWS", rows, comment="the hard rows that bound the first move's variable "
                             "U0_VAR alone (coefficient 1)") + f"#define U0_NROWS {len(rows)}\n"
                 + f"#define U0_VAR {int(np.flatnonzero(d.out_z[0])[0]) if rows else 0}\n")
    if M is not None:
        parts.append(c_array("LDP_M", M, comment=f"DAQP's scaled LDP rows M = A R^-1 ({d.m - d.ms} x {d.nc}), "
                             "as its set-up forms them: checked at init"))
    if d.shortcuts:
        parts.append("/* [c; u0] = CS p: the unconstrained minimiser and its first move */\n"
                     + _map_code("CS", SparseMap.of(d.Cs)))
    if not d.out_z_identity:
        parts.append(c_array("OUT_Z", d.out_z, comment=f"plan rows over c ({d.N} x {d.nc})"))
    if d.ns:
        parts += [c_array("SOFT_RHO", d.rho, comment="soft rows: reciprocal quadratic weight"),
                  c_array("SOFT_W", d.w, comment="soft rows: linear weight")]
    if kf is not None:
        parts += [c_array("KF_A", kf.A, comment="estimator: z = KF_A z + KF_B u"), c_array("KF_B", kf.B),
                  c_array("KF_L", kf.L, comment="estimator gain: z += KF_L (y - z[:2])")]
    return "\n".join(parts)


def _settings_code(d: ControllerData) -> str:
    """C statements that set DAQP's settings as daqp.Model's settings setter does."""
    defaults = daqp.Model().settings
    lines = [f"    c->settings.{key} = {c_double(value) if isinstance(value, float) else int(value)};"
             for key, value in d.settings.items()]
    if d.settings["rho_soft"] != defaults["rho_soft"] or d.settings["w_soft"] != defaults["w_soft"]:
        lines.append("    daqp_refresh_soft_weights(w);")
    return "\n".join(lines)


def _summary(d: ControllerData, kf: EstimatorData | None, rows_in_ram: bool) -> str:
    limits = [f"|u| <= {d.u_max:g} V"]
    if np.isfinite(d.du_max):
        limits.append(f"|du| <= {d.du_max:g} V/sample")
    if d.ns:
        limits.append(f"{d.ns} soft rows")
    estimator = "no estimator" if kf is None else (
        "steady-state Kalman filter" + (" with an input-disturbance state" if kf.disturbance else ""))
    return (f"N = {d.N}, Ts = {d.Ts:g} s, {d.nc} inputs, {d.m} rows; " + ", ".join(limits) + f"; {estimator}; "
            f"shortcut {'on' if d.shortcuts else 'off'}; DAQP iter_limit {d.settings['iter_limit']}"
            + ("; general rows built at init." if rows_in_ram else "."))


#: The sample function of the exported README, with and without an exported estimator.
_USE = {True: """void sample(const double y[2], double r, double *u)
{
    int status = {name}_step(&mpc, y, r, u);   /* y: cart positions (m), r: target (m) */
    (void)status;                               /* < 0: bad input, *u = 0 */
}""", False: """void sample(const double x[4], double r, double d, double *u)
{
    /* x: [xc, x2, dxc, dx2] (m, m/s), r: target (m), d: input disturbance (V) */
    int status = {name}_step_state(&mpc, x, r, d, u);
    (void)status;                               /* < 0: bad input, *u = 0 */
}"""}


#: The exported README's word on where the general rows live (built at init or not).
_ROWS_NOTE = {False: "the solver's general rows (rate and soft rows) are constant data (flash); exported with "
                     "`rows=\"init\"` (`lfjc-opt export --rows init`) they are built at init into the struct "
                     "instead: less code + data, as much more RAM.",
              True: "it holds the solver's general rows (rate and soft rows), which `{name}_init` builds from "
                    "their segments (a few hundred constants instead of the dense rows), and DAQP's scaled "
                    "rows M = A R^-1, which DAQP forms from them."}


#: The exported README's word on DAQP's scaled rows M (constants or formed into the struct).
_LDP_NOTE = {True: " DAQP's scaled rows M = A R^-1 are constant data too (DAQP forms them at init into the "
                   "memory of its factor, which no solve has used yet, and they are checked bit for bit).",
             False: ""}


def _struct_bytes(d: ControllerData, nt: int, rows_in_ram: bool, ldp_in_flash: bool) -> int:
    """About sizeof(<name>_t): its arrays of doubles and ints (see controller.h.in)."""
    mA = d.m - d.ms
    doubles = ((mA * d.nc if rows_in_ram else 0) + (0 if ldp_in_flash else max(mA * d.nc, 1))
               + d.nc * 6 + 5 * d.m + max(mA, 1) + d.nc * (d.nc + 1) // 2 + 5 * (nt + 1)
               + (nt + 1) * (nt + 2) // 2 + 2 * d.nc + 1 + 14 + 5)
    ints = d.m + (nt + 1) + d.nc
    return 8 * doubles + 4 * ints + 1024


def substitutions(d: ControllerData, kf: EstimatorData | None, name: str, daqp_version: str,
                  rows_in_ram: bool = False) -> dict[str, Any]:
    """The template fields for controller `d`, estimator `kf` (or None), C prefix `name`, the
    general rows built at init (`rows_in_ram`) or constants."""
    nt = d.nc + d.ns                                 # DAQP's n + ns: the bound of its working set
    mA = d.m - d.ms
    M = ldp_rows(d, rows_in_ram)
    nz = 0 if kf is None else kf.A.shape[0]
    try:
        tool = importlib.metadata.version("lfjc-opt")
    except importlib.metadata.PackageNotFoundError:
        tool = "(source tree)"
    notes = d.notes + ([] if kf is None else [
        "The C estimator predicts with the command it returned; the Python loop predicts with the "
        "amplifier's output, the same while |u| stays within the amplifier's limit."])
    return {
        "name": name, "NAME": name.upper(), "tool_version": tool, "daqp_version": daqp_version,
        "summary": _summary(d, kf, rows_in_ram), "rows_in_ram": int(rows_in_ram),
        "rows_note": _ROWS_NOTE[rows_in_ram].replace("{name}", name), "N": d.N, "Ts_c": c_double(d.Ts), "Ts": f"{d.Ts:g}", "u_max_c": c_double(d.u_max),
        "nc": d.nc, "m": d.m, "ms": d.ms, "ns": d.ns, "has_kf": int(kf is not None), "nz": nz,
        "nz_1": max(nz, 1), "mA_n": max(mA * d.nc, 1), "mA_1": max(mA, 1),
        "rinv_n": d.nc * (d.nc + 1) // 2, "nt1": nt + 1, "l_n": (nt + 1) * (nt + 2) // 2,
        "stats_fields": "\n".join(f"    {ctype} {field}; /* {doc} */" for field, ctype, doc in STATS_FIELDS),
        "struct_kb": f"{_struct_bytes(d, nt, rows_in_ram, M is not None) / 1024:.0f}", "ldp_in_flash": int(M is not None),
        "ldp_note": _LDP_NOTE[M is not None],
        "shortcuts": int(d.shortcuts), "out_z_identity": int(d.out_z_identity),
        "has_rate": int(np.isfinite(d.du_max)), "r_max_c": c_double(d.r_max), "du_max_c": c_double(d.du_max),
        "primal_tol_c": c_double(d.primal_tol), "constants": _constants(d, kf, rows_in_ram, M), "settings_code": _settings_code(d),
        "notes": "\n".join(f"- {n}" for n in notes) or "- none",
        "daqp_c_files": " ".join(SOURCES), "daqp_wheel_flags": WHEEL_FLAGS, "daqp_dense_files": " ".join(DENSE_SOURCES),
        "daqp_dense_modules": " ".join(f.removesuffix(".c") for f in DENSE_SOURCES),
        "use_sample": _USE[kf is not None].replace("{name}", name), "iter_limit": d.settings["iter_limit"], "status_solved": SOLVED, "status_max_iter": MAX_ITER,
        "status_unsolved": UNSOLVED, "status_backend_error": BACKEND_ERROR,
        "trace_records": int(round(TRACE_SECONDS / d.Ts)),
    }


def export_c(controller: Any, directory: str | Path, *, estimator: Any = None, name: str = "lfjc_mpc",
             rows: str = "const") -> ExportedFiles | NonlinearExport:
    """Write `controller` (an :class:`mpc.MPC` solved by DAQP) and `estimator` (a
    :class:`mpc.KalmanFilter` or None) as a self-contained C99 library into `directory`; an
    :class:`mpc.NMPC` (with an :class:`mpc.MHE` or None) goes to
    ``mpc.export.nonlinear.export_nmpc_c``.

    Parameters
    ----------
    controller
        The MPC: its condensed QP, limits, LQR gain, DAQP settings (iteration cap) and
        shortcut are exported. Its deadline is not (the C step has no clock).
    directory
        Output folder: a new or empty one, or a previous export (its ``MARKER`` file names
        what it wrote), which is replaced as a whole. The files are written into a new folder
        beside it that then takes its place: on any failure `directory` is left as it was.
    estimator
        The Kalman filter the C step runs on the measured positions (``<name>_step``); None:
        only ``<name>_step_state`` (the state and disturbance come from the caller).
    name
        Prefix of every exported symbol and file: lowercase letters, digits and ``_``.
    rows
        Where the solver's general rows and DAQP's scaled form of them (``M = A R^-1``) live
        (``ROWS``): ``"const"``, both as constant data (no RAM; ``M`` as DAQP's set-up forms
        it, checked by ``<name>_init``); ``"init"``, the rows built by ``<name>_init`` into the
        struct from their segments (the condensed prediction's Toeplitz rows share their
        values) and ``M`` formed there by DAQP, which moves them from the constant data to
        RAM: S3 at N = 50 takes 117 kB less code + data and 117 kB more RAM. The moves are
        the same bit for bit.

    Returns
    -------
    ExportedFiles
        The paths written. Build with ``make`` in `directory` (see its README.md).

    Raises
    ------
    ExportError
        A controller the C code does not reproduce (another solver than DAQP), an estimator
        at another sample time, a bad `name` or `rows`, an unsupported daqp version, DAQP's sources
        unavailable (offline without the cached sdist: the message names the pip command), or
        a `directory` holding files no export of ours wrote (none is deleted or overwritten).

    Examples
    --------
    >>> import tempfile
    >>> from lfjc_opt import Parameters
    >>> from mpc import MPC, KalmanFilter, export_c
    >>> rig = Parameters()
    >>> files = export_c(MPC(rig, Ts=0.01, u_max=5.0), tempfile.mkdtemp() + "/lfjc_mpc", estimator=KalmanFilter(rig, 0.01))
    >>> files.c.name, files.h.name
    ('lfjc_mpc.c', 'lfjc_mpc.h')
    """
    if isinstance(controller, NMPC):                      # the nonlinear export (mpc.export.nonlinear)
        return export_nmpc_c(controller, directory, mhe=estimator, name=name)
    if not isinstance(name, str) or not _NAME.match(name):
        raise ExportError(f"name must be a C identifier of lowercase letters, digits and _ (at most 31), got {name!r}")
    if rows not in ROWS:
        raise ExportError(f"rows must be one of {', '.join(ROWS)}, got {rows!r}")
    d = controller_data(controller)
    rows_in_ram = rows == "init" and d.m > d.ms
    kf = None if estimator is None else estimator_data(estimator, d.Ts)
    out = Path(directory)
    replaced = _previous_export(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_folder(out) as staging:
        sources = daqp_sources(staging)
        fields = substitutions(d, kf, name, sources.version, rows_in_ram)
        paths = {role: out / filename.format(name=name) for role, _, filename in _FILES}
        write_rendered(staging, {template: paths[role].name for role, template, _ in _FILES}, fields)
        paths["bench_input"] = out / write_bench_input(staging, bench_trace(controller)).name
        written = sorted(str(p.relative_to(staging)) for p in staging.rglob("*") if p.is_file())
        atomic_write_text(staging / MARKER, json.dumps({"toolkit": fields["tool_version"], "name": name, "files": written,
                                                        "products": [p.format(name=name) for p in _PRODUCTS]},
                                                       indent=1) + "\n")
    return ExportedFiles(daqp=out / sources.root.name, summary=fields["summary"], replaced=replaced,
                         ram_estimate=_struct_bytes(d, d.nc + d.ns, rows_in_ram, bool(fields["ldp_in_flash"])),
                         **paths)


def _previous_export(out: Path) -> bool:
    """Whether the folder `out` holds a previous export (True: it may be replaced), or is absent
    or empty (False).

    Raises
    ------
    ExportError
        `out` is a file, or a folder holding anything no export of ours wrote: a folder without
        the ``MARKER`` file, or a file its marker does not name (nor the Makefile built).
    """
    if out.exists() and not out.is_dir():
        raise ExportError(f"{out} exists and is not a folder")
    if not out.is_dir() or not any(out.iterdir()):
        return False
    try:
        marker = json.loads((out / MARKER).read_text(encoding="utf-8"))
        ours = {str(f) for f in marker["files"]} | {MARKER}
        built = tuple(str(p) for p in marker["products"])
    except FileNotFoundError:
        raise ExportError(f"{out} is not empty and holds no export of ours (no {MARKER}): the export writes a "
                          "Makefile, README.md and daqp/ and would replace the folder; give a new or empty "
                          "folder") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ExportError(f"{out / MARKER} is unreadable ({exc}): the folder is not replaced; give a new or "
                          "empty folder") from None
    foreign = []
    for root, folders, files in os.walk(out):
        rel = Path(root).relative_to(out)
        folders[:] = [f for f in folders if str(rel / f) not in built]
        foreign += [str(rel / f) for f in files if str(rel / f) not in ours and str(rel / f) not in built]
    if foreign:
        shown = ", ".join(sorted(foreign)[:5]) + (", …" if len(foreign) > 5 else "")
        raise ExportError(f"{out} is a previous export but also holds files it did not write ({shown}); the "
                          "export replaces the folder as a whole, so move them out or give a new folder")
    return True
