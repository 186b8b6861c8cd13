"""G-buffer EXR files: one multi-channel EXR per G-buffer, plus the eye as metadata.

Layout written by :func:`write_gbuffer_exr` (single part, scanline, ZIP = lossless):

* ``P.X P.Y P.Z`` — world-space position, 32-bit float.
* ``N.X N.Y N.Z`` — world-space normal, 32-bit float.
* ``material_id`` — 32-bit FLOAT holding the integer id exactly; ``-1`` = background.
  Float, not UINT, because that is what other tools write and read for id passes
  (Blender's ``IndexMA``/``IndexOB``, Nuke, Cryptomatte-free pipelines): a viewer or
  compositor sees the real id, and -1 needs no offset. Every integer with
  ``|id| <= 2**24`` is exact in float32; larger ids raise ``ValueError`` on write.
* ``manylights:eye`` (string) — the eye as three ``repr``-formatted float64 numbers,
  which round-trip exactly (OpenImageIO's EXR writer drops double-typed attributes).
  ``manylights:eye_v3f`` (float vector) repeats it, rounded, for other tools.

:func:`read_gbuffer_exr` reads these and the G-buffers of other renderers (Blender,
Mitsuba 3, ...): channel names in :mod:`manylights.io.exr_channels`, background rules and
normal clean-up in :mod:`manylights.io.exr_pixels`. It returns arrays, not a
:class:`~manylights.records.GBuffer` (``GBuffer.from_exr`` wraps it), so this module
does not import the records. EXR stores channels sorted by name; they are always looked
up by name.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt
import OpenImageIO as oiio

from ..validation import as_float_array
from .exr_channels import ChannelMap, find_channels
from .exr_pixels import FAR_DEPTH, background_mask, background_rules, clean_normals
from .files import atomic_write
from .image import write_oiio

#: Channel names written, in the order given to OpenImageIO.
CHANNELS: tuple[str, ...] = ("P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z", "material_id")
#: Metadata attribute holding the exact float64 eye (a string of three reprs).
EYE_ATTRIBUTE = "manylights:eye"
#: Metadata attribute holding the eye rounded to float32 (a v3f), for other tools.
EYE_V3F_ATTRIBUTE = "manylights:eye_v3f"
#: The standard OpenEXR header attribute (an M44f) other renderers store the camera in.
WORLD_TO_CAMERA = "worldToCamera"
#: Largest material id stored exactly in a float32 channel.
MAX_MATERIAL_ID = 2**24
#: Default largest display or data window read (pixels): 8K UHD (7680 x 4320) fits. A
#: header can claim any size in a few bytes; this refuses it before anything is allocated.
MAX_PIXELS = 2**25
_RULE_TEXT = {
    "nan": "non-finite position",
    "id": "id < 0",
    "object_index": "id = 0",
    "alpha": "alpha = 0",
    "depth": f"depth >= {FAR_DEPTH:g} or <= 0",
    "zero": "position and normal all 0",
}


@dataclass(frozen=True)
class ExrReport:
    """What :func:`read_gbuffer_exr` found and did (``GBuffer.exr_report``)."""

    path: str
    channels: dict[str, object]  # kind -> channel name(s) read
    eye_source: str  # "eye=", "worldToCamera", "manylights:eye" or "manylights:eye_v3f"
    id_mapping: str
    background_rules: dict[str, int] = field(default_factory=dict)  # rule -> pixels
    background_pixels: int = 0
    outside_data_window: int = 0
    normals_rescaled: int = 0  # foreground normals rescaled to unit length
    unlit_pixels: int = 0  # foreground pixels with a zero normal (ambient only)

    @property
    def background_source(self) -> str:
        """One line: each rule applied, its channel and how many pixels it marked."""
        parts = []
        for rule, count in self.background_rules.items():
            chan = {k: k for k in ("id", "object_index", "alpha", "depth")}
            names = self.channels.get(chan.get(rule, "position"))
            where = f" ({names})" if isinstance(names, str) else ""
            parts.append(f"{_RULE_TEXT[rule]}{where}: {count}")
        if self.outside_data_window:
            parts.append(f"outside the data window: {self.outside_data_window}")
        return "; ".join(parts) + f" -> {self.background_pixels} background pixels"


@dataclass(frozen=True)
class ExrGBuffer:
    """The arrays read from a G-buffer EXR; ``GBuffer.from_exr`` validates them once."""

    position: np.ndarray  # (H, W, 3) float32
    normal: np.ndarray  # (H, W, 3) float32
    material_id: np.ndarray  # (H, W) int32, -1 = background
    eye: np.ndarray  # (3,) float64
    report: ExrReport

    @property
    def shape(self) -> tuple[int, int]:
        return self.material_id.shape  # type: ignore[return-value]

    @property
    def foreground(self) -> np.ndarray:
        return self.material_id >= 0


def write_gbuffer_exr(gbuffer: object, path: str | os.PathLike[str]) -> None:
    """Write ``gbuffer`` to one multi-channel EXR (see the module docstring for the layout).

    Parameters
    ----------
    gbuffer : GBuffer
        (Or any object with the same ``position``, ``normal``, ``material_id``, ``eye``
        and ``foreground``; this module does not import the records.)
    path : str or path-like
        Destination, must end in ``.exr``. The parent directory is created if
        missing; the write is atomic (temporary file + :func:`os.replace`).

    Notes
    -----
    Positions and normals are stored as float32: a float64 G-buffer is rounded to
    float32, a float32 one round-trips bit-exactly (NaN/Inf background values
    included). Ids and the float64 eye always round-trip exactly.

    Raises
    ------
    TypeError
        ``gbuffer`` is not a :class:`~manylights.records.GBuffer`.
    ValueError
        ``path`` does not end in ``.exr``; a material id exceeds ``2**24``; a
        foreground position/normal overflows float32.
    OSError
        OpenImageIO could not write the file.

    Examples
    --------
    >>> import os, tempfile, numpy as np
    >>> from manylights import GBuffer
    >>> from manylights.io.exr import write_gbuffer_exr
    >>> p = np.zeros((2, 3, 3), np.float32); n = np.tile(np.float32([0, 0, 1]), (2, 3, 1))
    >>> gb = GBuffer(p, n, [[0, 1, -1], [2, 0, -1]], eye=(0.1, 0.2, 5.0))
    >>> path = os.path.join(tempfile.mkdtemp(), "gb.exr")
    >>> write_gbuffer_exr(gb, path)
    >>> back = GBuffer.from_exr(path)
    >>> back.material_id.tolist(), back.eye.tolist()
    ([[0, 1, -1], [2, 0, -1]], [0.1, 0.2, 5.0])
    """
    if not all(
        hasattr(gbuffer, a) for a in ("position", "normal", "material_id", "eye", "foreground")
    ):
        raise TypeError(f"gbuffer must be a GBuffer, got {type(gbuffer).__name__}")
    final = os.fspath(path)
    if Path(final).suffix.lower() != ".exr":
        raise ValueError(f"G-buffer path must end in .exr, got {final!r}")
    ids = np.asarray(gbuffer.material_id)
    if ids.max() > MAX_MATERIAL_ID:
        raise ValueError(
            f"material_id {int(ids.max())} exceeds {MAX_MATERIAL_ID} (2**24), the largest id "
            "a float32 EXR channel stores exactly"
        )
    fg = gbuffer.foreground
    planes = []
    for name in ("position", "normal"):
        with np.errstate(over="ignore"):
            a32 = getattr(gbuffer, name).astype(np.float32)
        if not np.all(np.isfinite(a32[fg])):
            raise ValueError(f"gbuffer.{name} overflows float32 at foreground pixels")
        planes.append(a32)
    pixels = np.concatenate([*planes, ids.astype(np.float32)[..., None]], axis=2)
    eye = gbuffer.eye
    attrs = {
        "compression": "zip",
        EYE_ATTRIBUTE: " ".join(repr(float(v)) for v in eye),
        EYE_V3F_ATTRIBUTE: ("vector", tuple(float(np.float32(v)) for v in eye)),
        "Software": "manylights",
    }
    atomic_write(final, lambda tmp: write_oiio(tmp, final, pixels, CHANNELS, attrs))


def _check_max_pixels(max_pixels: object) -> int:
    if isinstance(max_pixels, bool) or not isinstance(max_pixels, (int, np.integer)):
        raise TypeError(f"max_pixels must be an integer, got {max_pixels!r}")
    if max_pixels < 1:
        raise ValueError(f"max_pixels must be >= 1, got {max_pixels!r}")
    return int(max_pixels)


def _check_size(name: str, spec: oiio.ImageSpec, max_pixels: int) -> None:
    """Refuse windows beyond ``max_pixels`` before anything is allocated."""
    for what, w, h in (
        ("display window", spec.full_width, spec.full_height),
        ("data window", spec.width, spec.height),
    ):
        if w * h > max_pixels:
            size = os.path.getsize(name)
            raise ValueError(
                f"G-buffer EXR {name!r} ({size:,} bytes) has a {what} of {w} x {h} = "
                f"{w * h:,} pixels, more than max_pixels={max_pixels:,}; pass a larger "
                "max_pixels= to read it (about 30 bytes per pixel)"
            )
        if w < 1 or h < 1:
            raise ValueError(f"G-buffer EXR {name!r} has an empty {what} ({w} x {h})")


def _read_channels(
    inp: oiio.ImageInput, name: str, names: list[str], wanted: list[str], native: bool = False
) -> np.ndarray:
    """``(h, w, len(wanted))`` of the data window; one read per run of adjacent channels."""
    spec = inp.spec()
    idx = [names.index(c) for c in wanted]
    out = np.empty((spec.height, spec.width, len(idx)), np.float64 if native else np.float32)
    for k, i in enumerate(idx):
        if k and idx[k - 1] == i - 1 and not native:
            continue  # read with the run it belongs to
        j = k
        while j + 1 < len(idx) and idx[j + 1] == idx[j] + 1 and not native:
            j += 1
        fmt = spec.channelformat(i) if native else oiio.FLOAT
        data = inp.read_image(0, 0, i, idx[j] + 1, fmt)
        if data is None:
            raise ValueError(
                f"cannot read G-buffer EXR {name!r} (corrupt or truncated?): {inp.geterror()}"
            )
        out[..., k : j + 1] = np.asarray(data).reshape(spec.height, spec.width, j + 1 - k)
    return out


def _eye_from_world_to_camera(name: str, values: object) -> np.ndarray:
    """The camera position of a ``worldToCamera`` matrix, either vector convention."""
    m = np.asarray(values, np.float64).reshape(4, 4)
    if not np.all(np.isfinite(m)) or abs(np.linalg.det(m)) < 1e-30:
        raise ValueError(f"{name!r}: {WORLD_TO_CAMERA} {m.tolist()} is not invertible")
    inv = np.linalg.inv(m)
    if np.allclose(m[:3, 3], 0) and m[3, 3] != 0:  # OpenEXR/Imath: row vectors, p * M
        return inv[3, :3] / inv[3, 3]
    if np.allclose(m[3, :3], 0) and m[3, 3] != 0:  # column vectors, M @ p (transposed)
        return inv[:3, 3] / inv[3, 3]
    raise ValueError(f"{name!r}: {WORLD_TO_CAMERA} {m.tolist()} is not an affine transform")


def _file_eye(name: str, spec: oiio.ImageSpec) -> tuple[np.ndarray | None, str]:
    """The eye the file states, and from where: worldToCamera, then manylights' own."""
    matrix = spec.getattribute(WORLD_TO_CAMERA)
    if matrix is not None:
        return _eye_from_world_to_camera(name, matrix), WORLD_TO_CAMERA
    text = spec.getattribute(EYE_ATTRIBUTE)
    if text is not None:
        try:
            values = [float(v) for v in str(text).split()]
        except ValueError:
            values = []
        if len(values) != 3:
            raise ValueError(
                f"{name!r}: malformed {EYE_ATTRIBUTE} metadata {text!r}; expected three numbers"
            )
        return np.array(values), EYE_ATTRIBUTE
    vec = spec.getattribute(EYE_V3F_ATTRIBUTE)
    if vec is not None and len(vec) == 3:
        return np.array([float(v) for v in vec]), EYE_V3F_ATTRIBUTE
    return None, ""


