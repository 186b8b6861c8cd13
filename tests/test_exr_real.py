"""G-buffers made by Blender 3.4.1 (Cycles) and Mitsuba 3.9.1, read with GBuffer.from_exr.

The fixtures and the scripts that make them are in tests/data/fixtures (neither renderer
is needed here). Truth comes from the scenes themselves (tests/exr_truth.py): the camera
and shapes each script recorded, rays cast analytically, the files' raw channels.

Tolerances: positions and ids bit-exact; positions on their analytic shape to float32
rounding (Mitsuba) or the UV sphere's faceting (Blender, 0.5 % of the radius); relit
float32 image within FLOAT32_TOL of the float64 reference on every pixel (max_rel_error);
the float64 reference within 1e-12 of an independent float64 computation.
"""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest

import manylights as ml
from exr_truth import (
    FIXTURES,
    Camera,
    blender_shapes,
    coverage,
    mitsuba_shapes,
    raw_channels,
    relight64,
    stack,
    truth,
)
from manylights.metrics import max_rel_error

#: Largest per-pixel relative error of float32 shading: s = 200 highlights amplify the
#: float32 rounding of N·H (~6e-8) up to 200-fold. Measured on seeds 1-6 (not those
#: below): at most 3.3e-6 over the four fixtures.
FLOAT32_TOL = 1e-5
#: (file, renderer, from_exr keywords, layer prefix of the raw channels)
CASES = [
    ("blender_gbuffer.exr", "blender", {}, "ViewLayer."),
    ("blender_two_layers.exr", "blender", {"layer": "Passes"}, "Passes."),
    ("mitsuba_gbuffer.exr", "mitsuba", {}, ""),
    ("mitsuba_typenamed.exr", "mitsuba", {}, ""),
]
IDS = [c[0].removesuffix(".exr") for c in CASES]


def scene(case):
    fname, renderer, kw, prefix = case
    t = truth(f"{renderer}_gbuffer.json")
    cam = (Camera.blender if renderer == "blender" else Camera.mitsuba)(t["cameras"][fname])
    shapes = (blender_shapes if renderer == "blender" else mitsuba_shapes)(t)
    gb = ml.GBuffer.from_exr(FIXTURES / fname, eye=cam.eye, **kw)
    return gb, raw_channels(FIXTURES / fname), cam, shapes


def raw_passes(raw, renderer, prefix):
    """(position, normal, id, expected background) from the raw channels, by hand."""
    if renderer == "blender":
        p = stack(raw, [f"{prefix}Position.{c}" for c in "XYZ"])
        n = stack(raw, [f"{prefix}Normal.{c}" for c in "XYZ"])
        ids = raw[f"{prefix}IndexMA.X"]
        # Blender: no sample hit (alpha 0) or the first sample missed (depth 1e10)
        bg = (raw[f"{prefix}Combined.A"] == 0) | (raw[f"{prefix}Depth.Z"] >= 1e9)
        return p, n, ids, bg, raw[f"{prefix}IndexOB.X"]
    pname = "P" if "P.X" in raw else "position"
    nname = "N" if "N.X" in raw else "sh_normal"
    shape_index = raw["S.I"] if "S.I" in raw else raw["shape_index.I"]
    p = stack(raw, [f"{pname}.{c}" for c in "XYZ"])
    n = stack(raw, [f"{nname}.{c}" for c in "XYZ"])
    return p, n, shape_index - 1, shape_index == 0, shape_index


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_background_matches_the_scene(case):
    gb, raw, cam, shapes = scene(case)
    renderer = case[1]
    _, _, _, expected_bg, _ = raw_passes(raw, renderer, case[3])
    np.testing.assert_array_equal(~gb.foreground, expected_bg)
    assert gb.exr_report.background_pixels == int(expected_bg.sum())
    # Blender's first sample (positions, ids, depth) is at the pixel centre; Mitsuba's one
    # sample anywhere in the pixel: rays over that area that all miss / all hit one shape.
    reach, n = (0.05, 3) if renderer == "blender" else (0.52, 7)
    sure_bg, sure_shape = coverage(cam, shapes, reach, n)
    material = np.array([s[4] for s in shapes])
    assert not np.any(gb.foreground[sure_bg])
    hit = sure_shape >= 0
    np.testing.assert_array_equal(gb.material_id[hit], material[sure_shape[hit]])
    assert (sure_bg | hit).mean() > 0.85  # the truth decides nearly every pixel
    assert 0.2 < expected_bg.mean() < 0.6  # both kinds present in earnest


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_positions_normals_ids_map_exactly(case):
    gb, raw, cam, shapes = scene(case)
    renderer = case[1]
    p, n, ids, _, object_index = raw_passes(raw, renderer, case[3])
    fg = gb.foreground
    np.testing.assert_array_equal(gb.position[fg], p[fg])
    np.testing.assert_array_equal(gb.material_id[fg], ids[fg])
    length = np.linalg.norm(n.astype(np.float64), axis=-1)
    off = fg & (np.abs(length - 1) > 1e-4)
    assert gb.exr_report.normals_rescaled == int(off.sum())
    want = np.where(off[..., None], n / np.where(off, length, 1)[..., None], n)
    np.testing.assert_array_equal(gb.normal[fg], want.astype(np.float32)[fg])
    np.testing.assert_allclose(np.linalg.norm(gb.normal[fg], axis=-1), 1, atol=1e-4)
    # Each position lies on the shape its id names and projects onto its own pixel.
    rows, cols = np.nonzero(fg)
    col, row = cam.project(p[fg].astype(np.float64))
    slack = 1e-3 if renderer == "blender" else 0.5 + 1e-3
    assert np.abs(col - cols - 0.5).max() <= slack and np.abs(row - rows - 0.5).max() <= slack
    by_index = {s[3]: s for s in shapes}
    for k in np.unique(object_index[fg]):
        kind, a, b, *_ = by_index[int(k)]
        q = p[fg & (object_index == k)].astype(np.float64)
        if kind == "sphere":
            r = np.linalg.norm(q - a, axis=1)
            inward = 5e-3 if renderer == "blender" else 2e-6  # UV-sphere facets
            assert np.all((r <= b * (1 + 2e-6)) & (r >= b * (1 - inward))), kind
        else:
            tol = 2e-6 * (1 + np.abs(q).max())
            inside = np.all((q >= a - tol) & (q <= b + tol), axis=1)
            on_face = np.min(np.minimum(np.abs(q - a), np.abs(q - b)), axis=1) <= tol
            assert np.all(inside & on_face), kind


