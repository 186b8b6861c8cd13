"""Image and G-buffer file I/O: manylights.io.image and manylights.io.exr."""

from __future__ import annotations

import doctest
import os

import numpy as np
import OpenImageIO as oiio
import pytest

import manylights.io.exr as exr_mod
import manylights.io.image as image_mod
from manylights.io.exr import MAX_MATERIAL_ID, read_gbuffer_exr, write_gbuffer_exr
from manylights.io.image import read_image, write_image
from manylights.records import GBuffer

EYE = (0.1, 1 / 3, -np.pi * 1e7)


def make_gbuffer(dtype=np.float32, h=3, w=5, seed=0) -> GBuffer:
    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(h, w, 3)).astype(dtype) * dtype(1e3)
    nrm = rng.normal(size=(h, w, 3)).astype(dtype)
    ids = rng.integers(0, 7, size=(h, w)).astype(np.int32)
    ids[0, 0] = -1
    ids[h - 1, w - 1] = -1
    ids[0, w - 1] = MAX_MATERIAL_ID
    ids[h - 1, 0] = MAX_MATERIAL_ID - 1
    pos[0, 0] = np.nan
    nrm[0, 0] = np.nan
    pos[h - 1, w - 1] = [np.inf, -np.inf, np.nan]
    return GBuffer(pos, nrm, ids, eye=EYE)


def write_raw_exr(path, channels: dict[str, np.ndarray], attrs=None, fmt=oiio.FLOAT) -> None:
    """Write an EXR with arbitrary channel names, as another renderer would."""
    names = tuple(channels)
    data = np.stack([np.asarray(channels[n], np.float32) for n in names], axis=2)
    spec = oiio.ImageSpec(data.shape[1], data.shape[0], len(names), fmt)
    spec.channelnames = names
    for k, v in (attrs or {}).items():
        spec.attribute(k, v)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(data) and out.close(), out.geterror()


def blender_channels(prefix="ViewLayer.", h=2, w=4, id_pass="IndexMA"):
    rng = np.random.default_rng(1)
    pos = rng.normal(size=(h, w, 3)).astype(np.float32)
    nrm = rng.normal(size=(h, w, 3)).astype(np.float32)
    ids = np.arange(h * w, dtype=np.float32).reshape(h, w)
    ch = {f"{prefix}Combined.{c}": np.ones((h, w)) for c in "RGBA"}
    for i, c in enumerate("XYZ"):
        ch[f"{prefix}Position.{c}"] = pos[..., i]
        ch[f"{prefix}Normal.{c}"] = nrm[..., i]
    if id_pass:
        ch[f"{prefix}{id_pass}.X"] = ids
    return ch, pos, nrm, ids


def bits(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, np.float32).view(np.uint32)


# --------------------------------------------------------------------- G-buffer EXR


def test_gbuffer_round_trip_is_bit_exact(tmp_path):
    gb = make_gbuffer()
    path = tmp_path / "gb.exr"
    gb.to_exr(path)
    back = GBuffer.from_exr(path)
    assert back.shape == gb.shape == (3, 5)
    assert back.position.dtype == back.normal.dtype == np.float32
    np.testing.assert_array_equal(bits(back.position), bits(gb.position))  # NaN/Inf too
    np.testing.assert_array_equal(bits(back.normal), bits(gb.normal))
    np.testing.assert_array_equal(back.material_id, gb.material_id)
    assert back.material_id.dtype == np.int32
    assert back.eye.dtype == np.float64 and back.eye.tolist() == list(EYE)  # exact


def test_gbuffer_file_layout(tmp_path):
    path = tmp_path / "gb.exr"
    write_gbuffer_exr(make_gbuffer(), path)
    spec = oiio.ImageInput.open(str(path)).spec()
    assert sorted(spec.channelnames) == sorted(exr_mod.CHANNELS)
    assert spec.format == oiio.FLOAT and spec.getattribute("compression") == "zip"
    assert [float(v) for v in spec.getattribute("manylights:eye").split()] == list(EYE)
    np.testing.assert_allclose(spec.getattribute("manylights:eye_v3f"), EYE, rtol=1e-7)
    assert [p.name for p in tmp_path.iterdir()] == ["gb.exr"]  # no temporary file left


