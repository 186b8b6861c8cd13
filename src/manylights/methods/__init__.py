"""Approximate many-light methods, plugged into :func:`manylights.shade` by name.

Each method module registers a :class:`Method` in :data:`REGISTRY` at import; the names
listed in :data:`MODULES` are imported on first use. ``"brute"`` (exact) lives in
:mod:`manylights.shading` itself. ``manylights.conventions.METHODS`` lists every name;
``tests/test_methods_registry.py`` checks both agree.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field

#: method name → module (relative to this package) that registers it.
MODULES: dict[str, str] = {
    "tiled": "culled",
    "clustered": "culled",
    "auto": "auto",
    "lightcuts": "lightcuts",
    "stochastic": "stochastic",
}


@dataclass(frozen=True)
class Method:
    """A shading method: its runner, its keyword options with defaults, and what it promises.

    ``run(dc, gbuffer, lights, materials, ambient_light, background, *, precision,
    specular, progress, stats, **options) -> (H, W, 3) ndarray`` gets validated records
    and options.
    """

    name: str
    run: Callable
    options: dict = field(default_factory=dict)
    exact: bool = False
    summary: str = ""


REGISTRY: dict[str, Method] = {}


def register(method: Method) -> Method:
    REGISTRY[method.name] = method
    return method


def get(name: str) -> Method:
    """The registered method ``name`` (importing its module on first use)."""
    if name not in REGISTRY and name in MODULES:
        importlib.import_module(f".{MODULES[name]}", __name__)
    return REGISTRY[name]


def resolve_options(method: Method, given: dict) -> dict:
    """``given`` keyword options merged over the method's defaults; unknown names refused."""
    unknown = sorted(set(given) - set(method.options))
    if unknown:
        valid = ", ".join(sorted(method.options)) or "none"
        raise TypeError(
            f"method={method.name!r} takes no option {', '.join(map(repr, unknown))}; "
            f"its options are: {valid}"
        )
    return {**method.options, **given}