def test_blender_filtered_normals_are_counted_and_filtered_background_stays_background():
    gb, raw, cam, shapes = scene(CASES[0])
    p, n, _, bg, _ = raw_passes(raw, "blender", "ViewLayer.")
    length = np.linalg.norm(n, axis=-1)
    # Blender's default pixel filter averages normals: short ones at silhouettes and
    # non-zero ones at background pixels whose first sample missed.
    assert gb.exr_report.normals_rescaled > 0.05 * gb.foreground.sum()
    assert np.any(bg & (length > 0)) and np.all(~gb.foreground[bg & (length > 0)])
    assert gb.exr_report.unlit_pixels == 0
    rng = np.random.default_rng(7)
    lights, mats = light_set(rng, gb, 50, "none")
    img = ml.shade(gb, lights, mats, background=(0.25, 0.5, 0.75))
    np.testing.assert_array_equal(
        img[bg], np.broadcast_to(np.float32([0.25, 0.5, 0.75]), (bg.sum(), 3))
    )


def light_set(rng, gb, count, attenuation):
    """Lights 3.5-5 from the scene centre (>= 0.6 from every surface), 30 % directional."""
    center = gb.position[gb.foreground].astype(np.float64).mean(axis=0)
    d = rng.normal(size=(count, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    xyz = center + d * rng.uniform(3.5, 5.0, (count, 1))
    w = (rng.uniform(size=count) > 0.3).astype(float)
    xyz = np.where(w[:, None] == 1, xyz, d)
    radius = rng.uniform(4, 9, count) if attenuation == "windowed" else None
    lights = ml.Lights(np.c_[xyz, w], rng.uniform(0, 1, (count, 3)), rng.uniform(0.5, 3, count),
                       attenuation=attenuation, radius=radius)  # fmt: skip
    m = int(gb.material_id.max()) + 1
    shininess = [0, 8.5, 64, 200][:m] + [16] * (m - 4)
    mats = ml.Materials(rng.uniform(0, 0.2, (m, 3)), rng.uniform(0, 1, (m, 3)),
                        rng.uniform(0, 1, (m, 3)), shininess)  # fmt: skip
    return lights, mats


@pytest.mark.parametrize("seed", [101, 202, 303])
@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_relighting_float32_matches_float64_on_every_pixel(case, seed):
    gb, *_ = scene(case)
    rng = np.random.default_rng(seed)
    attenuation = ("none", "inverse_square", "windowed")[seed % 3]
    lights, mats = light_set(rng, gb, 200, attenuation)
    kw = dict(ambient_light=(0.1, 0.1, 0.1), background=(0.3, 0.2, 0.1))
    ref = ml.reference.shade(gb, lights, mats, **kw)
    mine = relight64(gb, lights, mats, **kw)
    img = ml.shade(gb, lights, mats, **kw)
    assert max_rel_error(mine, ref) <= 1e-12
    assert max_rel_error(img, ref) <= FLOAT32_TOL
    bg = ~gb.foreground
    np.testing.assert_array_equal(ref[bg], np.broadcast_to([0.3, 0.2, 0.1], (bg.sum(), 3)))
    lit = np.linalg.norm(ref[gb.foreground] - mats.ambient[gb.material_id[gb.foreground]] * 0.1,
                         axis=1) > 1e-3  # fmt: skip
    assert lit.mean() > 0.5  # the lights reach most of the surface


def test_layers_of_a_two_layer_blender_file():
    path = FIXTURES / "blender_two_layers.exr"
    eye = truth("blender_gbuffer.json")["cameras"]["blender_two_layers.exr"]["eye"]
    passes = ml.GBuffer.from_exr(path, eye=eye, layer="Passes")
    extra = ml.GBuffer.from_exr(path, eye=eye, layer="Extra.")
    np.testing.assert_array_equal(passes.foreground, extra.foreground)
    fg = passes.foreground
    np.testing.assert_array_equal(passes.position[fg], extra.position[fg])
    assert "id" not in extra.exr_report.channels and np.all(extra.material_id[fg] == 0)
    # Opaque film: alpha is 1 everywhere, so the depth pass finds the background; all-zero
    # pixels alone would miss those whose filtered normal is not zero.
    rules = passes.exr_report.background_rules
    assert rules["alpha"] == 0 and rules["depth"] == (~fg).sum() > rules["zero"]


def test_object_index_rule_on_request():
    path = FIXTURES / "blender_gbuffer.exr"
    eye = truth("blender_gbuffer.json")["cameras"]["blender_gbuffer.exr"]["eye"]
    raw = raw_channels(path)
    auto = ml.GBuffer.from_exr(path, eye=eye)
    by_index = ml.GBuffer.from_exr(path, eye=eye, background="object_index")
    np.testing.assert_array_equal(~by_index.foreground, raw["ViewLayer.IndexOB.X"] == 0)
    np.testing.assert_array_equal(by_index.foreground, auto.foreground)  # one sample: same
    assert list(by_index.exr_report.background_rules) == ["object_index"]
    alpha_only = ml.GBuffer.from_exr(path, eye=eye, background=["alpha"])
    assert (~alpha_only.foreground).sum() == (raw["ViewLayer.Combined.A"] == 0).sum()


def test_channels_keyword_names_passes_explicitly():
    path = FIXTURES / "mitsuba_gbuffer.exr"
    eye = truth("mitsuba_gbuffer.json")["cameras"]["mitsuba_gbuffer.exr"]["eye"]
    auto = ml.GBuffer.from_exr(path, eye=eye)
    named = ml.GBuffer.from_exr(
        path, eye=eye, channels={"position": "P", "normal": ("N.X", "N.Y", "N.Z"),
                                 "id": "S.I", "depth": "D.T"})  # fmt: skip
    np.testing.assert_array_equal(named.material_id, auto.material_id)
    no_ids = ml.GBuffer.from_exr(path, eye=eye, channels={"id": None})
    np.testing.assert_array_equal(no_ids.foreground, auto.foreground)  # zeros, depth 0
    assert np.all(no_ids.material_id[no_ids.foreground] == 0)


def with_world_to_camera(src, dst, matrix):
    inp = oiio.ImageInput.open(str(src))
    spec = inp.spec()
    data = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
    inp.close()
    spec.attribute("worldToCamera", oiio.TypeDesc("matrix"), tuple(float(v) for v in matrix))
    out = oiio.ImageOutput.create(str(dst))
    assert out.open(str(dst), spec) and out.write_image(data) and out.close()


@pytest.mark.parametrize("convention", ["row-vector (OpenEXR)", "column-vector"])
def test_eye_from_world_to_camera_header(tmp_path, convention):
    cam = truth("blender_gbuffer.json")["cameras"]["blender_gbuffer.exr"]
    world_to_camera = np.linalg.inv(np.array(cam["matrix_world"]))  # column vectors
    m = world_to_camera.T if convention.startswith("row") else world_to_camera
    with_world_to_camera(FIXTURES / "blender_gbuffer.exr", tmp_path / "w2c.exr", m.ravel())
    gb = ml.GBuffer.from_exr(tmp_path / "w2c.exr")
    np.testing.assert_allclose(gb.eye, cam["eye"], rtol=1e-6, atol=1e-6)
    assert gb.exr_report.eye_source == "worldToCamera"
    assert ml.GBuffer.from_exr(tmp_path / "w2c.exr", eye=(0, 0, 9)).eye.tolist() == [0, 0, 9]


def test_from_exr_docstring_example():
    import doctest

    from manylights import records

    finder = doctest.DocTestFinder()
    tests = [t for t in finder.find(records) if t.name.endswith("GBuffer.from_exr")]
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
    for t in tests:
        runner.run(t)
    assert tests and runner.failures == 0 and runner.tries > 5
