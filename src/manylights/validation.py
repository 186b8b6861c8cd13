"""Argument checks shared by the input records: clear errors naming the argument."""

from __future__ import annotations

import numpy as np


def as_float_array(
    name: str,
    value: object,
    shape: tuple[int | None, ...],
    *,
    nonnegative: bool = False,
    dtype: type = np.float64,
) -> np.ndarray:
    """A C-contiguous float copy of ``value`` of ``shape`` (``None`` = any length).

    Always a copy, so a record built from it owns its data: a write through the caller's
    array cannot change (or bypass the validation of) what the record holds.

    Raises ``TypeError`` for non-numeric input and ``ValueError`` for a wrong shape,
    NaN/Inf, or (with ``nonnegative``) negative entries.
    """
    arr = np.asarray(value)
    if arr.dtype == object or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise TypeError(f"{name} must be a real numeric array, got dtype {arr.dtype}")
    fits = arr.ndim == len(shape) and all(
        s is None or s == a for s, a in zip(shape, arr.shape, strict=True)
    )
    if not fits:
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    arr = np.array(arr, dtype=dtype, order="C", copy=True)  # the caller owns it
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(
            f"{name} contains NaN or Inf (first at index {tuple(int(i) for i in bad)})"
        )
    if nonnegative and np.any(arr < 0):
        bad = np.argwhere(arr < 0)[0]
        idx = tuple(int(i) for i in bad)
        raise ValueError(f"{name} must be >= 0, got {arr[idx]!r} at index {idx}")
    return arr


def as_rgb(name: str, value: object, *, nonnegative: bool = True) -> np.ndarray:
    """A length-3 float64 colour."""
    return as_float_array(name, value, (3,), nonnegative=nonnegative)


def all_finite_at(a: np.ndarray, mask: np.ndarray) -> bool:
    """Whether ``a`` ``(H, W, 3)`` is finite wherever ``mask`` ``(H, W)`` holds. (A pixel's
    component sum is non-finite where a component is, or where it overflows: only those
    pixels are checked one by one; masking every foreground pixel copies the array, 0.1 s
    at 1920x1080.)"""
    with np.errstate(over="ignore", invalid="ignore"):
        total = a[..., 0] + a[..., 1] + a[..., 2]
    suspect = mask & ~np.isfinite(total)
    return not suspect.any() or bool(np.isfinite(a[suspect]).all())
