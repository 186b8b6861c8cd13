"""More bad input (issue 6): each raises ValueError/TypeError naming the argument and the rule.

Complements ``test_validation.py``: every array's shape and dtype, NaN/Inf and negative
values, id ranges, homogeneous ``w``, empty images, layouts (Fortran, strided: accepted
and copied), option names (the valid ones listed), method options, scene files (file and
key named), G-buffer EXRs, and values valid in float64 that float32 cannot hold.
"""

from __future__ import annotations

import numpy as np
import pytest

import manylights as ml
from manylights.methods import names

P = np.zeros((2, 3, 3), np.float32)
N = np.tile(np.float32([0, 0, 1]), (2, 3, 1))
IDS = np.zeros((2, 3), np.int64)
EYE = (0, 0, 5)
MATS = ml.Materials([[0.1] * 3], [[0.5] * 3], [[0.5] * 3], [8])
LIGHTS = ml.Lights([[0, 0, 1, 1]], [[1, 1, 1]])
GB = ml.GBuffer(P, N, IDS, EYE)

GBUFFER_CASES = [
    ({"position": P.astype(np.complex64)}, TypeError, "position must be float32 or float64"),
    (
        {"normal": N.astype(np.int16)},
        TypeError,
        "normal must be float32 or float64, got dtype int16",
    ),
    (
        {"normal": N[..., :2]},
        ValueError,
        r"normal must have shape \(2, 3, 3\) to match material_id",
    ),
    ({"position": P[None]}, ValueError, r"position must have shape \(2, 3, 3\)"),
    (
        {"material_id": IDS.astype(bool)},
        TypeError,
        "material_id must be an integer array, got dtype bool",
    ),
    ({"material_id": IDS + 2**40}, ValueError, "material_id values must fit in int32"),
    ({"material_id": np.zeros((0, 5), int)}, ValueError, r"H, W >= 1, got \(0, 5\)"),
    ({"material_id": np.zeros((4, 0), int)}, ValueError, r"H, W >= 1, got \(4, 0\)"),
    ({"material_id": IDS - 5}, ValueError, "material_id must be >= -1 .* got min -5"),
    ({"eye": "abc"}, TypeError, "eye must be a real numeric array"),
    ({"eye": [[0, 0, 5]]}, ValueError, r"eye must have shape \(3\), got \(1, 3\)"),
    ({"eye": (0, 0, np.inf)}, ValueError, r"eye contains NaN or Inf \(first at index \(2,\)\)"),
    (
        {"normal": np.where(True, -np.inf, N)},
        ValueError,
        "normal contains NaN or Inf at foreground",
    ),
]


@pytest.mark.parametrize(("kwargs", "exc", "match"), GBUFFER_CASES)
def test_gbuffer_rejects_more(kwargs, exc, match):
    args = {"position": P, "normal": N, "material_id": IDS, "eye": EYE, **kwargs}
    with pytest.raises(exc, match=match):
        ml.GBuffer(**args)


LIGHT_CASES = [
    ({"position": [0, 0, 1, 1]}, ValueError, r"position must have shape \(N, 4\), got \(4,\)"),
    ({"position": [[0, 0, 1, 2]]}, ValueError, r"\(w\) must be 0 \(directional\) or 1 .*2\.0"),
    ({"position": [[0, 0, 1, -1]]}, ValueError, r"\(w\) must be 0 .* got .*-1\.0\)? at light 0"),
    ({"position": [[0, 0, np.inf, 1]]}, ValueError, "position contains NaN or Inf"),
    (
        {"position": [[0, 0, 0, 1], [0, 0, 0, 0]], "color": [[1] * 3] * 2},
        ValueError,
        r"position\[1\] is a directional light",
    ),
    ({"color": [["a", "b", "c"]]}, TypeError, "color must be a real numeric array"),
    ({"color": [[1, np.nan, 1]]}, ValueError, "color contains NaN or Inf"),
    ({"color": [[1, 1, 1, 1]]}, ValueError, r"color must have shape \(1, 3\)"),
    ({"intensity": 2.0}, ValueError, r"intensity must have shape \(1\), got \(\)"),
    ({"intensity": [[1.0]]}, ValueError, r"intensity must have shape \(1\)"),
    ({"intensity": [True]}, TypeError, "intensity must be a real numeric array, got dtype bool"),
    (
        {"attenuation": None},
        ValueError,
        "attenuation=None is not valid; expected one of none, inverse_square, windowed",
    ),
    ({"attenuation": "windowed", "radius": [[1.0]]}, ValueError, r"radius must have shape \(1\)"),
    ({"attenuation": "windowed", "radius": [np.inf]}, ValueError, "radius contains NaN or Inf"),
    ({"d_min": "a"}, ValueError, "d_min must be a finite number > 0, got 'a'"),
    ({"d_min": -1}, ValueError, "d_min must be a finite number > 0, got -1"),
    ({"d_min": np.inf}, ValueError, "d_min must be a finite number > 0, got inf"),
]


