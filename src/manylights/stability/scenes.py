"""The data types of the stability cases (:class:`Case`, :class:`Scene`, :class:`Limit`).

A case is a valid input that some implementation could get wrong (an undefined
half-vector, a grazing light, a light on the surface, huge shininess, odd normals,
far-away coordinates, a million tiny lights, ...). A case may state a *documented limit*
per precision: an error bound, with its formula, that the method cannot beat and that
the documentation promises instead of the usual tolerance. A case may also name a
*known bug* per precision (a result the project considers wrong and has reported).

Scenes are built from fixed numbers or seeded generators, so every run gives the same
table; ``quick=True`` shrinks the expensive cases (light count, image size) for CI.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..records import GBuffer, Lights, Materials

#: float32 / float64 unit roundoff.
EPS32 = 2.0**-24
EPS64 = 2.0**-53


@dataclass(frozen=True)
class Limit:
    """A documented limit: the error may reach ``bound`` (and why).

    ``bound`` is a max per-pixel relative error, or with ``absolute=True`` the largest
    absolute error of any channel (for results a precision cannot hold at all, where
    every relative error is 100 %).
    """

    bound: float
    reason: str
    absolute: bool = False


@dataclass
class Scene:
    """What one case shades: records, ``shade`` keyword options and how truth is made.

    ``truth`` is ``"reference"`` (the float64 NumPy reference) or ``"float64-kernel"``
    (the float64 OpenCL kernel, checked against the reference on ``validate_pixels``
    pixels first; for scenes too large for the reference). ``patch`` sets attributes of
    :mod:`manylights.shading` while the case runs (e.g. a small ``PIXEL_TILE``).
    """

    gbuffer: GBuffer
    lights: Lights
    materials: Materials
    options: dict = field(default_factory=dict)
    limits: dict[str, Limit] = field(default_factory=dict)
    truth: str = "reference"
    validate_pixels: int = 4
    patch: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Case:
    """A named degenerate-but-valid input; ``build(quick)`` makes its :class:`Scene`."""

    name: str
    group: str
    summary: str
    build: Callable[[bool], Scene]
    known_bug: dict[str, str] = field(default_factory=dict)


MAT = Materials([[0.1, 0.1, 0.1]], [[0.5, 0.4, 0.3]], [[0.3, 0.3, 0.3]], [16.0])
WHITE = [[1.0, 1.0, 1.0]]


def gb1(pos, nrm, eye, ids=None, dtype=np.float64) -> GBuffer:
    """A one-row G-buffer of the pixels ``pos`` (normals ``nrm`` broadcast), ids 0 by default."""
    pos = np.asarray(pos, np.float64).reshape(1, -1, 3)
    nrm = np.broadcast_to(np.asarray(nrm, np.float64), pos.shape)
    ids = np.zeros(pos.shape[:2], int) if ids is None else np.asarray(ids).reshape(1, -1)
    return GBuffer(pos.astype(dtype), nrm.astype(dtype), ids, eye)


def unit(v) -> np.ndarray:
    """``v`` scaled to unit length (float64)."""
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


def plane(h: int, w: int, spacing=0.05, z=0.0, dtype=np.float32) -> tuple[np.ndarray, ...]:
    """Positions and +z normals of an ``h × w`` grid on the plane ``z``, centred at 0."""
    ys, xs = np.mgrid[0:h, 0:w]
    pos = np.stack([spacing * (xs - w / 2), spacing * (ys - h / 2), np.full(xs.shape, z)], -1)
    nrm = np.broadcast_to(np.float64([0, 0, 1]), pos.shape)
    return pos.astype(dtype), nrm.astype(dtype)


def random_lights(rng, n, intensity=1.0, attenuation="inverse_square") -> Lights:
    """``n`` point lights 0.8 to 3 above the plane z = 0 (radii 1 to 5 when windowed)."""
    xyz = np.c_[rng.uniform(-3, 3, (n, 2)), rng.uniform(0.8, 3, n)]
    radius = rng.uniform(1, 5, n) if attenuation == "windowed" else None
    return Lights(
        np.c_[xyz, np.ones(n)],
        rng.uniform(0.2, 1, (n, 3)),
        intensity * rng.uniform(0.5, 1.5, n),
        attenuation=attenuation,
        radius=radius,
    )
