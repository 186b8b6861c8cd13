"""Rasterize a :class:`~manylights.scene.Scene` into a float G-buffer with VTK (offscreen EGL).

All meshes are merged into one ``PolyData`` whose point arrays carry the world-space
position, the normal and ``material + 1``; the GPU interpolates them per pixel (no
lighting, no MSAA) into float32 render targets; ``supersample=k`` renders ``k × k``
samples per pixel for anti-aliasing after shading (:func:`manylights.io.image.resolve`).
Two methods:

``"framebuffer"`` (default)
    A ``vtkFramebufferPass`` with an RGBA32F colour texture and a fragment-shader
    replacement: two renders, ``(position, id + 1)`` then ``(normal, 1)`` (VTK's shader
    discards alpha <= 0). The id is a ``flat`` varying (exact); blending is switched off
    so the alpha channel survives.
``"value_pass"``
    ``vtkValuePass``: one render per component (7), NaN background; slower, kept as a
    cross-check. Its ids are interpolated floats rounded to the nearest integer: exact
    for material ids below about ``2**20``.
"""

from __future__ import annotations

import os

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

import numpy as np  # noqa: E402
import pyvista as pv  # noqa: E402
from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: E402
from vtkmodules.vtkCommonCore import VTK_FLOAT, reference, vtkCommand  # noqa: E402
from vtkmodules.vtkCommonDataModel import vtkDataObject, vtkStaticCellLocator  # noqa: E402
from vtkmodules.vtkRenderingCore import VTK_SCALAR_MODE_USE_POINT_FIELD_DATA, vtkActor  # noqa: E402
from vtkmodules.vtkRenderingOpenGL2 import (  # noqa: E402
    vtkCameraPass,
    vtkFramebufferPass,
    vtkOpenGLPolyDataMapper,
    vtkRenderPassCollection,
    vtkRenderStepsPass,
    vtkSequencePass,
    vtkTextureObject,
    vtkValuePass,
)

from .records import GBuffer  # noqa: E402
from .scene import Camera, Scene  # noqa: E402

METHODS = ("framebuffer", "value_pass")
#: Largest ``supersample`` and G-buffer side ``rasterize`` accepts.
MAX_SUPERSAMPLE, MAX_SIDE = 8, 16384
_GL_BLEND = 0x0BE2

_VS_DEC = """//VTK::Normal::Dec
in vec3 ml_position; in vec3 ml_normal; in float ml_id;
out vec3 mlPositionV; out vec3 mlNormalV; flat out float mlIdV;"""
_VS_IMPL = """//VTK::Normal::Impl
mlPositionV = ml_position; mlNormalV = ml_normal; mlIdV = ml_id;"""
_FS_DEC = """//VTK::Normal::Dec
in vec3 mlPositionV; in vec3 mlNormalV; flat in float mlIdV;"""
_FS_IMPL = """//VTK::Light::Impl
if (mlChannel == 0) { gl_FragData[0] = vec4(mlPositionV, mlIdV); }
else { gl_FragData[0] = vec4(mlNormalV, 1.0); }"""


def _plotter(camera: Camera, poly: pv.PolyData) -> pv.Plotter:
    bounds = tuple(poly.bounds)
    w, h = camera.resolution
    pl = pv.Plotter(off_screen=True, window_size=(w, h))
    pl.disable_anti_aliasing()
    pl.ren_win.SetMultiSamples(0)
    ren = pl.renderer
    ren.SetBackground(0.0, 0.0, 0.0)
    ren.GradientBackgroundOff()
    ren.SetBackgroundAlpha(0.0)
    cam = ren.GetActiveCamera()
    cam.SetPosition(*camera.position)
    cam.SetFocalPoint(*camera.focal_point)
    cam.SetViewUp(*camera.view_up)
    cam.SetViewAngle(camera.view_angle)
    cam.UseHorizontalViewAngleOff()
    cam.OrthogonalizeViewUp()
    ren.ResetCameraClippingRange(*bounds)
    near, far = cam.GetClippingRange()
    corners = np.array(np.meshgrid(*np.reshape(bounds, (3, 2)), indexing="ij")).reshape(3, -1).T
    if np.min((corners - camera.position) @ camera.direction) <= near:
        # The eye is inside (or near) the bounding box and VTK clamped near to
        # far * NearClippingPlaneTolerance, which may cut geometry: go below every visible
        # depth, >= distance to the mesh * cos(frustum corner angle).
        tan_v = np.tan(np.radians(camera.view_angle) / 2)
        cos_corner = 1 / np.sqrt(1 + tan_v**2 * (1 + camera.aspect**2))
        needed = 0.99 * _distance_to_mesh(poly, camera.position) * cos_corner
        if needed < near:
            cam.SetClippingRange(max(needed, far * 1e-7), far)
    return pl