def _material_ids(name: str, chmap: ChannelMap, raw: np.ndarray) -> np.ndarray:
    """Material ids from the id channel's values (see ``GBuffer.from_exr``)."""
    low = 0 if chmap.shape_index else -1
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(raw) | (raw != np.round(raw)) | (raw < low) | (raw > 2**31 - 1)
    if np.any(bad):
        r, c = (int(i) for i in np.argwhere(bad)[0])
        hint = (
            " (a filtered id pass? render ids with a box filter and 1 sample per pixel, or "
            "pass channels={'id': None})"
            if np.any(np.isfinite(raw) & (raw != np.round(raw)))
            else ""
        )
        raise ValueError(
            f"{name!r}: id channel {chmap.id!r} must hold integers >= {low}, got "
            f"{float(raw[r, c])!r} at row {r}, column {c} ({int(bad.sum())} bad pixels){hint}"
        )
    return raw - 1 if chmap.shape_index else raw


def _first_bad(name: str, kind: str, array: np.ndarray, foreground: np.ndarray) -> None:
    bad = foreground & ~np.all(np.isfinite(array), axis=2)
    if np.any(bad):
        r, c = (int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"{name!r}: invalid G-buffer: {kind} contains NaN or Inf at foreground pixels "
            f"({int(bad.sum())}, first at row {r}, column {c})"
        )


