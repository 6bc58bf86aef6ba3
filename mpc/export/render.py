"""What both exports (``export_c`` of an MPC, and of an NMPC) write the same way: the templates
of ``templates/`` rendered (``string.Template``, ``${field}``) with the C fragments their
timing harnesses and main loops share, and the harness's input, the recorded trace."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from string import Template
from typing import Any

import numpy as np

from lfjc_opt.io.files import atomic_open, atomic_write_text

TEMPLATES = Path(__file__).resolve().parent / "templates"
#: The timing harness's input: the recorded trace (:func:`mpc.export.data.bench_trace`).
BENCH_INPUT = "bench_input.bin"
#: The C fragments (field -> template) both exports include: the harness's clocks, percentiles
#: and record reader, the main loop's stand-in I/O, the controller's stand-ins for DAQP's
#: features a dense QP never reaches.
_FRAGMENTS = {"bench_helpers": "bench_helpers.c.in", "trace_io": "trace_io.c.in", "daqp_dense_stubs": "daqp_dense.c.in"}


def render(template: str, fields: Mapping[str, Any]) -> str:
    """The template file `template` (in ``templates/``) with `fields` and the shared fragments
    (themselves rendered with `fields`) substituted."""
    shared = {key: Template((TEMPLATES / file).read_text()).substitute(fields) for key, file in _FRAGMENTS.items()}
    return Template((TEMPLATES / template).read_text()).substitute({**fields, **shared})


def write_rendered(staging: Path, files: Mapping[str, str], fields: Mapping[str, Any]) -> None:
    """Each template of `files` (template -> file name) rendered into the folder `staging`."""
    for template, target in files.items():
        atomic_write_text(staging / target, render(template, fields))


def write_bench_input(staging: Path, trace: np.ndarray) -> Path:
    """The recorded trace (K, 5) as the harness reads it (doubles, this machine's byte order),
    :data:`BENCH_INPUT` in `staging`; its path."""
    path = staging / BENCH_INPUT
    with atomic_open(path, "wb") as fh:
        fh.write(np.ascontiguousarray(trace, dtype=np.float64).tobytes())
    return path
