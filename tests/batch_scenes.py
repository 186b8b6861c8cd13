"""Animated scene files for the batch tests: a sphere on a plane, per-frame light tables."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyvista as pv

SCENE = """
[camera]
position = [0, -6, 2]
focal_point = [0, 0, 0]
view_up = [0, 0, 1]
resolution = [32, 24]

[[materials]]
ambient = [0.05, 0.05, 0.05]
diffuse = [0.8, 0.3, 0.2]
specular = [0.4, 0.4, 0.4]
shininess = 24

[[materials]]
ambient = [0.05, 0.05, 0.05]
diffuse = [0.6, 0.6, 0.6]
specular = [0.0, 0.0, 0.0]
shininess = 1

[[meshes]]
path = "sphere.ply"
material = 0

[[meshes]]
path = "plane.ply"
material = 1

[lights]
attenuation = "inverse_square"
file = "static.npy"

[render]
ambient_light = [0.2, 0.2, 0.2]
"""


def materials_toml(mats) -> str:
    """A materials TOML file (``[[materials]]`` tables) holding ``mats``."""
    lines = []
    for i in range(len(mats)):
        lines += ["[[materials]]"] + [
            f"{k} = {np.asarray(getattr(mats, k)[i]).tolist()}"
            for k in ("ambient", "diffuse", "specular", "shininess")
        ]
    return "\n".join(lines) + "\n"


def light_table(rng, n: int) -> np.ndarray:
    xyz = rng.uniform(-2, 2, (n, 3)) + [0, 0, 2.5]
    return np.c_[xyz, np.ones(n), rng.uniform(0, 1, (n, 3)), rng.uniform(0.2, 1, n)]


def write_scene(root: Path, animation: str, *, frames: int = 4, seed: int = 0) -> Path:
    """``root/scene.toml`` with ``animation`` appended; lights_0000.npy ... for ``frames``."""
    root.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    pv.Sphere(radius=1.0, theta_resolution=16, phi_resolution=16).save(root / "sphere.ply")
    pv.Plane(i_size=6, j_size=6).translate((0, 0, -1)).save(root / "plane.ply")
    np.save(root / "static.npy", light_table(rng, 50))
    for f in range(frames):
        np.save(root / f"lights_{f:04d}.npy", light_table(rng, 60))
    path = root / "scene.toml"
    path.write_text(SCENE + animation)
    return path


ORBIT = """
[animation]
frames = [0, 4]
lights = "lights_{frame:04d}.npy"

[animation.orbit]
period = 8
"""