def read_gbuffer_exr(
    path: str | os.PathLike[str],
    *,
    eye: npt.ArrayLike | None = None,
    layer: str | None = None,
    channels: dict | None = None,
    background: object = "auto",
    max_pixels: int = MAX_PIXELS,
) -> ExrGBuffer:
    """Read the arrays of a G-buffer EXR; :meth:`GBuffer.from_exr` is the public entry.

    Takes the arguments of :meth:`~manylights.records.GBuffer.from_exr` (documented
    there) and returns an :class:`ExrGBuffer` (arrays plus the :class:`ExrReport`).
    """
    name = os.fspath(path)
    max_pixels = _check_max_pixels(max_pixels)
    if not os.path.exists(name):
        raise FileNotFoundError(2, "G-buffer EXR file not found", name)
    if os.path.isdir(name):
        raise ValueError(f"G-buffer EXR {name!r} is a directory, not an EXR file")
    user_eye = None if eye is None else as_float_array("eye", eye, (3,))
    inp = oiio.ImageInput.open(name)
    if inp is None:
        raise ValueError(
            f"cannot read G-buffer EXR {name!r} (not an image, corrupt or "
            f"truncated?): {oiio.geterror()}"
        )
    try:
        return _read(inp, name, user_eye, layer, channels, background, max_pixels)
    finally:
        inp.close()


