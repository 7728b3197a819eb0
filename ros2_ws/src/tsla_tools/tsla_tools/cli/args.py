"""Argument types for the ``tsla`` commands: numbers are checked up front, with their range.

An ``argparse`` ``type=`` that refuses NaN, infinities and values out of range, so a bad
value stops the command before it starts anything (exit code 2, one line naming the
option, the value and the range).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def number(low: float, high: float, *, low_open: bool = False, unit: str = "",
           integer: bool = False) -> Callable[[str], float]:
    """A type for a finite number in ``[low, high]`` (``(low, high]`` with ``low_open``)."""
    left = "(" if low_open else "["
    span = f"{left}{low:g}, {high:g}]" + (f" {unit}" if unit else "")

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number; use one in "
                                             f"{span}") from None
        ok = math.isfinite(value) and (value > low if low_open else value >= low)
        if not ok or value > high:
            raise argparse.ArgumentTypeError(f"{text!r} is out of range; use a number in "
                                             f"{span}")
        if integer and value != int(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number")
        return int(value) if integer else value

    parse.__name__ = "number"
    return parse


SECONDS = number(0.0, 3600.0, low_open=True, unit="s")
"""A timeout or a duration: (0, 3600] s."""
