"""Seeded geometry of the benchmark scene families: a floor, primitives on it, a camera.

One seed gives one scene, whatever the resolution and the family (the families differ in
materials and lights, :mod:`manylights.bench.families`), so a held-out seed is a scene
nobody has looked at, and a study at a reduced resolution sees the same scene as the
full-resolution run.

Layout (``y`` is up, lengths in scene units)
--------------------------------------------
* region half-size ``R ~ U(4, 6)``: objects stand in ``[-R, R]²``; the floor is the square
  of half-size ``2R`` at ``y = 0``;
* ``U{16..26}`` objects, each a sphere (resting on the floor or floating up to ``0.5 R``
  above it), a box (random yaw), a cone or a cylinder, sizes log-uniform over 8.3× (from
  ``0.03 R`` to ``0.25 R``, heights 1–2.5× that); overlaps are allowed;
* camera: looks at a point near the region's centre from azimuth ``U(0, 360°)``,
  elevation ``U(20°, 45°)``, distance ``U(1.6, 2.1) R``, vertical view angle ``U(40°, 55°)``;
* light box: ``[-R, R]`` in x and z, ``[0.02 R, h]`` in y, ``h`` 1.2× the tallest object
  (at least ``0.3 R``).

Every mesh is also kept as triangles with outward facet normals (all primitives are
convex), so light generators can sample points on the surfaces by area
(:func:`sample_surface`) without looking at the rasterized pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Stream tags of the seeded generators (``default_rng([seed, tag, ...])``).
GEOMETRY_STREAM = 0x6E0
KINDS = ("sphere", "box", "cone", "cylinder")


@dataclass(frozen=True)
class Primitive:
    """One object: its kind, mesh, triangles and outward unit facet normals."""

    kind: str
    mesh: object  # pyvista.PolyData (triangulated)
    smooth: bool
    triangles: np.ndarray  # (m, 3, 3) float64 vertex positions
    normals: np.ndarray  # (m, 3) float64 outward unit normals
    area: float


@dataclass(frozen=True)
class FamilyGeometry:
    """The seeded geometry of one scene (see the module docstring).

    Attributes
    ----------
    seed : int
    region : float
        ``R``, the half-size of the square the objects stand in.
    floor : Primitive
        The floor (material 0 in every family).
    objects : tuple of Primitive
    camera : dict
        ``position``, ``focal_point``, ``view_up``, ``view_angle`` (degrees).
    light_box : (2, 3) ndarray
    up : (3,) ndarray
    """

    seed: int
    region: float
    floor: Primitive
    objects: tuple[Primitive, ...]
    camera: dict
    light_box: np.ndarray
    up: np.ndarray

    @property
    def size(self) -> float:
        """The scene's size: the diagonal of its light box (σ and radii are relative to it)."""
        return float(np.linalg.norm(self.light_box[1] - self.light_box[0]))

    @property
    def height(self) -> float:
        """Top of the tallest object."""
        return max(float(p.triangles[..., 1].max()) for p in self.objects)


def _triangles(mesh, centre: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, float]:
    """Vertex triples and outward unit normals of a triangulated mesh (``centre`` of a
    convex object orients them; ``None``: the floor, normals +y)."""
    faces = np.asarray(mesh.faces).reshape(-1, 4)[:, 1:]
    tri = np.asarray(mesh.points, np.float64)[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1)
    keep = length > 1e-12 * max(float(length.max()), 1e-300)
    tri, n, length = tri[keep], n[keep], length[keep]
    n /= length[:, None]
    if centre is None:
        n *= np.sign(n[:, 1:2] + (n[:, 1:2] == 0))
    else:
        outward = np.einsum("ij,ij->i", tri.mean(axis=1) - centre, n)
        n *= np.where(outward < 0, -1.0, 1.0)[:, None]
    return tri, n, float(0.5 * length.sum())


def _primitive(kind: str, mesh, centre, smooth: bool) -> Primitive:
    mesh = mesh.triangulate()
    tri, n, area = _triangles(mesh, centre)
    return Primitive(kind, mesh, smooth, tri, n, area)


def _object(rng: np.random.Generator, region: float) -> Primitive:
    import pyvista as pv

    kind = KINDS[rng.integers(len(KINDS))]
    size = region * np.exp(rng.uniform(np.log(0.03), np.log(0.25)))
    x, z = rng.uniform(-region, region, 2)
    if kind == "sphere":
        lift = rng.uniform(0, 0.5 * region) if rng.uniform() < 0.3 else 0.0
        c = np.array([x, size + lift, z])
        mesh = pv.Sphere(radius=size, center=c, theta_resolution=48, phi_resolution=48)
        return _primitive(kind, mesh, c, smooth=True)
    height = size * rng.uniform(1.0, 2.5)
    c = np.array([x, height / 2, z])
    if kind == "box":
        mesh = pv.Cube(center=(0, 0, 0), x_length=size, y_length=height, z_length=size)
        mesh = mesh.rotate_y(rng.uniform(0, 90), inplace=False).translate(c, inplace=False)
    elif kind == "cone":
        mesh = pv.Cone(center=c, direction=(0, 1, 0), height=height, radius=size, resolution=48)
    else:
        mesh = pv.Cylinder(
            center=c, direction=(0, 1, 0), radius=size / 2, height=height, resolution=48
        )
    return _primitive(kind, mesh, c, smooth=False)


