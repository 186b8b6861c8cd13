"""The built-in demo scene: glossy primitives on a dark floor, lit by many coloured lights.

Only meshes pyvista builds itself (no downloads). Lights are seeded, so the demo image
is the same on every run. Most lights sit low over the floor, each with an intensity
proportional to its height squared: every one lights an equally bright pool (its peak
irradiance ``I / h²`` is the same) while their sum stays dim, so the floor shows hundreds
of separate coloured pools instead of one grey haze. The rest float around the objects,
where the glossy ones catch them as highlights.
"""

from __future__ import annotations

import numpy as np

from .records import Lights, Materials

#: Materials of the demo: floor, red plastic, gold, blue glaze, white ceramic.
DEMO_MATERIALS = Materials(
    ambient=[[0.15] * 3, [0.8, 0.08, 0.06], [0.8, 0.6, 0.2], [0.1, 0.2, 0.8], [0.8, 0.8, 0.8]],
    diffuse=[[0.15] * 3, [0.75, 0.06, 0.05], [0.5, 0.35, 0.1], [0.08, 0.18, 0.7], [0.7] * 3],
    specular=[[0.35] * 3, [0.6] * 3, [0.9, 0.75, 0.45], [0.5] * 3, [0.5] * 3],
    shininess=[60.0, 96.0, 48.0, 128.0, 32.0],
)
#: Shading and output settings of ``manylights render --demo`` (flags override them).
DEMO_SETTINGS = {
    "ambient_light": (0.04, 0.04, 0.05),
    "background": (0.012, 0.014, 0.02),
    "exposure": 0.0,
}


def _objects():
    """The demo's objects: ``(mesh, material, smooth)`` each (the floor not included)."""
    import pyvista as pv

    sphere = pv.Sphere(radius=0.9, center=(-1.7, 0.9, 0.0), theta_resolution=96, phi_resolution=96)
    torus = pv.ParametricTorus(ringradius=0.8, crosssectionradius=0.3)
    torus = torus.rotate_x(90, inplace=False).translate((1.5, 0.3, 0.5))
    # The cone has no normals of its own: computed, split at the rim (feature angle).
    cone = pv.Cone(
        center=(0.1, 0.75, -1.6), direction=(0, 1, 0), height=1.5, radius=0.7, resolution=96
    )
    cube = pv.Cube(center=(0.0, 0.5, 1.7), x_length=1, y_length=1, z_length=1)
    cube = cube.rotate_y(30, point=(0.0, 0.5, 1.7))
    cylinder = pv.Cylinder(
        center=(2.7, 0.8, -1.4), direction=(0, 1, 0), radius=0.4, height=1.6, resolution=96
    )
    return [
        (sphere, 1, True),
        (torus, 2, True),
        (cone, 3, True),
        (cube, 4, False),
        (cylinder, 4, True),
    ]


def demo_scene():
    """``(scene, camera)`` of the demo: a floor with a sphere, torus, cone, cube and cylinder."""
    import pyvista as pv

    from .scene import Camera, Scene

    scene = Scene()
    floor = pv.Plane(direction=(0, 1, 0), i_size=14, j_size=14, i_resolution=1, j_resolution=1)
    scene.add_mesh(floor, material=0)
    for mesh, material, smooth in _objects():
        scene.add_mesh(mesh, material=material, smooth=smooth)
    camera = Camera(
        position=(0.0, 3.6, 7.6),
        focal_point=(0.2, 0.45, 0.0),
        view_angle=38.0,
        resolution=(768, 432),
    )
    return scene, camera


def _hues(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` saturated colours of random hue (max channel 1)."""
    hue = rng.uniform(0, 1, n)
    rgb = 0.5 + 0.5 * np.cos(2 * np.pi * (hue[:, None] + np.array([0.0, 1 / 3, 2 / 3])))
    rgb = rgb**2  # deepen the saturation
    return rgb / rgb.max(axis=1, keepdims=True)


def _near_surfaces(rng: np.random.Generator, n: int, gap: np.ndarray) -> np.ndarray:
    """``n`` points ``gap`` outside the objects' surfaces (area-weighted, outward normals)."""
    surfaces = []
    for mesh, _, _ in _objects():
        tri = mesh.triangulate().compute_normals(
            cell_normals=True, point_normals=False, auto_orient_normals=True
        )
        surfaces.append((tri.points[tri.regular_faces], tri.cell_data["Normals"]))
    corners = np.concatenate([c for c, _ in surfaces])
    normals = np.concatenate([nrm for _, nrm in surfaces])
    area = 0.5 * np.linalg.norm(
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
    )
    pick = rng.choice(len(area), size=n, p=area / area.sum())
    u, v = rng.uniform(0, 1, (2, n))
    flip = u + v > 1
    u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
    c = corners[pick]
    p = c[:, 0] + u[:, None] * (c[:, 1] - c[:, 0]) + v[:, None] * (c[:, 2] - c[:, 0])
    p = p + gap[:, None] * normals[pick]
    p[:, 1] = np.maximum(p[:, 1], 0.02)  # stay above the floor
    return p


def demo_lights(n: int = 2048, *, seed: int = 7) -> Lights:
    """``n`` coloured point lights (inverse square): 5/8 in pools just above the floor,
    1/8 hovering close to the objects, 1/4 in the air, plus one directional sky light.

    Floor and object lights have intensity ``k · gap²`` (gap = height above the surface)
    so each lights an equally bright spot below it while their sum stays dim.
    """
    rng = np.random.default_rng(seed)
    n_point = max(n - 1, 0)
    n_floor, n_object = (5 * n_point) // 8, n_point // 8
    n_air = n_point - n_floor - n_object
    height = np.exp(rng.uniform(np.log(0.02), np.log(0.15), n_floor))
    floor = np.c_[rng.uniform(-6, 6, n_floor), height, rng.uniform(-5, 4.5, n_floor)]
    gap = np.exp(rng.uniform(np.log(0.03), np.log(0.25), n_object))
    near = _near_surfaces(rng, n_object, gap)
    air = np.c_[
        rng.uniform(-4, 4, n_air), rng.uniform(0.4, 2.5, n_air), rng.uniform(-3.5, 3.5, n_air)
    ]
    position = np.r_[floor, near, air]
    position = np.r_[np.c_[position, np.ones(n_point)], [[0.3, 1.0, 0.6, 0.0]]][:n]
    color = np.r_[_hues(rng, n_point), [[0.55, 0.65, 1.0]]][:n]
    intensity = np.r_[
        3.0 * height**2,
        0.5 * gap**2,
        rng.uniform(0.5, 1.5, n_air) * 0.8 / max(n_air, 1),
        [0.25],
    ][:n]
    return Lights(position, color, intensity, attenuation="inverse_square", d_min=0.02)
