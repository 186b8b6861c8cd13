"""Scene description for the G-buffer rasterizer: triangle meshes with material ids, a camera.

A :class:`Scene` holds world-space triangle meshes, each tagged with an index into the
:class:`~manylights.records.Materials` table and a choice of smooth (interpolated point)
or flat (per-facet) normals. A :class:`Camera` is a pinhole camera with a vertical view
angle and an output resolution. :func:`manylights.raster.rasterize` turns both into a
:class:`~manylights.records.GBuffer`.
"""

from __future__ import annotations

import os

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

from collections.abc import Sequence  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pyvista as pv  # noqa: E402
from vtkmodules.vtkFiltersGeometry import vtkDataSetSurfaceFilter  # noqa: E402

from ._validate import as_float_array  # noqa: E402

#: Material ids are carried through float32 framebuffers as ``id + 1``; keep them exact.
MAX_MATERIAL_ID = 2**24 - 2


@dataclass(frozen=True)
class _Mesh:
    points: np.ndarray  # (n, 3) float64
    normals: np.ndarray  # (n, 3) float32
    triangles: np.ndarray  # (m, 3) int64
    material: int


def _check_material(material: object) -> int:
    if isinstance(material, bool) or not isinstance(material, (int, np.integer)):
        raise TypeError(f"material must be a non-negative int, got {type(material).__name__}")
    if not 0 <= material <= MAX_MATERIAL_ID:
        raise ValueError(f"material must be in [0, {MAX_MATERIAL_ID}], got {material}")
    return int(material)


def _as_polydata(mesh: object) -> pv.PolyData:
    if isinstance(mesh, (str, Path)):
        path = Path(mesh)
        if not path.is_file():
            raise FileNotFoundError(f"mesh file not found: {str(path)!r}")
        mesh = pv.read(path)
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
    return mesh