def test_float64_gbuffer_is_rounded_to_float32(tmp_path):
    gb = make_gbuffer(np.float64)
    write_gbuffer_exr(gb, tmp_path / "gb.exr")
    back = read_gbuffer_exr(tmp_path / "gb.exr")
    fg = gb.foreground
    np.testing.assert_array_equal(back.position[fg], gb.position[fg].astype(np.float32))
    np.testing.assert_array_equal(back.normal[fg], gb.normal[fg].astype(np.float32))


def test_gbuffer_write_rejects_bad_input(tmp_path):
    gb = make_gbuffer()
    ids = gb.material_id.copy()
    ids[1, 1] = MAX_MATERIAL_ID + 1
    big = GBuffer(gb.position, gb.normal, ids, eye=EYE)
    with pytest.raises(ValueError, match=r"exceeds 16777216 \(2\*\*24\)"):
        write_gbuffer_exr(big, tmp_path / "big.exr")
    with pytest.raises(ValueError, match=r"must end in \.exr"):
        write_gbuffer_exr(gb, tmp_path / "gb.png")
    with pytest.raises(TypeError, match="must be a GBuffer"):
        write_gbuffer_exr({"position": gb.position}, tmp_path / "x.exr")
    p = np.full((1, 1, 3), 1e300)
    huge = GBuffer(p, np.ones((1, 1, 3)), [[0]], eye=EYE)
    with pytest.raises(ValueError, match="position overflows float32"):
        write_gbuffer_exr(huge, tmp_path / "huge.exr")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("prefix", "id_pass"), [("ViewLayer.", "IndexMA"), ("", "IndexOB"), ("View Layer.", None)]
)
def test_reads_blender_style_channels(tmp_path, prefix, id_pass):
    ch, pos, nrm, ids = blender_channels(prefix, id_pass=id_pass)
    path = tmp_path / "blender.exr"
    write_raw_exr(path, ch)
    with pytest.raises(ValueError, match=r"no eye metadata .*eye=\(x, y, z\)"):
        read_gbuffer_exr(path)
    gb = read_gbuffer_exr(path, eye=(1, 2, 3))
    np.testing.assert_array_equal(gb.position, pos)
    # Another renderer's non-unit normals are rescaled to unit length (and counted).
    unit = nrm / np.linalg.norm(nrm.astype(np.float64), axis=2, keepdims=True)
    np.testing.assert_array_equal(gb.normal, unit.astype(np.float32))
    assert gb.report.normals_rescaled == nrm.shape[0] * nrm.shape[1]
    want = ids if id_pass else np.zeros_like(ids)
    np.testing.assert_array_equal(gb.material_id, want)
    assert gb.eye.tolist() == [1.0, 2.0, 3.0]


def test_reads_short_names_with_rgb_components(tmp_path):
    ch = {f"{p}.{c}": np.full((2, 2), i, np.float32) for p in "PN" for i, c in enumerate("RGB")}
    ch["material_id"] = np.array([[0, 3], [-1, 2]])
    write_raw_exr(tmp_path / "g.exr", ch)
    gb = read_gbuffer_exr(tmp_path / "g.exr", eye=(0, 0, 1))
    assert gb.material_id.tolist() == [[0, 3], [-1, 2]]
    assert gb.position[0, 0].tolist() == [0, 1, 2]


def test_without_id_channel_nonfinite_positions_are_background(tmp_path):
    ch, pos, nrm, _ = blender_channels("", id_pass=None)
    ch["Position.X"][0, 1] = np.nan
    ch["Position.Z"][1, 3] = np.inf
    write_raw_exr(tmp_path / "g.exr", ch)
    gb = read_gbuffer_exr(tmp_path / "g.exr", eye=(0, 0, 1))
    assert gb.material_id.tolist() == [[0, -1, 0, 0], [0, 0, 0, -1]]


