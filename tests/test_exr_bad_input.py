"""GBuffer.from_exr on bad input: each mistake gets a clear error naming what is wrong."""

from __future__ import annotations

import struct

import numpy as np
import OpenImageIO as oiio
import pytest

import manylights as ml
from exr_truth import FIXTURES, truth
from manylights.io.exr import CHANNELS, MAX_PIXELS

BLENDER = FIXTURES / "blender_gbuffer.exr"
TWO_LAYERS = FIXTURES / "blender_two_layers.exr"
MITSUBA = FIXTURES / "mitsuba_gbuffer.exr"
EYE = (0.0, -5.0, 2.0)


def write_exr(path, names, data, *, full=None, attrs=None):
    """An EXR with channels ``names``; ``full`` = (width, height) of the display window."""
    h, w = data.shape[:2]
    spec = oiio.ImageSpec(w, h, len(names), oiio.FLOAT)
    spec.channelnames = tuple(names)
    if full is not None:
        spec.full_width, spec.full_height = full
    for k, v in (attrs or {}).items():
        spec.attribute(k, v)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(np.float32(data)) and out.close()


def test_missing_eye_says_how_to_give_one():
    with pytest.raises(
        ValueError,
        match=r"blender_gbuffer\.exr' has no eye metadata .*pass eye=\(x, y, z\), the camera "
        r"position .*no worldToCamera header attribute",
    ):
        ml.GBuffer.from_exr(BLENDER)
    with pytest.raises(ValueError, match=r"eye must have shape \(3\), got \(2,\)"):
        ml.GBuffer.from_exr(BLENDER, eye=(1, 2))


def test_layers_unknown_and_ambiguous():
    with pytest.raises(
        ValueError, match=r"several layers \('Extra', 'Passes'\); pass layer= to choose one"
    ):
        ml.GBuffer.from_exr(TWO_LAYERS, eye=EYE)
    with pytest.raises(
        ValueError,
        match=r"no position channels in layer 'Nope' \(unknown layer\?\); layers with "
        r"position passes: 'Extra', 'Passes'",
    ):
        ml.GBuffer.from_exr(TWO_LAYERS, eye=EYE, layer="Nope")
    with pytest.raises(TypeError, match="layer must be a string"):
        ml.GBuffer.from_exr(TWO_LAYERS, eye=EYE, layer=1)


def test_channels_naming_a_missing_channel_lists_the_available_ones():
    with pytest.raises(
        ValueError,
        match=r"channels\['id'\]='ViewLayer\.IndexXX\.X': .*blender_gbuffer\.exr' has no such "
        r"channel; available channels: .*ViewLayer\.IndexMA\.X",
    ):
        ml.GBuffer.from_exr(BLENDER, eye=EYE, channels={"id": "ViewLayer.IndexXX.X"})
    with pytest.raises(ValueError, match=r"has no channels Q\.X/Y/Z .*available channels: .*D\.T"):
        ml.GBuffer.from_exr(MITSUBA, eye=EYE, channels={"position": "Q"})
    with pytest.raises(ValueError, match=r"has no channel 'N\.W'; available channels"):
        ml.GBuffer.from_exr(MITSUBA, eye=EYE, channels={"normal": ("N.X", "N.Y", "N.W")})


def test_channels_unknown_key_and_wrong_types():
    with pytest.raises(
        ValueError,
        match=r"channels has unknown key 'colour'; valid keys: position, normal, id, depth, "
        "alpha, object_index",
    ):
        ml.GBuffer.from_exr(MITSUBA, eye=EYE, channels={"colour": "R"})
    with pytest.raises(TypeError, match="channels must be a dict"):
        ml.GBuffer.from_exr(MITSUBA, eye=EYE, channels=["P"])
    with pytest.raises(TypeError, match=r"channels\['depth'\] must be a channel name or None"):
        ml.GBuffer.from_exr(MITSUBA, eye=EYE, channels={"depth": 3})
    with pytest.raises(TypeError, match=r"channels\['position'\] must be a pass name"):
        ml.GBuffer.from_exr(MITSUBA, eye=EYE, channels={"position": ("P.X", "P.Y")})


