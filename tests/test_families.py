"""The benchmark's seeded scene families: deterministic, different per seed, and what they
claim to be (σ, directional count, shininess set, radii ratio, translation, intensity)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from manylights.bench import families, family_geometry, scenes
from manylights.bench.cli import config_from_args
from manylights.cli import build_parser, main

RES = (64, 36)
N = 4000


@pytest.fixture(scope="module")
def built():
    """Every family at seeds 1 and 2 (64x36) with N lights: {(family, seed): (scene, fl)}."""
    out = {}
    for name in families.FAMILIES:
        for seed in (1, 2):
            scene = scenes.make_scene(name, RES, seed)
            out[name, seed] = scene, families.family_lights(scene.family, N, seed)
    return out


@pytest.mark.parametrize("name", families.FAMILIES)
def test_family_is_deterministic_per_seed_and_differs_across_seeds(built, name):
    scene, fl = built[name, 1]
    again = scenes.make_scene(name, RES, 1)
    assert scene.gbuffer.shape == RES[::-1] and scene.foreground.size > 0.3 * RES[0] * RES[1]
    np.testing.assert_array_equal(scene.gbuffer.position, again.gbuffer.position)
    np.testing.assert_array_equal(scene.gbuffer.material_id, again.gbuffer.material_id)
    lights = scenes.make_lights("family", N, again, 1)
    np.testing.assert_array_equal(lights.position, fl.lights.position)
    np.testing.assert_array_equal(lights.intensity, fl.lights.intensity)
    other, other_fl = built[name, 2]
    assert not np.array_equal(scene.gbuffer.eye, other.gbuffer.eye)
    assert not np.array_equal(scene.gbuffer.material_id, other.gbuffer.material_id)
    assert not np.array_equal(fl.lights.position, other_fl.lights.position)


@pytest.mark.parametrize("name", families.FAMILIES)
def test_total_intensity_is_fixed(built, name):
    """Point lights sum to the total (75 % with directional lights, which carry the other
    25 % scaled by (size / 2)²), at every light count."""
    scene, fl = built[name, 1]
    g = scene.family.geometry
    total = 0.02 * g.size**2
    assert scene.total_intensity == pytest.approx(total, rel=1e-12)
    for lights in (fl.lights, families.family_lights(scene.family, 37, 1).lights):
        point = lights.intensity[lights.is_point].sum()
        directional = lights.intensity[~lights.is_point].sum() * (g.size / 2) ** 2
        share = families.DIRECTIONAL_SHARE if (~lights.is_point).any() else 0.0
        assert point == pytest.approx((1 - share) * total, rel=1e-12)
        assert directional == pytest.approx(share * total, rel=1e-12)
        assert lights.d_min == families.D_MIN


def test_clusters_have_the_sigma_they_claim(built):
    """σ per cluster is 2–5 % of the scene size, and the lights' horizontal spread in each
    well-populated cluster is that σ (y is mirrored at the floor, x and z are not)."""
    for seed in (1, 2):
        scene, _ = built["clusters", seed]
        fl = families.family_lights(scene.family, 40000, seed)
        size = scene.family.geometry.size
        assert 16 <= fl.sigma.size <= 64
        assert np.all((fl.sigma >= 0.02 * size) & (fl.sigma <= 0.05 * size))
        xyz = fl.lights.position[:, :3]
        assert np.all(xyz[:, 1] >= 0)  # mirrored above the floor
        checked = 0
        for k in range(fl.sigma.size):
            members = xyz[fl.cluster == k]
            if members.shape[0] >= 300:  # σ's sampling error ~ 4 %
                spread = members[:, [0, 2]].std(axis=0, ddof=1)
                np.testing.assert_allclose(spread, fl.sigma[k], rtol=0.2)
                checked += 1
        assert checked >= 5


def test_cluster_layout_is_the_same_at_every_light_count(built):
    scene, fl = built["clusters", 1]
    few = families.family_lights(scene.family, 500, 1)
    np.testing.assert_array_equal(few.sigma, fl.sigma)
    assert not np.array_equal(few.lights.position[:500], fl.lights.position[:500])


def test_volume_lights_fill_the_light_box(built):
    scene, fl = built["volume", 1]
    xyz, box = fl.lights.position[:, :3], scene.light_box
    assert np.all((xyz >= box[0]) & (xyz <= box[1]))
    centre = xyz.mean(axis=0)
    np.testing.assert_allclose(centre, box.mean(axis=0), atol=0.03 * scene.family.geometry.size)


def test_vpl_lights_sit_just_above_the_surfaces(built):
    """Every light is within d_min of a surface, and (as it was lifted 0.2–1 d_min along
    the normal) outside every object but where objects overlap."""
    import pyvista as pv

    scene, fl = built["vpl", 1]
    mesh = scene.mesh_scene.merged()
    pts = pv.PolyData(fl.lights.position[:, :3])
    dist = np.abs(pts.compute_implicit_distance(mesh)["implicit_distance"])
    d_min = families.D_MIN
    assert np.all(dist <= d_min * (1 + 1e-3))
    assert np.mean(dist >= 0.2 * d_min * (1 - 1e-3)) > 0.9


def test_directional_family_has_1_to_100_directional_lights(built):
    counts = []
    for seed in (1, 2):
        scene, fl = built["directional", seed]
        lights = fl.lights
        k = int((~lights.is_point).sum())
        assert 1 <= k <= 100 and k == fl.n_directional
        assert np.all(~lights.is_point[-k:]) and np.all(lights.is_point[:-k])
        d = lights.position[~lights.is_point, :3]
        elevation = np.degrees(np.arcsin(d[:, 1] / np.linalg.norm(d, axis=1)))
        assert np.all((elevation >= 10 - 1e-9) & (elevation <= 80 + 1e-9))
        counts.append(k)
    assert families.family_lights(built["directional", 1][0].family, 3, 1).n_directional <= 3
    for name in ("clusters", "volume", "vpl", "glossy", "materials", "windowed", "far"):
        assert built[name, 1][1].lights.is_point.all(), name


def test_glossy_family_has_high_and_non_integer_shininess(built):
    for seed in (1, 2):
        scene, _ = built["glossy", seed]
        s = scene.materials.shininess
        assert set(families.GLOSSY_SHININESS) <= set(s.tolist()) and s.max() == 1000.0
        used = set(scene.family.material_ids)
        for value in families.GLOSSY_SHININESS:  # each on at least one object
            assert int(np.flatnonzero(s == value)[0]) in used


def test_materials_family_has_16_or_more_distinct_shininesses(built):
    for seed in (1, 2):
        scene, _ = built["materials", seed]
        s = scene.materials.shininess
        assert len(scene.materials) >= 16 and np.unique(s).size == s.size
        assert s.min() >= 1 and s.max() <= 1000
        assert set(scene.family.material_ids) == set(range(len(scene.materials)))


def test_windowed_radii_vary_exactly_100x(built):
    scene, fl = built["windowed", 1]
    r, size = fl.lights.radius, scene.family.geometry.size
    assert fl.lights.attenuation == "windowed"
    assert r.max() / r.min() == pytest.approx(families.RADIUS_RATIO, rel=1e-12)
    assert r.min() == pytest.approx(0.02 * size, rel=1e-12)
    assert families.family_lights(scene.family, 1, 1).lights.radius.size == 1


def test_far_is_clusters_moved_by_1e5(built):
    for seed in (1, 2):
        near, near_fl = built["clusters", seed]
        far, far_fl = built["far", seed]
        offset = far.family.offset
        assert np.linalg.norm(offset) == pytest.approx(families.FAR_DISTANCE, rel=1e-12)
        np.testing.assert_allclose(
            far_fl.lights.position[:, :3] - offset, near_fl.lights.position[:, :3], atol=1e-6
        )
        np.testing.assert_allclose(far.gbuffer.eye - offset, near.gbuffer.eye, atol=1e-6)
        np.testing.assert_array_equal(far.materials.shininess, near.materials.shininess)
        same = (far.gbuffer.material_id == near.gbuffer.material_id) & near.gbuffer.foreground
        assert same.sum() > 0.97 * near.foreground.size
        moved = far.gbuffer.position[same].astype(np.float64) - offset
        err = np.abs(moved - near.gbuffer.position[same])
        # float32 at 1e5 rounds to 2^-7; the rasterizer's interpolation adds a few ulps
        assert np.median(err) < 0.02 and np.all(
            np.abs(far.light_box - near.light_box - offset) < 1e-9
        )


def test_geometry_is_seeded_and_its_surface_samples_lie_on_it():
    a, b = family_geometry.family_geometry(5), family_geometry.family_geometry(5)
    assert a.region == b.region and len(a.objects) == len(b.objects)
    np.testing.assert_array_equal(a.camera["position"], b.camera["position"])
    c = family_geometry.family_geometry(6)
    assert not np.array_equal(a.camera["position"], c.camera["position"])
    kinds = {p.kind for p in a.objects} | {p.kind for p in c.objects}
    assert kinds == set(family_geometry.KINDS)
    rng = np.random.default_rng(0)
    pts, nrm = family_geometry.sample_surface(a, 20000, rng, floor_share=0.5)
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, rtol=1e-12)
    on_floor = (pts[:, 1] == 0) & (nrm[:, 1] == 1)  # (objects' bottoms face down)
    assert abs(on_floor.mean() - 0.5) < 0.02
    assert np.all(np.abs(pts[on_floor][:, [0, 2]]) <= a.region * (1 + 1e-6))
    for p in a.objects:  # outward normals of convex objects: centroid behind every facet
        centre = p.triangles.reshape(-1, 3).mean(axis=0)
        assert np.all(np.einsum("ij,ij->i", p.triangles.mean(axis=1) - centre, p.normals) > 0)


def test_bad_family_input_is_refused():
    with pytest.raises(ValueError, match="family='nope' is not valid"):
        families.family_scene("nope", 0)
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        family_geometry.family_geometry(-1)
    fam = families.family_scene("volume", 0)
    with pytest.raises(ValueError, match="need at least one light"):
        families.family_lights(fam, 0)
    demo = scenes.make_scene("random", (8, 6), 0)
    with pytest.raises(ValueError, match="placement='family' needs a family scene"):
        scenes.make_lights("family", 10, demo, 0)
    args = build_parser().parse_args(["bench", "--scene", "random,vpl", "--placement", "family"])
    with pytest.raises(ValueError, match="--placement family is a family scene's own lights"):
        config_from_args(args)


def test_bench_sweeps_a_family_with_its_own_lights(tmp_path):
    out = tmp_path / "b"
    argv = ["bench", "--scene", "windowed", "--resolution", "48x27", "--lights", "30"]
    argv += ["--methods", "brute,reference", "--precision", "float32", "--kernels"]
    argv += ["specialized", "--min-time-s", "0", "--no-charts", "--no-progress"]
    assert main([*argv, "--seed", "3", "--out", str(out)]) == 0
    doc = json.loads((out / "results.json").read_text())
    runs = [r for r in doc["runs"] if r["key"] == "brute/float32/specialized"]
    assert len(runs) == 1 and runs[0]["placement"] == "family" and runs[0]["status"] == "ok"
    assert runs[0]["accuracy"]["rel_rmse"] < 1e-5
