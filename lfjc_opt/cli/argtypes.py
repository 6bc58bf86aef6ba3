"""argparse ``type=`` converters for numbers: finite, positive, bounded integers (a size checked
before anything is allocated), bounded numbers, time intervals no shorter than a log's sample."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

from lfjc_opt.checks import SAMPLE_TIME_RANGE


def finite_float(text: str) -> float:
    """argparse type: a finite number (NaN and inf are refused with a clear message); `text` is the option's value."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0; `text` is the option's value."""
    value = finite_float(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} is not positive")
    return value


def bounded_int(low: int, high: int) -> Callable[[str], int]:
    """argparse type: an integer within ``[low, high]`` (a size to check before allocating)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value} is outside [{low}, {high}]")
        return value
    parse.__name__ = "integer"
    return parse


def bounded_float(low: float, high: float = math.inf, unit: str = "") -> Callable[[str], float]:
    """argparse type: a finite number within ``[low, high]`` (in `unit`, shown in the messages)."""
    shown = f" {unit}" if unit else ""

    def parse(text: str) -> float:
        """The number `text` when within the bounds."""
        value = finite_float(text)
        if value < low:
            raise argparse.ArgumentTypeError(f"{text!r} is below the smallest value, {low:g}{shown}")
        if value > high:
            raise argparse.ArgumentTypeError(f"{text!r} is above the largest value, {high:g}{shown}")
        return value
    parse.__name__ = "number"
    return parse


def time_interval(text: str) -> float:
    """argparse type: a time interval (s; `text` is the option's value) no shorter than the
    shortest sample time of a log (:data:`lfjc_opt.checks.SAMPLE_TIME_RANGE`), e.g. the spacing
    of prediction windows."""
    return bounded_float(SAMPLE_TIME_RANGE[0], unit="s (the shortest sample time of a log)")(text)
