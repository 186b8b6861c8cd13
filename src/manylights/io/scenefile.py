"""Scene files (TOML or JSON) for ``manylights render SCENE``.

Layout (paths are relative to the scene file)::

    [camera]                      # required
    position = [0, 2, 6]
    focal_point = [0, 0, 0]
    view_up = [0, 1, 0]           # optional
    view_angle = 30               # optional, vertical, degrees
    resolution = [640, 480]       # optional

    [[materials]]                 # one table per material id, in order; all four keys
    ambient = [0.1, 0.1, 0.1]
    diffuse = [0.8, 0.2, 0.2]
    specular = [0.5, 0.5, 0.5]
    shininess = 32

    [[meshes]]
    path = "bunny.ply"            # PLY, OBJ, STL, VTK/VTP, glTF: anything pyvista.read opens
    material = 0                  # optional, default 0
    smooth = true                 # optional: false = flat facet normals
    normals = "auto"              # optional: auto | given | compute
    feature_angle = 30            # optional: computed normals split above this (degrees)
    scale = 2.0                   # optional: a number or [sx, sy, sz]
    rotate = [0, 90, 0]           # optional: degrees about x, then y, then z (fixed axes)
    # rotate = {axis = [0, 1, 0], angle = 90}   # or an axis and an angle
    translate = [0, 1, 0]         # optional
    transform = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]  # optional

    [lights]
    attenuation = "inverse_square"  # optional: none | inverse_square | windowed
    d_min = 1e-4                    # optional
    file = "lights.npy"  # (N, 7..9): x y z w r g b [intensity [radius]]  — or inline:
    # position = [[0, 3, 0, 1]]
    # color = [[1, 1, 1]]
    # intensity = [1.0]             # optional
    # radius = [2.0]                # windowed only

    [render]                      # all optional; command-line flags override them
    method = "lightcuts"          # brute | tiled | clustered | auto | lightcuts | stochastic
    options = {error_threshold = 0.01}   # the method's options
    supersample = 2               # anti-aliasing samples per pixel side (1 = off)
    filter = "box"                # box | tent
    exposure = 0.0                # PNG exposure in stops
    ambient_light = [0.1, 0.1, 0.1]
    background = [0, 0, 0]
    specular = "blinn-phong"
    precision = "float32"
    output = "out/scene.png"      # an .exr is written beside it as well

A mesh is placed by ``transform · translate · rotate · scale`` (scale first, ``transform``
last, as a VTK actor's scale, orientation, position and then its user matrix); normals
follow by the inverse transpose. ``[animation]`` is read by ``manylights.batch``; this
module keeps its table as it is (:attr:`SceneFile.animation`).

Everything is checked strictly: unknown keys anywhere are refused with the valid ones
listed, inline lights next to ``file =`` are refused, booleans must be booleans. Every
error names the file and the key.
"""

from __future__ import annotations

import difflib
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..conventions import PRECISIONS, SPECULARS
from ..records import Lights, Materials
from ..transforms import check_affine, compose, rotation_about_axis, rotation_xyz
from ..validation import as_float_array, as_rgb
from .inputfiles import check_input_file, light_table_columns, load_npy_table

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

TOP_KEYS = ("camera", "materials", "meshes", "lights", "render", "animation")
CAMERA_KEYS = ("position", "focal_point", "view_up", "view_angle", "resolution")
MATERIAL_KEYS = ("ambient", "diffuse", "specular", "shininess")
MESH_KEYS = (
    "path", "material", "smooth", "normals", "feature_angle",
    "scale", "rotate", "translate", "transform",
)  # fmt: skip
LIGHT_KEYS = ("attenuation", "d_min", "file", "position", "color", "intensity", "radius")
INLINE_LIGHT_KEYS = ("position", "color", "intensity", "radius")
#: [render] keys passed to :func:`manylights.shade` as they are (SceneFile.render).
SHADE_KEYS = ("ambient_light", "background", "specular", "precision")
RENDER_KEYS = (*SHADE_KEYS, "output", "method", "options", "supersample", "filter", "exposure")


