"""Values of command-line options: comma lists (``Ks,Beq1``) and ``name=value`` maps
(``Ks=10%,Mc2=0.1``), read by one parser whose every error is an :class:`OptionError` that
names the option and the item at fault."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

from lfjc_opt.errors import OptionError

T = TypeVar("T")


def name(text: str) -> str:
    """The item `text` taken as it is (a parameter or signal name), surrounding blanks removed."""
    if not text:
        raise ValueError("an empty name")
    return text


def number(text: str) -> float:
    """The item `text` as a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{text!r} is not a finite number")
    return value


def nonnegative(text: str) -> float:
    """The item `text` as a finite number >= 0."""
    value = number(text)
    if value < 0.0:
        raise ValueError(f"{text!r} is negative")
    return value


def positive(text: str) -> float:
    """The item `text` as a finite number > 0."""
    value = number(text)
    if value <= 0.0:
        raise ValueError(f"{text!r} is not positive")
    return value


def fraction(text: str) -> float:
    """The item `text` as a relative amount: ``5%`` or ``0.05`` (both 0.05), finite and >= 0."""
    percent = text.endswith("%")
    return nonnegative(text[:-1].strip() if percent else text) / (100.0 if percent else 1.0)


def interval(text: str) -> tuple[float, float]:
    """The item `text`, ``lower:upper``, as a pair; either side empty for no bound (-inf, inf),
    lower < upper."""
    lo, colon, hi = text.partition(":")
    if not colon:
        raise ValueError(f"{text!r} is not lower:upper")
    bounds = (number(lo.strip()) if lo.strip() else -math.inf, number(hi.strip()) if hi.strip() else math.inf)
    if not bounds[0] < bounds[1]:
        raise ValueError(f"{text!r}: the lower bound must be below the upper")
    return bounds


def _items(text: str | None, option: str, example: str, allow_empty: bool) -> list[str]:
    if text is None or not text.strip():
        if allow_empty:
            return []
        raise OptionError(f"{option} is empty; give e.g. {example}")
    items = [item.strip() for item in text.split(",")]
    if "" in items:
        raise OptionError(f"{option} {text!r} has an empty item; separate items by single commas, e.g. {example}")
    return items


def parse_list(text: str | None, option: str, item: Callable[[str], T] = name, *, count: int | None = None,
               example: str = "a,b", allow_empty: bool = False, unique: bool = True) -> tuple[T, ...]:
    """The comma-separated items of the option `option`'s value `text`, each read by `item`.

    Parameters
    ----------
    text
        The option's value (None or blank: empty, refused unless `allow_empty`).
    option
        The option's name, e.g. ``"--free"``, for the messages.
    item
        Reads one item (:func:`name`, :func:`number`, …); a ValueError it raises becomes the
        message.
    count
        The number of items required, or None for any.
    example
        A valid value, shown in the messages.
    allow_empty, unique
        Whether an empty value is allowed, and whether an item may appear twice.

    Raises
    ------
    OptionError
        Naming `option` and the item that cannot be read, a repeated item or a wrong count.
    """
    items = _items(text, option, example, allow_empty)
    if count is not None and len(items) != count:
        raise OptionError(f"{option} takes {count} comma-separated values, e.g. {example}, got {len(items)} in {text!r}")
    values = []
    for raw in items:
        try:
            values.append(item(raw))
        except ValueError as exc:
            raise OptionError(f"{option}: item {raw!r}: {exc}; e.g. {example}") from None
    if unique:
        repeated = sorted({raw for raw in items if items.count(raw) > 1})
        if repeated:
            raise OptionError(f"{option} names {', '.join(repeated)} more than once")
    return tuple(values)


def parse_map(text: str | None, option: str, value: Callable[[str], Any] = name, *, example: str = "a=1,b=2",
              allow_empty: bool = False) -> dict[str, Any]:
    """The ``name=value`` items of the option `option`'s value `text`, values read by `value`.

    Parameters
    ----------
    text, option, example, allow_empty
        As in :func:`parse_list`.
    value
        Reads one value; a ValueError it raises becomes the message.

    Raises
    ------
    OptionError
        Naming `option` and the item without ``=``, with an empty name, a value that cannot be
        read, or a name given twice.
    """
    out: dict[str, Any] = {}
    for raw in _items(text, option, example, allow_empty):
        key, sep, rest = raw.partition("=")
        key, rest = key.strip(), rest.strip()
        if not sep or not key:
            raise OptionError(f"{option} takes name=value items separated by commas, e.g. {example}; got {raw!r}")
        if key in out:
            raise OptionError(f"{option} gives {key} more than once")
        try:
            out[key] = value(rest)
        except ValueError as exc:
            raise OptionError(f"{option}: item {raw!r}: {exc}; e.g. {example}") from None
    return out
