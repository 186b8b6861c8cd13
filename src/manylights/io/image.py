"""Write and read shaded images (linear float EXR, or sRGB-encoded 8-bit PNG), and
:func:`resolve` supersampled ones down to their pixel size (anti-aliasing).

Arrays are ``(H, W, C)`` with row 0 at the top of the image (OpenImageIO's
convention, so no flip is ever needed). Every write is atomic
(:func:`manylights.io.files.atomic_write`), so an interrupted write never leaves a
half-written image.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from .files import atomic_write

#: File extensions :func:`write_image` and :func:`read_image` accept (case-insensitive).
SUPPORTED_EXTENSIONS: tuple[str, ...] = (".exr", ".png")


def _extension(path: str | os.PathLike[str], what: str) -> str:
    ext = Path(path).suffix.lower()
    if ext not in SUPPORTED_EXTENSIONS:
        raise ValueError(
            f"cannot {what} {os.fspath(path)!r}: unsupported extension {ext!r}; "
            f"supported: {', '.join(SUPPORTED_EXTENSIONS)}"
        )
    return ext


def write_oiio(
    tmp: str, final: str, pixels: np.ndarray, names: tuple[str, ...], attrs: dict
) -> None:
    """Write ``pixels`` (H, W, C) to ``tmp`` with OpenImageIO; OSError naming ``final``."""
    h, w, c = pixels.shape
    fmt = oiio.UINT8 if pixels.dtype == np.uint8 else oiio.FLOAT
    spec = oiio.ImageSpec(w, h, c, fmt)
    spec.channelnames = names
    for key, value in attrs.items():
        if isinstance(value, tuple):
            spec.attribute(key, *value)
        else:
            spec.attribute(key, value)
    out = oiio.ImageOutput.create(tmp)
    if out is None:
        raise OSError(f"cannot write {final!r}: {oiio.geterror()}")
    try:
        ok = out.open(tmp, spec) and out.write_image(pixels)
    finally:
        closed = out.close()
    if not (ok and closed):
        raise OSError(f"cannot write {final!r}: {out.geterror() or oiio.geterror()}")


def _check_image(image: object) -> np.ndarray:
    arr = np.asarray(image)
    if not np.issubdtype(arr.dtype, np.floating):
        raise TypeError(f"image must be a float array of linear radiance, got dtype {arr.dtype}")
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"image must have shape (H, W, 3) with H, W >= 1, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise ValueError(f"image contains NaN or Inf (first at index {bad}: {arr[bad]!r})")
    return arr


def _exposure_scale(exposure: object) -> float:
    real = (int, float, np.integer, np.floating)
    if isinstance(exposure, bool) or not isinstance(exposure, real):
        raise TypeError(f"exposure must be a real number (stops), got {type(exposure).__name__}")
    if not math.isfinite(exposure):
        raise ValueError(f"exposure must be finite, got {exposure!r}")
    try:
        return 2.0 ** float(exposure)
    except OverflowError:
        raise ValueError(f"exposure={exposure!r} overflows 2**exposure") from None


def write_image(path: str | os.PathLike[str], image: np.ndarray, *, exposure: float = 0.0) -> None:
    """Write a linear-radiance RGB image, scaled by ``2**exposure``, to EXR or PNG.

    Parameters
    ----------
    path : str or path-like
        Destination; its extension picks the format (``.exr`` or ``.png``, any case).
        The parent directory is created if missing. The write is atomic.
    image : (H, W, 3) float array
        Linear RGB radiance, row 0 at the top. Must be finite (NaN/Inf raise).
    exposure : float, optional
        Exposure in stops; pixels are multiplied by ``2**exposure`` (in float64).

    Notes
    -----
    * ``.exr``: float32 RGB, ZIP (lossless) compression, tagged ``lin_rec709``. A float32
      image written with an integer exposure that neither overflows nor underflows is
      stored bit-exactly; float64 input is rounded to float32.
    * ``.png``: clamped to [0, 1], converted linear → sRGB with
      ``oiio.ImageBufAlgo.colorconvert(buf, "linear", "sRGB")`` (``"linear"`` is
      linear Rec.709 in OIIO's built-in config; ``"scene_linear"`` would be ACEScg),
      then rounded to 8 bits.

    Raises
    ------
    TypeError
        ``image`` is not a float array, or ``exposure`` is not a real number.
    ValueError
        Unsupported extension (the message lists the supported ones), wrong shape,
        NaN/Inf in ``image``, non-finite ``exposure``, or values that overflow float32
        after exposure (EXR).
    OSError
        OpenImageIO could not write the file.

    Examples
    --------
    >>> import os, tempfile, numpy as np
    >>> from manylights.io.image import write_image, read_image
    >>> img = np.full((2, 3, 3), 0.25, np.float32)
    >>> d = tempfile.mkdtemp()
    >>> write_image(os.path.join(d, "out", "shaded.exr"), img, exposure=1)
    >>> read_image(os.path.join(d, "out", "shaded.exr"))[0, 0]
    array([0.5, 0.5, 0.5], dtype=float32)
    >>> write_image(os.path.join(d, "shaded.png"), img)
    >>> read_image(os.path.join(d, "shaded.png"), raw=True)[0, 0]  # sRGB(0.25) = 0.537
    array([137, 137, 137], dtype=uint8)
    """
    ext = _extension(path, "write image")
    arr = _check_image(image)
    scale = _exposure_scale(exposure)
    scaled = arr.astype(np.float64) * scale
    final = os.fspath(path)
    if ext == ".exr":
        with np.errstate(over="ignore"):
            pixels = np.ascontiguousarray(scaled, dtype=np.float32)
        if not np.all(np.isfinite(pixels)):
            raise ValueError(
                f"image * 2**exposure exceeds the float32 range (max |value| "
                f"{np.abs(scaled).max():.6g}); lower exposure"
            )
        attrs = {"compression": "zip", "oiio:ColorSpace": "lin_rec709"}
    else:
        linear = oiio.ImageBuf(np.ascontiguousarray(np.clip(scaled, 0.0, 1.0), dtype=np.float32))
        encoded = oiio.ImageBufAlgo.colorconvert(linear, "linear", "sRGB")
        if encoded.has_error:
            raise OSError(f"cannot write {final!r}: sRGB conversion failed: {encoded.geterror()}")
        srgb = encoded.get_pixels(oiio.FLOAT).reshape(arr.shape)
        pixels = np.round(np.clip(srgb, 0.0, 1.0) * 255.0).astype(np.uint8)
        attrs = {"oiio:ColorSpace": "sRGB"}

    atomic_write(path, lambda tmp: write_oiio(tmp, final, pixels, ("R", "G", "B"), attrs))


#: Filters :func:`resolve` knows.
RESOLVE_FILTERS: tuple[str, ...] = ("box", "tent")


def tent_taps(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel offsets (from a pixel's first sub-pixel) and weights of the tent filter.

    The tent is ``max(0, 1 - |d|)`` with ``d`` the distance from the pixel centre in
    output pixels, so it reaches one pixel into each neighbour; the weights are sampled
    at the sub-pixel centres and normalized to sum to 1.

    Examples
    --------
    >>> from manylights.io.image import tent_taps
    >>> offsets, weights = tent_taps(2)
    >>> offsets.tolist(), weights.tolist()
    ([-1, 0, 1, 2], [0.125, 0.375, 0.375, 0.125])
    """
    offsets = np.arange(-k, 2 * k)
    weights = np.maximum(0.0, 1.0 - np.abs(offsets + 0.5 - k / 2) / k)
    keep = weights > 0
    return offsets[keep], weights[keep] / weights[keep].sum()


def _tent_axis(a: np.ndarray, k: int, axis: int) -> np.ndarray:
    """Tent-filter and decimate ``a`` by ``k`` along ``axis``; taps falling off the image
    are dropped and the remaining weights renormalized."""
    offsets, weights = tent_taps(k)
    a = np.moveaxis(a, axis, 0)
    n = a.shape[0] // k
    lo, hi = int(-offsets.min()), int(offsets.max() - (k - 1))
    padded = np.pad(a, [(lo, hi)] + [(0, 0)] * (a.ndim - 1))
    inside = np.pad(np.ones(a.shape[0]), (lo, hi))
    out = np.zeros((n, *a.shape[1:]))
    norm = np.zeros(n)
    base = np.arange(n) * k + lo
    for o, w in zip(offsets, weights, strict=True):
        out += w * padded[base + o]
        norm += w * inside[base + o]
    out /= norm.reshape((n,) + (1,) * (a.ndim - 1))
    return np.moveaxis(out, 0, axis)


def resolve(image: np.ndarray, k: int, *, filter: str = "box") -> np.ndarray:
    """Filter a supersampled linear image down by ``k`` per side (anti-aliasing).

    Parameters
    ----------
    image : (k·H, k·W, C) or (k·H, k·W) float array
        Linear radiance, e.g. :func:`manylights.shade` of a G-buffer from
        ``rasterize(..., supersample=k)``. Resolve before the sRGB conversion (that is,
        before :func:`write_image`): averaging encoded values darkens edges.
    k : int
        Samples per pixel side, ``>= 1`` (``1`` returns a copy).
    filter : {"box", "tent"}, keyword-only
        ``"box"``: each pixel is the mean of its ``k × k`` sub-pixels. ``"tent"``: a
        separable tent reaching one pixel into each neighbour (weights
        :func:`tent_taps`, sum 1; renormalized at the image border): smoother edges,
        slightly softer texture.

    Returns
    -------
    numpy.ndarray
        ``(H, W[, C])``, computed in float64, returned in the input's float dtype.

    Raises
    ------
    TypeError
        ``image`` is not a float array (8-bit images are sRGB-encoded: resolve the
        radiance instead), or ``k`` is not an int.
    ValueError
        ``k < 1``, image sides not multiples of ``k``, a wrong number of dimensions,
        NaN/Inf in ``image``, or an unknown ``filter``.

    Examples
    --------
    >>> import numpy as np
    >>> from manylights.io.image import resolve
    >>> edge = np.zeros((2, 4, 3)); edge[:, :1] = 1.0  # one of a pixel's 4 samples lit
    >>> resolve(edge, 2)[..., 0].tolist()
    [[0.5, 0.0]]
    >>> resolve(edge, 2, filter="tent")[..., 0].round(4).tolist()
    [[0.4286, 0.0]]
    """
    arr = np.asarray(image)
    if not np.issubdtype(arr.dtype, np.floating):
        raise TypeError(
            f"image must be a float array of linear radiance, got dtype {arr.dtype} "
            "(resolve before encoding to 8 bits)"
        )
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
        raise TypeError(f"k must be an int >= 1, got {type(k).__name__}")
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    if filter not in RESOLVE_FILTERS:
        raise ValueError(f"filter must be one of {RESOLVE_FILTERS}, got {filter!r}")
    if arr.ndim not in (2, 3) or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"image must have shape (k*H, k*W[, C]), got {arr.shape}")
    if arr.shape[0] % k or arr.shape[1] % k:
        raise ValueError(
            f"image sides {arr.shape[:2]} must be multiples of k={k} "
            "(rasterize with supersample=k gives such an image)"
        )
    if not np.all(np.isfinite(arr)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise ValueError(f"image contains NaN or Inf (first at index {bad})")
    k = int(k)
    a = arr.astype(np.float64)
    if k == 1:
        return arr.copy()
    h, w = a.shape[0] // k, a.shape[1] // k
    if filter == "box":
        out = a.reshape(h, k, w, k, *a.shape[2:]).mean(axis=(1, 3))
    else:
        out = _tent_axis(_tent_axis(a, k, 0), k, 1)
    return out.astype(arr.dtype)


def srgb_to_linear(encoded: np.ndarray) -> np.ndarray:
    """The inverse sRGB transfer function (IEC 61966-2-1) on values in [0, 1], in float64.

    Examples
    --------
    >>> from manylights.io.image import srgb_to_linear
    >>> srgb_to_linear([0.0, 0.5, 1.0]).round(6).tolist()
    [0.0, 0.214041, 1.0]
    """
    v = np.asarray(encoded, dtype=np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def read_image(path: str | os.PathLike[str], *, raw: bool = False) -> np.ndarray:
    """Read an EXR or PNG image as an ``(H, W, C)`` array, row 0 at the top.

    Parameters
    ----------
    path : str or path-like
        An ``.exr`` or ``.png`` file.
    raw : bool, optional
        If True, return the stored values in their stored type (e.g. ``uint8`` for an
        8-bit PNG, ``float32``/``float16`` for EXR), alpha left unassociated.

    Returns
    -------
    numpy.ndarray
        With ``raw=False``: float32 linear values. EXR pixels are returned as stored;
        PNG colour channels (the first 1 or 3) are normalized to [0, 1] and decoded from
        sRGB to linear with :func:`srgb_to_linear`; an alpha channel is only normalized.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    ValueError
        Unsupported extension, or a file OpenImageIO cannot read (corrupt/truncated).

    Examples
    --------
    >>> import os, tempfile, numpy as np
    >>> from manylights.io.image import write_image, read_image
    >>> p = os.path.join(tempfile.mkdtemp(), "img.png")
    >>> write_image(p, np.array([[[0.0, 0.5, 1.0]]]))
    >>> read_image(p, raw=True).tolist(), read_image(p).round(2).tolist()
    ([[[0, 188, 255]]], [[[0.0, 0.5, 1.0]]])
    """
    name = os.fspath(path)
    ext = _extension(path, "read image")
    if not os.path.exists(name):
        raise FileNotFoundError(2, "image file not found", name)
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    inp = oiio.ImageInput.open(name, config)
    if inp is None:
        raise ValueError(f"cannot read image {name!r}: {oiio.geterror()}")
    try:
        spec = inp.spec()
        pixels = inp.read_image(0, 0, 0, spec.nchannels, oiio.UNKNOWN)
        if pixels is None:
            raise ValueError(
                f"cannot read image {name!r} (corrupt or truncated?): {inp.geterror()}"
            )
    finally:
        inp.close()
    pixels = np.asarray(pixels).reshape(spec.height, spec.width, spec.nchannels)
    if raw:
        return pixels
    if ext == ".exr":
        return pixels.astype(np.float32)
    if np.issubdtype(pixels.dtype, np.integer):
        values = pixels / float(np.iinfo(pixels.dtype).max)
    else:
        values = pixels.astype(np.float64)
    ncolor = 1 if spec.nchannels < 3 else 3
    values[..., :ncolor] = srgb_to_linear(values[..., :ncolor])
    return values.astype(np.float32)
