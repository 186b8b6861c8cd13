"""G-buffer rasterizer: every channel against known geometry, orientation, flat normals, errors."""

from __future__ import annotations

import os

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

import numpy as np
import pytest
import pyvista as pv

from manylights.raster import rasterize
from manylights.scene import Camera, Scene

SPHERE_C = np.array([0.2, -0.1, 0.0])
SPHERE_R = 1.0
PLANE_Z = -1.5
PLANE_HALF = 2.5  # the plane is the square |x|, |y| <= PLANE_HALF at z = PLANE_Z
RES = 128  # sphere theta/phi resolution


def _sphere(center=SPHERE_C, radius=SPHERE_R, res=RES) -> pv.PolyData:
    return pv.Sphere(radius=radius, center=center, theta_resolution=res, phi_resolution=res)


def _plane() -> pv.PolyData:
    return pv.Plane(
        center=(0, 0, PLANE_Z),
        direction=(0, 0, 1),
        i_size=2 * PLANE_HALF,
        j_size=2 * PLANE_HALF,
        i_resolution=20,
        j_resolution=20,
    )


def _rays(camera: Camera) -> np.ndarray:
    """(H, W, 3) unit directions through the pixel centres, row 0 at the top."""
    w, h = camera.resolution
    fwd = camera.direction
    right = np.cross(fwd, camera.view_up)
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    t = np.tan(np.radians(camera.view_angle) / 2)
    x = ((np.arange(w) + 0.5) / w * 2 - 1) * t * camera.aspect
    y = (1 - (np.arange(h) + 0.5) / h * 2) * t
    d = fwd + x[None, :, None] * right + y[:, None, None] * up
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _near_boundary(mask: np.ndarray) -> np.ndarray:
    """Pixels with a differently classified pixel among their 8 neighbours."""
    p = np.pad(mask, 1, mode="edge")
    h, w = mask.shape
    out = np.zeros_like(mask)
    for di in (0, 1, 2):
        for dj in (0, 1, 2):
            out |= p[di : di + h, dj : dj + w] != mask
    return out


def _mesh_errors(points: np.ndarray, normals: np.ndarray, mesh: pv.PolyData):
    """Distances to ``mesh`` and angles (deg) to its interpolated normal at the closest point."""
    cells, closest = mesh.find_closest_cell(points.astype(np.float64), return_closest_point=True)
    tri = np.asarray(mesh.regular_faces)[cells]
    a, b, c = (np.asarray(mesh.points)[tri[:, k]] for k in range(3))
    v0, v1, v2 = b - a, c - a, closest - a
    d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
    d20, d21 = (v2 * v0).sum(1), (v2 * v1).sum(1)
    den = d00 * d11 - d01 * d01
    wb = (d11 * d20 - d01 * d21) / den
    wc = (d00 * d21 - d01 * d20) / den
    vn = np.asarray(mesh.point_data["Normals"], np.float64)[tri]
    n_ref = (1 - wb - wc)[:, None] * vn[:, 0] + wb[:, None] * vn[:, 1] + wc[:, None] * vn[:, 2]
    dist = np.linalg.norm(points - closest, axis=1)
    return dist, _angle_deg(normals, n_ref)


def _angle_deg(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), (u * v).sum(-1)))


@pytest.fixture(scope="module")
def plane_sphere():
    scene = Scene()
    scene.add_mesh(_sphere(), material=3)
    scene.add_mesh(_plane(), material=1)
    camera = Camera(
        (0.5, 0.3, 6.0), (0, 0, 0), view_up=(0, 1, 0), view_angle=40, resolution=(240, 180)
    )
    return scene, camera, rasterize(scene, camera)


def test_gbuffer_layout(plane_sphere):
    _, camera, gb = plane_sphere
    assert gb.shape == (180, 240)
    assert gb.position.dtype == np.float32 and gb.normal.dtype == np.float32
    np.testing.assert_array_equal(gb.eye, camera.position)
    bg = ~gb.foreground
    assert bg.any() and np.isnan(gb.position[bg]).all() and np.isnan(gb.normal[bg]).all()


def test_ids_and_background_match_ray_cast(plane_sphere):
    _, camera, gb = plane_sphere
    d = _rays(camera)
    o = camera.position
    # Sphere: |o + t d - c|^2 = r^2. Plane: o_z + t d_z = PLANE_Z inside the square.
    oc = o - SPHERE_C
    bq = (d * oc).sum(-1)
    disc = bq**2 - (oc @ oc - SPHERE_R**2)
    hit_s = disc > 0
    t_p = (PLANE_Z - o[2]) / d[..., 2]
    xy = o[:2] + t_p[..., None] * d[..., :2]
    hit_p = (t_p > 0) & (np.abs(xy) <= PLANE_HALF).all(-1)
    expected = np.where(hit_s, 3, np.where(hit_p, 1, -1))
    assert set(np.unique(gb.material_id)) == {-1, 1, 3}
    wrong = gb.material_id != expected
    tolerated = _near_boundary(hit_s) | _near_boundary(hit_p)
    assert not (wrong & ~tolerated).any(), f"{int((wrong & ~tolerated).sum())} bad pixels"
    assert wrong.sum() <= 0.02 * tolerated.sum()


