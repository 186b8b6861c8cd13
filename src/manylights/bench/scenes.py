"""Benchmark scenes (G-buffers) and seeded light-placement generators.

Scenes
------
``"demo"``    the built-in demo scene (:mod:`manylights.demo`) rasterized with VTK at the
              requested resolution; five materials with shininess 2…128.
``"random"``  a synthetic random G-buffer (points in a slab, random normals facing the
              eye, 15 % background, as ``tests/conftest.py``); three materials sharing
              shininess 32, so the constant-shininess kernels and C build apply.
families      ``"clusters"``, ``"volume"``, ``"vpl"``, ``"directional"``, ``"glossy"``,
              ``"materials"``, ``"windowed"``, ``"far"`` (:mod:`manylights.bench.families`):
              seeded geometry (a floor and 16–26 primitives, a seeded camera) rasterized at
              the requested resolution, the family's materials, and its own lights
              (placement ``"family"``, the default for these scenes).

Light placements (all seeded, inverse-square attenuation, ``d_min = 0.05``)
---------------------------------------------------------------------------
``"uniform"``    point lights uniform in the scene's light box.
``"clustered"``  point lights in Gaussian blobs (``max(1, round(n**(1/3)))`` centres
                 uniform in the box, σ = 5 % of the box diagonal, clipped to the box).
``"surface"``    point lights on the visible surfaces: random foreground G-buffer points
                 lifted by 0.02 along their normal (virtual point lights).
``"mixed"``      80 % uniform point lights, 20 % directional lights from the upper
                 hemisphere of the scene's "up" axis.
``"family"``     a family scene's own lights (:func:`manylights.bench.families.family_lights`);
                 only for the family scenes.

Every placement has total intensity ``TOTAL_INTENSITY`` of the scene split evenly
(× U(0.5, 1.5)) and random hues, so images stay in the same range at every light count.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from ..records import GBuffer, Lights, Materials
from . import families as _families

SCENES: tuple[str, ...] = ("demo", "random")
#: Every scene ``make_scene`` builds: the two above and the seeded families.
ALL_SCENES: tuple[str, ...] = (*SCENES, *_families.FAMILIES)
PLACEMENTS: tuple[str, ...] = ("uniform", "clustered", "surface", "mixed")
#: The placement of a family scene's own lights.
FAMILY_PLACEMENT = "family"
D_MIN = 0.05


@dataclass
class BenchScene:
    """A G-buffer with its materials and shading options, plus what the peers need.

    Attributes
    ----------
    name : str
        ``"demo"`` or ``"random"``.
    gbuffer : GBuffer
    materials : Materials
    ambient_light, background : tuple of float
    light_box : (2, 3) ndarray
        Low and high corners of the box lights are placed in.
    up : (3,) ndarray
        The "up" axis (directional lights come from its hemisphere).
    total_intensity : float
        Sum of the light intensities of every placement.
    raster_s : float
        Rasterization time (0 for the synthetic scene).
    mesh_scene, camera
        The :class:`~manylights.scene.Scene` and :class:`~manylights.scene.Camera` of a
        rasterized scene (``None`` for the synthetic one): the VTK peer renders them.
    family : FamilyScene or None
        A family scene's generator state (:mod:`manylights.bench.families`).
    """

    name: str
    gbuffer: GBuffer
    materials: Materials
    ambient_light: tuple[float, float, float]
    background: tuple[float, float, float]
    light_box: np.ndarray
    up: np.ndarray
    total_intensity: float
    raster_s: float = 0.0
    mesh_scene: object = None
    camera: object = None
    family: _families.FamilyScene | None = None
    foreground: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.foreground = np.flatnonzero(self.gbuffer.material_id.reshape(-1) >= 0)

    @property
    def shade_kwargs(self) -> dict:
        """``ambient_light`` and ``background`` for every shading call."""
        return {"ambient_light": self.ambient_light, "background": self.background}


def subsampled(scene: BenchScene, step: int) -> BenchScene:
    """``scene`` with every ``step``-th row and column of its G-buffer (same eye); screen
    tiles and depth structure survive, so approximate methods can be timed on it."""
    gb = scene.gbuffer
    sl = (slice(None, None, step), slice(None, None, step))
    small = GBuffer(gb.position[sl], gb.normal[sl], gb.material_id[sl], eye=gb.eye)
    return dataclasses.replace(scene, gbuffer=small, mesh_scene=None, camera=None)


def random_gbuffer(width: int, height: int, seed: int, background: float = 0.15) -> GBuffer:
    """The synthetic G-buffer: points in ``|z| <= 0.2``, normals facing ``+z`` mostly."""
    rng = np.random.default_rng(seed)
    shape = (height, width)
    pos = np.stack(
        [rng.uniform(-1, 1, shape), rng.uniform(-1, 1, shape), rng.uniform(-0.2, 0.2, shape)],
        axis=-1,
    )
    nrm = rng.normal(size=(*shape, 3))
    nrm[..., 2] = np.abs(nrm[..., 2]) + 0.5
    ids = rng.integers(0, 3, shape)
    ids[rng.uniform(size=shape) < background] = -1
    return GBuffer(pos.astype(np.float32), nrm.astype(np.float32), ids, eye=(0.3, 0.2, 4.0))


#: Materials of the synthetic scene: one shininess (32) for all three.
RANDOM_MATERIALS = Materials(
    ambient=[[0.2, 0.2, 0.2], [0.3, 0.1, 0.1], [0.1, 0.1, 0.3]],
    diffuse=[[0.7, 0.7, 0.7], [0.8, 0.2, 0.2], [0.2, 0.3, 0.8]],
    specular=[[0.3, 0.3, 0.3], [0.5, 0.5, 0.5], [0.2, 0.2, 0.2]],
    shininess=[32.0, 32.0, 32.0],
)


def default_placement(name: str) -> str:
    """The placement a scene is swept with when ``--placement`` is not given."""
    return FAMILY_PLACEMENT if name in _families.FAMILIES else "uniform"


def family_bench_scene(name: str, resolution: tuple[int, int], seed: int) -> BenchScene:
    """Family ``name`` at ``seed`` rasterized at ``resolution``."""
    from ..raster import rasterize
    from .family_geometry import scene_and_camera

    fam = _families.family_scene(name, seed)
    mesh_scene, camera = scene_and_camera(
        fam.geometry, list(fam.material_ids), tuple(resolution), fam.offset
    )
    t0 = time.perf_counter()
    gbuffer = rasterize(mesh_scene, camera)
    raster_s = time.perf_counter() - t0
    return BenchScene(
        name,
        gbuffer,
        fam.materials,
        _families.AMBIENT_LIGHT,
        (0.0, 0.0, 0.0),
        fam.light_box,
        fam.geometry.up,
        total_intensity=fam.total_intensity,
        raster_s=raster_s,
        mesh_scene=mesh_scene,
        camera=camera,
        family=fam,
    )


def make_scene(name: str, resolution: tuple[int, int], seed: int = 0) -> BenchScene:
    """Build scene ``name`` at ``resolution = (W, H)``.

    Parameters
    ----------
    name : str
        ``"demo"``, ``"random"`` or a family (:data:`ALL_SCENES`).
    resolution : (int, int)
    seed : int
        Seed of the synthetic G-buffer and of a family's geometry, materials and camera
        (the demo scene is fixed).

    Returns
    -------
    BenchScene
    """
    w, h = resolution
    if name == "random":
        return BenchScene(
            "random",
            random_gbuffer(w, h, seed),
            RANDOM_MATERIALS,
            (0.05, 0.05, 0.05),
            (0.0, 0.0, 0.0),
            np.array([[-2.0, -2.0, 0.8], [2.0, 2.0, 3.0]]),
            np.array([0.0, 0.0, 1.0]),
            total_intensity=3.0,
        )
    if name in _families.FAMILIES:
        return family_bench_scene(name, (w, h), seed)
    if name != "demo":
        raise ValueError(f"scene={name!r} is not valid; expected one of {', '.join(ALL_SCENES)}")
    from ..demo import DEMO_MATERIALS, demo_scene
    from ..raster import rasterize
    from ..scene import Camera

    mesh_scene, cam = demo_scene()
    cam = Camera(cam.position, cam.focal_point, cam.view_up, cam.view_angle, resolution=(w, h))
    t0 = time.perf_counter()
    gbuffer = rasterize(mesh_scene, cam)
    raster_s = time.perf_counter() - t0
    return BenchScene(
        "demo",
        gbuffer,
        DEMO_MATERIALS,
        (0.03, 0.03, 0.04),
        (0.0, 0.0, 0.0),
        np.array([[-4.5, 0.1, -4.0], [4.5, 1.6, 4.0]]),
        np.array([0.0, 1.0, 0.0]),
        total_intensity=4.0,
        raster_s=raster_s,
        mesh_scene=mesh_scene,
        camera=cam,
    )


def _colours(rng: np.random.Generator, n: int) -> np.ndarray:
    hue = rng.uniform(0, 1, n)
    return 0.5 + 0.5 * np.cos(2 * np.pi * (hue[:, None] + np.array([0.0, 1 / 3, 2 / 3])))


def _uniform(rng, box: np.ndarray, n: int) -> np.ndarray:
    return rng.uniform(box[0], box[1], (n, 3))


def _clustered(rng, box: np.ndarray, n: int) -> np.ndarray:
    k = max(1, round(n ** (1 / 3)))
    centres = _uniform(rng, box, k)
    sigma = 0.05 * np.linalg.norm(box[1] - box[0])
    xyz = centres[rng.integers(0, k, n)] + rng.normal(0, sigma, (n, 3))
    return np.clip(xyz, box[0], box[1])


def _surface(rng, scene: BenchScene, n: int) -> np.ndarray:
    gb = scene.gbuffer
    pick = rng.choice(scene.foreground, n, replace=scene.foreground.size < n)
    pos = gb.position.reshape(-1, 3)[pick].astype(np.float64)
    nrm = gb.normal.reshape(-1, 3)[pick].astype(np.float64)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    return pos + 0.02 * nrm


def make_lights(placement: str, n: int, scene: BenchScene, seed: int = 0) -> Lights:
    """``n`` seeded lights of ``placement`` for ``scene`` (see the module docstring).

    Parameters
    ----------
    placement : {"uniform", "clustered", "surface", "mixed", "family"}
        ``"family"``: the family scene's own lights.
    n : int
        Number of lights, ``>= 1``.
    scene : BenchScene
    seed : int

    Returns
    -------
    Lights
        Inverse-square attenuation, ``d_min = 0.05``.
    """
    if placement == FAMILY_PLACEMENT:
        if scene.family is None:
            raise ValueError(
                f"placement='family' needs a family scene ({', '.join(_families.FAMILIES)}), "
                f"got scene {scene.name!r}"
            )
        return _families.family_lights(scene.family, n, seed).lights
    if placement not in PLACEMENTS:
        raise ValueError(
            f"placement={placement!r} is not valid; expected one of "
            f"{', '.join((*PLACEMENTS, FAMILY_PLACEMENT))}"
        )
    if n < 1:
        raise ValueError(f"need at least one light, got n={n}")
    rng = np.random.default_rng([seed, PLACEMENTS.index(placement), n])
    box = scene.light_box
    w = np.ones(n)
    if placement == "uniform":
        xyz = _uniform(rng, box, n)
    elif placement == "clustered":
        xyz = _clustered(rng, box, n)
    elif placement == "surface":
        xyz = _surface(rng, scene, n)
    else:
        xyz = _uniform(rng, box, n)
        directional = rng.uniform(size=n) < 0.2
        d = rng.normal(size=(n, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        d += np.outer(np.abs(d @ scene.up) - d @ scene.up, scene.up)  # upper hemisphere
        xyz[directional] = d[directional] + 1e-3 * scene.up
        w[directional] = 0.0
    intensity = rng.uniform(0.5, 1.5, n) * scene.total_intensity / n
    # A directional light does not fall off: scale it like a point light at half the box
    # diagonal so the two kinds contribute comparably.
    half_diag2 = (0.5 * np.linalg.norm(box[1] - box[0])) ** 2
    intensity = np.where(w == 0, intensity / half_diag2, intensity)
    return Lights(
        np.c_[xyz, w], _colours(rng, n), intensity, attenuation="inverse_square", d_min=D_MIN
    )
