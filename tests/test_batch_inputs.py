"""manylights.batch without a cluster: [animation] camera paths, input files, option checks,
the relight / render --frames command lines, and the modules' docstring examples."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest

import manylights as ml
from batch_scenes import ORBIT, materials_toml, write_scene
from conftest import random_gbuffer, random_lights, random_materials
from manylights.batch import inputs, manifest, relight, render_frames
from manylights.batch import relighting as relighting_mod
from manylights.batch.animation import parse_animation
from manylights.batch.cli import parse_frames, pocl_environment
from manylights.cli import main
from manylights.io.files import temp_path
from manylights.scene import Camera

CAMERA = Camera((0, -6, 2), (0, 0, 0), view_up=(0, 0, 1), view_angle=40, resolution=(32, 24))


def test_orbit_keeps_distance_and_turns_by_period(tmp_path):
    a = parse_animation({"orbit": {"period": 8}}, CAMERA, tmp_path / "s.toml")
    r0 = np.linalg.norm(CAMERA.position)
    for f in range(9):
        cam = a.camera(f)
        assert np.linalg.norm(cam.position) == pytest.approx(r0, rel=1e-12)
        assert np.allclose(cam.focal_point, 0) and cam.view_angle == 40
        assert cam.position[2] == pytest.approx(2.0)  # turns about the view_up axis (z)
        v0, v = CAMERA.position[:2], cam.position[:2]
        angle = math.atan2(v0[0] * v[1] - v0[1] * v[0], v0 @ v) - 2 * math.pi * f / 8
        assert (math.cos(angle), math.sin(angle)) == pytest.approx((1, 0), abs=1e-9)
    assert np.allclose(a.camera(8).position, CAMERA.position)
    assert a.camera(3, resolution=(64, 48)).resolution == (64, 48)
    custom = parse_animation(
        {"orbit": {"period": -4, "center": [1, 0, 0], "axis": [0, 0, 2], "start_frame": 2}},
        CAMERA,
        tmp_path / "s.toml",
    )
    assert np.allclose(custom.camera(2).position, CAMERA.position)  # start_frame: no turn
    assert np.allclose(custom.camera(3).focal_point, [1, 0, 0])


def test_keyframes_interpolate_inherit_and_hold(tmp_path):
    table = {
        "keyframes": [
            {"frame": 10, "position": [0, -4, 0]},
            {"frame": 20, "position": [4, 0, 0], "view_angle": 60},
        ]
    }
    a = parse_animation(table, CAMERA, tmp_path / "s.toml")
    assert np.allclose(a.camera(0).position, [0, -4, 0])  # held before the first
    assert np.allclose(a.camera(15).position, [2, -2, 0]) and a.camera(15).view_angle == 50
    assert np.allclose(a.camera(99).position, [4, 0, 0]) and a.camera(99).view_angle == 60
    assert np.allclose(a.camera(12).focal_point, CAMERA.focal_point)  # inherited
    assert np.allclose(a.camera(12).view_up, CAMERA.view_up)


@pytest.mark.parametrize(
    "table, match",
    [
        ({"orbit": {"period": 8}, "keyframes": [{"frame": 0}]}, "both orbit and keyframes"),
        ({"orbit": {"period": 0}}, r"orbit\.period must be a non-zero number"),
        ({"orbit": {"period": 8, "speed": 2}}, r"unknown keys \['speed'\]"),
        ({"orbit": {}}, "needs period"),
        ({"orbit": {"period": 8, "axis": [0, 0, 0]}}, "axis must be non-zero"),
        ({"cameras": []}, r"\[animation\] has unknown keys \['cameras'\]"),
        ({"keyframes": [{"frame": 5}, {"frame": 5}]}, "must be greater than the previous"),
        ({"keyframes": [{"frame": 1.5}]}, r"frame must be an integer, got 1\.5"),
        ({"keyframes": [{"frame": 0, "position": [0, 1]}]}, "position must be 3 finite numbers"),
        ({"keyframes": []}, "non-empty list"),
        ({"lights": "lights.npy"}, "same file for every frame"),
        ({"lights": "lights_{n}.npy"}, r"must use only \{frame\}"),
        ({"lights": "l_{frame}.txt"}, "must name .npy files"),
        ({"frames": [5, 5]}, r"frames must be \[start, stop\]"),
    ],
)
def test_bad_animation_tables_name_the_file_and_key(tmp_path, table, match):
    with pytest.raises(ValueError, match=match) as info:
        parse_animation(table, CAMERA, tmp_path / "scene.toml")
    assert "scene.toml" in str(info.value)


def test_degenerate_camera_on_a_path_names_the_frame(tmp_path):
    a = parse_animation({"keyframes": [{"frame": 3, "position": [0, 0, 0]}]}, CAMERA, "s.toml")
    with pytest.raises(ValueError, match="camera at frame 3: position and focal_point must"):
        a.camera(3)
    with pytest.raises(ValueError, match="has no frames"):
        parse_animation({}, CAMERA, "s.toml").frame_range()


def test_scene_file_animation_table_must_be_a_table(tmp_path):
    path = write_scene(tmp_path, "[[animation]]\norbit = 1\n")
    with pytest.raises(ValueError, match=r"\[animation\] must be a table"):
        render_frames(path, [0], tmp_path / "out")


def test_render_frames_skips_current_frames_and_rerenders_changed_lights(tmp_path):
    scene = write_scene(tmp_path, ORBIT)
    first = render_frames(scene, None, tmp_path / "out", progress=False)
    assert len(first.done) == 4 and not first.failed
    assert render_frames(scene, range(4), tmp_path / "out", progress=False).done == []
    np.save(tmp_path / "lights_0002.npy", np.load(tmp_path / "lights_0002.npy")[:10])
    again = render_frames(scene, range(4), tmp_path / "out", progress=False)
    assert again.done == ["scene.0002.exr"]
    entry = manifest.read_entry(tmp_path / "out" / "scene.0002.exr")
    assert entry["lights"] == 10 and entry["timings"]["raster_s"] > 0
    assert entry["inputs"]["lights"]["path"].endswith("lights_0002.npy")
    moved = render_frames(scene, [1], tmp_path / "out", progress=False, resolution=(16, 12))
    assert moved.done == ["scene.0001.exr"]
    assert ml.read_image(tmp_path / "out" / "scene.0001.exr").shape == (12, 16, 3)


def test_light_and_material_files(tmp_path):
    rng = np.random.default_rng(3)
    lights = random_lights(rng, 20, attenuation="windowed")
    table = np.c_[lights.position, lights.color, lights.intensity, lights.radius]
    np.save(tmp_path / "w.npy", table)
    loaded = inputs.load_lights(tmp_path / "w.npy", attenuation="windowed")
    assert inputs.record_hash(loaded) == inputs.record_hash(lights)
    np.save(tmp_path / "bad.npy", table[:, :5])
    with pytest.raises(ValueError, match=r"must be an \(N, 7\.\.9\) array .* got shape \(20, 5\)"):
        inputs.load_lights(tmp_path / "bad.npy")
    (tmp_path / "junk.npy").write_bytes(b"not numpy")
    with pytest.raises(ValueError, match=r"light set .*junk\.npy' is not a NumPy \.npy array"):
        inputs.load_lights(tmp_path / "junk.npy")
    np.save(tmp_path / "objects.npy", np.array([{"x": 1}], dtype=object))
    with pytest.raises(ValueError, match=r"objects\.npy' holds Python objects \(dtype=object\)"):
        inputs.load_lights(tmp_path / "objects.npy")  # refused, never unpickled
    with pytest.raises(FileNotFoundError, match="light set .*missing.npy"):
        inputs.load_lights(tmp_path / "missing.npy")
    (tmp_path / "m.toml").write_text("[[materials]]\nambient = [0, 0, 0]\ndiffuse = [1, 1, 1]\n")
    with pytest.raises(ValueError, match=r"materials\[0\] needs exactly .* missing \['specular'"):
        inputs.load_materials(tmp_path / "m.toml")
    (tmp_path / "s.toml").write_text("[camera]\nposition = [0, 0, 1]\n")
    with pytest.raises(ValueError, match=r"unknown top-level keys \['camera'\]"):
        inputs.load_materials(tmp_path / "s.toml")


@pytest.fixture
def small_batch(tmp_path):
    rng = np.random.default_rng(5)
    for name in ("a", "b"):
        random_gbuffer(rng, h=6, w=8).to_exr(tmp_path / "in" / f"{name}.exr")
    return tmp_path, random_lights(rng, 10), random_materials(rng)


def test_relight_refuses_bad_arguments_before_running(small_batch):
    root, lights, mats = small_batch
    pattern = str(root / "in" / "*.exr")
    with pytest.raises(FileNotFoundError, match="no file matches"):
        relight(str(root / "none" / "*.exr"), lights, mats, root / "out")
    with pytest.raises(FileNotFoundError, match="missing.exr' not found"):
        relight([root / "in" / "a.exr", root / "missing.exr"], lights, mats, root / "out")
    (root / "in2").mkdir()
    (root / "in2" / "a.exr").write_bytes((root / "in" / "a.exr").read_bytes())
    with pytest.raises(ValueError, match="have the same name 'a'"):
        relight([root / "in" / "a.exr", root / "in2" / "a.exr"], lights, mats, root / "out")
    with pytest.raises(ValueError, match="light set name 'a/b' must be"):
        relight(pattern, {"a/b": lights}, mats, root / "out")
    with pytest.raises(TypeError, match="method='brute' takes no option 'max_error'"):
        relight(pattern, lights, mats, root / "out", max_error=0.1)
    with pytest.raises(ValueError, match="is not valid; expected one of brute"):
        relight(pattern, lights, mats, root / "out", method="fastest")
    with pytest.raises(TypeError, match=r"may not include \['stats'\]"):
        relight(pattern, lights, mats, root / "out", stats={})
    with pytest.raises(ValueError, match="suffix must be one of"):
        relight(pattern, lights, mats, root / "out", suffix=".tif")
    with pytest.raises(ValueError, match="retries must be an integer >= 0"):
        relight(pattern, lights, mats, root / "out", retries=-1)
    assert not (root / "out").exists() or not any((root / "out").iterdir())


def test_png_outputs_and_the_in_process_retry_count(small_batch):
    root, lights, mats = small_batch
    s = relight(str(root / "in" / "*.exr"), [lights], mats, root / "out", suffix=".png",
                exposure=1.0, progress=False)  # fmt: skip
    assert sorted(s.done) == ["a.lights000.png", "b.lights000.png"] and s.retried == []
    img = ml.read_image(root / "out" / "a.lights000.png", raw=True)
    assert img.dtype == np.uint8 and img.shape == (6, 8, 3)
    assert "2 tasks: 2 done, 0 skipped (up to date), 0 retried, 0 failed" in s.report()


def test_temporaries_of_the_batch_outputs_are_removed(tmp_path):
    long = "x" * 240 + ".key.exr"  # its temporary's name is cut short to fit 255 bytes
    outs = [tmp_path / "x.key.exr", tmp_path / long]
    mine = [temp_path(outs[0]).name, temp_path(manifest.entry_path(outs[0])).name,
            temp_path(outs[1]).name]  # fmt: skip
    near = temp_path(tmp_path / ("x" * 240 + ".other.exr")).name  # same cut-short head
    other = [".y.key.exr.0a1b2c3d.tmp.exr", "x.key.exr", ".x.key.exr.notes",
             ".x.key.exr.0a1b.tmp.exr", near]  # fmt: skip
    assert all(len(n.encode()) <= 255 for n in mine + other)
    for name in mine + other:
        (tmp_path / name).write_text("")
    assert manifest.remove_temporaries(outs) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(other)


def test_relight_and_render_command_lines(small_batch, capsys):
    root, lights, mats = small_batch
    np.save(root / "key.npy", np.c_[lights.position, lights.color, lights.intensity])
    (root / "m.toml").write_text(materials_toml(mats))
    args = ["relight", str(root / "in" / "*.exr"), "--lights", str(root / "key.npy"),
            "--materials", str(root / "m.toml"), "--out", str(root / "out"),
            "--no-progress"]  # fmt: skip
    assert main(args) == 0
    assert "2 tasks: 2 done" in capsys.readouterr().out
    assert main(args) == 0
    assert "0 done, 2 skipped" in capsys.readouterr().out
    assert main(args + ["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"]) == 1
    assert "not both" in capsys.readouterr().err
    scene = write_scene(root / "scene", ORBIT, frames=2)
    cmd = ["render", str(scene), "--frames", "0:4", "--out", str(root / "frames"), "--no-progress"]
    assert main(cmd) == 1  # frames 2 and 3 have no lights file
    out = capsys.readouterr().out
    assert "4 tasks: 2 done" in out and "FAILED: scene.0002.exr" in out and "lights_0002" in out
    assert main(["render", str(scene), "--workers", "2"]) == 1
    assert "give --frames too" in capsys.readouterr().err
    assert parse_frames("0:10:3") == [0, 3, 6, 9] and parse_frames("4,2") == [4, 2]
    assert parse_frames("all") == "all"
    env = pocl_environment(8, None)
    assert env["POCL_MAX_PTHREAD_COUNT"] == env["POCL_CPU_MAX_CU_COUNT"] == "1"


@pytest.mark.parametrize("module", [inputs, relighting_mod])
def test_docstring_examples(module):
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0


def test_frame_zero_equals_a_plain_render_of_the_scene(tmp_path, capsys):
    scene = write_scene(tmp_path, "[animation]\n[animation.orbit]\nperiod = 8\n", frames=0)
    assert main(["render", str(scene), "--out", str(tmp_path / "one"), "--supersample", "2"]) == 0
    cmd = ["render", str(scene), "--frames", "0", "--out", str(tmp_path / "seq"), "--no-progress"]
    assert main(cmd) == 0
    capsys.readouterr()
    single = ml.read_image(tmp_path / "one" / "scene.exr")
    frame = ml.read_image(tmp_path / "seq" / "scene.0000.exr")
    assert single.shape == frame.shape == (24, 32, 3) and np.array_equal(single, frame)
    entry = manifest.read_entry(tmp_path / "seq" / "scene.0000.exr")
    assert entry["samples"] == [48, 64] and entry["identity"]["output"]["filter"] == "box"
