"""Scene.add_mesh: given normals survive, computed ones are split at a feature angle and
reported, transforms move points and normals (inverse transpose), bad options refused."""

from __future__ import annotations

import doctest
import os

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

import numpy as np
import pytest
import pyvista as pv

import manylights as ml
from manylights import transforms
from manylights.raster import rasterize
from manylights.scene import Camera, Scene
from manylights.transforms import compose, rotation_about_axis, rotation_xyz


def _angle_deg(u, v):
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), (u * v).sum(-1)))


def _jittered_normals(points, seed):
    """Unit normals near radial but not what VTK would compute (so a recompute shows)."""
    n = points / np.linalg.norm(points, axis=1, keepdims=True)
    n = n + np.random.default_rng(seed).normal(0, 0.05, n.shape)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


@pytest.mark.parametrize("seed", [3, 4])
@pytest.mark.parametrize("build", ["from_regular_faces", "PolyData(points, faces)", "quads"])
def test_given_normals_survive_exactly(build, seed):
    if build == "quads":
        src = pv.Plane(i_resolution=5, j_resolution=4).translate((0, 0, 1))
        points, faces = np.asarray(src.points), src.faces  # quads: triangulated by add_mesh
        mesh = pv.PolyData(points, faces)
    else:
        src = pv.Sphere(theta_resolution=10 + seed, phi_resolution=9)
        points = np.asarray(src.points)
        mesh = (
            pv.PolyData.from_regular_faces(points, src.regular_faces)
            if build == "from_regular_faces"
            else pv.PolyData(points, src.faces)
        )
    given = _jittered_normals(points, seed)
    mesh.point_data["Normals"] = given
    assert mesh.point_data.active_normals is None  # the case that used to be recomputed
    scene = Scene()
    info = scene.add_mesh(mesh, material=2)
    assert (info.normals, info.normals_from, info.n_split) == ("given", "point_data['Normals']", 0)
    merged = scene.merged()
    np.testing.assert_array_equal(merged.points, points)
    np.testing.assert_array_equal(merged.point_data["ml_normal"], given.astype(np.float32))


def test_given_normals_reach_the_gbuffer_and_the_highlight():
    """A coarse sphere with exact radial normals: the rasterized normal is the interpolated
    given normal, so an s = 100 highlight matches shading with those normals."""
    src = pv.Sphere(radius=1.0, theta_resolution=20, phi_resolution=20)
    points = np.asarray(src.points)
    radial = points / np.linalg.norm(points, axis=1, keepdims=True)
    mesh = pv.PolyData.from_regular_faces(points, src.regular_faces)
    mesh.point_data["Normals"] = radial
    scene = Scene()
    scene.add_mesh(mesh)
    gb = rasterize(scene, Camera((0, 0, 4), (0, 0, 0), view_angle=35, resolution=(160, 160)))
    fg = gb.foreground
    p = gb.position[fg].astype(np.float64)
    cells, closest = mesh.find_closest_cell(p, return_closest_point=True)
    tri = np.asarray(mesh.regular_faces)[cells]
    a, b, c = (points[tri[:, k]] for k in range(3))
    v0, v1, v2 = b - a, c - a, closest - a
    d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
    d20, d21 = (v2 * v0).sum(1), (v2 * v1).sum(1)
    den = d00 * d11 - d01 * d01
    wb, wc = (d11 * d20 - d01 * d21) / den, (d00 * d21 - d01 * d20) / den
    vn = radial[tri]
    interp = (1 - wb - wc)[:, None] * vn[:, 0] + wb[:, None] * vn[:, 1] + wc[:, None] * vn[:, 2]
    assert _angle_deg(gb.normal[fg].astype(np.float64), interp).max() < 0.02
    normal = np.zeros(gb.normal.shape)
    normal[fg] = interp
    exact = ml.GBuffer(np.nan_to_num(gb.position), normal, gb.material_id, gb.eye)
    mats = ml.Materials([[0, 0, 0]], [[0, 0, 0]], [[1, 1, 1]], [100])
    light = ml.Lights([[0.6, 0.5, 1.0, 0.0]], [[1, 1, 1]])
    got, want = ml.reference.shade(gb, light, mats), ml.reference.shade(exact, light, mats)
    assert want.max() > 0.9
    assert np.abs(got - want).max() < 2e-3 * want.max()


