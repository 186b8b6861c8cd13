"""Scene description for the G-buffer rasterizer: triangle meshes with material ids, a camera.

A :class:`Scene` holds world-space triangle meshes, each tagged with an index into the
:class:`~manylights.records.Materials` table and a choice of smooth (interpolated point)
or flat (per-facet) normals. Smooth meshes keep the normals they come with; normals that
have to be computed are split at a feature angle so sharp edges stay sharp, and
:attr:`Scene.mesh_info` says which is which. A :class:`~manylights.camera.Camera` (also
importable from here) is a pinhole camera with a vertical view angle and an output
resolution. :func:`manylights.raster.rasterize` turns both into a
:class:`~manylights.records.GBuffer`.
"""

from __future__ import annotations

import os

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pyvista as pv  # noqa: E402
from vtkmodules.vtkFiltersGeometry import vtkDataSetSurfaceFilter  # noqa: E402

from .camera import Camera  # noqa: E402
from .io.inputfiles import read_mesh  # noqa: E402
from .plotter import PlotterScene, scene_from_plotter  # noqa: E402
from .transforms import check_affine, transform_normals, transform_points  # noqa: E402

#: Material ids are carried through float32 framebuffers as ``id + 1``; keep them exact.
MAX_MATERIAL_ID = 2**24 - 2
#: Computed normals are split where neighbouring faces differ by more than this (degrees).
DEFAULT_FEATURE_ANGLE = 30.0
NORMALS_MODES = ("auto", "given", "compute")

__all__ = ["Camera", "MeshInfo", "Scene", "DEFAULT_FEATURE_ANGLE", "MAX_MATERIAL_ID"]


@dataclass(frozen=True)
class _Mesh:
    points: np.ndarray  # (n, 3) float64
    normals: np.ndarray  # (n, 3) float32
    triangles: np.ndarray  # (m, 3) int64
    material: int


@dataclass(frozen=True)
class MeshInfo:
    """What :meth:`Scene.add_mesh` did with one mesh.

    Attributes
    ----------
    material : int
    n_points, n_triangles : int
        After triangulation (and vertex splitting, for computed or flat normals).
    normals : {"given", "computed", "flat"}
        ``"given"``: the mesh's own point normals (see :attr:`normals_from`);
        ``"computed"``: area-weighted point normals computed by VTK, split at
        :attr:`feature_angle`; ``"flat"``: one normal per triangle (``smooth=False``).
    normals_from : str
        Where the normals came from, e.g. ``"point_data['Normals']"`` or
        ``"compute_normals(feature_angle=30.0)"``.
    feature_angle : float or None
        The split angle used for computed normals (``None``: not split or not computed).
    n_split : int
        Vertices added by splitting at the feature angle.
    source : str
        The file path, or the dataset's type name.
    """

    material: int
    n_points: int
    n_triangles: int
    normals: str
    normals_from: str
    feature_angle: float | None
    n_split: int
    source: str


def _check_material(material: object) -> int:
    if isinstance(material, bool) or not isinstance(material, (int, np.integer)):
        raise TypeError(f"material must be a non-negative int, got {type(material).__name__}")
    if not 0 <= material <= MAX_MATERIAL_ID:
        raise ValueError(f"material must be in [0, {MAX_MATERIAL_ID}], got {material}")
    return int(material)


def _check_options(smooth: object, feature_angle: object, normals: object) -> float | None:
    if not isinstance(smooth, (bool, np.bool_)):
        raise TypeError(f"smooth must be a bool, got {type(smooth).__name__}")
    if normals not in NORMALS_MODES:
        raise ValueError(f"normals must be one of {NORMALS_MODES}, got {normals!r}")
    if not smooth and normals != "auto":
        raise ValueError(
            f"normals={normals!r} applies to smooth meshes; smooth=False always uses facet normals"
        )
    if feature_angle is None:
        return None
    if isinstance(feature_angle, bool) or not isinstance(
        feature_angle, (int, float, np.integer, np.floating)
    ):
        raise TypeError(
            f"feature_angle must be a number of degrees or None, got {type(feature_angle).__name__}"
        )
    if not 0 <= feature_angle <= 180:
        raise ValueError(f"feature_angle must be in [0, 180] degrees, got {feature_angle!r}")
    return float(feature_angle)


