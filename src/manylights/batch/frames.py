"""``render_frames``: frames of a scene file's ``[animation]``, one output file per frame."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from . import manifest, options
from .inputs import file_hash, record_hash, scene_hash
from .runner import BatchSummary, Failure, Task, run_tasks
from .tasks import frame_task

#: Samples per pixel side when neither the call nor the scene file says (as ``render``).
DEFAULT_SUPERSAMPLE = 2
FILTERS = ("box", "tent")


def check_frames(frames, animation) -> list[int]:
    """``None`` (the animation's ``frames``), a range or an iterable of ints >= 0 → list."""
    if frames is None:
        frames = animation.frame_range()
    if isinstance(frames, (str, bytes)) or not isinstance(frames, Iterable):
        raise TypeError(
            f"frames must be a range or an iterable of ints, got {type(frames).__name__}"
        )
    out = list(frames)
    bad = [f for f in out if not isinstance(f, (int, np.integer)) or isinstance(f, bool) or f < 0]
    if bad:
        raise ValueError(f"frames must be integers >= 0, got {bad[:5]!r}")
    if not out:
        raise ValueError("frames is empty: nothing to render")
    if len(set(out)) != len(out):
        raise ValueError("frames has repeated frame numbers")
    return [int(f) for f in out]


def render_frames(
    scene,
    frames,
    out_dir,
    *,
    client=None,
    retries: int = 2,
    progress: bool | None = None,
    suffix: str = ".exr",
    exposure: float | None = None,
    resolution: tuple[int, int] | None = None,
    supersample: int | None = None,
    filter: str | None = None,
    **shade_options,
) -> BatchSummary:
    """Rasterize and shade frames of a scene file's ``[animation]``; skip current outputs.

    Parameters
    ----------
    scene : str or path
        A scene file (:mod:`manylights.io.scenefile`); its ``[animation]`` table (see
        :mod:`manylights.batch.animation`) moves the camera and names per-frame lights.
        Workers read it, its meshes and lights files by the same path (a shared folder).
    frames : range, iterable of int, or None
        Frame numbers (``range(0, 240)``); ``None`` takes ``[animation] frames``.
    out_dir : path
        Outputs ``{scene stem}.{frame:04d}{suffix}``, each with a manifest entry beside it.
    client : distributed.Client, optional
        Run on this Dask cluster; ``None`` runs in this process, without Dask.
    retries, progress, suffix
        As for :func:`manylights.batch.relight`.
    exposure, supersample, filter : optional
        As ``manylights render`` does them: default the scene file's ``[render]`` values,
        else 0 stops, 2x2 samples per pixel and the ``"box"`` filter
        (:func:`manylights.io.image.resolve`).
    resolution : (W, H), optional
        Overrides ``[camera] resolution``.
    **shade_options
        Passed to :func:`manylights.shade`, over the scene file's ``[render]`` method,
        options and shade keywords.

    Each frame is what ``manylights render SCENE`` gives for that frame's camera and lights.

    Returns
    -------
    BatchSummary
    """
    from ..io.scenefile import load_scene_file
    from .animation import parse_animation

    if not isinstance(scene, (str, os.PathLike)):
        raise TypeError(f"scene must be the path of a scene file, got {type(scene).__name__}")
    path = Path(scene).resolve()
    sf = load_scene_file(path)
    anim = parse_animation(sf.animation, sf.camera, path)
    frame_list = check_frames(frames, anim)
    render = {k: v for k, v in sf.render.items() if k != "output"}
    if sf.method is not None:
        render.update(method=sf.method, **sf.options)
    if "method" in shade_options and shade_options["method"] != render.get("method"):
        render = {k: v for k, v in render.items() if k not in sf.options}  # another method's
    shade_opts = options.check_shade_options({**render, **shade_options}, sf.materials)
    if exposure is None:
        exposure = sf.exposure if sf.exposure is not None else 0.0
    output_opts = options.check_output_options(suffix, exposure)
    output_opts["supersample"] = supersample or sf.supersample or DEFAULT_SUPERSAMPLE
    output_opts["filter"] = filter or sf.filter or "box"
    if output_opts["filter"] not in FILTERS:
        raise ValueError(f"filter must be one of {FILTERS}, got {output_opts['filter']!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    shared: dict = {"materials": sf.materials, "lights": sf.lights}
    base_inputs = {
        "scene": {"path": str(path), "hash": scene_hash(sf.scene)},
        "materials": {"hash": record_hash(sf.materials), "materials": len(sf.materials)},
    }
    scene_lights = {"hash": record_hash(sf.lights), "lights": len(sf.lights)}
    tasks, failures = [], []
    for frame in frame_list:
        output = out / f"{path.stem}.{frame:04d}{suffix}"
        cam = anim.camera(frame, resolution)
        camera = {
            "position": cam.position,
            "focal_point": cam.focal_point,
            "view_up": cam.view_up,
            "view_angle": cam.view_angle,
            "resolution": list(cam.resolution),
        }
        lights_file = anim.lights_path(frame)
        if lights_file is None:
            lights_input, lights_key = scene_lights, "lights"
        else:
            lights_input = {
                "path": str(lights_file),
                "attenuation": sf.lights.attenuation,
                "d_min": sf.lights.d_min,
            }
            lights_key = None
            try:
                lights_input["hash"] = file_hash(lights_file)
            except OSError as exc:
                inputs = {**base_inputs, "lights": lights_input}
                error = f"lights file of frame {frame} not readable: {exc}"
                failures.append(Failure(output.name, inputs, error, 0))
                continue
        inputs = {**base_inputs, "lights": lights_input}
        ident = options.identity(
            "frame", inputs, shade_opts, output_opts, camera=manifest.canonical(camera)
        )
        key = manifest.identity_key(ident)
        spec = {
            "key": key,
            "identity": ident,
            "inputs": inputs,
            "camera": manifest.canonical(camera),
            "frame": frame,
            "shade": shade_opts,
            "output": str(output),
            "exposure": output_opts["exposure"],
            "supersample": output_opts["supersample"],
            "filter": output_opts["filter"],
        }
        tasks.append(Task(output.name, output, key, frame_task, spec, lights_key, "materials"))
    return run_tasks(
        tasks,
        shared,
        client=client,
        retries=retries,
        progress=progress,
        desc="frames",
        failures=failures,
    )
