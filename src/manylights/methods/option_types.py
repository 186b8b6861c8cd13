"""The value types of methods' options, declared once per option in each :class:`Method`
record (``option_types``) and checked in one place (:func:`manylights.methods.resolve_options`).

Each type's ``check(name, value)`` returns the value as a plain Python ``int``, ``float``,
``bool`` or ``str`` (NumPy scalars such as ``np.float32(0.02)`` or ``np.int64(3)`` are
accepted wherever Python numbers are), or raises :class:`OptionValueError` naming the
option, what it got and what is expected.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np


class OptionValueError(ValueError, TypeError):
    """A method option of the wrong type or out of range (a ``ValueError`` and a
    ``TypeError``: either ``except`` clause catches it)."""


def _is_integer(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def _is_real(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


@dataclass(frozen=True)
class Integer:
    """An integer in ``[lo, hi]`` (``hi=None``: no upper limit); ``optional``: ``None`` is
    allowed too."""

    lo: int
    hi: int | None = None
    optional: bool = False

    def describe(self) -> str:
        what = (
            f"an integer >= {self.lo}"
            if self.hi is None
            else f"an integer in [{self.lo}, {self.hi}]"
        )
        return what + (" or None" if self.optional else "")

    def check(self, name: str, value) -> int | None:
        if value is None and self.optional:
            return None
        ok = _is_integer(value) and value >= self.lo and (self.hi is None or value <= self.hi)
        if not ok:
            raise OptionValueError(f"{name} must be {self.describe()}, got {value!r}")
        return int(value)


@dataclass(frozen=True)
class Real:
    """A finite real number in the open interval ``(lo, hi)`` (``hi=None``: no upper
    limit; ``lo_included``: ``lo`` itself too); ``optional``: ``None`` is allowed too."""

    lo: float
    hi: float | None = None
    optional: bool = False
    lo_included: bool = False

    def describe(self) -> str:
        above = ">=" if self.lo_included else ">"
        left = "[" if self.lo_included else "("
        what = (
            f"a finite number {above} {self.lo:g}"
            if self.hi is None
            else f"a number in {left}{self.lo:g}, {self.hi:g})"
        )
        return what + (" or None" if self.optional else "")

    def check(self, name: str, value) -> float | None:
        if value is None and self.optional:
            return None
        ok = (
            _is_real(value)
            and math.isfinite(float(value))
            and (float(value) > self.lo or (self.lo_included and float(value) == self.lo))
            and (self.hi is None or float(value) < self.hi)
        )
        if not ok:
            raise OptionValueError(f"{name} must be {self.describe()}, got {value!r}")
        return float(value)


@dataclass(frozen=True)
class Flag:
    """``True`` or ``False`` (``np.bool_`` too); ``optional``: ``None`` is allowed too."""

    optional: bool = False

    def describe(self) -> str:
        return "True or False" + (" or None" if self.optional else "")

    def check(self, name: str, value) -> bool | None:
        if value is None and self.optional:
            return None
        if not isinstance(value, (bool, np.bool_)):
            raise OptionValueError(f"{name} must be {self.describe()}, got {value!r}")
        return bool(value)


@dataclass(frozen=True)
class Choice:
    """One of the given strings."""

    choices: tuple[str, ...]

    def describe(self) -> str:
        return "one of " + ", ".join(map(repr, self.choices))

    def check(self, name: str, value) -> str:
        if not isinstance(value, str) or value not in self.choices:
            raise OptionValueError(f"{name}={value!r} is not valid; expected {self.describe()}")
        return value


OptionType = Integer | Real | Flag | Choice
