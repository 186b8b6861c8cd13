"""Anti-aliasing: rasterize(supersample=k) then ml.resolve(image, k) in linear light."""

from __future__ import annotations

import os

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

import numpy as np
import pytest
import pyvista as pv

import manylights as ml
from manylights.io.image import resolve, tent_taps
from manylights.raster import rasterize
from manylights.scene import Camera, Scene

UNLIT = ml.Materials([[1.0, 1.0, 1.0]], [[0, 0, 0]], [[0, 0, 0]], [1])


def _tilted_square(angle_deg: float) -> Scene:
    """A large square at z = 0 rotated in its plane: its edges cross the pixel grid."""
    plane = pv.Plane(i_size=1.2, j_size=1.2).rotate_z(angle_deg, inplace=False)
    scene = Scene()
    scene.add_mesh(plane)
    return scene


def _coverage(camera: Camera, angle_deg: float, n: int = 16) -> np.ndarray:
    """Fraction of each pixel covered by the rotated square, from n × n point samples."""
    w, h = camera.resolution
    t = np.tan(np.radians(camera.view_angle) / 2)
    d = camera.position[2]
    sub = (np.arange(n) + 0.5) / n
    xs = ((np.arange(w)[:, None] + sub).ravel() / w * 2 - 1) * t * camera.aspect * d
    ys = (1 - (np.arange(h)[:, None] + sub).ravel() / h * 2) * t * d
    c, s = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
    x, y = np.meshgrid(xs, ys)
    u, v = c * x + s * y, -s * x + c * y  # into the square's own axes
    inside = (np.abs(u) <= 0.6) & (np.abs(v) <= 0.6)
    return inside.reshape(h, n, w, n).mean(axis=(1, 3))


def _white_on_black(gb: ml.GBuffer) -> np.ndarray:
    """Ambient-only shading without lights: each sample is 1 on the square, 0 off it."""
    no_lights = ml.Lights(np.zeros((0, 4)), np.zeros((0, 3)))
    return ml.shade(gb, no_lights, UNLIT, ambient_light=(1, 1, 1))


@pytest.mark.parametrize(("angle", "k"), [(17.0, 2), (33.0, 3), (61.0, 4)])
def test_resolved_edges_follow_the_area_coverage(angle, k):
    camera = Camera((0, 0, 3), (0, 0, 0), view_angle=30, resolution=(48, 40))
    gb = rasterize(_tilted_square(angle), camera, supersample=k)
    assert gb.shape == (40 * k, 48 * k)
    image = resolve(_white_on_black(gb), k)
    cover = _coverage(camera, angle)
    edge = (cover > 0) & (cover < 1)
    assert edge.sum() > 40
    # Box-filtered k x k samples estimate the covered area to within ~1/k at a straight edge.
    err = np.abs(image[..., 0] - cover)
    assert err[edge].max() <= 1.0 / k + 0.05
    assert err[edge].mean() < 0.5 / k
    # One sample per pixel only ever gives 0 or 1 there.
    single = _white_on_black(rasterize(_tilted_square(angle), camera))
    assert set(np.unique(single[..., 0][edge])) <= {0.0, 1.0}


def test_box_resolve_is_the_mean_of_each_pixels_samples_at_silhouettes():
    scene = Scene()
    scene.add_mesh(pv.Sphere(radius=0.8), material=0)
    camera = Camera((0, 0, 3), (0, 0, 0), resolution=(40, 30))
    k = 3
    gb = rasterize(scene, camera, supersample=k)
    mats = ml.Materials([[0.1, 0.1, 0.1]], [[0.8, 0.3, 0.2]], [[0.5] * 3], [20])
    radiance = ml.shade(gb, ml.Lights([[1, 2, 3, 0]], [[1, 1, 1]]), mats, background=(0, 0, 0.5))
    out = resolve(radiance, k)
    blocks = radiance.reshape(30, k, 40, k, 3)
    ids = gb.material_id.reshape(30, k, 40, k)
    silhouette = (ids < 0).any(axis=(1, 3)) & (ids >= 0).any(axis=(1, 3))
    assert silhouette.sum() > 30
    np.testing.assert_allclose(
        out[silhouette], blocks.astype(np.float64).mean(axis=(1, 3))[silhouette], rtol=1e-6
    )
    assert out.dtype == radiance.dtype and out.shape == (30, 40, 3)