def test_eye_keyword_overrides_metadata(tmp_path):
    make_gbuffer().to_exr(tmp_path / "gb.exr")
    assert read_gbuffer_exr(tmp_path / "gb.exr", eye=(4, 5, 6)).eye.tolist() == [4, 5, 6]


def test_several_layers_need_layer_keyword(tmp_path):
    ch, *_ = blender_channels("A.")
    ch2, pos_b, _, ids_b = blender_channels("B.")
    ch.update({k: v + 1 for k, v in ch2.items()})
    write_raw_exr(tmp_path / "g.exr", ch)
    with pytest.raises(ValueError, match=r"several layers \('A', 'B'\).*layer="):
        read_gbuffer_exr(tmp_path / "g.exr", eye=(0, 0, 1))
    gb = read_gbuffer_exr(tmp_path / "g.exr", eye=(0, 0, 1), layer="B")
    np.testing.assert_array_equal(gb.position, pos_b + 1)
    np.testing.assert_array_equal(gb.material_id, ids_b + 1)


def test_missing_channels_raise_naming_file_found_and_expected(tmp_path):
    ch, *_ = blender_channels("ViewLayer.")
    del ch["ViewLayer.Normal.Y"]
    path = tmp_path / "nonormal.exr"
    write_raw_exr(path, ch)
    with pytest.raises(
        ValueError,
        match=r"nonormal\.exr.*no normal channels in layer 'ViewLayer'"
        r".*expected N\.X N\.Y N\.Z.*found channels: .*ViewLayer\.Normal\.X",
    ):
        read_gbuffer_exr(path, eye=(0, 0, 1))
    write_raw_exr(tmp_path / "rgb.exr", {c: np.zeros((2, 2)) for c in "RGB"})
    with pytest.raises(ValueError, match=r"no position channels; expected P\.X.*found channels: R"):
        read_gbuffer_exr(tmp_path / "rgb.exr", eye=(0, 0, 1))


@pytest.mark.parametrize("bad", [0.5, np.nan, -2.0])
def test_bad_id_values_raise(tmp_path, bad):
    ch, *_ = blender_channels("")
    ch["IndexMA.X"][1, 2] = bad
    write_raw_exr(tmp_path / "g.exr", ch)
    with pytest.raises(ValueError, match=r"'IndexMA\.X' must hold integers >= -1.*row 1, column 2"):
        read_gbuffer_exr(tmp_path / "g.exr", eye=(0, 0, 1))


def test_integer_id_channel_is_read_unnormalized(tmp_path):
    ch, *_ = blender_channels("", id_pass=None)
    names = tuple(ch) + ("material_id",)
    spec = oiio.ImageSpec(4, 2, len(names), oiio.FLOAT)
    spec.channelnames = names
    spec.channelformats = (oiio.TypeDesc("float"),) * len(ch) + (oiio.TypeDesc("uint"),)
    # OIIO converts float -> uint by scaling [0, 1] to [0, 2**32 - 1].
    uint7 = np.full((2, 4), 7 / (2**32 - 1))
    data = np.stack(list(ch.values()) + [uint7], axis=2).astype(np.float32)
    path = str(tmp_path / "g.exr")
    out = oiio.ImageOutput.create(path)
    assert out.open(path, spec) and out.write_image(data) and out.close()
    assert read_gbuffer_exr(path, eye=(0, 0, 1)).material_id.tolist() == [[7] * 4] * 2


def test_data_window_smaller_than_display_window(tmp_path):
    data = np.ones((1, 2, 7), np.float32)
    spec = oiio.ImageSpec(2, 1, 7, oiio.FLOAT)
    spec.channelnames = exr_mod.CHANNELS
    spec.x, spec.y, spec.full_width, spec.full_height = 1, 1, 4, 3
    spec.attribute("manylights:eye", "0 0 1")
    path = str(tmp_path / "g.exr")
    out = oiio.ImageOutput.create(path)
    assert out.open(path, spec) and out.write_image(data) and out.close()
    gb = read_gbuffer_exr(path)
    assert gb.shape == (3, 4)
    assert gb.material_id.tolist() == [[-1] * 4, [-1, 1, 1, -1], [-1] * 4]


