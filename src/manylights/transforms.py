"""Affine 4×4 transforms for meshes: build them from translate/rotate/scale, apply them.

Points ``x`` (as columns) map to ``M @ [x, 1]``; normals to ``A^{-T} n`` (``A`` the upper
3×3), renormalized, so they stay perpendicular to the transformed surface under any
non-uniform scale or shear. A composed transform applies, in this order, ``scale``, then
``rotate``, then ``translate`` — a VTK actor's ``scale``, ``orientation``, ``position``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .validation import as_float_array


def rotation_about_axis(axis: Sequence[float], degrees: float) -> np.ndarray:
    """The 3×3 rotation by ``degrees`` (right-handed) about ``axis`` (any non-zero length).

    Examples
    --------
    >>> from manylights.transforms import rotation_about_axis
    >>> (rotation_about_axis((0, 0, 1), 90) @ [1, 0, 0]).round(12).tolist()
    [0.0, 1.0, 0.0]
    """
    a = as_float_array("axis", axis, (3,))
    scale = np.abs(a).max()
    if scale == 0:
        raise ValueError("rotation axis must be non-zero, got [0, 0, 0]")
    a = a / scale
    a /= np.linalg.norm(a)
    angle = _finite("angle", degrees)
    t = np.radians(angle)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(t) * k + (1 - np.cos(t)) * (k @ k)


def rotation_xyz(degrees: Sequence[float]) -> np.ndarray:
    """The 3×3 rotation by ``(rx, ry, rz)`` degrees about the fixed x, then y, then z axes.

    Examples
    --------
    >>> from manylights.transforms import rotation_xyz
    >>> (rotation_xyz((90, 0, 90)) @ [0, 1, 0]).round(12).tolist()  # y -> z -> z
    [-0.0, 0.0, 1.0]
    """
    rx, ry, rz = as_float_array("rotate", degrees, (3,))
    return (
        rotation_about_axis((0, 0, 1), rz)
        @ rotation_about_axis((0, 1, 0), ry)
        @ rotation_about_axis((1, 0, 0), rx)
    )


def _finite(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return float(value)


def compose(
    translate: Sequence[float] | None = None,
    rotation: np.ndarray | None = None,
    scale: float | Sequence[float] | None = None,
) -> np.ndarray:
    """The 4×4 ``T · R · S``: scale first, then the 3×3 ``rotation``, then ``translate``.

    Examples
    --------
    >>> from manylights.transforms import compose
    >>> compose(translate=(1, 2, 3), scale=2) @ [1, 1, 1, 1]
    array([3., 4., 5., 1.])
    """
    m = np.eye(4)
    if scale is not None:
        if np.ndim(scale) == 0:
            s = np.full(3, _finite("scale", scale))
        else:
            s = as_float_array("scale", scale, (3,))
        if np.any(s == 0):
            raise ValueError(f"scale must be non-zero (0 flattens the mesh), got {s.tolist()}")
        m[:3, :3] = np.diag(s)
    if rotation is not None:
        m[:3, :3] = as_float_array("rotation", rotation, (3, 3)) @ m[:3, :3]
    if translate is not None:
        m[:3, 3] = as_float_array("translate", translate, (3,))
    return m


def check_affine(matrix: object, name: str = "transform") -> np.ndarray:
    """``matrix`` as a float64 4×4 affine transform with an invertible upper 3×3.

    Raises
    ------
    ValueError
        Not 4×4, not finite, a last row other than ``[0, 0, 0, 1]`` (projective), or a
        singular 3×3 part (it would flatten the mesh and leave no normals).
    """
    m = as_float_array(name, matrix, (4, 4))
    if not np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]):
        raise ValueError(f"{name} must be affine: last row [0, 0, 0, 1], got {m[3].tolist()}")
    a = m[:3, :3]
    if abs(np.linalg.det(a)) <= 1e-12 * max(np.abs(a).max(), 1e-300) ** 3:
        raise ValueError(f"{name}'s 3x3 part is singular (it flattens the mesh): {a.tolist()}")
    return m


def transform_points(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``(n, 3)`` points mapped by the 4×4 affine ``matrix``, in float64."""
    return np.asarray(points, np.float64) @ matrix[:3, :3].T + matrix[:3, 3]


def transform_normals(matrix: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``(n, 3)`` normals mapped by the inverse transpose of ``matrix``'s 3×3, unit length.

    Zero normals stay zero (unlit, by the convention).

    Examples
    --------
    >>> import numpy as np
    >>> from manylights.transforms import compose, transform_normals
    >>> squash = compose(scale=(1, 0.5, 1))  # a 45-degree slope becomes flatter
    >>> transform_normals(squash, np.array([[1.0, 1.0, 0.0]]) / 2**0.5).round(4).tolist()
    [[0.4472, 0.8944, 0.0]]
    """
    n = np.asarray(normals, np.float64) @ np.linalg.inv(matrix[:3, :3])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)
