"""Error metrics against a float64 ground truth, with their exact definitions.

``rel_rmse``          ``sqrt(Σ_p ‖c_p − r_p‖² / Σ_p ‖r_p‖²)`` over the given pixels (RGB norm).
``max_rel_error``     ``max_p ‖c_p − r_p‖ / max(‖r_p‖, floor · RMS_p ‖r_p‖)``; the floor
                      (default 1e-3) keeps pixels that are black in the truth from
                      dividing by zero: there the error is relative to the image's RMS.
``frac_above(t)``     fraction of pixels whose per-pixel relative error (as above) exceeds t.
"""

from __future__ import annotations

import numpy as np

REL_FLOOR = 1e-3


def _flat(a) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    return a.reshape(-1, a.shape[-1])


def rel_rmse(image, truth) -> float:
    """Relative RMS error of ``image`` against ``truth`` (see module docstring)."""
    c, r = _flat(image), _flat(truth)
    denom = np.sum(r * r)
    num = np.sum((c - r) ** 2)
    return float(np.sqrt(num / denom)) if denom > 0 else float(np.sqrt(num))


def per_pixel_rel_error(image, truth, *, floor: float = REL_FLOOR) -> np.ndarray:
    """Per-pixel relative error ``‖c − r‖ / max(‖r‖, floor · RMS‖r‖)``.

    The result has shape ``image.shape[:-1]``.
    """
    image = np.asarray(image, dtype=np.float64)
    c, r = _flat(image), _flat(truth)
    norm_r = np.linalg.norm(r, axis=1)
    rms = np.sqrt(np.mean(norm_r**2)) if norm_r.size else 0.0
    denom = np.maximum(norm_r, floor * rms)
    err = np.linalg.norm(c - r, axis=1)
    out = np.where(denom > 0, err / np.where(denom > 0, denom, 1.0), np.where(err > 0, np.inf, 0))
    return out.reshape(image.shape[:-1])


def max_rel_error(image, truth, *, floor: float = REL_FLOOR) -> float:
    """Largest per-pixel relative error (see module docstring)."""
    e = per_pixel_rel_error(image, truth, floor=floor)
    return float(e.max()) if e.size else 0.0


def frac_above(image, truth, threshold: float, *, floor: float = REL_FLOOR) -> float:
    """Fraction of pixels whose relative error exceeds ``threshold``."""
    e = per_pixel_rel_error(image, truth, floor=floor)
    return float(np.mean(e > threshold)) if e.size else 0.0