@dataclass
class SceneFile:
    """A parsed scene file: everything ``render`` needs.

    ``render`` holds the :func:`manylights.shade` keywords of ``[render]`` and ``output``
    (resolved against the file's folder); the other ``[render]`` keys have their own
    fields (``None`` where the file does not set them).
    """

    scene: object
    camera: object
    materials: Materials
    lights: Lights
    render: dict = field(default_factory=dict)
    method: str | None = None
    options: dict = field(default_factory=dict)
    supersample: int | None = None
    filter: str | None = None
    exposure: float | None = None
    animation: dict | None = None


class SceneFileError(ValueError):
    """A scene file that cannot be used; the message names the file and key."""


def _load_dict(path: Path) -> dict:
    if not path.exists():
        raise FileNotFoundError(f"scene file not found: {str(path)!r}")
    check_input_file(path, "scene file")
    if path.suffix.lower() not in (".toml", ".json"):
        raise SceneFileError(f"{path}: scene files must end in .toml or .json")
    text = path.read_text(encoding="utf-8", errors="replace")
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise SceneFileError(f"{path}: not valid {path.suffix[1:].upper()}: {exc}") from exc
    if not isinstance(data, dict):
        raise SceneFileError(f"{path}: the top level must be a table, got {type(data).__name__}")
    return data


def _check_keys(path: Path, where: str, table: dict, valid: tuple[str, ...]) -> None:
    unknown = [k for k in table if k not in valid]
    if unknown:
        hints = [
            f"{k!r} → {close[0]!r}?"
            for k in unknown
            if (close := difflib.get_close_matches(k, valid, n=1, cutoff=0.6))
        ]
        raise SceneFileError(
            f"{path}: {where} has unknown keys {sorted(unknown)}"
            + (f" (did you mean {', '.join(hints)})" if hints else "")
            + f"; valid keys: {', '.join(valid)}"
        )


def _section(path: Path, data: dict, key: str, kind: type, required: bool = True):
    if key not in data:
        if required:
            close = difflib.get_close_matches(key, [k for k in data if k not in TOP_KEYS], n=1)
            hint = f" (found unknown key [{close[0]}]: a typo?)" if close else ""
            raise SceneFileError(f"{path}: missing required key [{key}]{hint}")
        return kind()
    value = data[key]
    if not isinstance(value, kind):
        raise SceneFileError(
            f"{path}: [{key}] must be a {'table' if kind is dict else 'list of tables'}"
            f", got {type(value).__name__}"
        )
    if kind is list and not all(isinstance(v, dict) for v in value):
        raise SceneFileError(f"{path}: [[{key}]] must be a list of tables")
    return value


def _wrap(path: Path, key: str, fn, *args, **kwargs):
    """Call ``fn`` and re-raise its ValueError/TypeError with the file and key named."""
    try:
        return fn(*args, **kwargs)
    except (ValueError, TypeError) as exc:
        raise SceneFileError(f"{path}: {key}: {exc}") from exc


def _typed(path: Path, where: str, value: object, kind: type | tuple, what: str):
    """``value`` if it has ``kind`` (bool is no int here), else a SceneFileError."""
    kinds = kind if isinstance(kind, tuple) else (kind,)
    ok = isinstance(value, kinds) and (bool in kinds or not isinstance(value, bool))
    if not ok:
        raise SceneFileError(f"{path}: {where} must be {what}, got {value!r}")
    return value


def _refuse_bools(path: Path, where: str, table: dict, allowed: tuple[str, ...] = ()) -> None:
    """Numbers must be numbers: ``true``/``false`` anywhere in ``table``'s values (outside
    the ``allowed`` keys) is refused rather than read as 1/0."""

    def has_bool(v: object) -> bool:
        return isinstance(v, bool) or (isinstance(v, list) and any(has_bool(x) for x in v))

    for key, value in table.items():
        if key not in allowed and has_bool(value):
            raise SceneFileError(
                f"{path}: {where}.{key} must be numbers or text, not true/false: {value!r}"
            )