def test_computed_normals_are_reported_and_split_at_the_rim():
    for resolution in (24, 60):
        cone = pv.Cone(resolution=resolution)
        assert cone.point_data.active_normals is None
        scene = Scene()
        info = scene.add_mesh(cone, feature_angle=30)
        assert (info.normals, info.feature_angle) == ("computed", 30.0)
        assert info.normals_from == "compute_normals(feature_angle=30.0)"
        assert info.n_split == resolution  # each rim vertex: one for the side, one for the base
        unsplit = scene.add_mesh(cone, feature_angle=None)
        assert (unsplit.n_split, unsplit.feature_angle) == (0, None)
        assert scene.mesh_info == (info, unsplit)
    flat = Scene().add_mesh(pv.Cube(), smooth=False)
    assert (flat.normals, flat.n_points, flat.n_triangles) == ("flat", 36, 12)
    forced = Scene().add_mesh(pv.Sphere(), normals="compute")
    assert forced.normals == "computed"


def _cone_side_deviation(feature_angle):
    """Angle (deg) of rasterized normals from the true cone side normal, lowest 15 %."""
    height, radius, centre = 1.5, 0.7, np.array([0.0, 0.75, 0.0])
    scene = Scene()
    cone = pv.Cone(center=centre, direction=(0, 1, 0), height=height, radius=radius, resolution=48)
    scene.add_mesh(cone, feature_angle=feature_angle)
    gb = rasterize(scene, Camera((0, 1.2, 5), (0, 0.6, 0), view_angle=30, resolution=(200, 200)))
    fg = gb.foreground
    p, n = gb.position[fg].astype(np.float64), gb.normal[fg].astype(np.float64)
    t = (p[:, 1] - (centre[1] - height / 2)) / height
    r = p[:, [0, 2]] / np.linalg.norm(p[:, [0, 2]], axis=1, keepdims=True)
    alpha = np.arctan(radius / height)
    true = np.c_[r[:, 0] * np.cos(alpha), np.full(len(r), np.sin(alpha)), r[:, 1] * np.cos(alpha)]
    side = (t > 0.002) & (t < 0.15)
    assert side.sum() > 1000
    return _angle_deg(n[side], true[side])


def test_sharp_rim_keeps_the_cone_side_normals_true():
    # Averaged across the rim, the side normals tilt towards the base (dark streaks).
    assert _cone_side_deviation(None).max() > 45
    # Split at 30 degrees: only the apex's averaged normal, interpolated down, remains.
    assert _cone_side_deviation(30.0).max() < 10


def test_feature_angle_per_mesh_on_a_cube_without_normals():
    src = pv.Cube()
    bare = pv.PolyData(np.asarray(src.points), src.faces)  # 8 shared corners, no normals
    camera = Camera((3, 2.5, 4), (0, 0, 0), resolution=(96, 72))
    for angle, sharp in ((30.0, True), (None, False), (120.0, False)):
        scene = Scene()
        scene.add_mesh(bare, feature_angle=angle)
        n = rasterize(scene, camera).normal
        n = n[~np.isnan(n[..., 0])]
        unit = n / np.linalg.norm(n, axis=1, keepdims=True)
        assert (np.abs(unit).max(axis=1).min() > 1 - 1e-6) == sharp, angle


def test_split_meshes_rasterize_the_same_with_both_methods():
    scene = Scene()
    scene.add_mesh(pv.Cone(resolution=32), material=1)
    scene.add_mesh(pv.Cube(center=(1.2, 0, 0)).clean(), material=3, normals="compute")
    camera = Camera((0.5, 1.5, 4), (0.5, 0, 0), resolution=(80, 60))
    a, b = rasterize(scene, camera), rasterize(scene, camera, method="value_pass")
    np.testing.assert_array_equal(a.material_id, b.material_id)
    assert set(np.unique(a.material_id)) == {-1, 1, 3}
    fg = a.foreground
    np.testing.assert_allclose(a.position[fg], b.position[fg], atol=1e-6)
    np.testing.assert_allclose(a.normal[fg], b.normal[fg], atol=1e-6)
    # Split vertices keep their positions: every pixel lies on the merged mesh.
    _, closest = scene.merged().find_closest_cell(
        a.position[fg].astype(np.float64), return_closest_point=True
    )
    assert np.linalg.norm(closest - a.position[fg], axis=1).max() < 1e-5


