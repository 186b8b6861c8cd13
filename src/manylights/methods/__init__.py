"""Shading methods, plugged into :func:`manylights.shade` by name.

Every module of this package is imported here, ``brute`` first; a method module registers
its :class:`~.protocol.Method` at import (:func:`~.protocol.register`), so adding a method is
adding one file. :data:`~.protocol.REGISTRY` is the one list of methods: ``names()``
gives them in order; each record carries the method's options, its ``stats`` keys and its
settings presets (used by ``method="auto"``, ``manylights bench`` and ``manylights
stability``). The protocol itself is :mod:`.protocol`.
"""

from __future__ import annotations

import importlib
import pkgutil

from .protocol import (
    COMMON_STATS,
    REGISTRY,
    Method,
    Preset,
    Shaded,
    ShadeRequest,
    get,
    names,
    register,
    resolve_options,
    run_method,
)

__all__ = [
    "COMMON_STATS",
    "REGISTRY",
    "Method",
    "Preset",
    "Shaded",
    "ShadeRequest",
    "get",
    "names",
    "register",
    "resolve_options",
    "run_method",
]


def _import_all() -> None:
    """Import every module of the package (brute force first, then by name)."""
    found = sorted(m.name for m in pkgutil.iter_modules(__path__) if m.name != "protocol")
    for name in sorted(found, key=lambda n: n != "brute"):
        importlib.import_module(f".{name}", __name__)


_import_all()
