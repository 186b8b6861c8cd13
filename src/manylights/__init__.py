"""manylights: shade images lit by thousands to millions of lights.

See :mod:`manylights.conventions` for the lighting model every implementation follows.
"""

from __future__ import annotations

import importlib

from . import reference
from .records import GBuffer, Lights, Materials
from .shading import shade

#: Public names whose modules import pyvista/VTK or OpenImageIO: loaded on first use.
_LAZY = {
    "Scene": "scene",
    "Camera": "scene",
    "rasterize": "raster",
    "write_image": "io.image",
    "read_image": "io.image",
    "resolve": "io.image",
}

__all__ = ["GBuffer", "Lights", "Materials", "reference", "shade", *_LAZY]
__version__ = "0.1.0"


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'manylights' has no attribute {name!r}")