def test_positions_and_normals_on_the_meshes(plane_sphere):
    scene, _, gb = plane_sphere
    size = np.linalg.norm(np.subtract(scene.bounds[1::2], scene.bounds[::2]))
    tol = 1e-4 * size

    plane = gb.material_id == 1
    p, n = gb.position[plane], gb.normal[plane]
    assert np.abs(p[:, 2] - PLANE_Z).max() <= tol
    assert (np.abs(p[:, :2]) <= PLANE_HALF + tol).all()
    assert _angle_deg(n, np.array([0.0, 0.0, 1.0])).max() < 1.0

    sphere = gb.material_id == 3
    p, n = gb.position[sphere].astype(np.float64), gb.normal[sphere].astype(np.float64)
    dist, angle = _mesh_errors(p, n, _sphere())
    assert dist.max() <= tol
    assert angle.max() < 1.0
    # The tessellation is inscribed: the polygon lies within a sag of the true sphere.
    sag = SPHERE_R * (1 - np.cos(np.pi / RES) ** 2)
    rad = np.linalg.norm(p - SPHERE_C, axis=1) - SPHERE_R
    assert rad.max() <= tol and rad.min() >= -sag - tol
    # Vertex normals are radial, so the interpolated one is within a facet's angular size.
    assert _angle_deg(n, p - SPHERE_C).max() < 360 / RES


def test_sphere_silhouette_matches_analytic_disc():
    w, h, dist, r = 160, 120, 5.0, 1.5
    scene = Scene()
    scene.add_mesh(_sphere(center=(0, 0, 0), radius=r, res=360), material=0)
    camera = Camera((0, 0, dist), (0, 0, 0), view_angle=45, resolution=(w, h))
    gb = rasterize(scene, camera)
    f = (h / 2) / np.tan(np.radians(camera.view_angle) / 2)  # focal length in pixels
    rho = np.hypot(np.arange(w)[None, :] + 0.5 - w / 2, np.arange(h)[:, None] + 0.5 - h / 2)
    radius_px = f * np.tan(np.arcsin(r / dist))
    inside = rho < radius_px
    wrong = gb.foreground != inside
    assert inside.sum() > 1000
    assert not (wrong & (np.abs(rho - radius_px) > 1.0)).any()
    assert wrong.sum() <= 0.05 * inside.sum() ** 0.5


def test_image_orientation_row0_is_top():
    scene = Scene()
    scene.add_mesh(_sphere(center=(1.0, 0.8, 0.0), radius=0.3, res=24), material=5)
    gb = rasterize(scene, Camera((0, 0, 5), (0, 0, 0), resolution=(80, 60)))
    rows, cols = np.nonzero(gb.foreground)
    assert rows.max() < 30 and cols.min() > 40  # +y up, +x right: top right quadrant
    assert gb.position[rows, cols, 1].min() > 0.4


def test_near_plane_does_not_cut_geometry_with_the_eye_inside_the_bounds():
    # Eye 0.05 above a 100-wide floor: VTK alone would clamp near to ~far / 1000 ~ 0.1.
    scene = Scene()
    scene.add_mesh(pv.Plane(i_size=100, j_size=100, i_resolution=10, j_resolution=10))
    camera = Camera(
        (0, 0, 0.05), (0, 1, 0.05), view_up=(0, 0, 1), view_angle=90, resolution=(64, 64)
    )
    gb = rasterize(scene, camera)
    below = _rays(camera)[..., 2] < 0
    assert below.sum() > 1500
    assert not (below & ~gb.foreground).any()
    dist = np.linalg.norm(gb.position[gb.foreground] - camera.position, axis=1)
    assert dist.min() < 0.075  # 0.05 / sin(45 deg) at the bottom rows
    np.testing.assert_allclose(gb.position[gb.foreground][:, 2], 0, atol=1e-6)


def test_flat_normals_on_a_cube_are_the_face_normals():
    cube = pv.Cube(center=(0, 0, 0), x_length=1, y_length=1, z_length=1)
    scene = Scene()
    scene.add_mesh(cube, material=2, smooth=False)
    gb = rasterize(scene, Camera((3, 2.5, 4), (0, 0, 0), resolution=(120, 90)))
    fg = gb.foreground
    p, n = gb.position[fg], gb.normal[fg]
    axis = np.argmax(np.abs(n), axis=1)
    face = np.zeros_like(n)
    face[np.arange(len(n)), axis] = np.sign(n[np.arange(len(n)), axis])
    np.testing.assert_allclose(n, face, rtol=0, atol=1e-6)
    assert {tuple(v) for v in face.astype(int)} == {(1, 0, 0), (0, 1, 0), (0, 0, 1)}
    # Each pixel's normal is the face its position lies on.
    np.testing.assert_allclose((p * face).sum(1), 0.5, atol=1e-5)
    np.testing.assert_array_equal(gb.material_id[fg], 2)
    # Smooth normals on the same cube are not face normals.
    smooth = Scene()
    smooth.add_mesh(cube, material=2, smooth=True)
    ns = rasterize(smooth, Camera((3, 2.5, 4), (0, 0, 0), resolution=(120, 90))).normal
    assert np.nanmax(np.abs(ns)) < 0.99