def test_transform_moves_points_and_normals():
    src = pv.Sphere(radius=1.0, theta_resolution=16, phi_resolution=12)
    points = np.asarray(src.points)
    radial = points / np.linalg.norm(points, axis=1, keepdims=True)
    mesh = pv.PolyData.from_regular_faces(points, src.regular_faces)
    mesh.point_data["Normals"] = radial
    axes = np.array([2.0, 0.5, 1.0])
    rot = rotation_about_axis((1, 2, 3), 40)
    m = compose(translate=(1, -2, 3), rotation=rot, scale=axes)
    scene = Scene()
    scene.add_mesh(mesh, transform=m)
    merged = scene.merged()
    want = points @ (rot @ np.diag(axes)).T + [1, -2, 3]
    np.testing.assert_allclose(merged.points, want, rtol=0, atol=1e-12)
    # An ellipsoid's normal is the gradient of sum((x_local / axes)^2): inverse transpose.
    local = (want - [1, -2, 3]) @ rot
    grad = (local / axes**2) @ rot.T
    assert _angle_deg(np.asarray(merged.point_data["ml_normal"], np.float64), grad).max() < 1e-4


@pytest.mark.parametrize("smooth", [True, False])
def test_reflections_keep_computed_and_flat_normals_outward(smooth):
    cube = pv.PolyData(np.asarray(pv.Cube().points), pv.Cube().faces)
    scene = Scene()
    m = compose(translate=(0.5, 0, 0), scale=(-1.0, 2.0, 1.0))
    info = scene.add_mesh(cube, smooth=smooth, transform=m)
    assert info.normals == ("computed" if smooth else "flat")
    merged = scene.merged()
    out = np.asarray(merged.points) - [0.5, 0, 0]
    assert ((np.asarray(merged.point_data["ml_normal"]) * out).sum(1) > 0).all()


@pytest.mark.parametrize(
    ("kwargs", "err", "match"),
    [
        ({"feature_angle": -1}, ValueError, r"feature_angle must be in \[0, 180\] degrees"),
        ({"feature_angle": 181}, ValueError, r"feature_angle must be in \[0, 180\]"),
        ({"feature_angle": "30"}, TypeError, "feature_angle must be a number of degrees or None"),
        ({"feature_angle": True}, TypeError, "feature_angle must be a number"),
        ({"normals": "smooth"}, ValueError, r"normals must be one of \('auto', 'given'"),
        ({"normals": "given"}, ValueError, 'normals="given" but mesh PolyData has no point'),
        ({"smooth": False, "normals": "compute"}, ValueError, "smooth=False always uses facet"),
        ({"smooth": "no"}, TypeError, "smooth must be a bool, got str"),
        ({"transform": np.eye(3)}, ValueError, r"transform must have shape \(4, 4\)"),
        ({"transform": np.diag([1, 1, 0, 1])}, ValueError, "transform's 3x3 part is singular"),
        ({"transform": np.r_[np.eye(4)[:3], [[0, 0, 1, 1]]]}, ValueError, "must be affine"),
        ({"transform": np.full((4, 4), np.nan)}, ValueError, "transform contains NaN"),
    ],
)
def test_add_mesh_refuses_bad_options(kwargs, err, match):
    with pytest.raises(err, match=match):
        Scene().add_mesh(pv.Cone(resolution=8), **kwargs)


def test_non_finite_given_normals_are_refused_not_recomputed():
    sphere = pv.Sphere(theta_resolution=8, phi_resolution=8)
    sphere.point_data["Normals"][[3, 5]] = np.nan
    with pytest.raises(ValueError, match=r"point_data\['Normals'\] has NaN or Inf at 2 points"):
        Scene().add_mesh(sphere)
    assert Scene().add_mesh(sphere, normals="compute").normals == "computed"


def test_rotation_helpers():
    for r in (rotation_xyz((10, -70, 200)), rotation_about_axis((1e-200, 3e-200, 0), 33)):
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert np.isclose(np.linalg.det(r), 1.0)
    cycle = rotation_about_axis((1, 1, 1), 120)  # x -> y -> z -> x
    np.testing.assert_allclose(cycle @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(
        rotation_xyz((30, 40, 50)),
        rotation_about_axis((0, 0, 1), 50)
        @ rotation_about_axis((0, 1, 0), 40)
        @ rotation_about_axis((1, 0, 0), 30),
    )
    with pytest.raises(ValueError, match="rotation axis must be non-zero"):
        rotation_about_axis((0, 0, 0), 10)
    with pytest.raises(ValueError, match="angle must be finite"):
        rotation_about_axis((0, 0, 1), float("inf"))
    with pytest.raises(ValueError, match="scale must be non-zero"):
        compose(scale=(1, 0, 1))
    with pytest.raises(TypeError, match="scale must be a real number"):
        compose(scale=True)


def test_docstring_examples():
    import manylights.camera
    import manylights.scene

    for module in (transforms, manylights.scene, manylights.camera):
        result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
        assert result.attempted > 0 and result.failed == 0, module.__name__
