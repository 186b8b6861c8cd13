"""ml.Scene.from_plotter: checked against the plotter's own state and VTK's own render."""

from __future__ import annotations

import doctest
import os

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

import numpy as np
import pytest
import pyvista as pv

import manylights as ml
from manylights import plotter as plotter_mod
from manylights.scene import Scene


def _plotter(lighting: str = "none", size=(160, 120)) -> pv.Plotter:
    pl = pv.Plotter(off_screen=True, window_size=size, lighting=lighting)
    pl.disable_anti_aliasing()
    pl.ren_win.SetMultiSamples(0)
    pl.renderer.SetTwoSidedLighting(False)  # manylights shades back faces as they are
    return pl


def _populate(pl: pv.Plotter, with_lights: bool = True) -> dict:
    actors = {
        "sphere": pl.add_mesh(
            pv.Sphere(radius=0.8, theta_resolution=48, phi_resolution=48),
            color=(0.8, 0.3, 0.2),
            ambient=0.1,
            diffuse=0.8,
            specular=0.4,
            specular_power=30,
            smooth_shading=True,
        ),
        "box": pl.add_mesh(pv.Cube(), color=(0.2, 0.6, 0.9), ambient=0.05, diffuse=0.7),
        "unlit": pl.add_mesh(
            pv.Cone(center=(-1.6, 0, 0), resolution=24),
            color="gold",
            lighting=False,
            ambient=0.2,
            diffuse=0.5,
        ),
    }
    box = actors["box"]
    box.position, box.orientation, box.scale = (1.6, 0.2, -0.5), (10, 30, 5), (0.8, 1.2, 0.6)
    box.user_matrix = np.array(
        [[1, 0, 0, 0.1], [0, 1, 0, -0.2], [0, 0, 1, 0.3], [0, 0, 0, 1.0]]
    ) @ np.diag([1.0, 0.9, 1.1, 1.0])
    if with_lights:
        pl.add_light(pv.Light(position=(2, 3, 4), color=(1.0, 0.9, 0.8), intensity=0.8))
        pl.add_light(
            pv.Light(
                position=(-2, 1, 2),
                positional=True,
                cone_angle=120,
                attenuation_values=(0, 0, 1),
                intensity=3.0,
                color=(0.6, 0.7, 1.0),
            )
        )
        pl.add_light(pv.Light(light_type="headlight", intensity=0.3))
    pl.set_background((0.1, 0.1, 0.15))
    pl.camera_position = [(1, 1.5, 6), (0.3, 0, 0), (0, 1, 0)]
    return actors


def _interior(mask: np.ndarray) -> np.ndarray:
    """Pixels whose 3 × 3 neighbourhood is all in ``mask``."""
    p = np.pad(mask, 1)
    h, w = mask.shape
    return np.all([p[i : i + h, j : j + w] for i in range(3) for j in range(3)], axis=0)


@pytest.mark.parametrize("lighting", ["none", "light kit"])
def test_shading_the_plotter_reproduces_vtks_own_render(lighting):
    pl = _plotter(lighting)
    _populate(pl, with_lights=lighting == "none")
    ps = Scene.from_plotter(pl)
    gb = ml.rasterize(ps.scene, ps.camera)
    ours = ml.shade(gb, ps.lights, ps.materials, **ps.shade_kwargs)
    shot = pl.screenshot(return_img=True)[..., :3].astype(np.float64)
    pl.close()
    levels = np.abs(shot - np.round(np.clip(ours, 0, 1) * 255))
    inside = _interior(gb.foreground) & (ours.max(axis=2) < 1)  # VTK clamps, so compare below 1
    assert inside.sum() > 2000
    assert np.median(levels[inside]) <= 0.5
    assert np.mean(levels[inside] <= 2) > 0.999
    assert set(np.unique(gb.material_id)) == {-1, 0, 1, 2}
    assert len(ps.lights) == (3 if lighting == "none" else 5)


