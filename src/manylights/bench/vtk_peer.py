"""The pyvista/VTK forward-rendering peer: the same meshes and lights through ``add_light``.

What a user would do instead of manylights: put the lights in a pyvista scene and render.
Measured end to end per frame (render + read-back of the 8-bit image), with the first
frame, which compiles VTK's shader for that light count, timed separately. Both grow
with the light count (the shader unrolls a loop over the lights), so the peer runs only
up to the light count that fits the time budget and says where it stopped.

VTK's lighting model is not manylights' model, so its image is not comparable with the
float64 reference as an "error": Phong (``R·V``) not Blinn-Phong; attenuation
``1 / (a + b·d + c·d²)`` set to ``(0, 0, 1)`` (no ``d_min`` clamp); ambient
``Ka · AmbientColor`` (set to ``Ca ⊙ A`` here, with ambient/diffuse/specular colours set
separately, since ``SetColor`` would tint all three with one colour); the result clamped
to [0, 1] and rounded to 8 bits. :func:`model_check` compares it where the models do
match: against the reference with ``specular="phong"``, clamped and quantized the same way,
at interior foreground pixels the reference does not clamp.
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

import numpy as np  # noqa: E402

from .. import reference  # noqa: E402
from ..pixels import select_pixels  # noqa: E402
from ..records import Lights  # noqa: E402
from . import accuracy  # noqa: E402
from .scenes import BenchScene  # noqa: E402

#: Before a first measurement: a frame ≈ 0.02 s + 2.5 ms per light (160×120, demo scene).
NOMINAL_FRAME = (0.02, 2.5e-3)
#: The first frame (shader compile) grew faster than linearly here: 0.1–0.4 s at 1–10
#: lights, 2 s at 50, ~6 s at 100, ~30 s at 256; modelled as FIRST_BASE + k · n^1.5
#: (nominal k = FIRST_K; after a measurement, k is refitted to it).
FIRST_BASE, FIRST_K, FIRST_EXPONENT = 0.1, 0.006, 1.5
MODEL_NOTE = (
    "VTK model differs (Phong, 1/d² without d_min, 8-bit clamp): its error "
    "against the Blinn-Phong reference is a model mismatch, not an accuracy; "
    "see model_check for the comparison where the models match"
)


def predict(n_lights: int, history: list[tuple[int, float, float]]) -> tuple[float, float]:
    """Predicted ``(first_frame_s, frame_s)`` at ``n_lights`` from the last measured
    ``(n, first_s, frame_s)``: first frame ``FIRST_BASE + k·n^1.5`` with ``k`` fitted to it,
    frames ∝ n (before any measurement: the nominal costs)."""
    if not history:
        return (
            FIRST_BASE + FIRST_K * n_lights**FIRST_EXPONENT,
            NOMINAL_FRAME[0] + NOMINAL_FRAME[1] * n_lights,
        )
    n0, first0, frame0 = history[-1]
    k = max(first0 - FIRST_BASE, 0.0) / max(n0, 1) ** FIRST_EXPONENT
    first = max(FIRST_BASE + k * n_lights**FIRST_EXPONENT, first0)
    return first, frame0 * max(n_lights / max(n0, 1), 1.0)


def _plotter(scene: BenchScene, lights: Lights):
    import pyvista as pv
    from vtkmodules.vtkRenderingCore import vtkActor, vtkPolyDataMapper

    cam = scene.camera
    w, h = cam.resolution
    pl = pv.Plotter(off_screen=True, window_size=(w, h), lighting="none")
    pl.disable_anti_aliasing()
    pl.ren_win.SetMultiSamples(0)
    pl.set_background(scene.background)
    ren = pl.renderer
    ren.SetTwoSidedLighting(False)
    poly = scene.mesh_scene.merged()
    tris = poly.regular_faces
    tri_mat = np.rint(poly.point_data["ml_id"][tris[:, 0]]).astype(int) - 1
    mats, amb = scene.materials, np.asarray(scene.ambient_light)
    for m in np.unique(tri_mat):
        sub = pv.PolyData.from_regular_faces(poly.points, tris[tri_mat == m])
        sub.point_data["Normals"] = poly.point_data["ml_normal"]
        sub.point_data.active_normals_name = "Normals"
        mapper = vtkPolyDataMapper()
        mapper.SetInputData(sub)
        mapper.ScalarVisibilityOff()
        actor = vtkActor()
        actor.SetMapper(mapper)
        prop = actor.GetProperty()
        prop.SetInterpolationToPhong()
        prop.SetAmbientColor(*(mats.ambient[m] * amb))
        prop.SetDiffuseColor(*mats.diffuse[m])
        prop.SetSpecularColor(*mats.specular[m])
        prop.SetAmbient(1.0)
        prop.SetDiffuse(1.0)
        prop.SetSpecular(1.0)
        prop.SetSpecularPower(float(mats.shininess[m]))
        ren.AddActor(actor)
    for pos, rad in zip(lights.position, lights.radiance, strict=True):
        peak = float(rad.max()) or 1.0
        if pos[3] == 1:
            light = pv.Light(
                position=tuple(pos[:3]),
                color=tuple(rad / peak),
                intensity=peak,
                positional=True,
                cone_angle=180.0,
                attenuation_values=(0, 0, 1),
            )
        else:  # xyz points towards the light: it shines from xyz towards the origin
            light = pv.Light(
                position=tuple(pos[:3]),
                focal_point=(0, 0, 0),
                color=tuple(rad / peak),
                intensity=peak,
            )
        pl.add_light(light)
    c = ren.GetActiveCamera()
    c.SetPosition(*cam.position)
    c.SetFocalPoint(*cam.focal_point)
    c.SetViewUp(*cam.view_up)
    c.SetViewAngle(cam.view_angle)
    c.UseHorizontalViewAngleOff()
    c.OrthogonalizeViewUp()
    ren.ResetCameraClippingRange(*poly.bounds)
    pl.camera_set = True  # else pyvista resets the camera on the first render
    return pl


def render(
    scene: BenchScene, lights: Lights, *, min_time_s: float, budget_s: float, max_repeats: int = 10
) -> tuple[np.ndarray, dict]:
    """Render ``scene`` with ``lights`` in VTK; time setup, first frame and frames.

    Returns
    -------
    image : (H, W, 3) float64
        The 8-bit frame divided by 255.
    timing : dict
        ``setup_s``, ``first_frame_s`` (includes the shader compile) and ``frames`` (s).
    """
    t0 = time.perf_counter()
    pl = _plotter(scene, lights)
    try:
        setup = time.perf_counter() - t0
        t0 = time.perf_counter()
        img = pl.screenshot(return_img=True)
        first = time.perf_counter() - t0
        frames: list[float] = []
        start = time.perf_counter()
        while len(frames) < max_repeats:
            if frames and (
                sum(frames) >= min_time_s
                or time.perf_counter() - start + frames[-1] + first > budget_s
            ):
                break
            t0 = time.perf_counter()
            pl.render()
            img = pl.screenshot(return_img=True)
            frames.append(time.perf_counter() - t0)
    finally:
        pl.close()
    return np.asarray(img[..., :3], np.float64) / 255.0, {
        "setup_s": setup,
        "first_frame_s": first,
        "frames": frames,
    }


def model_check(
    vtk_image: np.ndarray, phong_truth: np.ndarray, pixels: np.ndarray, interior: np.ndarray
) -> dict:
    """Compare VTK with the reference where the models match (see the module docstring).

    Parameters
    ----------
    vtk_image : (H, W, 3) float
        :func:`render`'s image.
    phong_truth : (k, 3) float64
        The reference with ``specular="phong"`` at flat pixel indices ``pixels``.
    pixels : (k,) int ndarray
    interior : (H*W,) bool ndarray
        Foreground pixels whose 3×3 neighbourhood is foreground (no silhouette).

    Returns
    -------
    dict
        ``against``, ``pixels`` (compared), ``rel_rmse``, ``max_abs_8bit`` (levels),
        ``frac_within_1_level``, ``note``.
    """
    keep = interior[pixels] & np.all(phong_truth < 1.0, axis=1)
    ref8 = np.round(np.clip(phong_truth[keep], 0, 1) * 255) / 255
    got = vtk_image.reshape(-1, 3)[pixels[keep]]
    diff = np.abs(got - ref8) * 255
    denom = float(np.sum(ref8**2))
    return {
        "against": "reference, specular='phong', clamped to [0, 1], 8-bit",
        "pixels": int(keep.sum()),
        "rel_rmse": float(np.sqrt(np.sum((got - ref8) ** 2) / denom)) if denom > 0 else None,
        "max_abs_8bit": float(diff.max()) if diff.size else None,
        "frac_within_1_level": float(np.mean(diff <= 1.0)) if diff.size else None,
        "note": "interior foreground pixels where the reference is below 1 in every channel",
    }


def interior_mask(foreground_2d: np.ndarray) -> np.ndarray:
    """Flat mask of foreground pixels whose 8 neighbours are foreground too."""
    fg = np.pad(foreground_2d, 1, constant_values=False)
    h, w = foreground_2d.shape
    ok = np.ones((h, w), bool)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            ok &= fg[dy : dy + h, dx : dx + w]
    return ok.reshape(-1)


class VTKPeer:
    """The VTK peer over a sweep: per scene, resolution and placement it remembers the
    measured ``(n, first_frame_s, frame_s)`` and, once stopped, why.

    Parameters
    ----------
    cfg : manylights.bench.sweep.BenchConfig
    """

    def __init__(self, cfg) -> None:
        self.cfg = cfg
        self.history: dict[tuple, list[tuple[int, float, float]]] = {}
        self.stopped: dict[tuple, str] = {}

    def run_group(self, group, rec: dict) -> dict:
        """Render ``group``'s scene and lights (or skip, with the reason) and fill ``rec``.

        ``group`` is a :class:`manylights.bench.groups.Group`; ``rec`` the run record with
        ``status="skipped"``, returned updated.
        """
        cfg, scene, lights = self.cfg, group.scene, group.lights
        n = len(lights)
        h, w = scene.gbuffer.shape
        hist_key = (scene.name, w, h, group.placement)
        if scene.mesh_scene is None:
            rec["reason"] = "synthetic G-buffer: no meshes to forward-render"
            return rec
        if cfg.vtk_resolutions is not None and (w, h) not in cfg.vtk_resolutions:
            rec["reason"] = f"VTK runs at {cfg.to_json()['vtk_resolutions']} in this preset"
            return rec
        if hist_key in self.stopped:
            rec["reason"] = self.stopped[hist_key]
            return rec
        history = self.history.setdefault(hist_key, [])
        first, frame = predict(n, history)
        if first + frame > cfg.budget_s:
            last = history[-1][0] if history else None
            why = (
                f"stopped: VTK forward rendering is impractical here from {n} lights on "
                f"(predicted first frame {first:,.1f} s incl. shader compile + frame "
                f"{frame:,.2f} s > --budget-s {cfg.budget_s:g}"
                + (f"; last measured at {last} lights)" if last else ")")
            )
            self.stopped[hist_key] = why
            rec["reason"] = why
            return rec
        try:
            img, t = render(
                scene,
                lights,
                min_time_s=cfg.min_time_s,
                budget_s=cfg.budget_s,
                max_repeats=cfg.max_repeats,
            )
        except Exception as exc:  # noqa: BLE001 - e.g. too many lights for the GL driver
            rec.update(status="failed", reason=f"{type(exc).__name__}: {exc}")
            self.stopped[hist_key] = f"stopped after a failure at {n} lights: {exc}"
            return rec
        frames = t["frames"] or [t["first_frame_s"]]
        stat = {"median": float(np.median(frames)), "min": min(frames), "max": max(frames)}
        history.append((n, t["first_frame_s"], stat["median"]))
        rec.update(
            status="ok",
            timing={
                "repeats": len(t["frames"]),
                "first_call_s": t["setup_s"] + t["first_frame_s"],
                "build_s": None,
                "total_s": stat,
                "kernel_s": stat,
                "upload_s": None,
                "download_s": None,
                "setup_s": t["setup_s"],
                "first_frame_s": t["first_frame_s"],
                "note": "end to end per frame: VTK render (raster + lighting) + 8-bit read-back",
            },
        )
        rec["pixel_lights_per_s"] = scene.foreground.size * n / stat["median"]
        flat = img.reshape(-1, 3)
        if not group.pixels.size:
            return rec
        rec["accuracy"] = {
            **accuracy.compare(flat[group.pixels], group.truth, subset=group.subset, seed=cfg.seed),
            "comparable": False,
            "note": MODEL_NOTE,
        }
        phong_gb = select_pixels(scene.gbuffer, group.pixels)
        phong = reference.shade(
            phong_gb, lights, scene.materials, specular="phong", **scene.shade_kwargs
        ).reshape(-1, 3)
        rec["model_check"] = model_check(
            img, phong, group.pixels, interior_mask(scene.gbuffer.foreground)
        )
        return rec