def _as_polydata(mesh: object) -> tuple[pv.PolyData, str]:
    if isinstance(mesh, (str, Path)):
        source = str(mesh)
        mesh = read_mesh(mesh)
    else:
        source = type(mesh).__name__
    if isinstance(mesh, pv.MultiBlock):
        mesh = mesh.combine()
    if not isinstance(mesh, pv.DataSet):
        raise TypeError(
            f"mesh must be a pyvista dataset or a mesh file path, got {type(mesh).__name__}"
        )
    if not isinstance(mesh, pv.PolyData):
        surface = vtkDataSetSurfaceFilter()  # what DataSet.extract_surface() runs
        surface.SetInputData(mesh)
        surface.Update()
        mesh = pv.wrap(surface.GetOutput())
    return mesh, source


def _given_normals(poly: pv.PolyData) -> tuple[np.ndarray | None, str]:
    """The mesh's own point normals: the active ones, else a 3-component ``"Normals"``."""
    active = poly.point_data.active_normals
    if active is not None:
        name = poly.point_data.active_normals_name
        return np.asarray(active, np.float64), f"point_data[{name!r}]"
    named = poly.point_data.get("Normals")
    if named is not None and np.ndim(named) == 2 and np.shape(named)[1] == 3:
        return np.asarray(named, np.float64), "point_data['Normals']"
    return None, ""


def _triangles(poly: pv.PolyData) -> tuple[np.ndarray, np.ndarray]:
    """Points and (m, 3) triangles of ``poly``'s surface (point data is kept by VTK's
    triangle filter, so point normals index the same points). Lines and vertices dropped."""
    if poly.GetNumberOfPolys() == 0 and poly.GetNumberOfStrips() == 0:
        return np.asarray(poly.points, np.float64), np.empty((0, 3), np.int64)
    tri = poly.triangulate()
    if tri.n_points != poly.n_points:
        raise RuntimeError("triangulation changed the point count; point normals would not match")
    faces = np.asarray(tri.faces).reshape(-1, 4)
    return np.asarray(tri.points, np.float64), faces[:, 1:].astype(np.int64)


def _facet_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    p0, p1, p2 = (points[triangles[:, k]] for k in range(3))
    n = np.cross(p1 - p0, p2 - p0)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def _computed_normals(points: np.ndarray, tris: np.ndarray, feature_angle: float | None):
    """VTK's area-weighted point normals, split at ``feature_angle`` (points duplicated)."""
    surf = pv.PolyData.from_regular_faces(points, tris)
    out = surf.compute_normals(
        cell_normals=False,
        point_normals=True,
        split_vertices=feature_angle is not None,
        feature_angle=180.0 if feature_angle is None else feature_angle,
        consistent_normals=False,
        auto_orient_normals=False,
    )
    faces = np.asarray(out.faces).reshape(-1, 4)[:, 1:].astype(np.int64)
    return np.asarray(out.points, np.float64), faces, np.asarray(out.point_data["Normals"])


