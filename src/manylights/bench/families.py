"""The benchmark's scene families: seeded materials and lights on seeded geometry.

Each family is a generator: ``family_scene(name, seed)`` gives a scene (geometry from
:mod:`manylights.bench.family_geometry`, the same for every family at one seed, plus the
family's materials), and ``family_lights(scene, n, seed)`` its ``n`` lights. The numbers
are those of issue 12:

=============  ==  =========================================================================
name           #   what it stresses
=============  ==  =========================================================================
clusters       1   inverse-square point lights in ``U{16..64}`` Gaussian clusters hugging
                   the surfaces: centres on the surfaces (by area, half on the floor),
                   lifted ``U(0, 1)·σ`` along the normal, σ ``U(2 %, 5 %)`` of the scene
                   size per cluster, cluster sizes Dirichlet(2); lights below the floor are
                   mirrored above it
volume         2   point lights uniform in the light box
vpl            3   point lights on the surfaces (by area, half on the floor), lifted
                   ``U(0.2, 1)·d_min`` along the normal: virtual point lights of a bounce
directional    4   ``U{1..100}`` directional lights (elevation 10–80°) with the rest of the
                   lights half ``clusters``, half ``volume``
glossy         5   shininess ``{12.5, 37.3, 1000}`` plus a seeded two of 100/250/500 and an
                   integer floor, strong specular; lights half clusters, half volume
materials      6   ``U{16..24}`` materials, every one with its own integer shininess in
                   1…1000 (log-spaced draw); lights half clusters, half volume
windowed       7   ``"windowed"`` lights, radii log-uniform with max/min exactly 100
                   (``2 %`` to ``200 %`` of the scene size); lights half clusters, half volume
far            8   ``clusters`` (the same geometry, materials and lights) moved by a seeded
                   offset of length 1e5
=============  ==  =========================================================================

The *scene size* is the diagonal of the light box. Every family has the fixed total
intensity :func:`total_intensity` ``= 0.02 · size²``: the point lights' intensities
(``U(0.5, 1.5)``, normalized) sum to it (to 75 % of it with directional lights, which
share the other 25 % scaled by ``(size / 2)²``, so each is as bright as a point light
half a diagonal away). ``d_min = 0.05`` everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..records import Lights, Materials
from .family_geometry import FamilyGeometry, family_geometry, sample_surface

FAMILIES: tuple[str, ...] = (
    "clusters",
    "volume",
    "vpl",
    "directional",
    "glossy",
    "materials",
    "windowed",
    "far",
)
D_MIN = 0.05
AMBIENT_LIGHT = (0.03, 0.03, 0.04)
#: Non-integer and very high shininess of the "glossy" family.
GLOSSY_SHININESS = (12.5, 37.3, 1000.0)
FAR_DISTANCE = 1e5
#: Ratio of the largest to the smallest radius of the "windowed" family.
RADIUS_RATIO = 100.0
#: Share of the total intensity given to the directional lights of "directional".
DIRECTIONAL_SHARE = 0.25
LIGHT_STREAM, MATERIAL_STREAM, LAYOUT_STREAM = 0x11, 0x3A7, 0x1A0


@dataclass(frozen=True)
class FamilyScene:
    """One family's scene at one seed: geometry, materials and what placed its lights."""

    family: str
    seed: int
    geometry: FamilyGeometry
    materials: Materials
    material_ids: tuple[int, ...]  # floor first, then each object
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def light_box(self) -> np.ndarray:
        return self.geometry.light_box + self.offset

    @property
    def total_intensity(self) -> float:
        return total_intensity(self.geometry)


@dataclass(frozen=True)
class FamilyLights:
    """A family's lights and what the generator drew (for tests and reports).

    ``cluster`` is each light's cluster (``-1``: not in a cluster; directional lights are
    ``-1``), ``sigma`` each cluster's σ, ``n_directional`` the directional lights (the
    last ones).
    """

    lights: Lights
    cluster: np.ndarray
    sigma: np.ndarray
    n_directional: int


