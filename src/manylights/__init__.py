"""manylights: shade images lit by thousands to millions of lights.

See :mod:`manylights.conventions` for the lighting model every implementation follows.
"""

from . import reference
from .records import GBuffer, Lights, Materials
from .shading import shade

__all__ = ["GBuffer", "Lights", "Materials", "reference", "shade"]
__version__ = "0.1.0"