def test_missing_and_corrupt_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothere.exr"):
        read_gbuffer_exr(tmp_path / "nothere.exr")
    path = tmp_path / "gb.exr"
    make_gbuffer(h=40, w=30).to_exr(path)
    data = path.read_bytes()
    for n in (len(data) - 20, 20):  # truncated pixel data, truncated header
        bad = tmp_path / f"bad{n}.exr"
        bad.write_bytes(data[:n])
        with pytest.raises(ValueError, match=rf"cannot read G-buffer EXR .*bad{n}\.exr"):
            read_gbuffer_exr(bad)
    (tmp_path / "text.exr").write_text("not an exr")
    with pytest.raises(ValueError, match="text.exr"):
        read_gbuffer_exr(tmp_path / "text.exr")
    write_raw_exr(
        tmp_path / "eye.exr",
        {c: np.zeros((1, 1)) for c in exr_mod.CHANNELS},
        attrs={"manylights:eye": "1 2"},
    )
    with pytest.raises(ValueError, match="malformed manylights:eye"):
        read_gbuffer_exr(tmp_path / "eye.exr")


# --------------------------------------------------------------------------- images


def srgb(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)


def test_png_matches_srgb_formula(tmp_path):
    x = np.concatenate([np.linspace(0, 1, 1000), [0, 0.001, 0.0031308, 1.5, 10, 1e6, -0.25]])
    img = np.stack([x, x[::-1], np.full_like(x, 0.18)], axis=1)[None]  # (1, N, 3)
    path = tmp_path / "grad.png"
    write_image(path, img)
    inp = oiio.ImageInput.open(str(path))
    spec = inp.spec()
    got = inp.read_image(0, 0, 0, 3, oiio.UINT8)
    inp.close()
    assert spec.format == oiio.UINT8 and (spec.height, spec.width) == (1, x.size)
    want = np.round(255 * srgb(img))
    assert np.abs(got.astype(int) - want).max() <= 1
    np.testing.assert_array_equal(read_image(path, raw=True), got)
    lin = read_image(path)
    assert lin.dtype == np.float32
    np.testing.assert_allclose(lin, np.clip(img, 0, 1), atol=0.011)  # 8-bit sRGB step


def test_png_exposure_and_row_order(tmp_path):
    img = np.zeros((2, 3, 3))
    img[0, :, 0] = 0.25  # top row red
    img[1, :, 2] = 0.25  # bottom row blue
    path = tmp_path / "rows.png"
    write_image(path, img, exposure=1)
    got = read_image(path, raw=True)
    want = np.round(255 * srgb(img * 2))
    assert np.abs(got.astype(int) - want).max() <= 1
    pil = pytest.importorskip("PIL.Image")  # an independent decoder for the row order
    with pil.open(path) as im:
        np.testing.assert_array_equal(np.asarray(im.convert("RGB")), got)


def test_exr_keeps_float32_and_exposure_scales(tmp_path):
    rng = np.random.default_rng(3)
    img = (rng.random((4, 6, 3)) * 100).astype(np.float32)
    img[0, 0] = [0, 1e-30, 3e38]
    write_image(tmp_path / "a.exr", img)
    back = read_image(tmp_path / "a.exr")
    assert back.dtype == np.float32 and back.shape == (4, 6, 3)
    np.testing.assert_array_equal(bits(back), bits(img))
    img[0, 0] = 1.0
    write_image(tmp_path / "b.EXR", img, exposure=-3)
    np.testing.assert_array_equal(read_image(tmp_path / "b.EXR"), img / 8)
    write_image(tmp_path / "c.exr", img.astype(np.float64), exposure=0.5)
    want = (img.astype(np.float64) * 2**0.5).astype(np.float32)
    np.testing.assert_array_equal(read_image(tmp_path / "c.exr"), want)