def total_intensity(geometry: FamilyGeometry) -> float:
    """``0.02 · size²``: the fixed total intensity of every family on this geometry."""
    return 0.02 * geometry.size**2


def _check_family(name: str) -> int:
    if name not in FAMILIES:
        raise ValueError(f"family={name!r} is not valid; expected one of {', '.join(FAMILIES)}")
    return FAMILIES.index(name)


def _table(rng, shininess: np.ndarray, specular: tuple[float, float]) -> Materials:
    m = shininess.size
    diffuse = rng.uniform(0.1, 0.9, (m, 3))
    spec = np.repeat(rng.uniform(*specular, (m, 1)), 3, axis=1)
    return Materials(0.8 * diffuse, diffuse, spec, shininess)


def _assign(rng, n_materials: int, n_objects: int) -> list[int]:
    """Floor 0, objects over materials ``1..`` (each used once before any repeats)."""
    pool = np.arange(1, n_materials)
    ids = np.r_[rng.permutation(pool), rng.choice(pool, max(0, n_objects - pool.size))]
    return [0, *rng.permutation(ids[:n_objects]).tolist()]


def _materials(family: str, rng, n_objects: int) -> tuple[Materials, list[int]]:
    if family == "glossy":
        extra = rng.choice([100.0, 250.0, 500.0], 2, replace=False)
        s = np.r_[rng.choice([4.0, 8.0, 16.0]), GLOSSY_SHININESS, extra]
        return _table(rng, s, (0.3, 1.0)), _assign(rng, s.size, n_objects)
    if family == "materials":
        m = int(rng.integers(16, min(24, n_objects + 1) + 1))
        candidates = np.unique(np.round(np.geomspace(1, 1000, 400)))
        s = np.sort(rng.choice(candidates, m, replace=False))
        return _table(rng, s, (0.05, 0.8)), _assign(rng, m, n_objects)
    m = int(rng.integers(4, 7))
    s = rng.choice([2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0], m, replace=False)
    return _table(rng, s, (0.05, 0.6)), _assign(rng, m, n_objects)


def family_scene(name: str, seed: int) -> FamilyScene:
    """The scene of family ``name`` at ``seed`` (geometry, materials, offset).

    Parameters
    ----------
    name : str
        One of :data:`FAMILIES`.
    seed : int

    Returns
    -------
    FamilyScene

    Examples
    --------
    >>> from manylights.bench.families import family_scene
    >>> s = family_scene("materials", 2)
    >>> len(s.materials) >= 16, len(set(s.materials.shininess)) == len(s.materials)
    (True, True)
    """
    index = _check_family(name)
    geometry = family_geometry(seed)
    # "far" is "clusters" moved: the same materials (and lights, see family_lights)
    base = FAMILIES.index("clusters") if name == "far" else index
    rng = np.random.default_rng([int(seed), MATERIAL_STREAM, base])
    materials, ids = _materials(name, rng, len(geometry.objects))
    offset = np.zeros(3)
    if name == "far":
        d = np.random.default_rng([int(seed), LAYOUT_STREAM, index]).normal(size=3)
        offset = FAR_DISTANCE * d / np.linalg.norm(d)
    return FamilyScene(name, int(seed), geometry, materials, tuple(ids), offset)


def _intensities(rng, n: int, total: float) -> np.ndarray:
    w = rng.uniform(0.5, 1.5, n)
    return w * (total / w.sum()) if n else w


def _clusters(layout, rng, g: FamilyGeometry, n: int):
    """``n`` positions in Gaussian clusters hugging the surfaces, their cluster, each σ."""
    k = int(layout.integers(16, 65))
    centre, normal = sample_surface(g, k, layout)
    sigma = layout.uniform(0.02, 0.05, k) * g.size
    centre = centre + normal * (layout.uniform(0, 1, k) * sigma)[:, None]
    share = layout.dirichlet(np.full(k, 2.0))
    label = rng.choice(k, n, p=share)
    xyz = centre[label] + rng.normal(size=(n, 3)) * sigma[label, None]
    xyz[:, 1] = np.abs(xyz[:, 1])  # mirrored above the floor (y = 0)
    return xyz, label, sigma


