"""Accuracy against the float64 reference: full image, or a seeded random pixel subset
(shaded as a row, :func:`manylights.pixels.select_pixels`).

All metrics are over *foreground* pixels (background pixels are a constant colour in
every implementation). Definitions are those of :mod:`manylights.metrics`, plus:

``psnr_db``      PSNR of the tone-mapped images, ``10 log10(1 / MSE)`` over RGB, with the
                 tone map ``t(c) = (c / (1 + c))^(1/2.2)`` (Reinhard, then display gamma);
                 ``None`` where the images are identical (infinite PSNR).
``nan_count``    foreground pixels with a NaN channel (``inf_count``: with an infinite one).
``rel_rmse_ci95`` with a subset: the 95 % percentile-bootstrap interval of rel-RMSE over
                 the sampled pixels (``BOOTSTRAP`` resamples, seeded); ``[v, v]`` for the
                 full image (no sampling error).
"""

from __future__ import annotations

import numpy as np

from .. import metrics

BOOTSTRAP = 1000


def sample_pixels(foreground: np.ndarray, k: int, seed: int) -> np.ndarray:
    """``k`` distinct flat foreground indices (sorted), seeded; all if ``k >= len``.

    Parameters
    ----------
    foreground : (F,) int ndarray
        Flat indices of the foreground pixels.
    k : int
    seed : int

    Returns
    -------
    (min(k, F),) int ndarray
    """
    if k >= foreground.size:
        return foreground.copy()
    rng = np.random.default_rng([seed, 0x5EED])
    return np.sort(rng.choice(foreground, k, replace=False))


def lower_bound(fraction: float, n: int, z: float = 1.645) -> float:
    """One-sided 95 % (``z = 1.645``) Wilson lower bound of a proportion seen as
    ``fraction`` of ``n`` samples: e.g. all of 73 pixels within 2 % says only that at
    least 96.4 % of the image is, all of 560 that at least 99.5 % is.

    Raises ``ValueError`` unless ``0 <= fraction <= 1`` and ``n >= 1``.
    """
    if not 0.0 <= fraction <= 1.0 or n < 1:
        raise ValueError(f"need 0 <= fraction <= 1 and n >= 1, got {fraction!r} and {n!r}")
    z2 = z * z
    centre = fraction + z2 / (2 * n)
    spread = z * np.sqrt(fraction * (1 - fraction) / n + z2 / (4 * n * n))
    return float(max((centre - spread) / (1 + z2 / n), 0.0))


def tone_map(c: np.ndarray) -> np.ndarray:
    """``(c / (1 + c))^(1/2.2)`` for ``c >= 0`` (negative values clipped to 0)."""
    c = np.maximum(np.asarray(c, np.float64), 0.0)
    return (c / (1.0 + c)) ** (1 / 2.2)


def psnr_db(image: np.ndarray, truth: np.ndarray) -> float | None:
    """PSNR of the tone-mapped images in dB (``None`` if they are identical)."""
    mse = float(np.mean((tone_map(image) - tone_map(truth)) ** 2))
    return None if mse == 0 else 10.0 * np.log10(1.0 / mse)


def bootstrap_ci(
    image: np.ndarray, truth: np.ndarray, seed: int, n: int = BOOTSTRAP
) -> list[float]:
    """95 % percentile-bootstrap interval of rel-RMSE over the rows (pixels) given."""
    e2 = np.sum((image - truth) ** 2, axis=1)
    r2 = np.sum(truth * truth, axis=1)
    rng = np.random.default_rng([seed, 0xB007])
    draws = rng.integers(0, e2.size, (n, e2.size))
    num, den = e2[draws].sum(axis=1), r2[draws].sum(axis=1)
    rel = np.sqrt(num / np.where(den > 0, den, 1.0))
    return [float(np.percentile(rel, 2.5)), float(np.percentile(rel, 97.5))]


def compare(image: np.ndarray, truth: np.ndarray, *, subset: bool, seed: int) -> dict:
    """Every accuracy metric of ``image`` against ``truth``, both ``(k, 3)`` foreground rows.

    Parameters
    ----------
    image, truth : (k, 3) array_like
        The method's and the reference's radiance at the same pixels.
    subset : bool
        The pixels are a random sample (a confidence interval is computed).
    seed : int
        Seed of the bootstrap.

    Returns
    -------
    dict
        ``mode``, ``pixels``, ``rel_rmse``, ``rel_rmse_ci95``, ``max_rel_error``,
        ``frac_above_1pct``, ``frac_above_2pct``, ``psnr_db``, ``nan_count``, ``inf_count``.
    """
    image = np.asarray(image, np.float64).reshape(-1, 3)
    truth = np.asarray(truth, np.float64).reshape(-1, 3)
    nan = np.isnan(image).any(axis=1)
    inf = np.isinf(image).any(axis=1)
    finite = ~(nan | inf)
    img, ref = image[finite], truth[finite]
    rel = metrics.rel_rmse(img, ref)
    per_pixel = metrics.per_pixel_rel_error(img, ref)
    return {
        "mode": "subset" if subset else "full",
        "pixels": int(image.shape[0]),
        "rel_rmse": rel,
        "rel_rmse_ci95": bootstrap_ci(img, ref, seed) if subset else [rel, rel],
        "max_rel_error": float(per_pixel.max()) if per_pixel.size else 0.0,
        "frac_above_1pct": float(np.mean(per_pixel > 0.01)) if per_pixel.size else 0.0,
        "frac_above_2pct": float(np.mean(per_pixel > 0.02)) if per_pixel.size else 0.0,
        "psnr_db": psnr_db(img, ref),
        "nan_count": int(nan.sum()),
        "inf_count": int(inf.sum()),
    }


def error_image(
    image: np.ndarray, truth: np.ndarray, foreground: np.ndarray, shape: tuple[int, int]
) -> np.ndarray:
    """``(H, W)`` per-pixel relative error (NaN on background) for the heat-map chart."""
    out = np.full(shape[0] * shape[1], np.nan)
    out[foreground] = metrics.per_pixel_rel_error(image, truth)
    return out.reshape(shape)
