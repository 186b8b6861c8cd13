"""argparse types shared by the command lines (``manylights render``, ``bench``, ...).

One parser for counts: ``--lights 1e5`` means 100000 wherever a count is read, and a
count that is negative, zero, fractional or not a number is refused with its text.
"""

from __future__ import annotations

import argparse
import math


def parse_count(text: str) -> int:
    """``"2048"``, ``"1e5"`` or ``"100_000"`` → that whole number ``>= 1``; an argparse
    type (``ArgumentTypeError`` for ``-5``, ``0``, ``1.5``, ``abc``)."""
    t = text.strip()
    try:
        value = int(t)
    except ValueError:
        try:
            number = float(t)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a whole number like 2048 or 1e5, got {text!r}"
            ) from None
        if not (math.isfinite(number) and number.is_integer()):
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        value = int(number)
    if value < 1:
        raise argparse.ArgumentTypeError(f"a count must be >= 1, got {text!r}")
    return value


def parse_counts(text: str) -> tuple[int, ...]:
    """A comma list of :func:`parse_count` values (``"1,10,1e3"``), at least one."""
    values = tuple(parse_count(v) for v in text.split(",") if v.strip())
    if not values:
        raise argparse.ArgumentTypeError(f"expected counts like 1,10,1e3, got {text!r}")
    return values