def _lights(path: Path, spec: dict) -> Lights:
    _check_keys(path, "[lights]", spec, LIGHT_KEYS)
    _refuse_bools(path, "lights", spec)
    kw = {k: spec[k] for k in ("attenuation", "d_min") if k in spec}
    if "file" in spec:
        inline = [k for k in INLINE_LIGHT_KEYS if k in spec]
        if inline:
            raise SceneFileError(
                f"{path}: [lights] has both file = ... and inline {inline}; give one or the other"
            )
        name = _typed(path, "lights.file", spec["file"], str, "a path string")
        lf = path.parent / name
        if not lf.exists():
            raise FileNotFoundError(f"{path}: lights.file: {str(lf)!r} not found")
        table = _wrap(path, "lights.file", load_npy_table, lf, "lights file")
        kw.update(_wrap(path, "lights.file", light_table_columns, table, lf.name))
    else:
        kw.update({k: spec[k] for k in INLINE_LIGHT_KEYS if k in spec})
        if "position" not in kw or "color" not in kw:
            raise SceneFileError(f"{path}: [lights] needs either file = ... or position and color")
    return _wrap(path, "[lights]", Lights, **kw)


def _placement(path: Path, where: str, m: dict) -> np.ndarray | None:
    """The mesh's 4×4 ``transform · T · R · S`` or None if it has none of those keys."""
    if not any(k in m for k in ("scale", "rotate", "translate", "transform")):
        return None
    rotation = None
    if "rotate" in m:
        rot = m["rotate"]
        if isinstance(rot, dict):
            _check_keys(path, f"{where}.rotate", rot, ("axis", "angle"))
            if set(rot) != {"axis", "angle"}:
                raise SceneFileError(f"{path}: {where}.rotate needs both axis and angle")
            angle = rot["angle"]
            rotation = _wrap(path, f"{where}.rotate", rotation_about_axis, rot["axis"], angle)
        elif isinstance(rot, list):
            rotation = _wrap(path, f"{where}.rotate", rotation_xyz, rot)
        else:
            raise SceneFileError(
                f"{path}: {where}.rotate must be [rx, ry, rz] degrees or "
                f"{{axis = [x, y, z], angle = degrees}}, got {rot!r}"
            )
    for k in ("scale", "translate"):
        if k in m and (isinstance(m[k], (bool, str)) or m[k] is None):
            raise SceneFileError(f"{path}: {where}.{k} must be numbers, got {m[k]!r}")
    trs = _wrap(path, where, compose, m.get("translate"), rotation, m.get("scale"))
    if "transform" in m:
        matrix = _wrap(path, f"{where}.transform", check_affine, m["transform"])
        trs = matrix @ trs
    return trs


def _meshes(path: Path, data: dict, n_materials: int):
    from ..scene import Scene

    scene = Scene()
    meshes = _section(path, data, "meshes", list)
    if not meshes:
        raise SceneFileError(f"{path}: [[meshes]] needs at least one mesh")
    for i, m in enumerate(meshes):
        where = f"meshes[{i}]"
        _check_keys(path, where, m, MESH_KEYS)
        _refuse_bools(path, where, m, allowed=("smooth", "rotate"))
        if isinstance(m.get("rotate"), dict):
            _refuse_bools(path, f"{where}.rotate", m["rotate"])
        elif "rotate" in m:
            _refuse_bools(path, where, {"rotate": m["rotate"]})
        if "path" not in m:
            raise SceneFileError(f"{path}: {where} is missing key 'path'")
        mesh_path = path.parent / _typed(path, f"{where}.path", m["path"], str, "a path string")
        if not mesh_path.exists():
            raise FileNotFoundError(f"{path}: {where}.path: {str(mesh_path)!r} not found")
        mat = m.get("material", 0)
        if isinstance(mat, bool) or not isinstance(mat, int) or not 0 <= mat < n_materials:
            raise SceneFileError(
                f"{path}: {where}.material must be an integer in [0, {n_materials}), got {mat!r}"
            )
        kw = {
            "smooth": _typed(path, f"{where}.smooth", m.get("smooth", True), bool, "true or false")
        }
        if "normals" in m:
            kw["normals"] = _typed(path, f"{where}.normals", m["normals"], str, "a string")
        if "feature_angle" in m:
            kw["feature_angle"] = _typed(
                path, f"{where}.feature_angle", m["feature_angle"], (int, float), "degrees"
            )
        kw["transform"] = _placement(path, where, m)
        _wrap(path, where, scene.add_mesh, str(mesh_path), material=mat, **kw)
    return scene