def _split(layout, rng, g: FamilyGeometry, n: int):
    """Half clusters, half uniform in the light box."""
    n_c = n // 2
    xyz, label, sigma = _clusters(layout, rng, g, n_c)
    uniform = rng.uniform(g.light_box[0], g.light_box[1], (n - n_c, 3))
    return np.r_[xyz, uniform], np.r_[label, np.full(n - n_c, -1)], sigma


def _colours(rng, n: int) -> np.ndarray:
    hue = rng.uniform(0, 1, n)
    return 0.5 + 0.5 * np.cos(2 * np.pi * (hue[:, None] + np.array([0.0, 1 / 3, 2 / 3])))


def family_lights(scene: FamilyScene, n: int, seed: int | None = None) -> FamilyLights:
    """``n`` seeded lights of ``scene``'s family (see the module docstring).

    The layout (clusters, their σ, the directional lights) depends on the seed only, the
    individual lights on the seed and ``n``: the same scene at every light count.

    Parameters
    ----------
    scene : FamilyScene
    n : int
        Number of lights, ``>= 1``.
    seed : int, optional
        Seed of the lights (default: the scene's).

    Returns
    -------
    FamilyLights
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"need at least one light, got n={n!r}")
    n = int(n)
    seed = scene.seed if seed is None else int(seed)
    g, family = scene.geometry, scene.family
    base = "clusters" if family == "far" else family
    index = FAMILIES.index(base)
    layout = np.random.default_rng([seed, LAYOUT_STREAM, index, 0])
    rng = np.random.default_rng([seed, LIGHT_STREAM, index, n])
    total = total_intensity(g)
    sigma = np.zeros(0)
    n_dir = 0
    if base == "clusters":
        xyz, label, sigma = _clusters(layout, rng, g, n)
    elif base == "volume":
        xyz, label = rng.uniform(g.light_box[0], g.light_box[1], (n, 3)), np.full(n, -1)
    elif base == "vpl":
        xyz, normal = sample_surface(g, n, rng)
        xyz = xyz + normal * (rng.uniform(0.2, 1.0, n) * D_MIN)[:, None]
        label = np.full(n, -1)
    else:
        if base == "directional":
            n_dir = min(int(layout.integers(1, 101)), n)
        xyz, label, sigma = _split(layout, rng, g, n - n_dir)
    intensity = _intensities(rng, n - n_dir, total * (1 - DIRECTIONAL_SHARE * (n_dir > 0)))
    position = np.c_[xyz + scene.offset, np.ones(n - n_dir)]
    if n_dir:
        azimuth = layout.uniform(0, 2 * np.pi, n_dir)
        elevation = np.radians(layout.uniform(10, 80, n_dir))
        d = np.c_[
            np.cos(elevation) * np.cos(azimuth),
            np.sin(elevation),
            np.cos(elevation) * np.sin(azimuth),
        ]
        dir_i = _intensities(rng, n_dir, DIRECTIONAL_SHARE * total / (g.size / 2) ** 2)
        position = np.r_[position, np.c_[d, np.zeros(n_dir)]]
        intensity = np.r_[intensity, dir_i]
        label = np.r_[label, np.full(n_dir, -1)]
    radius = None
    if base == "windowed":
        r = rng.uniform(0, 1, n)
        if n >= 2:  # exactly RADIUS_RATIO from the smallest to the largest
            r = (r - r.min()) / max(r.max() - r.min(), 1e-300)
        radius = 0.02 * g.size * RADIUS_RATIO**r
    lights = Lights(
        position,
        _colours(rng, n),
        intensity,
        attenuation="windowed" if radius is not None else "inverse_square",
        radius=radius,
        d_min=D_MIN,
    )
    return FamilyLights(lights, label, sigma, n_dir)
