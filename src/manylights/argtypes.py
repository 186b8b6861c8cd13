"""argparse types shared by the command lines (``manylights render``, ``bench``, ...).

One parser for counts: ``--lights 1e5`` means 100000 wherever a count is read, and a
count that is negative, zero, fractional or not a number is refused with its text. One
parser for resolutions (``640x480``) and one for the ``--option KEY=VALUE`` method options
of ``render``, ``render --frames`` and ``relight`` (:func:`parse_options`).
"""

from __future__ import annotations

import argparse
import math

#: ``--option`` words that are not text (any case).
OPTION_WORDS = {"true": True, "false": False, "none": None}
#: The ``--option`` help of every command that takes it.
OPTION_HELP = (
    "a method option, e.g. --option max_error=0.01 (repeatable; numbers, true/false and "
    "none are typed, anything else is text)"
)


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


def parse_resolution(text: str) -> tuple[int, int]:
    """``"640x480"`` → ``(640, 480)``; an argparse type (``ArgumentTypeError`` otherwise)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"resolution must look like 640x480, got {text!r}"
        ) from None
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError(f"resolution must be positive, got {text!r}")
    return w, h


def option_value(text: str) -> object:
    """One ``--option`` value: an int, else a float, else ``true``/``false``/``none`` (any
    case) as True/False/None, else the text itself (the method checks it by name)."""
    for conv in (int, float):
        try:
            value = conv(text)
        except ValueError:
            continue
        if not math.isfinite(value):
            raise ValueError(f"must be a finite number, got {text!r}")
        return value
    return OPTION_WORDS.get(text.strip().lower(), text)


def parse_options(items: list[str]) -> dict:
    """The ``--option KEY=VALUE`` items of a command line as shade keywords.

    Values go through :func:`option_value`: ``16`` → 16, ``0.01`` → 0.01, ``false`` →
    False, ``none`` → None, ``float64`` → ``"float64"``. Raises ``ValueError`` for an item
    without ``=`` or without a key, a non-finite number (``nan``, ``inf``), or a key given
    twice (the second would silently replace the first).

    Examples
    --------
    >>> parse_options(["tile_size=16", "epsilon=1e-3", "specialize=False", "seed=none"])
    {'tile_size': 16, 'epsilon': 0.001, 'specialize': False, 'seed': None}
    >>> parse_options(["max_error"])
    Traceback (most recent call last):
    ...
    ValueError: --option must look like KEY=VALUE, got 'max_error'
    """
    out: dict = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--option must look like KEY=VALUE, got {item!r}")
        if key in out:
            raise ValueError(f"--option {key} is given twice ({key}={out[key]!r} and {item!r})")
        try:
            out[key] = option_value(text)
        except ValueError as exc:
            raise ValueError(f"--option {key}: {exc}") from None
    return out
