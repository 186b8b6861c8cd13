"""``manylights info`` and ``render`` end to end (issue 15): every option reaches the image.

A scene file (a plane facing the camera, dim inverse-square lights from an ``.npy`` file,
a ``[render]`` table) is rendered through the command line with ``--method``,
``--option``, ``--resolution``, ``--precision`` and ``--exposure``; the EXR it writes must
equal what the same settings give through the API (rasterize + shade), and differ from
what they give without each option, so an option that is dropped fails. JSON and TOML,
``.npy`` and inline lights give the same image. The PNG is the EXR's sRGB encoding.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import manylights as ml
from manylights import cli
from manylights.io.image import read_image, resolve

pv = pytest.importorskip("pyvista")

RENDER = {
    "ambient_light": [0.2, 0.1, 0.05],
    "background": [0.25, 0.5, 0.75],
    "specular": "phong",
    "precision": "float32",
    "output": "out/plane.png",
}
MATERIAL = {"ambient": [0.2, 0.2, 0.2], "diffuse": [0.7, 0.5, 0.3], "specular": [0.4] * 3}


def lights_table(seed=3, n=60):
    """(n, 8) x y z w r g b intensity: dim lights 0.3-2 above the plane, a few far out."""
    rng = np.random.default_rng(seed)
    xyz = np.c_[rng.uniform(-3, 3, (n, 2)), rng.uniform(0.3, 2.0, n)]
    return np.c_[xyz, np.ones(n), rng.uniform(0.2, 1, (n, 3)), rng.uniform(2e-3, 2e-2, n)]


def scene_dict(lights: dict) -> dict:
    return {
        "camera": {"position": [0, 0, 3], "focal_point": [0, 0, 0], "resolution": [16, 12]},
        "materials": [{**MATERIAL, "shininess": 24}],
        "meshes": [{"path": "plane.ply", "material": 0}],
        "lights": {"attenuation": "inverse_square", **lights},
        "render": RENDER,
    }


def write_toml(path, data):
    def value(v):
        return json.dumps(v)

    lines = []
    for key in ("camera", "lights", "render"):
        lines.append(f"[{key}]")
        lines += [f"{k} = {value(v)}" for k, v in data[key].items()]
    for key in ("materials", "meshes"):
        for table in data[key]:
            lines.append(f"[[{key}]]")
            lines += [f"{k} = {value(v)}" for k, v in table.items()]
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("scene")
    pv.Plane(i_size=1.2, j_size=1.2, i_resolution=1, j_resolution=1).triangulate().save(
        d / "plane.ply"
    )
    table = lights_table()
    np.save(d / "lights.npy", table)
    write_toml(d / "scene.toml", scene_dict({"file": "lights.npy"}))
    (d / "scene.json").write_text(json.dumps(scene_dict({"file": "lights.npy"})))
    inline = {"position": table[:, :4].tolist(), "color": table[:, 4:7].tolist()}
    write_toml(d / "inline.toml", scene_dict({**inline, "intensity": table[:, 7].tolist()}))
    return d


ARGS = ["--method", "tiled", "--option", "epsilon=0.004", "--resolution", "40x30"]
ARGS += ["--precision", "float64", "--exposure", "-1", "--supersample", "1"]


def render(scene_dir, name, args, capsys):
    for f in ("plane.png", "plane.exr"):
        (scene_dir / "out" / f).unlink(missing_ok=True)
    assert cli.main(["render", str(scene_dir / name), *args]) == 0
    out = capsys.readouterr().out
    assert "wrote" in out and "plane.png" in out
    return read_image(scene_dir / "out" / "plane.exr"), read_image(
        scene_dir / "out" / "plane.png", raw=True
    )


def api_image(scene_dir, **overrides):
    """The same scene through the API: the file's records, rasterized at 40x30."""
    from manylights.io.scenefile import load_scene_file

    sf = load_scene_file(scene_dir / "scene.toml")
    c = sf.camera
    cam = ml.Camera(c.position, c.focal_point, c.view_up, c.view_angle, resolution=(40, 30))
    gb = ml.rasterize(sf.scene, cam)
    opts = {k: RENDER[k] for k in ("ambient_light", "background", "specular")}
    opts.update(method="tiled", epsilon=0.004, precision="float64")
    opts.update(overrides)
    return gb, ml.shade(gb, sf.lights, sf.materials, **opts)


def srgb8(linear):
    x = np.clip(linear, 0, 1)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
    return np.round(255 * s)