def _render(path: Path, spec: dict) -> dict:
    """``[render]`` validated; values as given, ``output`` resolved against the file."""
    _check_keys(path, "[render]", spec, RENDER_KEYS)
    _refuse_bools(path, "[render]", spec, allowed=("options",))
    out = dict(spec)
    for key in ("ambient_light", "background"):
        if key in out:
            out[key] = tuple(_wrap(path, f"[render] {key}", as_rgb, key, out[key]).tolist())
    from ..methods import names  # the registry (imports the kernels' modules: lazily)

    for key, valid in (("specular", SPECULARS), ("precision", PRECISIONS), ("method", names())):
        if key in out and out[key] not in valid:
            raise SceneFileError(
                f"{path}: [render] {key} = {out[key]!r} is not one of {', '.join(valid)}"
            )
    if "filter" in out and out["filter"] not in ("box", "tent"):
        raise SceneFileError(f"{path}: [render] filter = {out['filter']!r} is not box or tent")
    if "supersample" in out:
        k = _typed(path, "[render] supersample", out["supersample"], int, "an integer >= 1")
        if not 1 <= k <= 8:
            raise SceneFileError(f"{path}: [render] supersample must be in [1, 8], got {k}")
    if "exposure" in out:
        e = _typed(path, "[render] exposure", out["exposure"], (int, float), "a number")
        _wrap(path, "[render] exposure", as_float_array, "exposure", e, ())
    if "options" in out:
        opts = _typed(path, "[render] options", out["options"], dict, "a table")
        if "method" not in out:
            raise SceneFileError(f"{path}: [render] options = ... needs method = ...")
        _wrap(path, "[render] options", check_method_options, out["method"], opts)
    if "output" in out:
        out["output"] = str(
            path.parent / _typed(path, "[render] output", out["output"], str, "a path")
        )
        if Path(out["output"]).suffix.lower() not in (".png", ".exr"):
            raise SceneFileError(f"{path}: [render] output must end in .png or .exr")
    return out


def check_method_options(method: str, options: dict) -> None:
    """TypeError if ``method`` has no option named like a key of ``options``."""
    from .. import shading  # noqa: F401  (registers "brute")
    from ..methods import get, resolve_options

    resolve_options(get(method), options)


def load_scene_file(path: str | Path) -> SceneFile:
    """Parse and validate a scene file (see the module docstring for its layout).

    Raises
    ------
    FileNotFoundError
        The scene file, a mesh file or the lights file does not exist.
    SceneFileError
        (a ``ValueError``) anything else wrong, naming the file and the key.
    """
    from ..scene import Camera

    path = Path(path)
    data = _load_dict(path)
    for key in ("camera", "materials", "meshes", "lights"):
        _section(path, data, key, list if key in ("materials", "meshes") else dict)
    _check_keys(path, "the top level", data, TOP_KEYS)
    cam = _section(path, data, "camera", dict)
    _check_keys(path, "[camera]", cam, CAMERA_KEYS)
    _refuse_bools(path, "camera", cam)
    camera = _wrap(path, "[camera]", Camera, **cam)
    mats = _section(path, data, "materials", list)
    if not mats:
        raise SceneFileError(f"{path}: [[materials]] needs at least one material")
    for i, m in enumerate(mats):
        _check_keys(path, f"materials[{i}]", m, MATERIAL_KEYS)
        _refuse_bools(path, f"materials[{i}]", m)
        for k in MATERIAL_KEYS:
            if k not in m:
                raise SceneFileError(f"{path}: materials[{i}] is missing key {k!r}")
    cols = {k: [m[k] for m in mats] for k in MATERIAL_KEYS}
    materials = _wrap(path, "[[materials]]", Materials, **cols)
    scene = _meshes(path, data, len(materials))
    lights = _lights(path, _section(path, data, "lights", dict))
    render = _render(path, _section(path, data, "render", dict, required=False))
    animation = data.get("animation")
    return SceneFile(
        scene,
        camera,
        materials,
        lights,
        render={k: render[k] for k in (*SHADE_KEYS, "output") if k in render},
        method=render.get("method"),
        options=dict(render.get("options", {})),
        supersample=render.get("supersample"),
        filter=render.get("filter"),
        exposure=None if "exposure" not in render else float(render["exposure"]),
        animation=animation,
    )
