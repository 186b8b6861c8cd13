"""The built-in demo scene: pyvista primitives on a floor, lit by many coloured lights.

Only meshes pyvista builds itself (no downloads). Lights are seeded, so the demo image
is the same on every run.
"""

from __future__ import annotations

import numpy as np

from .records import Lights, Materials

#: Materials of the demo: floor, red plastic, gold, blue rubber, white ceramic.
DEMO_MATERIALS = Materials(
    ambient=[[0.6, 0.6, 0.6], [0.8, 0.1, 0.1], [0.8, 0.6, 0.2], [0.1, 0.2, 0.8], [0.9, 0.9, 0.9]],
    diffuse=[[0.5, 0.5, 0.5], [0.8, 0.1, 0.1], [0.6, 0.45, 0.15], [0.1, 0.2, 0.7], [0.8, 0.8, 0.8]],
    specular=[
        [0.1, 0.1, 0.1],
        [0.5, 0.5, 0.5],
        [0.9, 0.8, 0.5],
        [0.05, 0.05, 0.05],
        [0.6, 0.6, 0.6],
    ],
    shininess=[4.0, 32.0, 64.0, 2.0, 128.0],
)


def demo_scene():
    """``(scene, camera)`` of the demo: a floor with a sphere, torus, cone, cube and cylinder."""
    import pyvista as pv

    from .scene import Camera, Scene

    scene = Scene()
    scene.add_mesh(
        pv.Plane(
            center=(0, 0, 0),
            direction=(0, 1, 0),
            i_size=12,
            j_size=12,
            i_resolution=1,
            j_resolution=1,
        ).triangulate(),
        material=0,
    )
    scene.add_mesh(
        pv.Sphere(radius=0.9, center=(-1.6, 0.9, 0.0), theta_resolution=96, phi_resolution=96),
        material=1,
    )
    torus = pv.ParametricTorus(ringradius=0.8, crosssectionradius=0.3)
    torus = torus.rotate_x(90, inplace=False).translate((1.5, 0.3, 0.4), inplace=False)
    scene.add_mesh(torus, material=2)
    scene.add_mesh(
        pv.Cone(
            center=(0.2, 0.75, -1.8), direction=(0, 1, 0), height=1.5, radius=0.7, resolution=96
        ).triangulate(),
        material=3,
    )
    scene.add_mesh(
        pv.Cube(center=(0.0, 0.5, 1.6), x_length=1, y_length=1, z_length=1).triangulate(),
        material=4,
        smooth=False,
    )
    scene.add_mesh(
        pv.Cylinder(
            center=(2.6, 0.8, -1.5), direction=(0, 1, 0), radius=0.4, height=1.6, resolution=96
        ).triangulate(),
        material=4,
    )
    camera = Camera(
        position=(0.0, 4.2, 7.5),
        focal_point=(0.2, 0.4, 0.0),
        view_angle=40.0,
        resolution=(640, 480),
    )
    return scene, camera


def demo_lights(n: int = 2048, *, seed: int = 7) -> Lights:
    """``n`` coloured point lights (inverse square) hovering over the floor, plus a dim sky."""
    rng = np.random.default_rng(seed)
    n_point = max(n - 1, 0)
    xyz = np.c_[
        rng.uniform(-4.5, 4.5, n_point),
        rng.uniform(0.1, 1.6, n_point),
        rng.uniform(-4.0, 4.0, n_point),
    ]
    hue = rng.uniform(0, 1, n_point)
    color = 0.5 + 0.5 * np.cos(2 * np.pi * (hue[:, None] + np.array([0.0, 1 / 3, 2 / 3])))
    intensity = rng.uniform(0.5, 1.5, n_point) * 4.0 / max(n_point, 1)  # total ~4
    position = np.r_[np.c_[xyz, np.ones(n_point)], [[0.3, 1.0, 0.5, 0.0]]][:n]
    color = np.r_[color, [[0.6, 0.7, 1.0]]][:n]
    intensity = np.r_[intensity, [0.15]][:n]
    return Lights(position, color, intensity, attenuation="inverse_square", d_min=0.05)