def test_background_rules_unknown_or_unsupported():
    with pytest.raises(ValueError, match=r"unknown rule 'alpah'; expected 'auto' or rules from"):
        ml.GBuffer.from_exr(BLENDER, eye=EYE, background=("alpah",))
    with pytest.raises(
        ValueError,
        match=r"rule 'alpha' needs an alpha channel, and .*mitsuba_gbuffer\.exr' has none .*"
        r"supports: nan, id, depth, object_index, zero",
    ):
        ml.GBuffer.from_exr(MITSUBA, eye=EYE, background="alpha")
    with pytest.raises(TypeError, match="background must be 'auto', a rule name or a sequence"):
        ml.GBuffer.from_exr(MITSUBA, eye=EYE, background=1)


def test_filtered_id_pass_is_refused_with_a_hint(tmp_path):
    """Mitsuba's default gaussian filter averages shape_index into fractions."""
    data = np.zeros((2, 3, 7))
    data[..., 5] = 1  # N.Z
    data[0, 1, 6] = 1.5
    write_exr(tmp_path / "filtered.exr", ["P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z", "S.I"], data)
    with pytest.raises(
        ValueError,
        match=r"filtered\.exr': id channel 'S\.I' must hold integers >= 0, got 1\.5 at row 0, "
        r"column 1 \(1 bad pixels\) \(a filtered id pass\? .*box filter",
    ):
        ml.GBuffer.from_exr(tmp_path / "filtered.exr", eye=EYE)


def test_size_bomb_is_refused_before_allocating(tmp_path):
    """A few hundred bytes whose display window says 8000 x 8000 (64 M pixels)."""
    bomb = tmp_path / "bomb.exr"
    write_exr(bomb, CHANNELS, np.zeros((1, 1, 7)), full=(8000, 8000))
    assert bomb.stat().st_size < 2000
    with pytest.raises(
        ValueError,
        match=rf"bomb\.exr' \(\d+ bytes\) has a display window of 8000 x 8000 = 64,000,000 "
        rf"pixels, more than max_pixels={MAX_PIXELS:,}; pass a larger max_pixels=",
    ):
        ml.GBuffer.from_exr(bomb, eye=EYE)
    # The limit is the caller's: a modest window over a lowered limit, then allowed.
    small = tmp_path / "small.exr"
    write_exr(small, CHANNELS, np.zeros((1, 1, 7)), full=(300, 200))
    with pytest.raises(ValueError, match=r"60,000 pixels, more than max_pixels=50,000"):
        ml.GBuffer.from_exr(small, eye=EYE, max_pixels=50_000)
    gb = ml.GBuffer.from_exr(small, eye=EYE, max_pixels=60_000)
    assert gb.shape == (200, 300) and gb.foreground.sum() == 1
    assert gb.exr_report.outside_data_window == 60_000 - 1
    with pytest.raises(TypeError, match="max_pixels must be an integer, got 1.5"):
        ml.GBuffer.from_exr(small, eye=EYE, max_pixels=1.5)
    with pytest.raises(ValueError, match="max_pixels must be >= 1, got 0"):
        ml.GBuffer.from_exr(small, eye=EYE, max_pixels=0)


def test_data_window_bomb_is_refused(tmp_path):
    """The data window patched to 8000 x 8000 in the header of a 4 x 4 file."""
    path = tmp_path / "small.exr"
    write_exr(path, CHANNELS, np.zeros((4, 4, 7)), attrs={"manylights:eye": "0 0 5"})
    data = path.read_bytes()
    key = b"dataWindow\x00box2i\x00"
    at = data.index(key) + len(key) + 4  # after the attribute's size
    assert struct.unpack("<4i", data[at : at + 16]) == (0, 0, 3, 3)
    bomb = tmp_path / "dwbomb.exr"
    bomb.write_bytes(data[:at] + struct.pack("<4i", 0, 0, 7999, 7999) + data[at + 16 :])
    # OpenImageIO >= 3 refuses it itself ("corrupt or malicious header"); older ones pass
    # the header, and then the size limit refuses it: either way, no allocation.
    with pytest.raises(ValueError, match=r"dwbomb\.exr.*(malicious|more than max_pixels)"):
        ml.GBuffer.from_exr(bomb)