@pytest.mark.parametrize(("kwargs", "exc", "match"), LIGHT_CASES)
def test_lights_reject_more(kwargs, exc, match):
    args = {"position": [[0, 0, 1, 1]], "color": [[1, 1, 1]], **kwargs}
    with pytest.raises(exc, match=match):
        ml.Lights(**args)


MATERIAL_CASES = [
    ({"ambient": [[0.1] * 4]}, ValueError, r"ambient must have shape \(N, 3\), got \(1, 4\)"),
    ({"shininess": [[8]]}, ValueError, r"shininess must have shape \(1\), got \(1, 1\)"),
    (
        {"shininess": [8 + 1j]},
        TypeError,
        "shininess must be a real numeric array, got dtype complex128",
    ),
    ({"diffuse": [[True] * 3]}, TypeError, "diffuse must be a real numeric array, got dtype bool"),
    (
        {"ambient": [[np.inf] * 3]},
        ValueError,
        r"ambient contains NaN or Inf \(first at index \(0, 0\)\)",
    ),
    (
        {"diffuse": [[0.5, -0.5, 0.5]]},
        ValueError,
        r"diffuse must be >= 0, got .*-0\.5.* at index \(0, 1\)",
    ),
    ({"ambient": [[-1, 0, 0]]}, ValueError, "ambient must be >= 0"),
    ({"specular": [[0.5, np.nan, 0.5]]}, ValueError, "specular contains NaN or Inf"),
    ({"shininess": [np.inf]}, ValueError, "shininess contains NaN or Inf"),
]


@pytest.mark.parametrize(("kwargs", "exc", "match"), MATERIAL_CASES)
def test_materials_reject_more(kwargs, exc, match):
    args = {
        "ambient": [[0.1] * 3],
        "diffuse": [[0.5] * 3],
        "specular": [[0.5] * 3],
        "shininess": [8.0],
        **kwargs,
    }
    with pytest.raises(exc, match=match):
        ml.Materials(**args)


SHADE_CASES = [
    ({"method": 3}, ValueError, f"method=3 is not valid; expected one of {', '.join(names())}"),
    ({"method": "BRUTE"}, ValueError, "method='BRUTE' is not valid; expected one of brute"),
    (
        {"precision": None},
        ValueError,
        "precision=None is not valid; expected one of float32, float64",
    ),
    (
        {"specular": "Phong"},
        ValueError,
        "specular='Phong' is not valid; expected one of blinn-phong, phong, none",
    ),
    ({"ambient_light": "abc"}, TypeError, "ambient_light must be a real numeric array"),
    ({"ambient_light": (0, 0, np.inf)}, ValueError, "ambient_light contains NaN or Inf"),
    ({"background": (0, 0)}, ValueError, r"background must have shape \(3\), got \(2,\)"),
    ({"foo": 1}, TypeError, "method='brute' takes no option 'foo'"),
    (
        {"device": 0},
        TypeError,
        "device must be None, a pyopencl.Device or a string like '0:0', got int",
    ),
]


