"""Results as a command prints them: an aligned table with units for people, or the same figures as
one JSON object under ``--json`` (`print_result`)."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from numbers import Real
from typing import Any

from lfjc_opt.cli.outputs import print_json

#: What a table shows where a column has no value for a row.
MISSING = "-"


def cell(value: Any, digits: int = 4) -> str:
    """`value` as a table cell: a float to `digits` significant digits (``inf``, ``nan`` as such),
    a bool as ``yes``/``no``, None as ``-``, anything else as its ``str``."""
    if value is None:
        return MISSING
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, Real) and not isinstance(value, int):
        number = float(value)
        return f"{number:.{digits}g}" if math.isfinite(number) else str(number)
    return str(value)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def format_table(header: Sequence[str], rows: Sequence[Sequence[Any]], digits: int = 4) -> str:
    """An aligned table: the `header` line, then the `rows` (values formatted by `cell`); a column
    holding a number is aligned right, one of text only left (the first column always left).

    Parameters
    ----------
    header : sequence of str
        The columns' titles.
    rows : sequence of sequences
        One row per line, as many values as `header`.
    digits : int
        Significant digits of the floats.

    Returns
    -------
    str
        The table's lines, without a trailing newline.

    Raises
    ------
    ValueError
        A row with another number of values than `header`.
    """
    cells = [[cell(v, digits) for v in row] for row in rows]
    wrong = [i for i, row in enumerate(cells) if len(row) != len(header)]
    if wrong:
        raise ValueError(f"table rows {wrong} have other than the header's {len(header)} values")
    widths = [max([len(title)] + [len(row[j]) for row in cells]) for j, title in enumerate(header)]
    numeric = [j > 0 and any(_is_number(row[j]) for row in cells) for j in range(len(header))]

    def line(values: Sequence[str]) -> str:
        return "  ".join(v.rjust(w) if r else v.ljust(w) for v, w, r in zip(values, widths, numeric)).rstrip()

    return "\n".join([line(list(header))] + [line(row) for row in cells])


def figures_table(columns: Mapping[str, Mapping[str, Any]], units: Mapping[str, str], first: str = "figure",
                  digits: int = 4) -> str:
    """A table of named figures: one row per figure (the columns' keys, in the order first met),
    its unit, then one column per entry of `columns` (``-`` where it lacks the figure).

    Parameters
    ----------
    columns : mapping of str to mapping of str to value
        Each column's title with its figures, e.g. ``{"MPC": {"overshoot": 5.4, ...}, "LQR": {...}}``.
    units : mapping of str to str
        Each figure's unit (a figure without one gets an empty unit).
    first : str
        The title of the figures' column.
    digits : int
        Significant digits of the floats.

    Returns
    -------
    str
        The table (see `format_table`).
    """
    names = list(dict.fromkeys(name for figures in columns.values() for name in figures))
    rows = [[name, units.get(name, "")] + [figures.get(name) for figures in columns.values()] for name in names]
    return format_table([first, "unit", *columns], rows, digits)


def print_result(result: Any, as_json: bool, text: str | Callable[[], str]) -> None:
    """Print a command's result: `result` as one JSON object (`as_json`, ``--json``), else `text`
    (a string, or a function making it: the table for people).

    Parameters
    ----------
    result : JSON-ready object
        What ``--json`` prints (numpy values and non-finite floats are converted, see `print_json`).
    as_json : bool
        Whether ``--json`` was given.
    text : str or callable returning str
        What is printed otherwise.
    """
    if as_json:
        print_json(result)
    else:
        print(text() if callable(text) else text)
