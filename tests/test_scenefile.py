"""Scene files: strict keys everywhere, placement of meshes, formats, [render] settings,
and the render command (flags override the file; AA by default; damaged meshes refused)."""

from __future__ import annotations

import json
import os

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

import numpy as np
import pytest
import pyvista as pv

import manylights as ml
from manylights import cli
from manylights.io.scenefile import SceneFileError, load_scene_file
from manylights.transforms import compose, rotation_about_axis, rotation_xyz

BASE = """
[camera]
position = [0, 0, 5]
focal_point = [0, 0, 0]
resolution = [16, 12]

[[materials]]
ambient = [0.1, 0.1, 0.1]
diffuse = [0.8, 0.2, 0.2]
specular = [0.5, 0.5, 0.5]
shininess = 32

[[meshes]]
path = "ball.ply"
material = 0

[lights]
position = [[0, 3, 0, 1]]
color = [[1, 1, 1]]
"""


@pytest.fixture
def folder(tmp_path):
    pv.Sphere(theta_resolution=10, phi_resolution=8).save(tmp_path / "ball.ply")
    return tmp_path


def _write(folder, text: str, name: str = "scene.toml"):
    path = folder / name
    path.write_text(text)
    return path


def _edited(edits: dict) -> str:
    text = BASE
    for old, new in edits.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


STRICT = [
    ("top level", {"[camera]": "colour = 1\n[camera]"},
     r"the top level has unknown keys \['colour'\]; valid keys: camera, materials"),
    ("camera", {"resolution = [16, 12]": "resolutoin = [16, 12]"},
     r"\[camera\] has unknown keys \['resolutoin'\] \(did you mean 'resolutoin' → 'resolution'"),
    ("material", {"shininess = 32": "shininess = 32\nglossy = 1"},
     r"materials\[0\] has unknown keys \['glossy'\]; valid keys: ambient, diffuse"),
    ("mesh", {"material = 0": "material = 0\nsmoth = false"},
     r"meshes\[0\] has unknown keys \['smoth'\] \(did you mean 'smoth' → 'smooth'\?\)"),
    ("lights", {"[lights]": '[lights]\nattenutaion = "inverse_square"'},
     r"\[lights\] has unknown keys \['attenutaion'\].*'attenuation'"),
    ("render", {"[lights]": "[render]\nsupersampel = 2\n[lights]"},
     r"\[render\] has unknown keys \['supersampel'\]"),
    ("rotate table", {"material = 0": "material = 0\nrotate = {axis = [0, 1, 0], degrees = 9}"},
     r"meshes\[0\]\.rotate has unknown keys \['degrees'\]; valid keys: axis, angle"),
    ("inline next to file", {"[lights]": '[lights]\nfile = "l.npy"'},
     r"\[lights\] has both file = \.\.\. and inline \['position', 'color'\]"),
    ("smooth string", {"material = 0": 'material = 0\nsmooth = "no"'},
     r"meshes\[0\]\.smooth must be true or false, got 'no'"),
    ("bool material", {"material = 0": "material = true"},
     r"meshes\[0\]\.material must be numbers or text, not true/false"),
    ("bool in a vector", {"position = [0, 0, 5]": "position = [0, true, 5]"},
     r"camera\.position must be numbers or text, not true/false"),
    ("bool intensity", {"color = [[1, 1, 1]]": "color = [[1, 1, 1]]\nintensity = [true]"},
     r"lights\.intensity must be numbers"),
    ("bad method", {"[lights]": '[render]\nmethod = "fast"\n[lights]'},
     r"\[render\] method = 'fast' is not one of brute, .*tiled"),
    ("options without method", {"[lights]": "[render]\noptions = {tile_size = 8}\n[lights]"},
     r"options = \.\.\. needs method = \.\.\."),
    ("unknown option", {"[lights]": '[render]\nmethod = "tiled"\noptions = {tile = 8}\n[lights]'},
     r"\[render\] options: method='tiled' takes no option 'tile'; its options are"),
    ("supersample bool", {"[lights]": "[render]\nsupersample = true\n[lights]"},
     r"\[render\]\.supersample must be numbers or text"),
    ("supersample range", {"[lights]": "[render]\nsupersample = 9\n[lights]"},
     r"supersample must be in \[1, 8\], got 9"),
    ("filter", {"[lights]": '[render]\nfilter = "gauss"\n[lights]'}, "is not box or tent"),
    ("output", {"[lights]": '[render]\noutput = "x.jpg"\n[lights]'}, "must end in .png or .exr"),
    ("singular transform", {"material = 0": "material = 0\nscale = [1, 0, 1]"},
     r"meshes\[0\]: scale must be non-zero"),
    ("projective", {"material = 0": "material = 0\ntransform = "
                    "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,1,1]]"}, r"transform must be affine"),
    ("rotate kind", {"material = 0": 'material = 0\nrotate = "x"'},
     r"rotate must be \[rx, ry, rz\] degrees or \{axis"),
    ("missing camera", {"[camera]": "[kamera]"},
     r"missing required key \[camera\] \(found unknown key \[kamera\]: a typo\?\)"),
]  # fmt: skip