@pytest.mark.parametrize(("kwargs", "exc", "match"), SHADE_CASES)
def test_shade_rejects_more(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        ml.shade(GB, LIGHTS, MATS, **kwargs)


@pytest.mark.parametrize("method", names())
def test_unknown_method_option_lists_the_valid_ones(method):
    with pytest.raises(
        TypeError, match=rf"method='{method}' takes no option 'foo'; its options are"
    ):
        ml.shade(GB, LIGHTS, MATS, method=method, foo=1)


def test_material_id_equal_to_m_is_refused():
    gb = ml.GBuffer(P, N, IDS + 1, EYE)
    with pytest.raises(
        ValueError, match=r"has id 1 but materials has only 1 entries \(ids must be < 1 or -1\)"
    ):
        ml.shade(gb, LIGHTS, MATS)


def test_empty_light_set_is_valid_but_empty_image_is_not():
    empty = ml.Lights(np.zeros((0, 4)), np.zeros((0, 3)))
    out = ml.shade(GB, empty, MATS, ambient_light=(1, 1, 1))
    np.testing.assert_allclose(out, 0.1, rtol=1e-7)
    with pytest.raises(ValueError, match=r"material_id must have shape \(H, W\) with H, W >= 1"):
        ml.GBuffer(np.zeros((0, 0, 3)), np.zeros((0, 0, 3)), np.zeros((0, 0), int), EYE)


def test_fortran_strided_and_reversed_arrays_are_accepted_and_copied(rng):
    pos = rng.uniform(-1, 1, (4, 6, 3))
    pos[..., 2] = 0
    nrm = rng.normal(size=(4, 6, 3))
    nrm[..., 2] = np.abs(nrm[..., 2]) + 0.1
    ids = rng.integers(0, 2, (4, 6))
    big_p = np.zeros((4, 12, 3))
    big_p[:, ::2] = pos
    views = ml.GBuffer(big_p[:, ::2], np.asfortranarray(nrm)[:, ::-1][:, ::-1], ids.T.copy().T, EYE)
    plain = ml.GBuffer(pos.copy(), nrm.copy(), ids.copy(), EYE)
    assert views.position.flags.c_contiguous and views.normal.flags.c_contiguous
    big_p[:] = 7.0  # the record holds a copy, not a view
    assert not np.any(views.position == 7.0)
    lpos = np.asfortranarray(np.c_[rng.uniform(-2, 2, (5, 2)), rng.uniform(1, 2, 5), np.ones(5)])
    lights = ml.Lights(
        lpos[::-1], np.asfortranarray(rng.uniform(0, 1, (5, 3))), attenuation="inverse_square"
    )
    mats = ml.Materials(
        *(np.asfortranarray(rng.uniform(0, 1, (2, 3))) for _ in range(3)), [4.0, 16.0][::-1]
    )
    np.testing.assert_array_equal(ml.shade(views, lights, mats), ml.shade(plain, lights, mats))


def test_stats_must_be_a_dict():
    with pytest.raises(TypeError, match="stats must be a dict"):
        ml.shade(GB, LIGHTS, MATS, stats=[])


UP_FRONT = r".* has values up to 1e\+39, beyond the float32 range \(±3\.4e\+38\); rescale the scene or use precision='float64'$"  # noqa: E501
#: I·C and Ca·A beyond float32 are scaled for the kernels (issue 11, radiance_range.py);
#: a pixel whose value itself is beyond float32 is refused after the run, naming it.
RESULT = r"the result at pixel \(row 0, column 1\) channel 0 is 1e\+39, beyond the float32 range \(±3\.4e\+38\): use precision='float64' or scale the light intensities down$"  # noqa: E501
FLOAT32_RANGE = [
    ("intensity 1e39", ml.Lights([[0, 0, 1, 1]], [[1, 1, 1]], [1e39]), {}, RESULT),
    ("light z 1e39", ml.Lights([[0, 0, 1e39, 1]], [[1, 1, 1]]), {}, r"lights \(" + UP_FRONT),
    ("background 1e39", LIGHTS, {"background": (1e39, 0, 0)}, "background" + UP_FRONT),
    ("ambient 1e40", LIGHTS, {"ambient_light": (1e40, 0, 0)}, RESULT),
]


@pytest.mark.parametrize(
    ("name", "lights", "kwargs", "argument"), FLOAT32_RANGE, ids=[c[0] for c in FLOAT32_RANGE]
)
def test_values_beyond_float32_are_refused_naming_the_argument(name, lights, kwargs, argument):
    """float32 refuses (conventions.py), naming what is out of range (the argument, or
    the pixel whose value float32 cannot hold) and suggesting float64; float64 takes the
    same input and gives the reference."""
    ids = IDS.copy()
    ids[0, 0] = -1
    gb = ml.GBuffer(P, N, ids, EYE)
    with pytest.raises(
        ValueError,
        match=rf"^{argument}",
    ):
        ml.shade(gb, lights, MATS, **kwargs)
    out = ml.shade(gb, lights, MATS, precision="float64", **kwargs)
    ref = ml.reference.shade(gb, lights, MATS, **kwargs)
    assert np.all(np.isfinite(out))
    np.testing.assert_allclose(out, ref, rtol=1e-12)


# ------------------------------------------------------------------ scene files

SCENE = """
[camera]
position = [0, 0, 5]
focal_point = [0, 0, 0]
resolution = [8, 6]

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

SCENE_CASES = [
    (
        "missing mesh",
        {'path = "ball.ply"': 'path = "nothere.ply"'},
        FileNotFoundError,
        r"meshes\[0\]\.path: .*nothere\.ply.* not found",
    ),
    (
        "mesh without path",
        {'path = "ball.ply"': ""},
        ValueError,
        r"meshes\[0\] is missing key 'path'",
    ),
    (
        "material out of range",
        {"material = 0": "material = 3"},
        ValueError,
        r"meshes\[0\]\.material must be an integer in \[0, 1\), got 3",
    ),
    (
        "bad attenuation",
        {"[lights]": '[lights]\nattenuation = "cubic"'},
        ValueError,
        r"\[lights\]: attenuation='cubic' is not valid; expected one of",
    ),
    (
        "negative colour",
        {"color = [[1, 1, 1]]": "color = [[1, -1, 1]]"},
        ValueError,
        r"\[lights\]: color must be >= 0",
    ),
    ("no camera", {"[camera]": "[kamera]"}, ValueError, r"missing required key \[camera\]"),
    (
        "material missing key",
        {"shininess = 32": ""},
        ValueError,
        r"materials\[0\] is missing key 'shininess'",
    ),
    (
        "bad shininess",
        {"shininess = 32": "shininess = -1"},
        ValueError,
        r"\[\[materials\]\]: shininess must be >= 0",
    ),
    (
        "render key",
        {"[lights]": "[render]\nexposur = 2\n[lights]"},
        ValueError,
        r"\[render\] has unknown keys \['exposur'\] \(did you mean 'exposur' → 'exposure'\?\)",
    ),
    (
        "toml syntax",
        {"shininess = 32": "shininess = = 32"},
        ValueError,
        r"not valid TOML: .*\(at line 11, column 13\)",
    ),
]


@pytest.mark.parametrize(
    ("name", "edit", "exc", "match"), SCENE_CASES, ids=[c[0] for c in SCENE_CASES]
)
def test_scene_file_errors_name_the_file_and_key(tmp_path, name, edit, exc, match):
    pv = pytest.importorskip("pyvista")
    from manylights.io.scenefile import load_scene_file

    pv.Sphere(theta_resolution=8, phi_resolution=8).save(tmp_path / "ball.ply")
    text = SCENE
    for old, new in edit.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "scene.toml"
    path.write_text(text)
    with pytest.raises(exc, match=match) as info:
        load_scene_file(path)
    assert "scene.toml" in str(info.value)


def test_scene_file_that_is_fine_loads(tmp_path):
    pv = pytest.importorskip("pyvista")
    from manylights.io.scenefile import load_scene_file

    pv.Sphere(theta_resolution=8, phi_resolution=8).save(tmp_path / "ball.ply")
    (tmp_path / "scene.toml").write_text(SCENE)
    assert len(load_scene_file(tmp_path / "scene.toml").lights) == 1


# ------------------------------------------------------------------ G-buffer EXR


def _write_exr(path, names, data, eye="0 0 5"):
    import OpenImageIO as oiio

    spec = oiio.ImageSpec(data.shape[1], data.shape[0], len(names), oiio.FLOAT)
    spec.channelnames = tuple(names)
    if eye is not None:
        spec.attribute("manylights:eye", eye)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(data.astype(np.float32)) and out.close()


def test_exr_with_nan_foreground_position(tmp_path):
    from manylights.io.exr import CHANNELS, read_gbuffer_exr

    data = np.zeros((2, 2, 7))
    data[..., 5] = 1
    data[0, 1, 0] = np.nan  # material_id 0 there: foreground
    _write_exr(tmp_path / "g.exr", CHANNELS, data)
    with pytest.raises(
        ValueError, match=r"g\.exr.*invalid G-buffer: position contains NaN or Inf at foreground"
    ):
        read_gbuffer_exr(tmp_path / "g.exr")


def test_exr_without_eye_and_unknown_layer(tmp_path):
    from manylights.io.exr import CHANNELS, read_gbuffer_exr

    _write_exr(tmp_path / "g.exr", CHANNELS, np.zeros((2, 2, 7)), eye=None)
    with pytest.raises(ValueError, match=r"has no eye metadata \(manylights:eye\); pass eye="):
        read_gbuffer_exr(tmp_path / "g.exr")
    with pytest.raises(ValueError, match=r"no position channels in layer 'ViewLayer'"):
        read_gbuffer_exr(tmp_path / "g.exr", layer="ViewLayer", eye=(0, 0, 1))
