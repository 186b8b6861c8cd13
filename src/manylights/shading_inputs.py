"""Host-side preparation shared by the reference and the kernels (float64, before rounding).

See :mod:`manylights.conventions`, "Numerics shared by both implementations".
"""

from __future__ import annotations

import numpy as np

from .records import GBuffer, Lights, Materials
from .validation import as_rgb


def check_shade_args(
    gbuffer: GBuffer, lights: Lights, materials: Materials, ambient_light, background
) -> tuple[np.ndarray, np.ndarray]:
    """Check the records' types and their agreement; return ``(ambient_light, background)``."""
    for name, value, cls in (
        ("gbuffer", gbuffer, GBuffer),
        ("lights", lights, Lights),
        ("materials", materials, Materials),
    ):
        if not isinstance(value, cls):
            raise TypeError(
                f"{name} must be a manylights.{cls.__name__}, got {type(value).__name__}"
            )
    top = int(gbuffer.material_id.max())
    if top >= len(materials):
        raise ValueError(
            f"gbuffer.material_id has id {top} but materials has only "
            f"{len(materials)} entries (ids must be < {len(materials)} or -1)"
        )
    return as_rgb("ambient_light", ambient_light), as_rgb(
        "background", background, nonnegative=False
    )


def normalize_or_zero(v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` scaled to unit length in float64; exactly-zero rows stay zero.

    Squared lengths between 1e-290 and 1e290 (every G-buffer normal in practice) are
    used as they are: ``v / sqrt(v · v)``. Otherwise rows are first divided by their
    largest component so that lengths like 1e-200 or 1e200 neither underflow nor
    overflow when squared. Both give the same unit vectors to float64 rounding.
    """
    v = np.asarray(v, dtype=np.float64)
    length2 = np.einsum("...k,...k->...", v, v)
    small = ~(length2 >= 1e-290)  # (and NaN)
    if length2.size and length2.max() <= 1e290 and not v[small].any():  # (small: all zero)
        inverse = np.divide(1.0, np.sqrt(length2), out=np.zeros_like(length2), where=~small)
        return v * inverse[..., None]
    scale = np.max(np.abs(v), axis=-1, keepdims=True)
    safe = np.where(scale > 0, scale, 1.0)
    u = v / safe
    length = np.sqrt(np.einsum("...k,...k->...", u, u))[..., None]
    return np.where(scale > 0, u / np.where(length > 0, length, 1.0), 0.0)


def eye_relative_light_vectors(lights: Lights, eye: np.ndarray) -> np.ndarray:
    """``(N, 3)`` float64: point lights as ``p − eye``, directional lights as unit directions."""
    xyz = lights.position[:, :3]
    out = xyz - eye
    directional = ~lights.is_point
    if directional.any():  # normalize only the directional rows (row-wise: same values)
        out[directional] = normalize_or_zero(xyz[directional])
    return out


def squared_distance_floor(d_min: float, dtype) -> float:
    """``d_min²`` clamped below at the smallest normal number of ``dtype``.

    With ``d_min`` below ~1e-19 (float32) or ~1e-154 (float64), ``d_min²`` underflows to
    zero and ``1/max(d², d_min²)`` would be infinite at ``d = 0``; the clamp keeps it
    finite. Documented in :mod:`manylights.conventions`.
    """
    return max(d_min * d_min, float(np.finfo(dtype).tiny))
