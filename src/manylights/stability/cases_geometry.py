"""Stability cases: view and light directions, light distance, shininess, normals, offsets."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .. import reference
from ..records import GBuffer, Lights, Materials
from .scenes import EPS32, EPS64, MAT, WHITE, Limit, Scene, gb1, plane, random_lights, unit

# --- view and light directions -------------------------------------------------------


def opposite_view_exact(quick: bool) -> Scene:
    """L = −V exactly (axis-aligned, so exact in every precision); back-facing normal."""
    gb = gb1([[0, 0, 0]], unit([0.6, 0, -0.8]), eye=(0, 0, 2))
    lights = Lights([[0, 0, -3, 1], [0, 0, -1, 0]], WHITE * 2)
    return Scene(gb, lights, MAT, {"ambient_light": (0.2, 0.2, 0.2)})


def opposite_view_rounded(quick: bool) -> Scene:
    """L = −V in general position: collinear only to float64 rounding, H is rounding noise."""
    rng = np.random.default_rng(1)
    eye = np.array([0.3, 0.2, 4.0])
    x = rng.uniform(-0.5, 0.5, (4, 3))
    lights_xyz = x + 1.7 * (x - eye)
    gb = gb1(x, [0, 0, -1], eye, ids=np.arange(4) * 0)
    lights = Lights(np.c_[lights_xyz, np.ones(4)], WHITE * 4)
    # each pixel sees its own light at L = -V (N.L > 0) and the others at random angles;
    # bound: the whole Blinn-Phong lobe of a light at L = -V, Cs·I, over the pixel value
    truth = reference.shade(gb, lights, MAT)
    share = float(np.max(np.linalg.norm(MAT.specular[0]) / np.linalg.norm(truth, axis=-1)))
    why = "H = normalize(L + V) at L ≈ −V is rounding noise: the lobe lies anywhere in [0, Cs·I]"
    bound = 1.01 * share + 1e-4  # + rounding of the rest of the pixel
    return Scene(gb, lights, MAT, limits={p: Limit(bound, why) for p in ("float32", "float64")})


def grazing(n_dot_l: float) -> Scene:
    n = unit([1, 2, 3])
    t = unit(np.cross(n, [0, 0, 1]))
    l_dir = t * np.sqrt(1 - n_dot_l**2) + n * n_dot_l
    gb = gb1([[0, 0, 0]], n, eye=4 * unit([1, 2, 2.5]))
    lights = Lights([[*l_dir, 0], [*(3 * l_dir), 1]], WHITE * 2, attenuation="inverse_square")
    return Scene(gb, lights, MAT)


def grazing_1e3(quick: bool) -> Scene:
    """N·L = 1e-3 (tilted normal: cancellation in the dot product)."""
    return grazing(1e-3)


def grazing_1e7(quick: bool) -> Scene:
    """N·L = 1e-7, below float32 resolution of N·L: the [N·L > 0] gate may flip."""
    s = grazing(1e-7)
    truth = np.linalg.norm(reference.shade(s.gbuffer, s.lights, MAT)[0, 0])
    bound = (
        2 * np.linalg.norm(MAT.specular[0]) + 8 * EPS32 * np.linalg.norm(MAT.diffuse[0])
    ) / truth
    s.limits["float32"] = Limit(
        float(bound), "N·L has absolute error ~2^-24: the specular gate [N·L > 0] may flip"
    )
    return s


def grazing_zero(quick: bool) -> Scene:
    """N·L = 0 exactly: lights in the tangent plane add nothing (ambient only)."""
    gb = gb1([[0, 0, 0]], [0, 0, 1], eye=(0.3, 0.1, 2))
    lights = Lights([[1, 0, 0, 0], [0, 1, 0, 0], [2, 0, 0, 1]], WHITE * 3)
    return Scene(gb, lights, MAT, {"ambient_light": (0.2, 0.2, 0.2)})


def pixel_at_eye(quick: bool) -> Scene:
    """A pixel exactly at the eye (V undefined: V = 0, no specular)."""
    gb = gb1([[0, 0, 0], [0.1, 0, 0]], [0, 0, 1], eye=(0, 0, 0))
    return Scene(gb, Lights([[0, 0, 1, 1]], WHITE), MAT)


# --- distance to the light -----------------------------------------------------------


def near(att: str, d: float, eye_dist: float, radius=2.0) -> Scene:
    x = np.array([0.1, 0.2, 0.0])
    n = np.array([0, 0.6, 0.8])
    eye = x + eye_dist * unit([0.2, 0.3, 1.0])
    gb = gb1([x, x + [0.05, 0, 0]], n, eye)
    rad = {"radius": [radius, radius]} if att == "windowed" else {}
    p = x + d * unit([0.6, 0, 0.8])
    lights = Lights([[*p, 1], [0.5, 0.5, 1.5, 1]], WHITE * 2, attenuation=att, **rad)
    # The light's offset from x is rounded with |x − eye|·2^-24 (float32) while it is d_p
    # away from pixel p: its direction there is off by ~2·|x − eye|·2^-24 / d_p (all of it
    # once that exceeds 1), so its term, at most ‖Cd + Cs‖·I·att(d_p) (N·L, lobe <= 1),
    # may be off by that fraction: relative to the pixel's true value, per pixel.
    dp = np.linalg.norm(gb.position[0] - p, axis=-1)
    window = np.clip(1 - (dp / radius) ** 4, 0, 1) ** 2 if att == "windowed" else 1.0
    att_d = np.ones_like(dp) if att == "none" else window / np.maximum(dp, lights.d_min) ** 2
    share = np.linalg.norm(MAT.diffuse[0] + MAT.specular[0]) * att_d
    share = share / np.linalg.norm(reference.shade(gb, lights, MAT)[0], axis=-1)
    why = "d from float32 eye-relative coordinates: rel. error ~ |x − eye|·2^-24 / d"
    limits = {}
    for prec, e in (("float32", EPS32), ("float64", EPS64)):
        bound = float(np.max(share * np.minimum(1.0, 2 * eye_dist * e / dp)))
        limits[prec] = Limit(bound, why)
    return Scene(gb, lights, MAT, limits=limits)


def on_point(att: str) -> Callable[[bool], Scene]:
    def build(quick: bool) -> Scene:
        """A point light exactly at a shaded point (d = 0): it adds nothing there."""
        x = np.array([[0.1, 0.2, 0.0], [0.3, 0.2, 0.0]])
        gb = gb1(x, [0, 0, 1], eye=(0, 0, 3))
        rad = {"radius": [1.0, 3.0]} if att == "windowed" else {}
        lights = Lights([[*x[0], 1], [0, 0, 1, 1]], WHITE * 2, attenuation=att, **rad)
        return Scene(gb, lights, MAT, {"ambient_light": (0.2, 0.2, 0.2)})

    return build


def near_point(att: str) -> Callable[[bool], Scene]:
    def build(quick: bool) -> Scene:
        """d = 1e-5 < d_min, the eye 0.01 from the point."""
        return near(att, 1e-5, 0.01)

    return build


def near_far_from_eye(quick: bool) -> Scene:
    """d = 1e-3, the point 4 from the eye: the float32 limit |x − eye|·2^-24 / d."""
    return near("inverse_square", 1e-3, 4.0)


def unresolvable(quick: bool) -> Scene:
    """d = 1e-8 at 4 from the eye: below float32 resolution, the light may be lost."""
    return near("inverse_square", 1e-8, 4.0)


# --- shininess -----------------------------------------------------------------------


def shininess(values) -> Callable[[bool], Scene]:
    def build(quick: bool) -> Scene:
        m = len(values)
        pos, nrm = plane(1, 2 * m, spacing=0.02, dtype=np.float64)
        ids = np.repeat(np.arange(m), 2)
        gb = GBuffer(pos, nrm, ids.reshape(1, -1), eye=(0.004, 0.0, 2.0))
        mats = Materials([[0, 0, 0]] * m, [[0.05] * 3] * m, [[1, 1, 1]] * m, values)
        lights = Lights([[0.0, 0.0, 1.0, 1], [0.01, 0.003, 1.0, 0]], WHITE * 2)
        s = float(max(values))
        bound = {p: max(2 * s * e, 1e-300) for p, e in (("float32", EPS32), ("float64", EPS64))}
        why = "x^s amplifies the error of x = N·H: rel. error ~ s·2^-24"
        return Scene(gb, lights, mats, limits={p: Limit(b, why) for p, b in bound.items()})

    return build


# --- normals, coordinates, denormals -------------------------------------------------


def normal_scaled(scale: float, dtype=np.float32) -> Callable[[bool], Scene]:
    def build(quick: bool) -> Scene:
        rng = np.random.default_rng(2)
        n = rng.normal(size=(6, 3))
        n[:, 2] = np.abs(n[:, 2])
        x = rng.uniform(-0.5, 0.5, (6, 3))
        gb = gb1(
            x, (n / np.linalg.norm(n, axis=1, keepdims=True) * scale)[None], (0, 0, 3), None, dtype
        )
        return Scene(gb, random_lights(rng, 16), MAT)

    return build


def normal_zero(quick: bool) -> Scene:
    """Normals of exactly zero length: unlit, ambient only (conventions.py)."""
    gb = gb1([[0, 0, 0], [0.2, 0, 0]], [0, 0, 0], eye=(0, 0, 3))
    return Scene(
        gb, Lights([[0, 0, 1, 1], [0, 1, 1, 0]], WHITE * 2), MAT, {"ambient_light": (1, 1, 1)}
    )


def offset_1e6(dtype) -> Callable[[bool], Scene]:
    def build(quick: bool) -> Scene:
        """A scene 1e6 from the origin, the eye near it (positions relative to the eye)."""
        rng = np.random.default_rng(3)
        base = np.array([1e6, -1e6, 1e6])
        pos, nrm = plane(4, 8, dtype=np.float64)
        gb = GBuffer(
            (pos + base).astype(dtype),
            nrm.astype(dtype),
            np.zeros((4, 8), int),
            base + (0.1, 0.2, 3),
        )
        lights = random_lights(rng, 32)
        lights = Lights(
            lights.position + np.r_[base, 0],
            lights.color,
            lights.intensity,
            attenuation="inverse_square",
        )
        return Scene(gb, lights, MAT)

    return build


def denormal_inputs(quick: bool) -> Scene:
    """Denormal (float32) colours, intensities and normals next to ordinary values."""
    rng = np.random.default_rng(4)
    pos, nrm = plane(2, 8, dtype=np.float32)
    nrm = nrm * np.float32(1e-40)  # denormal in float32; renormalized on the host
    gb = GBuffer(pos, nrm, np.zeros((2, 8), int), (0.1, 0.1, 3))
    base = random_lights(rng, 8)
    color = base.color.copy()
    color[::2] = 1e-40
    lights = Lights(
        base.position, color, np.r_[base.intensity[:4], [1e-40] * 4], attenuation="inverse_square"
    )
    mats = Materials([[1e-40] * 3], [[0.5, 0.4, 1e-40]], [[0.3, 1e-40, 0.3]], [16.0])
    return Scene(gb, lights, mats, {"ambient_light": (1e-40, 0, 0)})


def denormal_results(quick: bool) -> Scene:
    """Every light ~1e-40: the image is denormal in float32 and flushed to zero."""
    gb = gb1([[0, 0, 0], [0.1, 0, 0]], [0, 0, 1], (0, 0, 3))
    lights = Lights([[0, 0, 1, 1], [0.2, 0, 1, 0]], WHITE * 2, [1e-40, 2e-40])
    why = "-cl-denorms-are-zero: results below 2^-126 ≈ 1.2e-38 are flushed (abs. error ≤ 1.2e-38)"
    # every term (2 lights × diffuse and specular) may be flushed: 4 × 2^-126 per channel
    return Scene(gb, lights, MAT, limits={"float32": Limit(4 * 2.0**-126, why, absolute=True)})


def windowed_edge(quick: bool) -> Scene:
    """A windowed light at d = r·(1 − 1e-6): the window (1 − (d/r)⁴)² ≈ 1.6e-11 is cancellation."""
    gb = gb1([[0, 0, 0], [0.05, 0, 0]], [0, 0, 1], eye=(0.1, 0, 3))
    lights = Lights([[0, 0, 1, 1]], WHITE, attenuation="windowed", radius=[1 / (1 - 1e-6)])
    why = "1 − (d/r)⁴ cancels near d = r: rel. error of the window ~ 2^-22 / (1 − (d/r)⁴)"
    bound = {p: min(1.0, 4 * 2 * e / 4e-6) for p, e in (("float32", EPS32), ("float64", EPS64))}
    return Scene(gb, lights, MAT, limits={p: Limit(b, why) for p, b in bound.items()})
