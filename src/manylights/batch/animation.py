"""A scene file's ``[animation]`` table: a camera path and per-frame light sets.

Either an orbit::

    [animation]
    frames = [0, 240]                     # optional default range: start, stop (exclusive)
    lights = "lights/l_{frame:04d}.npy"   # optional: one light table per frame (.npy,
                                          # x y z w r g b [intensity [radius]]), relative to
                                          # the scene file; [lights] gives attenuation, d_min
    [animation.orbit]
    period = 240                          # frames per turn (negative: the other way round)
    center = [0, 0, 0]                    # optional, default [camera] focal_point
    axis = [0, 1, 0]                      # optional, default [camera] view_up
    start_frame = 0                       # optional: the frame at the [camera] position

or camera keyframes, linearly interpolated (held before the first and after the last)::

    [[animation.keyframes]]
    frame = 0
    position = [0, 2, 6]                  # each of position, focal_point, view_up and
    focal_point = [0, 0, 0]               # view_angle is optional: missing ones keep the
    [[animation.keyframes]]               # previous keyframe's (the first: [camera]'s)
    frame = 120
    position = [6, 2, 0]

Neither: the camera stays where ``[camera]`` puts it (animate the lights only). Unknown
keys are errors; every error names the scene file and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..scene import Camera

ANIMATION_KEYS = ("frames", "lights", "orbit", "keyframes")
ORBIT_KEYS = ("period", "center", "axis", "start_frame")
CAMERA_FIELDS = ("position", "focal_point", "view_up", "view_angle")
KEYFRAME_KEYS = ("frame", *CAMERA_FIELDS)


class AnimationError(ValueError):
    """An ``[animation]`` table that cannot be used; the message names the file and key."""


def is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def is_real(value: object) -> bool:
    return isinstance(value, (int, float, np.number)) and not isinstance(value, bool)


@dataclass(frozen=True)
class Orbit:
    """The camera turns about ``axis`` through ``center``, one turn per ``period`` frames."""

    center: np.ndarray
    axis: np.ndarray
    period: float
    start_frame: float


@dataclass(frozen=True)
class Animation:
    """Cameras and light files per frame (see the module docstring)."""

    camera0: Camera
    source: Path
    orbit: Orbit | None = None
    keyframes: tuple[dict, ...] = ()
    lights: str | None = None
    frames: tuple[int, int] | None = None

    def camera(self, frame: int, resolution: tuple[int, int] | None = None) -> Camera:
        """The camera of ``frame`` (at ``resolution`` if given, else ``[camera]``'s)."""
        c = self.camera0
        res = resolution or c.resolution
        fields = dict(
            zip(CAMERA_FIELDS, (c.position, c.focal_point, c.view_up, c.view_angle), strict=True)
        )
        if self.orbit is not None:
            o = self.orbit
            angle = 2 * math.pi * (frame - o.start_frame) / o.period
            fields["position"] = o.center + rotate(c.position - o.center, o.axis, angle)
            fields["focal_point"] = o.center
            fields["view_up"] = rotate(c.view_up, o.axis, angle)
        elif self.keyframes:
            fields.update(interpolate(self.keyframes, frame))
        try:
            return Camera(**fields, resolution=res)
        except ValueError as exc:
            raise AnimationError(
                f"{self.source}: [animation] camera at frame {frame}: {exc}"
            ) from None

    def lights_path(self, frame: int) -> Path | None:
        """The lights file of ``frame``, or None when the scene's ``[lights]`` hold."""
        if self.lights is None:
            return None
        return self.source.parent / self.lights.format(frame=frame)

    def frame_range(self) -> range:
        if self.frames is None:
            raise AnimationError(
                f"{self.source}: [animation] has no frames = [start, stop]; give the frames "
                "to render (e.g. --frames 0:240)"
            )
        return range(*self.frames)


def rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation of ``v`` about the unit ``axis`` by ``angle`` radians."""
    c, s = math.cos(angle), math.sin(angle)
    return v * c + np.cross(axis, v) * s + axis * float(np.dot(axis, v)) * (1 - c)


def interpolate(keyframes: tuple[dict, ...], frame: int) -> dict:
    """Camera fields at ``frame``: linear between keyframes, held outside them."""
    if frame <= keyframes[0]["frame"]:
        return {k: keyframes[0][k] for k in CAMERA_FIELDS}
    for a, b in zip(keyframes[:-1], keyframes[1:], strict=True):
        if frame <= b["frame"]:
            t = (frame - a["frame"]) / (b["frame"] - a["frame"])
            return {k: a[k] + (b[k] - a[k]) * t for k in CAMERA_FIELDS}
    return {k: keyframes[-1][k] for k in CAMERA_FIELDS}


def vector(source: Path, key: str, value: object) -> np.ndarray:
    a = np.asarray(value, dtype=object)
    if a.shape != (3,) or not all(is_real(v) and math.isfinite(v) for v in a):
        raise AnimationError(f"{source}: {key} must be 3 finite numbers, got {value!r}")
    return a.astype(np.float64)


def check_keys(source: Path, key: str, table: object, allowed: tuple[str, ...]) -> dict:
    if not isinstance(table, dict):
        raise AnimationError(f"{source}: {key} must be a table, got {type(table).__name__}")
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise AnimationError(f"{source}: {key} has unknown keys {unknown}; allowed: {allowed}")
    return table


def parse_orbit(source: Path, table: object, camera: Camera) -> Orbit:
    t = check_keys(source, "[animation.orbit]", table, ORBIT_KEYS)
    if "period" not in t:
        raise AnimationError(f"{source}: [animation.orbit] needs period (frames per turn)")
    period = t["period"]
    if not is_real(period) or not math.isfinite(period) or period == 0:
        raise AnimationError(
            f"{source}: animation.orbit.period must be a non-zero number, got {period!r}"
        )
    center = vector(source, "animation.orbit.center", t.get("center", camera.focal_point))
    axis = vector(source, "animation.orbit.axis", t.get("axis", camera.view_up))
    norm = np.linalg.norm(axis)
    if norm == 0:
        raise AnimationError(f"{source}: animation.orbit.axis must be non-zero")
    start = t.get("start_frame", 0)
    if not is_real(start) or not math.isfinite(start):
        raise AnimationError(
            f"{source}: animation.orbit.start_frame must be a number, got {start!r}"
        )
    return Orbit(center, axis / norm, float(period), float(start))


def parse_keyframes(source: Path, tables: object, camera: Camera) -> tuple[dict, ...]:
    if not isinstance(tables, list) or not tables:
        raise AnimationError(
            f"{source}: [[animation.keyframes]] must be a non-empty list of tables"
        )
    previous = {
        "position": camera.position,
        "focal_point": camera.focal_point,
        "view_up": camera.view_up,
        "view_angle": camera.view_angle,
    }
    out = []
    for i, table in enumerate(tables):
        key = f"animation.keyframes[{i}]"
        t = check_keys(source, key, table, KEYFRAME_KEYS)
        if "frame" not in t or not is_int(t["frame"]):
            raise AnimationError(
                f"{source}: {key}.frame must be an integer, got {t.get('frame')!r}"
            )
        if out and t["frame"] <= out[-1]["frame"]:
            raise AnimationError(
                f"{source}: {key}.frame = {t['frame']} must be greater than the previous "
                f"keyframe's {out[-1]['frame']} (keyframes in increasing frame order)"
            )
        frame = {"frame": int(t["frame"])}
        for name in ("position", "focal_point", "view_up"):
            frame[name] = vector(source, f"{key}.{name}", t[name]) if name in t else previous[name]
        angle = t.get("view_angle", previous["view_angle"])
        if not is_real(angle) or not 0 < angle < 180:
            raise AnimationError(f"{source}: {key}.view_angle must be in (0, 180), got {angle!r}")
        frame["view_angle"] = float(angle)
        out.append(frame)
        previous = frame
    return tuple(out)


def parse_lights(source: Path, pattern: object) -> str:
    if not isinstance(pattern, str):
        raise AnimationError(
            f"{source}: animation.lights must be a file pattern such as "
            f"'lights_{{frame:04d}}.npy', got {pattern!r}"
        )
    try:
        first, second = pattern.format(frame=0), pattern.format(frame=1)
    except (KeyError, IndexError, ValueError) as exc:
        raise AnimationError(
            f"{source}: animation.lights = {pattern!r} must use only {{frame}} "
            f"(e.g. 'lights_{{frame:04d}}.npy'): {exc!r}"
        ) from None
    if first == second:
        raise AnimationError(
            f"{source}: animation.lights = {pattern!r} names the same file for every frame; "
            "use {frame}, e.g. 'lights_{frame:04d}.npy'"
        )
    if not first.lower().endswith(".npy"):
        raise AnimationError(f"{source}: animation.lights = {pattern!r} must name .npy files")
    return pattern


def parse_frames(source: Path, value: object) -> tuple[int, int]:
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(is_int(v) for v in value)
        or not 0 <= value[0] < value[1]
    ):
        raise AnimationError(
            f"{source}: animation.frames must be [start, stop] with 0 <= start < stop "
            f"(stop exclusive), got {value!r}"
        )
    return int(value[0]), int(value[1])


def parse_animation(table: object, camera: Camera, source: str | Path) -> Animation:
    """Validate an ``[animation]`` table (None or ``{}``: a still camera, the scene's lights)."""
    source = Path(source)
    if table is None:
        return Animation(camera, source)
    t = check_keys(source, "[animation]", table, ANIMATION_KEYS)
    if "orbit" in t and "keyframes" in t:
        raise AnimationError(
            f"{source}: [animation] has both orbit and keyframes; give one camera path"
        )
    return Animation(
        camera,
        source,
        orbit=parse_orbit(source, t["orbit"], camera) if "orbit" in t else None,
        keyframes=parse_keyframes(source, t["keyframes"], camera) if "keyframes" in t else (),
        lights=parse_lights(source, t["lights"]) if "lights" in t else None,
        frames=parse_frames(source, t["frames"]) if "frames" in t else None,
    )