def _triangles(poly: pv.PolyData) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Points, (m, 3) triangles and active point normals (or None) of ``poly``'s surface.

    Polygons and strips are triangulated; lines and vertices are dropped.
    """
    if poly.GetNumberOfPolys() == 0 and poly.GetNumberOfStrips() == 0:
        return np.asarray(poly.points, np.float64), np.empty((0, 3), np.int64), None
    tri = poly.triangulate()
    faces = np.asarray(tri.faces).reshape(-1, 4)
    normals = tri.point_data.active_normals
    if normals is not None:
        normals = np.asarray(normals, np.float64)
    return np.asarray(tri.points, np.float64), faces[:, 1:].astype(np.int64), normals


def _facet_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    p0, p1, p2 = (points[triangles[:, k]] for k in range(3))
    n = np.cross(p1 - p0, p2 - p0)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


class Scene:
    """A set of world-space triangle meshes, each with a material id.

    Meshes are copied and triangulated when added; lines and vertices are dropped.

    Examples
    --------
    >>> import pyvista as pv
    >>> from manylights.scene import Scene
    >>> scene = Scene()
    >>> scene.add_mesh(pv.Sphere(radius=0.5), material=0)
    >>> scene.add_mesh(pv.Cube(), material=1, smooth=False)
    >>> len(scene), scene.n_triangles
    (2, 1692)
    """

    def __init__(self) -> None:
        self._meshes: list[_Mesh] = []

    def add_mesh(
        self, mesh: pv.DataSet | str | Path, material: int = 0, *, smooth: bool = True
    ) -> None:
        """Add a mesh.

        Parameters
        ----------
        mesh : pyvista.DataSet or str or pathlib.Path
            A ``PolyData``, any other dataset (its outer surface is used, as by
            ``extract_surface()``), or a path to a mesh file readable by :func:`pyvista.read`.
        material : int, default 0
            Index into the materials table, ``0 <= material <= 2**24 - 2``.
        smooth : bool, default True
            ``True``: smooth point normals (the mesh's own active point normals if it has
            them, else area-weighted ones computed by VTK), interpolated across triangles.
            ``False``: flat facet normals, each triangle gets its own vertices.

        Raises
        ------
        FileNotFoundError
            If ``mesh`` is a path that does not exist.
        TypeError, ValueError
            For a bad ``material`` or ``mesh``, or a mesh without triangles.
        """
        material = _check_material(material)
        if not isinstance(smooth, (bool, np.bool_)):
            raise TypeError(f"smooth must be a bool, got {type(smooth).__name__}")
        poly = _as_polydata(mesh)
        points, tris, normals = _triangles(poly)
        if tris.shape[0] == 0:
            raise ValueError(
                f"mesh has no polygons to render ({poly.n_points} points, {poly.n_cells} cells)"
            )
        if not np.all(np.isfinite(points)):
            raise ValueError("mesh points contain NaN or Inf")
        if smooth:
            if normals is None or not np.all(np.isfinite(normals)):
                surf = pv.PolyData.from_regular_faces(points, tris)
                normals = surf.compute_normals(
                    cell_normals=False,
                    point_normals=True,
                    split_vertices=False,
                    consistent_normals=False,
                    auto_orient_normals=False,
                ).point_data["Normals"]
        else:
            normals = np.repeat(_facet_normals(points, tris), 3, axis=0)
            points = points[tris.reshape(-1)]
            tris = np.arange(points.shape[0], dtype=np.int64).reshape(-1, 3)
        self._meshes.append(_Mesh(points.copy(), np.asarray(normals, np.float32), tris, material))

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


class Camera:
    """A pinhole camera.

    Parameters
    ----------
    position, focal_point : (3,) array_like
        Eye position and the point looked at (must differ).
    view_up : (3,) array_like, default (0, 1, 0)
        Up direction; must not be parallel to ``focal_point - position``.
    view_angle : float, default 30
        Vertical field of view in degrees, in (0, 180).
    resolution : (int, int), default (640, 480)
        ``(W, H)`` in pixels.

    Examples
    --------
    >>> from manylights.scene import Camera
    >>> cam = Camera((0, 0, 5), (0, 0, 0), resolution=(320, 240))
    >>> cam.resolution, cam.aspect
    ((320, 240), 1.3333333333333333)
    """

    def __init__(
        self,
        position: Sequence[float],
        focal_point: Sequence[float],
        view_up: Sequence[float] = (0, 1, 0),
        view_angle: float = 30.0,
        resolution: tuple[int, int] = (640, 480),
    ) -> None:
        self.position = as_float_array("position", position, (3,))
        self.focal_point = as_float_array("focal_point", focal_point, (3,))
        self.view_up = as_float_array("view_up", view_up, (3,))
        d = self.focal_point - self.position
        dist = np.linalg.norm(d)
        if dist == 0:
            raise ValueError(
                f"position and focal_point must differ, both are {self.position.tolist()}"
            )
        up_len = np.linalg.norm(self.view_up)
        if up_len == 0 or np.linalg.norm(np.cross(d, self.view_up)) <= 1e-9 * dist * up_len:
            raise ValueError(
                f"view_up {self.view_up.tolist()} must be non-zero and not parallel "
                f"to the view direction {(d / dist).tolist()}"
            )
        if (
            isinstance(view_angle, bool)
            or not isinstance(view_angle, (int, float, np.number))
            or not 0 < view_angle < 180
        ):
            raise ValueError(
                f"view_angle must be a number of degrees in (0, 180), got {view_angle!r}"
            )
        self.view_angle = float(view_angle)
        res = tuple(resolution) if isinstance(resolution, (tuple, list, np.ndarray)) else None
        if (
            res is None
            or len(res) != 2
            or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in res)
            or not all(1 <= v <= 16384 for v in res)
        ):
            raise ValueError(
                f"resolution must be (W, H), two ints in [1, 16384], got {resolution!r}"
            )
        self.resolution = (int(res[0]), int(res[1]))
        for a in (self.position, self.focal_point, self.view_up):
            a.flags.writeable = False

    @property
    def direction(self) -> np.ndarray:
        """Unit view direction ``normalize(focal_point - position)``."""
        d = self.focal_point - self.position
        return d / np.linalg.norm(d)

    @property
    def aspect(self) -> float:
        """``W / H``."""
        return self.resolution[0] / self.resolution[1]

    def __repr__(self) -> str:
        return (
            f"Camera(position={self.position.tolist()}, "
            f"focal_point={self.focal_point.tolist()}, view_up={self.view_up.tolist()}, "
            f"view_angle={self.view_angle}, resolution={self.resolution})"
        )