def test_write_creates_parent_and_replaces_atomically(tmp_path, monkeypatch):
    target = tmp_path / "new" / "dir" / "out.png"
    write_image(target, np.full((2, 2, 3), 0.5))
    assert target.exists() and os.listdir(target.parent) == ["out.png"]
    before = target.read_bytes()

    def failing(tmp, final, pixels, names, attrs):
        assert os.path.basename(tmp).startswith(".out.png.") and tmp.endswith(".tmp.png")
        with open(tmp, "wb") as f:
            f.write(b"\x89PNG half")
        raise OSError("interrupted")

    monkeypatch.setattr(image_mod, "write_oiio", failing)
    with pytest.raises(OSError, match="interrupted"):
        write_image(target, np.zeros((2, 2, 3)))
    assert target.read_bytes() == before and os.listdir(target.parent) == ["out.png"]


@pytest.mark.parametrize(
    ("image", "kwargs", "err", "match"),
    [
        (np.zeros((2, 2, 3), np.uint8), {}, TypeError, r"image must be a float array.*uint8"),
        (np.zeros((2, 2)), {}, ValueError, r"image must have shape \(H, W, 3\).*\(2, 2\)"),
        (np.zeros((2, 2, 4)), {}, ValueError, r"image must have shape.*\(2, 2, 4\)"),
        (np.zeros((0, 2, 3)), {}, ValueError, r"H, W >= 1, got \(0, 2, 3\)"),
        (np.array([[[0, np.nan, 0]]]), {}, ValueError, r"image contains NaN.*\(0, 0, 1\)"),
        (np.array([[[0, 0, np.inf]]]), {}, ValueError, r"image contains NaN or Inf"),
        (np.zeros((1, 1, 3)), {"exposure": np.nan}, ValueError, "exposure must be finite"),
        (np.zeros((1, 1, 3)), {"exposure": "1"}, TypeError, "exposure must be a real number"),
        (np.zeros((1, 1, 3)), {"exposure": 1e4}, ValueError, "overflows 2\\*\\*exposure"),
        (np.full((1, 1, 3), 1e38), {"exposure": 4}, ValueError, "exceeds the float32 range"),
    ],
)
def test_write_image_rejects_bad_input(tmp_path, image, kwargs, err, match):
    with pytest.raises(err, match=match):
        write_image(tmp_path / "x.exr", image, **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_image_paths(tmp_path):
    with pytest.raises(ValueError, match=r"unsupported extension '\.jpg'; supported: \.exr, \.png"):
        write_image(tmp_path / "x.jpg", np.zeros((1, 1, 3)))
    with pytest.raises(ValueError, match="unsupported extension ''"):
        read_image(tmp_path / "noext")
    with pytest.raises(FileNotFoundError, match="missing.png"):
        read_image(tmp_path / "missing.png")
    (tmp_path / "bad.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    with pytest.raises(ValueError, match=r"cannot read image .*bad\.png"):
        read_image(tmp_path / "bad.png")


@pytest.mark.parametrize("module", [image_mod, exr_mod])
def test_docstring_examples(module):
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0


@pytest.mark.parametrize("length", [5, 200, 234, 245, 255])
def test_write_image_takes_any_valid_file_name_length(tmp_path, length):
    img = np.full((2, 3, 3), 0.25, np.float32)
    for ext in (".exr", ".png"):
        target = tmp_path / ("é" * ((length - 4) // 2) + "x" * ((length - 4) % 2) + ext)
        assert len(target.name.encode()) == length  # bytes, with 2-byte characters in it
        write_image(target, img)
        assert os.listdir(tmp_path).count(target.name) == 1
        np.testing.assert_allclose(read_image(target), img, atol=2e-3 if ext == ".png" else 0)
    assert not [n for n in os.listdir(tmp_path) if ".tmp" in n]  # no temporary left
