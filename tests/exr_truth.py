"""The truth about the committed Blender and Mitsuba fixtures, computed without manylights.

* :func:`raw_channels` reads a fixture's channels with OpenImageIO directly.
* :class:`Camera` turns the camera each fixture script recorded (``*.json``) into rays
  through pixel positions and projects points back to pixels.
* :func:`cast` intersects rays with the scene's shapes (analytic spheres and
  axis-aligned boxes; a plane is a box of zero thickness).
* :func:`coverage` says, per pixel, whether every ray through the pixel's sample area
  misses (sure background), hits one same shape (sure foreground), or neither.
* :func:`relight64` is the lighting model written out once more in float64.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

FIXTURES = Path(__file__).parent / "data" / "fixtures"


def truth(name: str) -> dict:
    return json.loads((FIXTURES / name).read_text())


def raw_channels(path) -> dict[str, np.ndarray]:
    inp = oiio.ImageInput.open(str(path))
    spec = inp.spec()
    data = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
    inp.close()
    return {n: data[..., i] for i, n in enumerate(spec.channelnames)}


def stack(ch: dict, names) -> np.ndarray:
    return np.stack([ch[n] for n in names], axis=-1)


@dataclass
class Camera:
    """A pinhole: ``axes`` columns are the camera's right, up and forward in world space."""

    eye: np.ndarray
    axes: np.ndarray
    tan_half: float  # tan(horizontal fov / 2)
    width: int
    height: int

    @classmethod
    def blender(cls, cam: dict) -> Camera:
        m = np.array(cam["matrix_world"])  # column vectors; the camera looks down -Z
        axes = np.stack([m[:3, 0], m[:3, 1], -m[:3, 2]], axis=1)
        return cls(np.array(cam["eye"]), axes, np.tan(np.radians(cam["fov_x_deg"]) / 2),
                   *cam["resolution"])  # fmt: skip

    @classmethod
    def mitsuba(cls, cam: dict) -> Camera:
        eye, target, up = (np.array(cam[k]) for k in ("eye", "target", "up"))
        forward = (target - eye) / np.linalg.norm(target - eye)
        left = np.cross(up, forward)
        left /= np.linalg.norm(left)
        true_up = np.cross(forward, left)
        axes = np.stack([-left, true_up, forward], axis=1)
        return cls(eye, axes, np.tan(np.radians(cam["fov_x_deg"]) / 2), *cam["resolution"])

    def rays(self, col: np.ndarray, row: np.ndarray) -> np.ndarray:
        """Unit world directions through image positions (pixel units, row 0 at the top)."""
        x = (2 * col / self.width - 1) * self.tan_half
        y = (1 - 2 * row / self.height) * self.tan_half * self.height / self.width
        d = np.stack([x, y, np.ones_like(x)], axis=-1) @ self.axes.T
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def project(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(col, row)`` in pixel units of world points ``p`` (..., 3)."""
        q = (p - self.eye) @ self.axes
        x, y = q[..., 0] / q[..., 2], q[..., 1] / q[..., 2]
        col = (x / self.tan_half + 1) * self.width / 2
        row = (1 - y / (self.tan_half * self.height / self.width)) * self.height / 2
        return col, row


def blender_shapes(t: dict) -> list[tuple]:
    """``(kind, a, b, object_index, material_index)``: sphere (center, radius) or box (lo, hi)."""
    out = []
    for o in t["objects"]:
        c, s = np.array(o["location"]), o["size"]
        if o["kind"] == "sphere":
            out.append(("sphere", c, s, o["object_index"], o["material_index"]))
        else:
            half = np.array([s, s, 0 if o["kind"] == "plane" else s]) / 2
            out.append(("box", c - half, c + half, o["object_index"], o["material_index"]))
    return out


def mitsuba_shapes(t: dict) -> list[tuple]:
    out = []
    for s in t["shapes"]:
        idx = s["shape_index"]
        if s["kind"] == "sphere":
            out.append(("sphere", np.array(s["center"]), s["radius"], idx, idx - 1))
        else:
            half = np.full(3, float(s["scale"]))
            if s["kind"] == "rectangle":  # the y = const square of the script
                half[1] = 0
            c = np.array(s["translate"])
            out.append(("box", c - half, c + half, idx, idx - 1))
    return out


def cast(origin: np.ndarray, d: np.ndarray, shapes) -> tuple[np.ndarray, np.ndarray]:
    """Nearest hit distance (inf = miss) and shape number (-1 = miss) of rays ``d``."""
    best = np.full(d.shape[:-1], np.inf)
    which = np.full(d.shape[:-1], -1)
    for k, (kind, a, b, *_) in enumerate(shapes):
        with np.errstate(divide="ignore", invalid="ignore"):
            if kind == "sphere":
                oc = origin - a
                half_b = d @ oc
                disc = half_b**2 - (oc @ oc - b * b)
                t = np.where(disc >= 0, -half_b - np.sqrt(np.maximum(disc, 0)), np.inf)
            else:
                t0, t1 = (a - origin) / d, (b - origin) / d
                near = np.nanmax(np.minimum(t0, t1), axis=-1)
                far = np.nanmin(np.maximum(t0, t1), axis=-1)
                t = np.where(near <= far, near, np.inf)
        t = np.where(t > 0, t, np.inf)
        closer = t < best
        best, which = np.where(closer, t, best), np.where(closer, k, which)
    return best, which


def coverage(cam: Camera, shapes, reach: float, n: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """``(sure_background, sure_shape)`` per pixel, from n x n rays within +-reach px of
    each pixel centre: background where all miss; ``sure_shape`` = the shape number where
    all hit that one shape, else -1."""
    rows, cols = np.mgrid[0 : cam.height, 0 : cam.width] + 0.5
    off = np.linspace(-reach, reach, n)
    hits = []
    for dy in off:
        for dx in off:
            hits.append(cast(cam.eye, cam.rays(cols + dx, rows + dy), shapes)[1])
    hits = np.stack(hits)
    sure_bg = np.all(hits < 0, axis=0)
    same = np.all(hits == hits[0], axis=0) & (hits[0] >= 0)
    return sure_bg, np.where(same, hits[0], -1)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 0, v / np.where(n > 0, n, 1), 0.0)


def relight64(gb, lights, mats, ambient_light, background) -> np.ndarray:
    """The model of conventions.py, written again in plain float64 NumPy."""
    out = np.empty(gb.shape + (3,))
    out[:] = background
    fg = gb.material_id >= 0
    m = gb.material_id[fg]
    x = gb.position[fg].astype(np.float64)
    n = _unit(gb.normal[fg].astype(np.float64))
    v = _unit(gb.eye - x)
    total = mats.ambient[m] * np.asarray(ambient_light, float)
    for i in range(len(lights)):
        p = lights.position[i]
        if p[3] == 1:
            to = p[:3] - x
            d2 = np.sum(to * to, axis=1)
            ldir = _unit(to)
            att = 1 / np.maximum(d2, lights.d_min**2)
            if lights.attenuation == "none":
                att = np.ones_like(d2)
            elif lights.attenuation == "windowed":
                att = att * np.clip(1 - (d2 / lights.radius[i] ** 2) ** 2, 0, 1) ** 2
        else:
            ldir = np.broadcast_to(p[:3] / np.linalg.norm(p[:3]), x.shape)
            att = np.ones(len(x))
        ndl = np.sum(n * ldir, axis=1)
        h = ldir + v
        h_len = np.linalg.norm(h, axis=1)
        ndh = np.maximum(np.sum(n * _unit(h), axis=1), 0)
        with np.errstate(divide="ignore"):
            lobe = np.where((ndl > 0) & (h_len > 0), ndh ** mats.shininess[m], 0)
        term = mats.diffuse[m] * np.maximum(ndl, 0)[:, None] + mats.specular[m] * lobe[:, None]
        total += (att[:, None] * lights.radiance[i]) * term
    out[fg] = total
    return out
