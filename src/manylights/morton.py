"""Morton (Z-order) codes of 3-D points and their stable sort, for the light tree.

Points are quantized to 21 bits per axis over their bounding cube and the bits interleaved
(x lowest) into 63-bit codes, by two table look-ups per axis. The stable sort of the codes
is two NumPy sorts of 64-bit ``(32-bit digit, index)`` keys, least significant digit
first: NumPy's (SIMD) sort of plain integers is several times faster than its stable
argsort (1e6 codes on the 2-core machine: ~0.04 s against ~0.11 s; 1e7: ~0.5 s against
~1.7 s).
"""

from __future__ import annotations

import numpy as np

_MORTON_BITS = 21


def _spread_bits(v: np.ndarray) -> np.ndarray:
    """Insert two zero bits between each of the low 21 bits of ``v`` (uint64)."""
    v = v.astype(np.uint64) & np.uint64(0x1FFFFF)
    for shift, mask in (
        (32, 0x1F00000000FFFF),
        (16, 0x1F0000FF0000FF),
        (8, 0x100F00F00F00F00F),
        (4, 0x10C30C30C30C30C3),
        (2, 0x1249249249249249),
    ):
        v = (v | (v << np.uint64(shift))) & np.uint64(mask)
    return v


#: :func:`_spread_bits` of every 11-bit value, shifted into place per axis (``[axis]``) for
#: the low 11 bits of a coordinate (``_SPREAD_LOW``) and its high 10 (``_SPREAD_HIGH``).
_SPREAD_11 = _spread_bits(np.arange(2048, dtype=np.uint64))
_SPREAD_LOW = [_SPREAD_11 << np.uint64(a) for a in range(3)]
_SPREAD_HIGH = [_SPREAD_11 << np.uint64(33 + a) for a in range(3)]
_LOW32 = np.uint64(0xFFFFFFFF)


def morton_codes(points: np.ndarray) -> np.ndarray:
    """``(n,)`` uint64 63-bit Morton codes of ``(n, 3)`` points quantized to 21 bits per
    axis over their bounding cube (see :func:`morton_order`)."""
    cols = [points[:, a] for a in range(3)]
    lo = [c.min() for c in cols]
    extent = max(float(c.max() - m) for c, m in zip(cols, lo, strict=True))
    scale = (2**_MORTON_BITS - 1) / (extent if extent > 0 else 1.0)
    n = points.shape[0]
    code = np.zeros(n, np.uint64)
    q, qi, part = np.empty(n), np.empty(n, np.intp), np.empty(n, np.intp)
    bits = q.view(np.uint64)  # reused for the table look-ups once qi is set
    for axis, c in enumerate(cols):
        np.subtract(c, lo[axis], out=q)
        q *= scale
        np.copyto(qi, q, casting="unsafe")  # truncation, as astype
        qi &= 0x1FFFFF
        np.right_shift(qi, 11, out=part)
        code |= _SPREAD_HIGH[axis].take(part, out=bits, mode="clip")  # indices < 1024
        qi &= 0x7FF
        code |= _SPREAD_LOW[axis].take(qi, out=bits, mode="clip")
    return code


def _stable_argsort(code: np.ndarray) -> np.ndarray:
    """``np.argsort(code, kind="stable")`` for uint64 codes, by two sorts of
    ``(32-bit digit, index)`` keys (least significant digit first): NumPy's sort of plain
    64-bit keys is several times faster than its stable argsort."""
    n = code.size
    if n >= 2**32:
        return np.argsort(code, kind="stable")
    index = np.arange(n, dtype=np.uint64)
    key = code << np.uint64(32)
    key |= index
    key.sort()
    key &= _LOW32
    perm = key.view(np.intp)  # indices < 2^32: the same values
    high = code.take(perm)
    high >>= np.uint64(32)
    high <<= np.uint64(32)
    high |= index
    high.sort()
    high &= _LOW32
    return perm.take(high.view(np.intp), out=index.view(np.intp), mode="clip")


def morton_order(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(order, sorted codes)``: ``(n, 3)`` points sorted (stably) by the Morton code of
    their quantized positions.

    One scale for all axes (the largest extent): Morton cells are cubes, so clusters stay
    compact for flat light sets too. Measured on the demo scene (lights in a 9 × 1.5 × 8
    slab, 480×270, error_threshold 0.2): with 1e4 lights, 0.56 s of shading against 5.3 s
    for per-axis scaling (whose slab-shaped clusters needed 4× larger cuts); with 1e6
    lights per-axis scaling was slightly more accurate per second (99.7 % of pixels within
    2 % in 1.25 s, cubes 98.2 % in 1.12 s), which a smaller threshold makes up.
    """
    code = morton_codes(points)
    order = _stable_argsort(code)
    return order, code.take(order)


def morton_sort(points: np.ndarray, band: np.ndarray | None = None) -> np.ndarray:
    """The ``order`` of :func:`morton_order` alone (without gathering the codes).

    ``band`` (``(n,)`` non-negative integers or bool, optional): a leading sort key: the
    points of band 0 first, then band 1, ..., each band in Morton order (stably).
    """
    order = _stable_argsort(morton_codes(points))
    if band is None:
        return order
    band = np.asarray(band)
    if band.size and band.min() < 0:
        raise ValueError(f"band must be non-negative, got {band.min()}")
    # (a stable sort of the Morton order by band: uint8 keys sort by radix, in one pass)
    key = band.take(order).astype(np.uint8 if band.max(initial=0) < 256 else np.int64)
    return order.take(np.argsort(key, kind="stable"))
