"""manylights: shade images lit by thousands to millions of lights.

See :mod:`manylights.conventions` for the lighting model every implementation follows.
"""

from .records import GBuffer, Lights, Materials

__all__ = ["GBuffer", "Lights", "Materials"]
__version__ = "0.1.0"