def test_meshes_land_where_the_actors_put_them():
    pl = _plotter()
    actor = pl.add_mesh(pv.Cube(), color="white")
    actor.scale = (2.0, 2.0, 2.0)
    actor.position = (0.0, 1.0, 0.0)
    actor.user_matrix = np.array([[1, 0, 0, 5.0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    actor.prop.interpolation = "gouraud"  # smooth: the points stay in their order
    points = np.asarray(actor.mapper.dataset.points, np.float64)
    ps = Scene.from_plotter(pl)
    # VTK applies scale, orientation, position, then the user matrix.
    np.testing.assert_allclose(ps.scene.merged().points, 2 * points + [5.0, 1.0, 0.0])
    actor2 = _populate(pl)["box"]
    ps = Scene.from_plotter(pl)
    box = np.asarray(actor2.mapper.dataset.points, np.float64)
    m = np.array([[actor2.GetMatrix().GetElement(i, j) for j in range(4)] for i in range(4)])
    merged = ps.scene.merged()
    flat = merged.points[merged.point_data["ml_id"] == 3]  # the box is material 2 (id + 1)
    np.testing.assert_allclose(
        np.unique(np.round(flat, 9), axis=0),
        np.unique(np.round(box @ m[:3, :3].T + m[:3, 3], 9), axis=0),
    )
    pl.close()


def test_materials_camera_and_lights_equal_the_plotters_state():
    pl = _plotter()
    actors = _populate(pl)
    ps = Scene.from_plotter(pl)
    for i, name in enumerate(("sphere", "box")):
        p = actors[name].prop
        np.testing.assert_allclose(
            ps.materials.ambient[i], p.ambient * np.array(p.ambient_color.float_rgb)
        )
        np.testing.assert_allclose(
            ps.materials.diffuse[i], p.diffuse * np.array(p.diffuse_color.float_rgb)
        )
        np.testing.assert_allclose(
            ps.materials.specular[i], p.specular * np.array(p.specular_color.float_rgb)
        )
        assert ps.materials.shininess[i] == p.specular_power
    unlit = actors["unlit"].prop
    np.testing.assert_allclose(
        ps.materials.ambient[2],
        unlit.ambient * np.array(unlit.ambient_color.float_rgb)
        + unlit.diffuse * np.array(unlit.diffuse_color.float_rgb),
    )
    assert ps.materials.diffuse[2].tolist() == [0, 0, 0]
    assert [m.normals for m in ps.scene.mesh_info] == ["given", "flat", "flat"]
    cam = pl.camera
    np.testing.assert_array_equal(ps.camera.position, cam.position)
    np.testing.assert_array_equal(ps.camera.focal_point, cam.focal_point)
    np.testing.assert_allclose(ps.camera.view_up, cam.up)
    assert ps.camera.view_angle == cam.view_angle and ps.camera.resolution == (160, 120)
    pl.ren_win.Render()  # VTK moves the headlight to the camera here
    head = pl.renderer.lights[2]
    np.testing.assert_allclose(
        ps.lights.position[2, :3], np.subtract(head.position, head.focal_point)
    )
    np.testing.assert_allclose(ps.lights.position[1], [-2, 1, 2, 1])
    assert ps.lights.attenuation == "inverse_square" and ps.lights.intensity[1] == 3.0
    np.testing.assert_allclose(ps.lights.color[0], pl.renderer.lights[0].diffuse_color.float_rgb)
    np.testing.assert_allclose(ps.lights.color[0], (1, 0.9, 0.8), atol=1 / 255)
    scene, camera, materials, lights = ps
    assert (scene, camera, materials, lights) == (ps.scene, ps.camera, ps.materials, ps.lights)
    pl.close()


def test_camera_lights_follow_the_camera_like_vtk():
    pl = _plotter("light kit")
    pl.add_mesh(pv.Sphere())
    pl.camera_position = [(3, -2, 5), (0, 0.5, 0), (0, 0, 1)]
    ps = Scene.from_plotter(pl)
    pl.ren_win.Render()  # VTK sets each camera light's transform from the camera here
    for i, light in enumerate(pl.renderer.lights):
        direction = np.subtract(light.world_position, light.world_focal_point)
        np.testing.assert_allclose(ps.lights.position[i, :3], direction, atol=1e-9)
    pl.close()


def test_unshown_plotter_gets_pyvistas_default_camera():
    shown, fresh = _plotter(), _plotter()
    for pl in (shown, fresh):
        pl.add_mesh(pv.Cone(center=(2, 1, 0)))
    shown.screenshot(return_img=True)  # pyvista places the camera on the first render
    camera = Scene.from_plotter(fresh).camera
    np.testing.assert_allclose(camera.position, shown.camera.position)
    np.testing.assert_allclose(camera.focal_point, shown.camera.focal_point)
    shown.close()
    fresh.close()


def test_horizontal_view_angle_is_converted():
    pl = _plotter(size=(200, 100))
    pl.add_mesh(pv.Sphere())
    pl.camera_position = [(0, 0, 5), (0, 0, 0), (0, 1, 0)]
    pl.camera.SetUseHorizontalViewAngle(True)
    pl.camera.view_angle = 60.0
    cam = Scene.from_plotter(pl).camera
    assert np.isclose(np.tan(np.radians(cam.view_angle) / 2) * 2, np.tan(np.radians(30)))
    pl.close()


def _refusal(edit) -> pv.Plotter:
    pl = _plotter()
    actor = pl.add_mesh(pv.Sphere(), color="white")
    edit(pl, actor)
    return pl


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda pl, a: setattr(a.prop, "opacity", 0.5), "has opacity 0.5"),
        (lambda pl, a: setattr(a.prop, "style", "wireframe"), "is drawn as wireframe"),
        (lambda pl, a: setattr(a.prop, "interpolation", "pbr"), "uses PBR"),
        (
            lambda pl, a: a.prop.SetDiffuseColor(1, 1, 1) or pl.add_mesh(_elevation()),
            r"coloured by scalars 'height'",
        ),
        (lambda pl, a: pl.add_light(pv.Light(positional=True, cone_angle=30)), "is a spotlight"),
        (
            lambda pl, a: pl.add_light(
                pv.Light(positional=True, cone_angle=90, attenuation_values=(1, 1, 0))
            ),
            r"attenuation_values \(1\.0, 1\.0, 0\.0\); only \(a, 0, 0\)",
        ),
        (
            lambda pl, a: [
                pl.add_light(pv.Light(positional=True, cone_angle=90, attenuation_values=v))
                for v in ((1, 0, 0), (0, 0, 1))
            ],
            r"attenuations \['inverse_square', 'none'\]",
        ),
        (lambda pl, a: pl.add_light(_two_colour_light()), "diffuse colour .* specular colour"),
        (lambda pl, a: pl.enable_parallel_projection(), "parallel projection"),
        (lambda pl, a: a.SetVisibility(False), "no visible meshes"),
    ],
)
def test_what_has_no_equivalent_is_refused(edit, match):
    pl = _refusal(edit)
    with pytest.raises(ValueError, match=match):
        Scene.from_plotter(pl)
    pl.close()


def _elevation() -> pv.PolyData:
    mesh = pv.Sphere(center=(2, 0, 0))
    mesh["height"] = mesh.points[:, 2]
    return mesh


def _two_colour_light() -> pv.Light:
    light = pv.Light(position=(1, 1, 1))
    light.diffuse_color, light.specular_color = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)
    return light


def test_not_a_plotter_and_skipped_actors():
    with pytest.raises(TypeError, match="plotter must be a pyvista.Plotter, got Scene"):
        Scene.from_plotter(Scene())
    pl = _plotter()
    pl.add_mesh(pv.Sphere())
    pl.add_text("hello")
    ps = Scene.from_plotter(pl)
    assert len(ps.scene) == 1 and len(ps.skipped) == 1 and len(ps.lights) == 0
    pl.close()


def test_docstring_examples():
    result = doctest.testmod(plotter_mod, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