@pytest.mark.parametrize(("name", "edit", "match"), STRICT, ids=[c[0] for c in STRICT])
def test_scene_files_are_strict(folder, name, edit, match):
    np.save(folder / "l.npy", np.ones((2, 7)))
    path = _write(folder, _edited(edit))
    with pytest.raises(SceneFileError, match=match) as info:
        load_scene_file(path)
    assert "scene.toml" in str(info.value)


def test_animation_is_kept_raw_for_the_batch_package(folder):
    text = BASE + '\n[animation]\nframes = 24\ncamera_orbit = {axis = "y", degrees = 360}\n'
    spec = load_scene_file(_write(folder, text))
    assert spec.animation == {"frames": 24, "camera_orbit": {"axis": "y", "degrees": 360}}
    assert load_scene_file(_write(folder, BASE)).animation is None


def test_mesh_placement_composes_scale_rotate_translate_then_transform(folder):
    ref = np.asarray(pv.read(folder / "ball.ply").points, np.float64)
    extra = [[1, 0, 0, 0.5], [0, 1, 0, 0], [0, 0, 1, -1], [0, 0, 0, 1]]
    placements = {
        'scale = 2.0\ntranslate = [1, 2, 3]': compose((1, 2, 3), None, 2.0),
        "scale = [1, 2, 3]\nrotate = [90, 0, 45]":
            compose(None, rotation_xyz((90, 0, 45)), (1, 2, 3)),
        "rotate = {axis = [1, 1, 0], angle = 30}\ntranslate = [0, 0, 1]":
            compose((0, 0, 1), rotation_about_axis((1, 1, 0), 30)),
        f"translate = [1, 0, 0]\ntransform = {extra}": np.array(extra) @ compose((1, 0, 0)),
    }  # fmt: skip
    for keys, matrix in placements.items():
        spec = load_scene_file(_write(folder, _edited({"material = 0": f"material = 0\n{keys}"})))
        got = spec.scene.merged().points
        np.testing.assert_allclose(got, ref @ matrix[:3, :3].T + matrix[:3, 3], atol=1e-12)


@pytest.mark.parametrize("ext", [".ply", ".obj", ".stl", ".vtk", ".vtp"])
def test_mesh_formats(folder, ext):
    pv.Cone(resolution=16).save(folder / f"cone{ext}")
    path = _write(folder, _edited({'"ball.ply"': f'"cone{ext}"'}))
    info = load_scene_file(path).scene.mesh_info[0]
    assert info.n_triangles >= 16 and info.source.endswith(f"cone{ext}")


def test_json_and_render_settings(folder):
    data = {
        "camera": {"position": [0, 0, 5], "focal_point": [0, 0, 0], "resolution": [8, 6]},
        "materials": [{"ambient": [0] * 3, "diffuse": [1] * 3, "specular": [0] * 3,
                       "shininess": 1}],
        "meshes": [{"path": "ball.ply", "smooth": False}],
        "lights": {"position": [[0, 0, 3, 1]], "color": [[1, 1, 1]]},
        "render": {"method": "lightcuts", "options": {"error_threshold": 0.05},
                   "supersample": 3, "filter": "tent", "exposure": -1, "background": [0, 0, 1],
                   "output": "renders/ball.png"},
    }  # fmt: skip
    (folder / "s.json").write_text(json.dumps(data))
    spec = load_scene_file(folder / "s.json")
    assert (spec.method, spec.options, spec.supersample) == (
        "lightcuts",
        {"error_threshold": 0.05},
        3,
    )
    assert (spec.filter, spec.exposure) == ("tent", -1.0)
    assert spec.render == {
        "background": (0.0, 0.0, 1.0),
        "output": str(folder / "renders/ball.png"),
    }
    data["meshes"][0]["smooth"] = "no"
    (folder / "s.json").write_text(json.dumps(data))
    with pytest.raises(SceneFileError, match=r"smooth must be true or false, got 'no'"):
        load_scene_file(folder / "s.json")


