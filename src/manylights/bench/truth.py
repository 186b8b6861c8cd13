"""The sweep's ground truth at a set of pixels: the float64 NumPy reference
(:mod:`manylights.reference`), or the float64 brute-force OpenCL kernel checked against it.

The kernel runs the same float64 model ~10× faster here (glossy scene, 1e6 lights: 7e7
pixel-lights/s against NumPy's 6.5e6), so a run's truth can cover hundreds of pixels at
1e6 lights where NumPy covers ~70 in the same time, and the fraction of pixels within 2 %
is then measured on enough pixels to mean something. It is trusted only where it agrees
with NumPy: the first ``check_pixels`` of the sample are shaded by both, and a relative
difference over :data:`CHECK_TOLERANCE` at any of them makes NumPy's values at those
pixels the only truth of the group (:func:`checked`).
"""

from __future__ import annotations

import time

import numpy as np

from .. import metrics, reference
from ..pixels import select_pixels

#: ``"numpy"``: the float64 NumPy reference; ``"float64-kernel"``: brute force in float64
#: OpenCL, checked against NumPy on a few pixels.
ENGINES = ("numpy", "float64-kernel")

#: Largest per-pixel relative difference (``metrics.per_pixel_rel_error``) between the
#: float64 kernel and the NumPy reference at which the kernel is the truth (they agree to
#: ~2e-15 on the bench's families).
CHECK_TOLERANCE = 1e-9


def check_engine(engine: str) -> str:
    """``engine`` if it is one of :data:`ENGINES`, else a ``ValueError``."""
    if engine not in ENGINES:
        raise ValueError(f"reference engine must be one of {ENGINES}, not {engine!r}")
    return engine


def shade_rows(engine: str, gbuffer, scene, lights) -> np.ndarray:
    """``(H·W, 3)`` float64 radiance of ``gbuffer`` by ``engine`` (scene's materials and
    shading options)."""
    if check_engine(engine) == "numpy":
        img = reference.shade(gbuffer, lights, scene.materials, **scene.shade_kwargs)
    else:
        from ..shading import shade

        img = shade(
            gbuffer,
            lights,
            scene.materials,
            method="brute",
            precision="float64",
            progress=False,
            **scene.shade_kwargs,
        )
    return np.asarray(img, np.float64).reshape(-1, 3)


def checked(scene, lights, pixels: np.ndarray, rows: np.ndarray, check_pixels: int) -> dict:
    """The float64 kernel's ``rows`` at ``pixels`` against NumPy at the first
    ``check_pixels`` of them.

    Returns
    -------
    dict
        ``pixels`` (how many were checked), ``max_rel_diff``, ``seconds`` (NumPy's),
        ``ok`` (``max_rel_diff <= CHECK_TOLERANCE``), ``numpy_rows`` (NumPy's ``(m, 3)``
        values: the truth where ``ok`` is false).
    """
    m = int(min(max(check_pixels, 1), pixels.size))
    t0 = time.perf_counter()
    ref = shade_rows("numpy", select_pixels(scene.gbuffer, pixels[:m]), scene, lights)
    seconds = time.perf_counter() - t0
    diff = float(metrics.per_pixel_rel_error(rows[:m], ref).max())
    return {
        "pixels": m,
        "max_rel_diff": diff,
        "seconds": seconds,
        "ok": bool(diff <= CHECK_TOLERANCE),
        "numpy_rows": ref,
    }


def verified(scene, lights, pixels: np.ndarray, rows: np.ndarray, check_pixels: int):
    """``(pixels, rows, check)``: the float64 kernel's truth as it is where it passes
    :func:`checked`, else NumPy's values at the checked pixels only; ``check`` is the
    record (:func:`checked`'s without ``numpy_rows``, and a ``note`` where it failed)."""
    check = checked(scene, lights, pixels, rows, check_pixels)
    numpy_rows = check.pop("numpy_rows")
    if check["ok"]:
        return pixels, rows, check
    check["note"] = (
        f"the float64 kernel differs from NumPy by {check['max_rel_diff']:.1e} "
        f"(> {CHECK_TOLERANCE:g}): the truth is NumPy's {check['pixels']} px only"
    )
    return pixels[: check["pixels"]], numpy_rows, check