def _camera(rng: np.random.Generator, region: float) -> dict:
    azimuth = rng.uniform(0, 2 * np.pi)
    elevation = np.radians(rng.uniform(20, 45))
    distance = rng.uniform(1.6, 2.1) * region
    focal = np.array([rng.uniform(-0.2, 0.2) * region, 0.0, rng.uniform(-0.2, 0.2) * region])
    ce = np.cos(elevation)
    direction = np.array([ce * np.cos(azimuth), np.sin(elevation), ce * np.sin(azimuth)])
    return {
        "position": focal + distance * direction,
        "focal_point": focal,
        "view_up": np.array([0.0, 1.0, 0.0]),
        "view_angle": float(rng.uniform(40, 55)),
    }


def family_geometry(seed: int) -> FamilyGeometry:
    """The seeded scene geometry of ``seed`` (see the module docstring).

    Parameters
    ----------
    seed : int
        Any non-negative integer.

    Returns
    -------
    FamilyGeometry

    Examples
    --------
    >>> from manylights.bench.family_geometry import family_geometry
    >>> g = family_geometry(3)
    >>> 16 <= len(g.objects) <= 26, g.light_box.shape
    (True, (2, 3))
    """
    import pyvista as pv

    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    rng = np.random.default_rng([int(seed), GEOMETRY_STREAM])
    region = float(rng.uniform(4, 6))
    floor_mesh = pv.Plane(
        center=(0, 0, 0),
        direction=(0, 1, 0),
        i_size=4 * region,
        j_size=4 * region,
        i_resolution=8,
        j_resolution=8,
    )
    floor = _primitive("floor", floor_mesh, None, smooth=False)
    objects = tuple(_object(rng, region) for _ in range(rng.integers(16, 27)))
    camera = _camera(rng, region)
    top = max(1.2 * max(float(p.triangles[..., 1].max()) for p in objects), 0.3 * region)
    light_box = np.array([[-region, 0.02 * region, -region], [region, top, region]])
    return FamilyGeometry(
        int(seed), region, floor, objects, camera, light_box, np.array([0.0, 1.0, 0.0])
    )


def region_floor(geometry: FamilyGeometry) -> tuple[np.ndarray, np.ndarray, float]:
    """Triangles, normals and area of the floor inside the objects' region (where lights
    are placed: the outer floor is only there to fill the view)."""
    f = geometry.floor
    inside = np.all(np.abs(f.triangles[:, :, [0, 2]]) <= geometry.region + 1e-9, axis=(1, 2))
    tri, n = f.triangles[inside], f.normals[inside]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return tri, n, float(area.sum())


def sample_surface(
    geometry: FamilyGeometry, n: int, rng: np.random.Generator, *, floor_share: float = 0.5
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points on the surfaces, uniform by area within each part, and their normals.

    ``floor_share`` of the points (on average) lie on the region's floor, the rest on the
    objects (by area).

    Returns
    -------
    points, normals : (n, 3) float64 ndarrays
    """
    ftri, fn, _ = region_floor(geometry)
    otri = np.concatenate([p.triangles for p in geometry.objects])
    on = np.concatenate([p.normals for p in geometry.objects])
    tri = np.concatenate([ftri, otri])
    nrm = np.concatenate([fn, on])
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    nf = ftri.shape[0]
    weight = np.r_[
        floor_share * area[:nf] / area[:nf].sum(), (1 - floor_share) * area[nf:] / area[nf:].sum()
    ]
    pick = rng.choice(tri.shape[0], n, p=weight / weight.sum())
    u, v = rng.uniform(size=(2, n))
    flip = u + v > 1
    u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
    t = tri[pick]
    points = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    return points, nrm[pick]


def scene_and_camera(
    geometry: FamilyGeometry,
    materials: list[int],
    resolution: tuple[int, int],
    offset: np.ndarray | None = None,
):
    """The :class:`~manylights.scene.Scene` (floor first, then the objects, with the given
    material ids) and :class:`~manylights.scene.Camera`, everything moved by ``offset``."""
    from ..scene import Camera, Scene

    offset = np.zeros(3) if offset is None else np.asarray(offset, np.float64)
    parts = (geometry.floor, *geometry.objects)
    if len(materials) != len(parts):
        raise ValueError(f"need {len(parts)} material ids (floor + objects), got {len(materials)}")
    scene = Scene()
    for part, material in zip(parts, materials, strict=True):
        mesh = part.mesh
        if offset.any():  # in float64: pyvista's primitives are float32
            mesh = mesh.copy()
            mesh.points = np.asarray(mesh.points, np.float64) + offset
        scene.add_mesh(mesh, material=int(material), smooth=part.smooth)
    cam = geometry.camera
    camera = Camera(
        cam["position"] + offset,
        cam["focal_point"] + offset,
        cam["view_up"],
        cam["view_angle"],
        resolution=resolution,
    )
    return scene, camera