def test_supersampled_gbuffer_is_the_finer_raster():
    scene = Scene()
    scene.add_mesh(pv.Cone(resolution=12), material=4)
    camera = Camera((1, 1, 3), (0, 0, 0), resolution=(20, 16))
    fine = Camera((1, 1, 3), (0, 0, 0), resolution=(60, 48))
    a, b = rasterize(scene, camera, supersample=3), rasterize(scene, fine)
    np.testing.assert_array_equal(a.material_id, b.material_id)
    np.testing.assert_array_equal(a.position[a.foreground], b.position[b.foreground])


@pytest.mark.parametrize("k", range(1, 9))
def test_tent_weights(k):
    offsets, weights = tent_taps(k)
    assert np.isclose(weights.sum(), 1.0) and (weights > 0).all()
    np.testing.assert_allclose(weights, weights[::-1])  # symmetric about the pixel centre
    assert offsets.min() >= -k and offsets.max() <= 2 * k - 1
    centre = (offsets + 0.5 - k / 2) / k  # tap distance from the pixel centre, in pixels
    assert np.all(np.abs(centre) < 1)
    # Constant images stay constant, borders included (weights renormalized there).
    flat = np.full((4 * k, 5 * k, 3), 0.7, np.float32)
    np.testing.assert_allclose(resolve(flat, k, filter="tent"), 0.7, rtol=1e-6)


def test_tent_spreads_into_neighbours_and_box_does_not():
    k = 2
    img = np.zeros((6 * k, 6 * k))
    img[2 * k : 3 * k, 2 * k : 3 * k] = 1.0  # one lit output pixel
    box, tent = resolve(img, k), resolve(img, k, filter="tent")
    assert box[2, 2] == 1 and box.sum() == 1
    assert np.isclose(tent.sum(), 1.0) and tent[2, 2] < 1 and tent[1, 2] > 0 and tent[2, 3] > 0
    assert tent[0, 0] == 0  # one pixel reach only


@pytest.mark.parametrize(
    ("image", "k", "kwargs", "err", "match"),
    [
        (np.zeros((4, 4, 3)), 0, {}, ValueError, "k must be >= 1, got 0"),
        (np.zeros((4, 4, 3)), -2, {}, ValueError, "k must be >= 1"),
        (np.zeros((4, 4, 3)), 1.5, {}, TypeError, "k must be an int >= 1, got float"),
        (np.zeros((4, 4, 3)), True, {}, TypeError, "k must be an int >= 1, got bool"),
        (np.zeros((6, 4, 3)), 4, {}, ValueError, r"image sides \(6, 4\) must be multiples of k=4"),
        (np.zeros((4, 4, 3), np.uint8), 2, {}, TypeError, "float array of linear radiance"),
        (np.zeros((4, 4, 3)), 2, {"filter": "gauss"}, ValueError, "filter must be one of"),
        (np.zeros(4), 2, {}, ValueError, r"shape \(k\*H, k\*W\[, C\]\)"),
        (np.full((2, 2, 3), np.nan), 2, {}, ValueError, "NaN or Inf"),
    ],
)
def test_resolve_refuses_bad_input(image, k, kwargs, err, match):
    with pytest.raises(err, match=match):
        resolve(image, k, **kwargs)


def test_rasterize_refuses_bad_supersample():
    scene = Scene()
    scene.add_mesh(pv.Sphere(theta_resolution=6, phi_resolution=6))
    camera = Camera((0, 0, 3), (0, 0, 0), resolution=(4000, 3000))
    for bad, err, match in (
        (0, ValueError, r"supersample must be in \[1, 8\], got 0"),
        (9, ValueError, r"supersample must be in \[1, 8\]"),
        (2.0, TypeError, "supersample must be an int"),
        (True, TypeError, "supersample must be an int"),
        (5, ValueError, r"needs a 20000x15000 G-buffer; sides are limited to 16384"),
    ):
        with pytest.raises(err, match=match):
            rasterize(scene, camera, supersample=bad)


def test_resolve_is_public():
    assert ml.resolve is resolve
    assert ml.resolve(np.ones((2, 2, 3)), 2).tolist() == [[[1.0, 1.0, 1.0]]]