class Scene:
    """A set of world-space triangle meshes, each with a material id.

    Meshes are copied and triangulated when added; lines and vertices are dropped.

    Examples
    --------
    >>> import pyvista as pv
    >>> from manylights.scene import Scene
    >>> scene = Scene()
    >>> scene.add_mesh(pv.Sphere(radius=0.5), material=0).normals
    'given'
    >>> info = scene.add_mesh(pv.Cone(resolution=24), material=1)
    >>> info.normals, info.normals_from, info.n_split
    ('computed', 'compute_normals(feature_angle=30.0)', 24)
    >>> len(scene), scene.n_triangles
    (2, 1726)
    """

    def __init__(self) -> None:
        self._meshes: list[_Mesh] = []
        self._info: list[MeshInfo] = []

    @classmethod
    def from_plotter(cls, plotter: object) -> PlotterScene:
        """A :class:`pyvista.Plotter`'s meshes, camera, materials and lights, ready to shade.

        Returns a :class:`~manylights.plotter.PlotterScene`, which unpacks as
        ``scene, camera, materials, lights``; see :func:`manylights.plotter.scene_from_plotter`
        for how actors, properties and lights map, and what is refused.

        Examples
        --------
        >>> import numpy as np, pyvista as pv, manylights as ml
        >>> pl = pv.Plotter(off_screen=True, window_size=(64, 48))
        >>> _ = pl.add_mesh(pv.Sphere(), color="gold", specular=0.6)
        >>> ps = ml.Scene.from_plotter(pl)
        >>> lights = ml.Lights(np.c_[np.random.default_rng(0).normal(0, 2, (1000, 3)),
        ...                          np.ones(1000)], np.ones((1000, 3)), np.full(1000, 1e-3))
        >>> image = ml.shade(ml.rasterize(ps.scene, ps.camera), lights, ps.materials)
        >>> image.shape
        (48, 64, 3)
        """
        return scene_from_plotter(plotter, scene_type=cls)

    def add_mesh(
        self,
        mesh: pv.DataSet | str | Path,
        material: int = 0,
        *,
        smooth: bool = True,
        feature_angle: float | None = DEFAULT_FEATURE_ANGLE,
        normals: str = "auto",
        transform: object = None,
    ) -> MeshInfo:
        """Add a mesh.

        Parameters
        ----------
        mesh : pyvista.DataSet or str or pathlib.Path
            A ``PolyData``, any other dataset (its outer surface is used, as by
            ``extract_surface()``), or a path to a mesh file (see
            :func:`manylights.io.inputfiles.read_mesh`; PLY files are validated first).
        material : int, default 0
            Index into the materials table, ``0 <= material <= 2**24 - 2``.
        smooth : bool, default True
            ``True``: point normals interpolated across triangles. ``False``: flat facet
            normals, each triangle gets its own vertices.
        feature_angle : float or None, default 30
            For computed normals: edges between faces whose normals differ by more than
            this many degrees stay sharp (their vertices are split). ``None``: never split.
        normals : {"auto", "given", "compute"}, default "auto"
            ``"auto"``: the mesh's own point normals (its active normals, else a
            3-component point array ``"Normals"``) if it has them, else computed;
            ``"given"``: the mesh's own, error if it has none; ``"compute"``: computed
            even if it has some.
        transform : (4, 4) array_like, optional
            An affine transform to world space: points ``M @ [x, 1]``, normals by the
            inverse transpose (computed normals are computed after it).

        Returns
        -------
        MeshInfo
            Also kept in :attr:`mesh_info`: where the normals came from, the split count.

        Raises
        ------
        FileNotFoundError
            If ``mesh`` is a path that does not exist.
        TypeError, ValueError
            For a bad ``material``, option or ``transform``, a damaged mesh file, a mesh
            without triangles, non-finite points, or given normals with NaN/Inf (or none
            with ``normals="given"``).
        """
        material = _check_material(material)
        feature_angle = _check_options(smooth, feature_angle, normals)
        matrix = None if transform is None else check_affine(transform)
        poly, source = _as_polydata(mesh)
        given, given_from = _given_normals(poly)
        points, tris = _triangles(poly)
        if tris.shape[0] == 0:
            raise ValueError(
                f"mesh {source} has no polygons to render ({poly.n_points} points, "
                f"{poly.n_cells} cells)"
            )
        if not np.all(np.isfinite(points)):
            raise ValueError(f"mesh {source} points contain NaN or Inf")
        if matrix is not None:
            points = transform_points(matrix, points)
        flip = matrix is not None and np.linalg.det(matrix[:3, :3]) < 0
        n_before, angle = len(points), None
        if smooth and normals != "compute" and given is not None:
            if not np.all(np.isfinite(given)):
                bad = int((~np.isfinite(given)).any(axis=1).sum())
                raise ValueError(
                    f"mesh {source} {given_from} has NaN or Inf at {bad} points; fix them "
                    'or pass normals="compute"'
                )
            kind, result = "given", given if matrix is None else transform_normals(matrix, given)
            origin = given_from
        elif smooth:
            if normals == "given":
                raise ValueError(
                    f'normals="given" but mesh {source} has no point normals (no active '
                    "normals, no 3-component point array 'Normals')"
                )
            points, tris, result = _computed_normals(points, tris, feature_angle)
            kind, angle = "computed", feature_angle
            origin = f"compute_normals(feature_angle={feature_angle})"
            result = -result if flip else result  # a reflection reversed the winding
        else:
            result = np.repeat(_facet_normals(points, tris), 3, axis=0)
            result = -result if flip else result
            points = points[tris.reshape(-1)]
            tris = np.arange(points.shape[0], dtype=np.int64).reshape(-1, 3)
            kind, origin = "flat", "facets"
        self._meshes.append(_Mesh(points.copy(), np.asarray(result, np.float32), tris, material))
        info = MeshInfo(
            material, len(points), len(tris), kind, origin, angle,
            len(points) - n_before if kind == "computed" else 0, source,
        )  # fmt: skip
        self._info.append(info)
        return info

    @property
    def mesh_info(self) -> tuple[MeshInfo, ...]:
        """One :class:`MeshInfo` per mesh, in insertion order."""
        return tuple(self._info)

    def __len__(self) -> int:
        return len(self._meshes)

    @property
    def n_triangles(self) -> int:
        """Total number of triangles."""
        return sum(m.triangles.shape[0] for m in self._meshes)

    @property
    def materials(self) -> list[int]:
        """Material id of each mesh, in insertion order."""
        return [m.material for m in self._meshes]

    @property
    def bounds(self) -> tuple[float, float, float, float, float, float]:
        """``(xmin, xmax, ymin, ymax, zmin, zmax)`` of all meshes (ValueError if empty)."""
        if not self._meshes:
            raise ValueError("scene is empty")
        lo = np.min([m.points.min(axis=0) for m in self._meshes], axis=0)
        hi = np.max([m.points.max(axis=0) for m in self._meshes], axis=0)
        return tuple(float(v) for pair in zip(lo, hi, strict=True) for v in pair)  # type: ignore[return-value]

    def merged(self) -> pv.PolyData:
        """One triangle ``PolyData`` of all meshes with point arrays for rasterizing.

        ``"ml_position"`` (float32 copy of the points), ``"ml_normal"`` (float32) and
        ``"ml_id"`` (float32 ``material + 1``, exact).
        """
        if not self._meshes:
            raise ValueError("scene is empty: add meshes with Scene.add_mesh before rasterizing")
        offsets = np.cumsum([0] + [m.points.shape[0] for m in self._meshes])
        points = np.concatenate([m.points for m in self._meshes])
        tris = np.concatenate(
            [m.triangles + o for m, o in zip(self._meshes, offsets[:-1], strict=True)]
        )
        poly = pv.PolyData.from_regular_faces(points, tris)
        poly.point_data["ml_position"] = points.astype(np.float32)
        poly.point_data["ml_normal"] = np.concatenate([m.normals for m in self._meshes])
        poly.point_data["ml_id"] = np.concatenate(
            [np.full(m.points.shape[0], m.material + 1, np.float32) for m in self._meshes]
        )
        return poly

    def __repr__(self) -> str:
        return f"Scene({len(self)} meshes, {self.n_triangles} triangles)"
