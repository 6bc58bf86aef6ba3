"""C99 text for numbers and arrays: every double as a hexadecimal floating constant, which
any conforming compiler converts exactly (no decimal rounding on the way)."""

from __future__ import annotations

import math
from typing import Iterable

import numpy as np

from mpc.errors import ExportError

#: Values per line in array initialisers.
PER_LINE = 4


def c_double(value: float) -> str:
    """`value` as a C99 constant that converts to exactly the same double: a hex float
    (``0x1.999999999999ap-4``), ``HUGE_VAL`` / ``-HUGE_VAL`` for infinities.

    Raises
    ------
    ExportError
        For NaN, which has no constant in C99 and never belongs in the exported data.
    """
    value = float(value)
    if math.isnan(value):
        raise ExportError("a NaN in the controller's data cannot be exported as a constant")
    if math.isinf(value):
        return "HUGE_VAL" if value > 0 else "(-HUGE_VAL)"
    text = value.hex()
    return f"({text})" if text.startswith("-") else text


def c_int(value: int) -> str:
    """`value` as a C int constant."""
    return str(int(value))


def _lines(items: list[str], indent: str) -> str:
    rows = [", ".join(items[i:i + PER_LINE]) for i in range(0, len(items), PER_LINE)]
    return (",\n" + indent).join(rows)


def c_array(name: str, values: Iterable[float] | np.ndarray, *, ctype: str = "double",
            comment: str = "") -> str:
    """``static const <ctype> name[n] = {...};`` for the flattened (row-major) `values`, with
    `comment` above it when given; an empty array becomes a one-element array of zero (C99
    has no empty arrays), whose length macro the caller states separately."""
    flat = np.asarray(values, dtype=float).reshape(-1)
    items = [c_double(v) for v in flat] or ["0.0"]
    head = f"/* {comment} */\n" if comment else ""
    return f"{head}static const {ctype} {name}[{len(items)}] = {{\n    {_lines(items, '    ')}\n}};\n"


def c_int_array(name: str, values: Iterable[int], *, comment: str = "") -> str:
    """``static const int name[n] = {...};`` for the integers `values` (a one-element array of 0
    when empty), with `comment` above it when given."""
    items = [c_int(v) for v in values] or ["0"]
    head = f"/* {comment} */\n" if comment else ""
    return f"{head}static const int {name}[{len(items)}] = {{\n    {_lines(items, '    ')}\n}};\n"