@pytest.mark.parametrize("fixture", [BLENDER, MITSUBA], ids=["blender", "mitsuba"])
def test_truncated_real_files_give_errors_naming_the_file(tmp_path, fixture):
    data = fixture.read_bytes()
    cuts = sorted({*np.linspace(1, len(data) - 1, 25).astype(int), 8, 300, len(data) - 4})
    for n in cuts:
        bad = tmp_path / f"cut{n}.exr"
        bad.write_bytes(data[:n])
        with pytest.raises(ValueError, match=rf"cannot read G-buffer EXR .*cut{n}\.exr"):
            ml.GBuffer.from_exr(bad, eye=EYE)


def test_corrupted_bytes_never_crash(tmp_path):
    """Flipped bytes in pixel data: a clean read or a ValueError naming the file."""
    data = bytearray(BLENDER.read_bytes())
    rng = np.random.default_rng(5)
    raised = 0
    for k in range(20):
        bad = data.copy()
        for i in rng.integers(400, len(data), 8):
            bad[i] ^= 0xFF
        path = tmp_path / f"flip{k}.exr"
        path.write_bytes(bytes(bad))
        try:
            ml.GBuffer.from_exr(path, eye=EYE)
        except ValueError as exc:
            assert f"flip{k}.exr" in str(exc)
            raised += 1
    assert raised > 0  # zlib's checksum catches most of them


def test_not_an_exr_and_missing(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothere.exr"):
        ml.GBuffer.from_exr(tmp_path / "nothere.exr", eye=EYE)
    with pytest.raises(ValueError, match="is a directory, not an EXR file"):
        ml.GBuffer.from_exr(tmp_path, eye=EYE)
    (tmp_path / "t.exr").write_text("hello")
    with pytest.raises(ValueError, match=r"cannot read G-buffer EXR .*t\.exr"):
        ml.GBuffer.from_exr(tmp_path / "t.exr", eye=EYE)


def test_singular_world_to_camera_is_refused(tmp_path):
    write_exr(tmp_path / "w.exr", CHANNELS, np.zeros((1, 1, 7)))
    src = oiio.ImageInput.open(str(tmp_path / "w.exr"))
    spec = src.spec()
    pixels = src.read_image(0, 0, 0, 7, oiio.FLOAT)
    src.close()
    spec.attribute("worldToCamera", oiio.TypeDesc("matrix"), (0.0,) * 16)
    out = oiio.ImageOutput.create(str(tmp_path / "z.exr"))
    assert out.open(str(tmp_path / "z.exr"), spec) and out.write_image(pixels) and out.close()
    with pytest.raises(ValueError, match=r"z\.exr': worldToCamera .* is not invertible"):
        ml.GBuffer.from_exr(tmp_path / "z.exr")
    assert ml.GBuffer.from_exr(tmp_path / "z.exr", eye=EYE).eye.tolist() == list(EYE)


def test_report_of_manylights_own_file(tmp_path):
    cam = truth("mitsuba_gbuffer.json")["cameras"]["mitsuba_gbuffer.exr"]
    gb = ml.GBuffer.from_exr(MITSUBA, eye=cam["eye"])
    gb.to_exr(tmp_path / "own.exr")
    back = ml.GBuffer.from_exr(tmp_path / "own.exr")
    assert back.exr_report.eye_source == "manylights:eye"
    assert list(back.exr_report.background_rules) == ["id"]
    np.testing.assert_array_equal(back.material_id, gb.material_id)
    assert "id < 0 (material_id)" in back.background_source
    assert gb.background_source.startswith("non-finite position: 0; id < 0 (S.I): ")
    plain = ml.GBuffer(gb.position, gb.normal, gb.material_id, gb.eye)
    assert plain.exr_report is None and "material_id = -1 (given)" in plain.background_source


def test_exr_modules_do_not_import_the_records():
    """records.GBuffer.from_exr imports exr lazily; exr must not import records back."""
    import ast
    import importlib.util
    from pathlib import Path

    src = Path(importlib.util.find_spec("manylights.io.exr").origin).parent
    for name in ("exr.py", "exr_channels.py", "exr_pixels.py"):
        tree = ast.parse((src / name).read_text())
        imported = {
            (node.module or "") for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
        }
        assert not any(m.split(".")[-1] == "records" for m in imported), name