def test_bad_files_named_in_the_scene(folder):
    (folder / "cut.ply").write_bytes((folder / "ball.ply").read_bytes()[:1500])
    for mesh, err, match in (
        ("cut.ply", SceneFileError, r"meshes\[0\]: PLY file '.*cut\.ply': .*truncated"),
        (".", SceneFileError, r"meshes\[0\]: mesh file '.*' is a directory"),
        ("nothere.ply", FileNotFoundError, r"meshes\[0\]\.path: .*nothere\.ply.* not found"),
    ):
        with pytest.raises(err, match=match):
            load_scene_file(_write(folder, _edited({'"ball.ply"': f'"{mesh}"'})))
    (folder / "lights.npy").write_text("0 3 0 1 1 1 1\n")
    lights = '[lights]\nfile = "lights.npy"\n'
    text = BASE.split("[lights]")[0] + lights
    with pytest.raises(SceneFileError, match=r"lights\.file: lights file .* is not a NumPy \.npy"):
        load_scene_file(_write(folder, text))


def _fake_shade(calls):
    def shade(gbuffer, lights, materials, *, stats=None, progress=None, **kwargs):
        calls.append(kwargs | {"shape": gbuffer.shape})
        stats.update(device="fake", shade_s=0.0)
        return np.zeros((*gbuffer.shape, 3), np.float32)

    return shade


def test_render_command_flags_override_the_file(folder, monkeypatch, capsys):
    calls: list = []
    monkeypatch.setattr(ml, "shade", _fake_shade(calls))
    render = '[render]\nmethod = "lightcuts"\noptions = {error_threshold = 0.05}\nsupersample = 3\n'
    path = _write(folder, _edited({"[lights]": render + "[lights]"}))
    out = folder / "out"
    assert cli.main(["render", str(path), "--out", str(out)]) == 0
    assert calls[-1]["method"] == "lightcuts" and calls[-1]["error_threshold"] == 0.05
    assert calls[-1]["shape"] == (36, 48)  # the file's supersample = 3
    assert (out / "scene.png").exists() and (out / "scene.exr").exists()
    assert "anti-aliasing: 3x3 samples per pixel" in capsys.readouterr().out
    argv = ["render", str(path), "--out", str(out), "--method", "brute", "--supersample", "1"]
    assert cli.main(argv) == 0
    assert calls[-1]["method"] == "brute" and "error_threshold" not in calls[-1]
    assert calls[-1]["shape"] == (12, 16)
    printed = capsys.readouterr().out
    assert "--method brute replaces the file's method 'lightcuts'" in printed
    assert "anti-aliasing" not in printed
    argv = ["render", str(path), "--out", str(out), "--option", "error_threshold=0.2"]
    assert cli.main(argv) == 0 and calls[-1]["error_threshold"] == 0.2


def test_render_command_anti_aliases_by_default_and_refuses_damaged_meshes(
    folder, monkeypatch, capsys
):
    calls: list = []
    monkeypatch.setattr(ml, "shade", _fake_shade(calls))
    path = _write(folder, BASE)
    assert cli.main(["render", str(path), "--out", str(folder / "o")]) == 0
    assert calls[-1]["shape"] == (24, 32)
    printed = capsys.readouterr().out
    assert "normals: 1 given" in printed and "2x2 samples per pixel" in printed
    assert cli.main(["render", str(path), "--supersample", "0"]) == 1
    assert "supersample must be in [1, 8], got 0" in capsys.readouterr().err
    (folder / "ball.ply").write_bytes((folder / "ball.ply").read_bytes()[:-100])  # truncated
    assert cli.main(["render", str(path), "--out", str(folder / "o")]) == 1  # not rc 139
    err = capsys.readouterr().err
    assert "PLY file" in err and "ball.ply" in err and "truncated" in err