def test_render_scene_file_applies_every_option(scene_dir, capsys):
    exr, png = render(scene_dir, "scene.toml", ARGS, capsys)
    gb, expected = api_image(scene_dir)
    assert exr.shape == (30, 40, 3)  # --resolution
    np.testing.assert_allclose(exr, expected.astype(np.float32), rtol=1e-6, atol=1e-9)
    bg = ~gb.foreground
    assert bg.any() and gb.foreground.any()
    np.testing.assert_array_equal(
        exr[bg], np.broadcast_to(np.float32(RENDER["background"]), (bg.sum(), 3))
    )
    # each option changes the image, so one dropped on the way would fail above
    from manylights.io.scenefile import load_scene_file

    sf = load_scene_file(scene_dir / "scene.toml")
    opts = {k: RENDER[k] for k in ("ambient_light", "background", "specular")}
    without = {
        "--method/--option": ml.shade(gb, sf.lights, sf.materials, precision="float64", **opts),
        "[render] specular": api_image(scene_dir, specular="blinn-phong")[1],
        "[render] ambient_light": api_image(scene_dir, ambient_light=(0, 0, 0))[1],
    }
    for name, other in without.items():
        assert np.abs(other - expected).max() > 1e-4, name
    # --exposure -1: the PNG is sRGB(EXR / 2), 8 bits
    assert png.dtype == np.uint8 and png.shape == (30, 40, 3)
    assert np.abs(png.astype(float) - srgb8(exr.astype(np.float64) * 0.5)).max() <= 1


def test_float64_option_is_float64_arithmetic(scene_dir, capsys):
    """--precision float64 reaches the kernel: the EXR is the float64 image rounded, not
    the float32 one (they differ by float32 rounding, ~1e-7, far above float64's)."""
    exr, _ = render(scene_dir, "scene.toml", ARGS, capsys)
    _, f32 = api_image(scene_dir, precision="float32")
    _, f64 = api_image(scene_dir)
    assert np.array_equal(exr, f64.astype(np.float32))
    assert not np.array_equal(exr, f32)


def test_json_and_inline_lights_give_the_same_image(scene_dir, capsys):
    toml, _ = render(scene_dir, "scene.toml", ARGS, capsys)
    js, _ = render(scene_dir, "scene.json", ARGS, capsys)
    inline, _ = render(scene_dir, "inline.toml", ARGS, capsys)
    np.testing.assert_array_equal(js, toml)
    np.testing.assert_array_equal(inline, toml)


def test_render_table_precision_and_defaults(scene_dir, capsys):
    """Without command-line options the [render] table rules: brute force, float32, at
    the file's resolution, anti-aliased by the default 2x2 box supersampling (issue 11)."""
    exr, _ = render(scene_dir, "scene.toml", [], capsys)
    from manylights.io.scenefile import load_scene_file

    sf = load_scene_file(scene_dir / "scene.toml")
    gb = ml.rasterize(sf.scene, sf.camera, supersample=2)
    opts = {k: RENDER[k] for k in ("ambient_light", "background", "specular")}
    expected = resolve(ml.shade(gb, sf.lights, sf.materials, **opts), 2, filter="box")
    assert exr.shape == (12, 16, 3)
    np.testing.assert_array_equal(exr, expected)


def test_render_demo_with_progress_bar(tmp_path, capsys):
    rc = cli.main(
        ["render", "--demo", "--lights", "64", "--resolution", "48x27", "--progress"]
        + ["--out", str(tmp_path), "--exposure", "1"]
    )
    assert rc == 0
    captured = capsys.readouterr()
    assert "shade" in captured.err and "100%" in captured.err  # the bar ran to the end
    exr = read_image(tmp_path / "demo.exr")
    png = read_image(tmp_path / "demo.png", raw=True)
    assert exr.shape == (27, 48, 3) and np.all(np.isfinite(exr)) and exr.min() >= 0
    assert np.abs(png.astype(float) - srgb8(exr.astype(np.float64) * 2.0)).max() <= 1
    assert "effective rate" in captured.out


def test_info_lists_the_device_shade_uses(capsys):
    assert cli.main(["info"]) == 0
    out = capsys.readouterr().out
    used = [line for line in out.splitlines() if line.endswith("<- used")]
    assert len(used) == 1
    stats: dict = {}
    gb = ml.GBuffer(np.zeros((1, 1, 3)), np.float64([[[0, 0, 1]]]), [[0]], eye=(0, 0, 1))
    ml.shade(
        gb,
        ml.Lights([[0, 0, 2, 1]], [[1, 1, 1]]),
        ml.Materials(*[[[0.5] * 3]] * 3, [1]),
        stats=stats,
    )
    from manylights.device.runtime import get_context

    assert get_context().device.name in used[0] and stats["device"] == get_context().describe()
