"""The batch's tasks: pure functions from inputs to one output file and its manifest entry.

They run in the driver (``client=None``) or in a Dask worker process; everything they need
comes in their arguments (a ``spec`` dict of plain values, plus the light set and materials,
which Dask scatters to each worker once). A task re-checks the content hash of each file it
reads against the one the driver planned with, writes its image to a temporary name beside
the output and renames it into place (:func:`os.replace`, so the output is whole or absent),
then writes the manifest entry the same way, and returns that entry.

One OpenCL context per process (:func:`manylights.shade` caches it); a process-wide lock
keeps a worker with several threads from shading two images at once (PoCL already uses the
process's share of the cores). Light trees are cached by :mod:`manylights.lighttree` per
:class:`~manylights.records.Lights` object: a scattered light set is one object per worker,
so each worker builds a set's tree once. Scenes of frame tasks are cached per process.
"""

from __future__ import annotations

import os
import socket
import threading
import time
from datetime import datetime, timezone
from pathlib import Path

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

from ..io.image import resolve, write_image  # noqa: E402
from ..records import GBuffer, Lights, Materials  # noqa: E402
from ..shading import shade  # noqa: E402
from . import manifest  # noqa: E402
from .inputs import file_hash, load_lights, scene_hash  # noqa: E402

#: One shade (or rasterize) at a time per process.
PROCESS_LOCK = threading.Lock()
#: Scenes loaded by this process, by content hash (a few at most).
SCENE_CACHE: dict[str, object] = {}
SCENE_CACHE_SIZE = 2
#: ``shade`` statistics worth keeping in the manifest (numbers, flags, short strings).
STAT_TYPES = (int, float, bool, str)


def check_unchanged(path: str, expected: str, what: str) -> None:
    """Raise if ``path`` no longer has the content hash the batch was planned with."""
    actual = file_hash(path)
    if actual != expected:
        raise RuntimeError(
            f"{what} {path!r} changed since the batch was planned (content hash "
            f"{expected[:12]}… is now {actual[:12]}…); run the batch again"
        )


def write_output(path: Path, radiance, *, exposure: float) -> dict:
    """Write the image (atomically: :func:`write_image`); return its ``{"size", "mtime_ns"}``."""
    write_image(path, radiance, exposure=exposure)
    return manifest.stat_fields(path)


def shade_and_write(spec: dict, gbuffer: GBuffer, lights: Lights, materials: Materials) -> dict:
    """Shade ``gbuffer``, resolve ``spec["supersample"]``, write the output and its entry."""
    timings = dict(spec.get("timings_before", {}))
    stats: dict = {}
    t0 = time.perf_counter()
    with PROCESS_LOCK:
        radiance = shade(gbuffer, lights, materials, stats=stats, progress=False, **spec["shade"])
    timings["shade_s"] = time.perf_counter() - t0
    k = spec.get("supersample", 1)
    if k > 1:  # anti-aliasing: k x k samples per pixel, filtered down
        t0 = time.perf_counter()
        radiance = resolve(radiance, k, filter=spec["filter"])
        timings["resolve_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    output = Path(spec["output"])
    written = write_output(output, radiance, exposure=spec["exposure"])
    timings["write_s"] = time.perf_counter() - t0
    entry = {
        "key": spec["key"],
        "identity": spec["identity"],
        "inputs": spec["inputs"],
        "method": spec["shade"].get("method", "brute"),
        "pixel_lights": int(gbuffer.foreground.sum()) * len(lights),
        "lights": len(lights),
        "samples": list(gbuffer.shape),
        "timings": timings,
        "stats": {k: v for k, v in stats.items() if isinstance(v, STAT_TYPES)},
        "output": written,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    manifest.write_entry(output, entry)
    return entry


def relight_task(spec: dict, lights: Lights, materials: Materials) -> dict:
    """Read one G-buffer EXR, shade it under ``lights``, write the output (see module doc)."""
    t0 = time.perf_counter()
    gb_input = spec["inputs"]["gbuffer"]
    check_unchanged(gb_input["path"], gb_input["hash"], "G-buffer")
    gbuffer = GBuffer.from_exr(gb_input["path"])
    spec = {**spec, "timings_before": {"read_s": time.perf_counter() - t0}}
    return shade_and_write(spec, gbuffer, lights, materials)


def cached_scene(path: str, expected_hash: str):
    """The scene of scene file ``path`` (loaded once per process and content hash)."""
    from ..io.scenefile import load_scene_file

    if expected_hash not in SCENE_CACHE:
        scene = load_scene_file(path).scene
        actual = scene_hash(scene)
        if actual != expected_hash:
            raise RuntimeError(
                f"scene file {path!r} (or a mesh it names) changed since the batch was "
                f"planned (geometry hash {expected_hash[:12]}… is now {actual[:12]}…)"
            )
        while len(SCENE_CACHE) >= SCENE_CACHE_SIZE:
            SCENE_CACHE.pop(next(iter(SCENE_CACHE)))
        SCENE_CACHE[expected_hash] = scene
    return SCENE_CACHE[expected_hash]


def frame_task(spec: dict, lights: Lights | None, materials: Materials) -> dict:
    """Rasterize one frame of a scene file, shade it, write the output (see module doc).

    ``lights`` is the scene's light set, or None when the frame has a lights file of its own
    (``spec["inputs"]["lights"]``, read here with the scene's attenuation).
    """
    from ..raster import rasterize
    from ..scene import Camera

    t0 = time.perf_counter()
    scene = cached_scene(spec["inputs"]["scene"]["path"], spec["inputs"]["scene"]["hash"])
    if lights is None:
        lf = spec["inputs"]["lights"]
        check_unchanged(lf["path"], lf["hash"], "lights file")
        lights = load_lights(lf["path"], attenuation=lf["attenuation"], d_min=lf["d_min"])
    t1 = time.perf_counter()
    camera = Camera(**spec["camera"])
    with PROCESS_LOCK:
        gbuffer = rasterize(scene, camera, supersample=spec["supersample"])
    timings = {"read_s": t1 - t0, "raster_s": time.perf_counter() - t1}
    return shade_and_write({**spec, "timings_before": timings}, gbuffer, lights, materials)
