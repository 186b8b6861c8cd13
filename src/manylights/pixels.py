"""G-buffer pixel subsets: chosen pixels as a row, and a mosaic of windows (a pilot).

Used by ``method="auto"`` (its pilot and truth pixels), the benchmark (reference subsets)
and the stability suite (the pixels its float64 truth is checked on).
"""

from __future__ import annotations

import numpy as np

from .records import GBuffer


def foreground_index(gbuffer: GBuffer) -> np.ndarray:
    """Flat (row-major) indices of the pixels with a material (``material_id >= 0``)."""
    return np.flatnonzero(gbuffer.material_id.reshape(-1) >= 0)


def select_pixels(gbuffer: GBuffer, pixels: np.ndarray) -> GBuffer:
    """A ``(1, k)`` G-buffer of the flat pixel indices ``pixels``, with the same eye.

    Examples
    --------
    >>> import numpy as np, manylights as ml
    >>> from manylights.pixels import foreground_index, select_pixels
    >>> normals = np.float64([[[0, 0, 1]] * 2] * 2)
    >>> gb = ml.GBuffer(np.zeros((2, 2, 3)), normals, [[0, -1], [0, 0]], eye=(0, 0, 1))
    >>> select_pixels(gb, foreground_index(gb)).shape
    (1, 3)
    """
    take = lambda a: a.reshape(-1, *a.shape[2:])[pixels][None]  # noqa: E731
    return GBuffer(
        take(gbuffer.position), take(gbuffer.normal), take(gbuffer.material_id), gbuffer.eye
    )


def window_mosaic(gbuffer: GBuffer, pixels: int, window: int) -> tuple[GBuffer, float]:
    """About ``pixels`` pixels in full-resolution ``window × window`` windows spread over
    the image as a grid, and the factor from their foreground pixel count to the image's.

    Windows, not every s-th pixel: methods that group pixels (tiles, blocks sharing a cut)
    then work on groups of their real size, so a pilot's error and time are theirs (a
    stride-8 pilot made 16x16-pixel blocks span 128x128 pixels and tripled their error).
    An image no larger than the mosaic is returned whole (factor 1).
    """
    h, w = gbuffer.shape
    k = max(1, int(pixels) // (window * window))
    if h * w <= k * window * window or h < window or w < window:  # small: the whole of it
        return gbuffer, 1.0
    gy = max(1, min(int(round(np.sqrt(k * h / w))), h // window))
    gx = max(1, min(k // gy, w // window))
    # window origins: the centre of each grid cell, snapped down to the window grid
    oy = ((np.arange(gy) + 0.5) * h / gy - window / 2).astype(int) // window * window
    ox = ((np.arange(gx) + 0.5) * w / gx - window / 2).astype(int) // window * window
    oy, ox = np.clip(oy, 0, h - window), np.clip(ox, 0, w - window)
    rows = (oy[:, None] + np.arange(window)[None, :]).reshape(-1)
    cols = (ox[:, None] + np.arange(window)[None, :]).reshape(-1)
    mosaic = GBuffer(
        gbuffer.position[np.ix_(rows, cols)],
        gbuffer.normal[np.ix_(rows, cols)],
        gbuffer.material_id[np.ix_(rows, cols)],
        gbuffer.eye,
    )
    n_full = int((gbuffer.material_id >= 0).sum())
    n_mosaic = int((mosaic.material_id >= 0).sum())
    return mosaic, n_full / max(n_mosaic, 1)