def _distance_to_mesh(poly: pv.PolyData, point: np.ndarray) -> float:
    locator = vtkStaticCellLocator()
    locator.SetDataSet(poly)
    locator.BuildLocator()
    closest = [0.0, 0.0, 0.0]
    cell, sub, dist2 = reference(0), reference(0), reference(0.0)
    locator.FindClosestPoint(list(point), closest, cell, sub, dist2)
    return float(dist2) ** 0.5


def _actor(poly: pv.PolyData) -> tuple[vtkActor, vtkOpenGLPolyDataMapper]:
    mapper = vtkOpenGLPolyDataMapper()
    mapper.SetInputData(poly)
    mapper.ScalarVisibilityOff()
    actor = vtkActor()
    actor.SetMapper(mapper)
    prop = actor.GetProperty()
    prop.LightingOff()
    prop.SetInterpolationToFlat()
    prop.SetOpacity(1.0)
    return actor, mapper


def _render_framebuffer(pl: pv.Plotter, poly: pv.PolyData) -> tuple[np.ndarray, ...]:
    actor, mapper = _actor(poly)
    points = vtkDataObject.FIELD_ASSOCIATION_POINTS
    for name in ("ml_position", "ml_normal", "ml_id"):
        mapper.MapDataArrayToVertexAttribute(name, name, points, -1)
    sp = actor.GetShaderProperty()
    sp.AddVertexShaderReplacement("//VTK::Normal::Dec", True, _VS_DEC, False)
    sp.AddVertexShaderReplacement("//VTK::Normal::Impl", True, _VS_IMPL, False)
    sp.AddFragmentShaderReplacement("//VTK::Normal::Dec", True, _FS_DEC, False)
    sp.AddFragmentShaderReplacement("//VTK::Light::Impl", True, _FS_IMPL, False)
    uniforms = sp.GetFragmentCustomUniforms()
    # VTK keeps blending on for opaque geometry; with it, alpha = id + 1 would scale the
    # colour. The mapper fires UpdateShaderEvent right before drawing: disable it there.
    state = pl.ren_win.GetState()
    mapper.AddObserver(vtkCommand.UpdateShaderEvent, lambda *_: state.vtkglDisable(_GL_BLEND))
    pl.renderer.AddActor(actor)

    fbp = vtkFramebufferPass()
    fbp.SetColorFormat(vtkTextureObject.Float32)
    fbp.SetDepthFormat(vtkTextureObject.Float32)
    fbp.SetDelegatePass(vtkRenderStepsPass())
    pl.renderer.SetPass(fbp)
    w, h = pl.window_size
    out = []
    try:
        for channel in (0, 1):
            uniforms.SetUniformi("mlChannel", channel)
            pl.ren_win.Render()
            pbo = fbp.GetColorTexture().Download()
            # Download() hands its caller a reference the wrapper also holds.
            if pbo.GetReferenceCount() > 1:
                pbo.UnRegister(None)
            rgba = np.empty((h, w, 4), np.float32)
            if not pbo.Download2D(VTK_FLOAT, rgba, [w, h], 4, [0, 0]):
                raise RuntimeError("reading back the float framebuffer failed")
            del pbo
            out.append(rgba[::-1])  # VTK rows run bottom-up
    finally:
        fbp.ReleaseGraphicsResources(pl.ren_win)
        pl.renderer.SetPass(None)
    ids = np.rint(out[0][..., 3]).astype(np.int32)
    ids -= 1
    return out[0][..., :3], out[1][..., :3], ids


def _render_value_pass(pl: pv.Plotter, poly: pv.PolyData) -> tuple[np.ndarray, ...]:
    actor, _ = _actor(poly)
    pl.renderer.AddActor(actor)
    vp = vtkValuePass()
    passes = vtkRenderPassCollection()
    passes.AddItem(vp)
    seq = vtkSequencePass()
    seq.SetPasses(passes)
    cam_pass = vtkCameraPass()
    cam_pass.SetDelegatePass(seq)
    pl.renderer.SetPass(cam_pass)
    w, h = pl.window_size
    planes = {}
    try:
        for name, n_comp in (("ml_position", 3), ("ml_normal", 3), ("ml_id", 1)):
            for c in range(n_comp):
                vp.SetInputArrayToProcess(VTK_SCALAR_MODE_USE_POINT_FIELD_DATA, name)
                vp.SetInputComponentToProcess(c)
                pl.ren_win.Render()
                values = vtk_to_numpy(vp.GetFloatImageDataArray(pl.renderer))
                planes[name, c] = values.reshape(h, w)[::-1].copy()
    finally:
        cam_pass.ReleaseGraphicsResources(pl.ren_win)
        pl.renderer.SetPass(None)
    position = np.stack([planes["ml_position", c] for c in range(3)], axis=-1)
    normal = np.stack([planes["ml_normal", c] for c in range(3)], axis=-1)
    ids = np.rint(np.nan_to_num(planes["ml_id", 0], nan=0.0)).astype(np.int32)  # NaN: background
    ids -= 1
    return position, normal, ids