def test_methods_and_mesh_order_agree():
    camera = Camera((0.5, 0.3, 6.0), (0, 0, 0), view_angle=40, resolution=(64, 48))
    a, b = Scene(), Scene()
    for s, meshes in (
        (a, ((_sphere(res=32), 3), (_plane(), 1))),
        (b, ((_plane(), 1), (_sphere(res=32), 3))),
    ):
        for mesh, mat in meshes:
            s.add_mesh(mesh, material=mat)
    ref = rasterize(a, camera)
    for gb in (rasterize(b, camera), rasterize(a, camera, method="value_pass")):
        np.testing.assert_array_equal(gb.material_id, ref.material_id)
        fg = ref.foreground
        np.testing.assert_allclose(gb.position[fg], ref.position[fg], atol=1e-6)
        np.testing.assert_allclose(gb.normal[fg], ref.normal[fg], atol=1e-6)


def test_large_material_id_and_mesh_inputs(tmp_path):
    left, right = tmp_path / "left.vtk", tmp_path / "right.ply"
    _sphere(center=(-1, 0, 0), radius=0.5, res=16).save(left)
    _sphere(center=(1, 0, 0), radius=0.5, res=16).save(right)
    scene = Scene()
    scene.add_mesh(str(left), material=2**24 - 2)
    scene.add_mesh(right, material=0)
    box = pv.ImageData(dimensions=(3, 3, 3), spacing=(0.25, 0.25, 0.25), origin=(-0.25, 1, 0))
    scene.add_mesh(box, material=1)  # not PolyData: its surface is used
    assert len(scene) == 3 and scene.materials == [2**24 - 2, 0, 1]
    gb = rasterize(scene, Camera((0, 0, 5), (0, 0, 0), resolution=(64, 48)))
    ids = gb.material_id
    assert set(np.unique(ids)) == {-1, 0, 1, 2**24 - 2}
    assert (ids[24, :32] == 2**24 - 2).any() and (ids[24, 32:] == 0).any()
    assert (ids[:24] == 1).any()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"position": (1, 2, 3), "focal_point": (1, 2, 3)}, "focal_point must differ"),
        ({"view_up": (0, 0, 2)}, "view_up"),
        ({"view_up": (0, 0, 0)}, "view_up"),
        ({"view_angle": 0}, "view_angle"),
        ({"view_angle": 180}, "view_angle"),
        ({"view_angle": float("nan")}, "view_angle"),
        ({"resolution": (0, 10)}, "resolution"),
        ({"resolution": (10.5, 10)}, "resolution"),
        ({"resolution": (10, 10, 3)}, "resolution"),
        ({"position": (0, 0)}, "position"),
        ({"focal_point": (0, 0, np.inf)}, "focal_point"),
    ],
)
def test_camera_rejects_bad_arguments(kwargs, match):
    args = {"position": (0, 0, 5), "focal_point": (0, 0, 0)} | kwargs
    with pytest.raises(ValueError, match=match):
        Camera(**args)


def test_scene_and_rasterize_reject_bad_input(tmp_path):
    scene = Scene()
    with pytest.raises(ValueError, match="material"):
        scene.add_mesh(_sphere(res=8), material=-1)
    with pytest.raises(ValueError, match="material"):
        scene.add_mesh(_sphere(res=8), material=2**24)
    for bad in (1.5, True, "0", None):
        with pytest.raises(TypeError, match="material"):
            scene.add_mesh(_sphere(res=8), material=bad)
    missing = tmp_path / "nope.ply"
    with pytest.raises(FileNotFoundError, match="nope.ply"):
        scene.add_mesh(missing)
    with pytest.raises(ValueError, match="no polygons"):
        scene.add_mesh(pv.PolyData())
    with pytest.raises(ValueError, match="no polygons"):
        scene.add_mesh(pv.Line())
    with pytest.raises(TypeError, match="mesh"):
        scene.add_mesh(42)
    camera = Camera((0, 0, 5), (0, 0, 0), resolution=(8, 8))
    with pytest.raises(ValueError, match="empty"):
        rasterize(scene, camera)
    scene.add_mesh(_sphere(res=8))
    with pytest.raises(ValueError, match="method"):
        rasterize(scene, camera, method="raytrace")
    with pytest.raises(TypeError, match="camera"):
        rasterize(scene, (0, 0, 5))
    with pytest.raises(TypeError, match="scene"):
        rasterize([_sphere()], camera)