def _read(inp, name, user_eye, layer, channels, background, max_pixels) -> ExrGBuffer:
    spec = inp.spec()
    if spec.deep or spec.depth != 1:
        raise ValueError(f"{name!r} is a deep or volume image; G-buffers must be flat 2-D")
    _check_size(name, spec, max_pixels)
    names = list(spec.channelnames)
    generator = str(spec.getattribute("generatedBy") or "")
    chmap = find_channels(name, names, layer=layer, channels=channels, generator=generator)
    rules = background_rules(name, chmap, background)
    if user_eye is None:
        file_eye, eye_source = _file_eye(name, spec)
    else:
        file_eye, eye_source = user_eye, "eye="  # the file's own eye is not even parsed
    if file_eye is None:
        raise ValueError(
            f"{name!r} has no eye metadata ({EYE_ATTRIBUTE}); pass eye=(x, y, z), the "
            f"camera position of the render (the file has no {WORLD_TO_CAMERA} header "
            "attribute either: Blender and Mitsuba store no camera)"
        )

    pos = _read_channels(inp, name, names, list(chmap.position))
    nrm = _read_channels(inp, name, names, list(chmap.normal))
    if chmap.id is None:
        ids = np.zeros(pos.shape[:2])
        id_mapping = "material 0 everywhere (no id channel)"
    else:
        raw = _read_channels(inp, name, names, [chmap.id], native=True)[..., 0]
        ids = _material_ids(name, chmap, raw)
        id_mapping = f"material_id = {chmap.id}" + (" - 1" if chmap.shape_index else "")
    scalars = {}
    for kind in ("depth", "alpha", "object_index"):
        chan = getattr(chmap, kind) if kind != "object_index" or kind in rules else None
        scalars[kind] = None if chan is None else _read_channels(inp, name, names, [chan])[..., 0]
    background_px, counts = background_mask(rules, pos, nrm, ids, **scalars)
    ids[background_px] = -1
    fg = ids >= 0
    _first_bad(name, "position", pos, fg)
    _first_bad(name, "normal", nrm, fg)
    rescaled = 0
    if not chmap.own_format:
        nrm, rescaled, _ = clean_normals(nrm, fg)
    unlit = int(np.sum(fg & np.all(nrm == 0, axis=2)))

    # Paste the data window into the display window (they are usually equal).
    full_h, full_w = spec.full_height, spec.full_width
    position = np.full((full_h, full_w, 3), np.nan, np.float32)
    normal = np.full((full_h, full_w, 3), np.nan, np.float32)
    material_id = np.full((full_h, full_w), -1, np.int32)
    y0, x0 = spec.y - spec.full_y, spec.x - spec.full_x
    ys = slice(max(y0, 0), max(min(y0 + spec.height, full_h), y0, 0))
    xs = slice(max(x0, 0), max(min(x0 + spec.width, full_w), x0, 0))
    src = (slice(ys.start - y0, ys.stop - y0), slice(xs.start - x0, xs.stop - x0))
    position[ys, xs] = pos[src]
    normal[ys, xs] = nrm[src]
    material_id[ys, xs] = ids[src]
    used = {"position": chmap.position, "normal": chmap.normal}
    used.update({k: getattr(chmap, k) for k in ("id", "depth", "alpha") if getattr(chmap, k)})
    if "object_index" in rules:
        used["object_index"] = chmap.object_index
    report = ExrReport(
        path=name,
        channels=used,
        eye_source=eye_source,
        id_mapping=id_mapping,
        background_rules=counts,
        background_pixels=int(np.sum(material_id < 0)),
        outside_data_window=full_h * full_w - (ys.stop - ys.start) * (xs.stop - xs.start),
        normals_rescaled=rescaled,
        unlit_pixels=unlit,
    )
    return ExrGBuffer(position, normal, material_id, np.asarray(file_eye, np.float64), report)