def _check_supersample(supersample: object, camera: Camera) -> int:
    if isinstance(supersample, bool) or not isinstance(supersample, (int, np.integer)):
        raise TypeError(f"supersample must be an int >= 1, got {type(supersample).__name__}")
    w, h = camera.resolution
    if not 1 <= supersample <= MAX_SUPERSAMPLE:
        raise ValueError(f"supersample must be in [1, {MAX_SUPERSAMPLE}], got {supersample}")
    if max(w, h) * supersample > MAX_SIDE:
        raise ValueError(
            f"supersample={supersample} at {w}x{h} needs a {w * supersample}x{h * supersample} "
            f"G-buffer; sides are limited to {MAX_SIDE} pixels"
        )
    return int(supersample)


def rasterize(
    scene: Scene, camera: Camera, *, method: str = "framebuffer", supersample: int = 1
) -> GBuffer:
    """Rasterize ``scene`` as seen by ``camera`` into a :class:`~manylights.records.GBuffer`.

    Parameters
    ----------
    scene : Scene
        At least one mesh.
    camera : Camera
        Its ``resolution`` gives the G-buffer's ``(W, H)``.
    method : {"framebuffer", "value_pass"}, keyword-only
        ``"framebuffer"`` (2 renders into an RGBA32F target) or ``vtkValuePass`` (7 renders);
        both give the same buffers.
    supersample : int, keyword-only, default 1
        ``k`` samples per pixel side: the G-buffer is ``k·W × k·H``, samples at the
        centres of a regular ``k × k`` grid in each pixel. Shade it, then bring the image
        back to ``W × H`` with :func:`manylights.io.image.resolve` (``ml.resolve``) for
        anti-aliased silhouettes at about ``k²`` times the shading cost.

    Returns
    -------
    GBuffer
        float32 world-space ``position`` and raw interpolated (not renormalized) ``normal``,
        ``material_id`` exact (``-1`` background, where position and normal are NaN),
        ``eye = camera.position``. Row 0 is the top of the image. One sample per pixel
        (sub-pixel) centre, no MSAA (it would blend ids at silhouettes). Back faces are
        rendered as they are: normals are not flipped towards the eye.

    Raises
    ------
    TypeError
        If ``scene`` or ``camera`` has the wrong type, or ``supersample`` is not an int.
    ValueError
        For an empty scene, an unknown ``method``, or ``supersample`` outside
        ``[1, 8]`` or making a side longer than 16384 pixels.

    Examples
    --------
    >>> import pyvista as pv
    >>> from manylights.scene import Camera, Scene
    >>> from manylights.raster import rasterize
    >>> scene = Scene()
    >>> _ = scene.add_mesh(pv.Sphere(radius=1.0), material=2)
    >>> gb = rasterize(scene, Camera((0, 0, 5), (0, 0, 0), resolution=(64, 48)))
    >>> gb.shape, int(gb.material_id[24, 32]), int(gb.material_id[0, 0])
    ((48, 64), 2, -1)
    >>> rasterize(scene, Camera((0, 0, 5), (0, 0, 0), resolution=(64, 48)), supersample=2).shape
    (96, 128)
    """
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a manylights.scene.Scene, got {type(scene).__name__}")
    if not isinstance(camera, Camera):
        raise TypeError(f"camera must be a manylights.scene.Camera, got {type(camera).__name__}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    k = _check_supersample(supersample, camera)
    if len(scene) == 0:
        raise ValueError("scene is empty: add meshes with Scene.add_mesh before rasterizing")
    if k > 1:
        w, h = camera.resolution
        camera = Camera(
            camera.position,
            camera.focal_point,
            camera.view_up,
            camera.view_angle,
            resolution=(w * k, h * k),
        )
    poly = scene.merged()
    pl = _plotter(camera, poly)
    try:
        render = _render_framebuffer if method == "framebuffer" else _render_value_pass
        position, normal, ids = render(pl, poly)
    finally:
        pl.close()
    if ids.shape != camera.resolution[::-1]:
        raise RuntimeError(f"render window gave {ids.shape[::-1]} pixels, not {camera.resolution}")
    bg = (ids < 0)[..., None]
    position = np.where(bg, np.float32(np.nan), position)
    normal = np.where(bg, np.float32(np.nan), normal)
    return GBuffer(position, normal, ids, eye=camera.position)
