"""Scene files (TOML or JSON) for ``manylights render SCENE``.

Layout (paths are relative to the scene file)::

    [camera]                      # required
    position = [0, 2, 6]
    focal_point = [0, 0, 0]
    view_up = [0, 1, 0]           # optional
    view_angle = 30               # optional, vertical, degrees
    resolution = [640, 480]       # optional

    [[materials]]                 # one table per material id, in order
    ambient = [0.1, 0.1, 0.1]
    diffuse = [0.8, 0.2, 0.2]
    specular = [0.5, 0.5, 0.5]
    shininess = 32

    [[meshes]]
    path = "bunny.ply"            # anything pyvista.read opens
    material = 0
    smooth = true                 # optional

    [lights]
    attenuation = "inverse_square"  # optional: none | inverse_square | windowed
    d_min = 1e-4                    # optional
    file = "lights.npy"  # (N, 7..9): x y z w r g b [intensity [radius]]  — or inline:
    position = [[0, 3, 0, 1]]
    color = [[1, 1, 1]]
    intensity = [1.0]               # optional
    radius = [2.0]                  # windowed only

    [render]                      # all optional
    ambient_light = [0.1, 0.1, 0.1]
    background = [0, 0, 0]
    specular = "blinn-phong"
    precision = "float32"
    output = "out/scene.png"      # an .exr is written beside it as well

    [animation]                   # optional: see manylights.batch.animation

Every error names the file and the key.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .records import Lights, Materials

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@dataclass
class SceneFile:
    """A parsed scene file: everything ``render`` needs."""

    scene: object
    camera: object
    materials: Materials
    lights: Lights
    render: dict = field(default_factory=dict)
    #: The raw ``[animation]`` table (parsed by :mod:`manylights.batch.animation`), or None.
    animation: dict | None = None


class SceneFileError(ValueError):
    """A scene file that cannot be used; the message names the file and key."""


def _load_dict(path: Path) -> dict:
    if not path.is_file():
        raise FileNotFoundError(f"scene file not found: {str(path)!r}")
    text = path.read_text()
    try:
        if path.suffix.lower() == ".json":
            return json.loads(text)
        if path.suffix.lower() == ".toml":
            return tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise SceneFileError(f"{path}: not valid {path.suffix[1:].upper()}: {exc}") from exc
    raise SceneFileError(f"{path}: scene files must end in .toml or .json")


def _section(path: Path, data: dict, key: str, kind: type, required: bool = True):
    if key not in data:
        if required:
            raise SceneFileError(f"{path}: missing required key [{key}]")
        return kind()
    value = data[key]
    if not isinstance(value, kind):
        raise SceneFileError(
            f"{path}: [{key}] must be a {'table' if kind is dict else 'list'}"
            f" of tables, got {type(value).__name__}"
        )
    return value


def _wrap(path: Path, key: str, fn, *args, **kwargs):
    """Call ``fn`` and re-raise its ValueError/TypeError with the file and key named."""
    try:
        return fn(*args, **kwargs)
    except (ValueError, TypeError) as exc:
        raise SceneFileError(f"{path}: {key}: {exc}") from exc


def _lights(path: Path, spec: dict) -> Lights:
    kw = {k: spec[k] for k in ("attenuation", "d_min") if k in spec}
    if "file" in spec:
        lf = path.parent / spec["file"]
        if not lf.is_file():
            raise FileNotFoundError(f"{path}: lights.file: {str(lf)!r} not found")
        table = np.load(lf, allow_pickle=False)
        if table.ndim != 2 or not 7 <= table.shape[1] <= 9:
            raise SceneFileError(
                f"{path}: lights.file: {lf.name} must be an (N, 7..9) array "
                f"(x y z w r g b [intensity [radius]]), got {table.shape}"
            )
        kw["position"], kw["color"] = table[:, :4], table[:, 4:7]
        if table.shape[1] >= 8:
            kw["intensity"] = table[:, 7]
        if table.shape[1] == 9:
            kw["radius"] = table[:, 8]
    else:
        for k in ("position", "color", "intensity", "radius"):
            if k in spec:
                kw[k] = spec[k]
        if "position" not in kw or "color" not in kw:
            raise SceneFileError(f"{path}: [lights] needs either file = ... or position and color")
    return _wrap(path, "[lights]", Lights, **kw)


def load_scene_file(path: str | Path) -> SceneFile:
    """Parse and validate a scene file (see the module docstring for its layout)."""
    from .scene import Camera, Scene

    path = Path(path)
    data = _load_dict(path)
    cam = _section(path, data, "camera", dict)
    camera = _wrap(path, "[camera]", Camera, **cam)
    mats = _section(path, data, "materials", list)
    if not mats:
        raise SceneFileError(f"{path}: [[materials]] needs at least one material")
    cols = {}
    for k in ("ambient", "diffuse", "specular", "shininess"):
        for i, m in enumerate(mats):
            if k not in m:
                raise SceneFileError(f"{path}: materials[{i}] is missing key {k!r}")
        cols[k] = [m[k] for m in mats]
    materials = _wrap(path, "[[materials]]", Materials, **cols)
    scene = Scene()
    meshes = _section(path, data, "meshes", list)
    if not meshes:
        raise SceneFileError(f"{path}: [[meshes]] needs at least one mesh")
    for i, m in enumerate(meshes):
        if "path" not in m:
            raise SceneFileError(f"{path}: meshes[{i}] is missing key 'path'")
        mesh_path = path.parent / m["path"]
        if not mesh_path.is_file():
            raise FileNotFoundError(f"{path}: meshes[{i}].path: {str(mesh_path)!r} not found")
        mat = m.get("material", 0)
        if not isinstance(mat, int) or not 0 <= mat < len(materials):
            raise SceneFileError(
                f"{path}: meshes[{i}].material must be an integer in "
                f"[0, {len(materials)}), got {mat!r}"
            )
        _wrap(
            path,
            f"meshes[{i}]",
            scene.add_mesh,
            str(mesh_path),
            material=mat,
            smooth=bool(m.get("smooth", True)),
        )
    lights = _lights(path, _section(path, data, "lights", dict))
    render = dict(_section(path, data, "render", dict, required=False))
    unknown = set(render) - {"ambient_light", "background", "specular", "precision", "output"}
    if unknown:
        raise SceneFileError(f"{path}: [render] has unknown keys {sorted(unknown)}")
    if "output" in render:
        render["output"] = str(path.parent / render["output"])
    animation = _section(path, data, "animation", dict) if "animation" in data else None
    return SceneFile(scene, camera, materials, lights, render, animation)
