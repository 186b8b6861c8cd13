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

EXR stores channels sorted by name; they are always looked up by name.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import numpy.typing as npt
import OpenImageIO as oiio

from .files import atomic_write
from .image import _write_oiio
from .records import GBuffer

#: Channel names written, in the order given to OpenImageIO.
CHANNELS: tuple[str, ...] = ("P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z", "material_id")
#: Metadata attribute holding the exact float64 eye (a string of three reprs).
EYE_ATTRIBUTE = "manylights:eye"
#: Metadata attribute holding the eye rounded to float32 (a v3f), for other tools.
EYE_V3F_ATTRIBUTE = "manylights:eye_v3f"
#: Largest material id stored exactly in a float32 channel.
MAX_MATERIAL_ID = 2**24

_POSITION_PASSES = ("P", "Position")
_NORMAL_PASSES = ("N", "Normal")
_ID_PASSES = ("material_id", "IndexMA", "IndexOB")
_COMPONENTS = (("X", "Y", "Z"), ("x", "y", "z"), ("R", "G", "B"), ("r", "g", "b"))
_EXPECTED = {
    "position": "P.X P.Y P.Z or Position.X/Y/Z",
    "normal": "N.X N.Y N.Z or Normal.X/Y/Z",
}


def write_gbuffer_exr(gbuffer: GBuffer, path: str | os.PathLike[str]) -> None:
    """Write ``gbuffer`` to one multi-channel EXR (see the module docstring for the layout).

    Parameters
    ----------
    gbuffer : GBuffer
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
    >>> from manylights.records import GBuffer
    >>> from manylights.exr import write_gbuffer_exr, read_gbuffer_exr
    >>> p = np.zeros((2, 3, 3), np.float32); n = np.tile(np.float32([0, 0, 1]), (2, 3, 1))
    >>> gb = GBuffer(p, n, [[0, 1, -1], [2, 0, -1]], eye=(0.1, 0.2, 5.0))
    >>> path = os.path.join(tempfile.mkdtemp(), "gb.exr")
    >>> write_gbuffer_exr(gb, path)
    >>> back = read_gbuffer_exr(path)
    >>> back.material_id.tolist(), back.eye.tolist()
    ([[0, 1, -1], [2, 0, -1]], [0.1, 0.2, 5.0])
    """
    if not isinstance(gbuffer, GBuffer):
        raise TypeError(f"gbuffer must be a GBuffer, got {type(gbuffer).__name__}")
    final = os.fspath(path)
    if Path(final).suffix.lower() != ".exr":
        raise ValueError(f"G-buffer path must end in .exr, got {final!r}")
    ids = gbuffer.material_id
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
    atomic_write(final, lambda tmp: _write_oiio(tmp, final, pixels, CHANNELS, attrs))


def _vector_pass(names: list[str], passes: tuple[str, ...]) -> dict[str, list[int]]:
    """``{layer: [ix, iy, iz]}`` for every ``[layer.]PASS.X/Y/Z`` triple in ``names``."""
    index = {n: i for i, n in enumerate(names)}
    found: dict[str, list[int]] = {}
    for name in names:
        for pass_ in passes:
            for comps in _COMPONENTS:
                tail = f"{pass_}.{comps[0]}"
                if name != tail and not name.endswith("." + tail):
                    continue
                layer = name[: -len(tail)]
                triple = [index.get(f"{layer}{pass_}.{c}") for c in comps]
                if layer not in found and None not in triple:
                    found[layer] = triple  # type: ignore[assignment]
    return found


def _id_channel(names: list[str], layer: str) -> int | None:
    """Index of the id channel of ``layer`` (``""`` or ``"Name."``), by pass priority."""
    for pass_ in _ID_PASSES:
        for i, name in enumerate(names):
            if not name.startswith(layer):
                continue
            rest = name[len(layer) :]
            if rest == pass_ or (rest.startswith(pass_ + ".") and len(rest) == len(pass_) + 2):
                return i
    return None


def _describe(names: list[str]) -> str:
    shown = " ".join(names[:40])
    return shown + (f" ... ({len(names)} in all)" if len(names) > 40 else "")


def _read(inp: oiio.ImageInput, name: str, chans: list[int], fmt: object) -> np.ndarray:
    """Read channels ``chans`` (one contiguous-range read) as ``(H, W, len(chans))``."""
    lo, hi = min(chans), max(chans) + 1
    data = inp.read_image(0, 0, lo, hi, fmt)
    if data is None:
        raise ValueError(
            f"cannot read G-buffer EXR {name!r} (corrupt or truncated?): {inp.geterror()}"
        )
    spec = inp.spec()
    data = np.asarray(data).reshape(spec.height, spec.width, hi - lo)
    return data[..., [c - lo for c in chans]]


def _parse_eye(name: str, spec: oiio.ImageSpec) -> np.ndarray | None:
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
        return np.array(values)
    vec = spec.getattribute(EYE_V3F_ATTRIBUTE)
    if vec is not None and len(vec) == 3:
        return np.array([float(v) for v in vec])
    return None


def read_gbuffer_exr(
    path: str | os.PathLike[str], *, eye: npt.ArrayLike | None = None, layer: str | None = None
) -> GBuffer:
    """Read a G-buffer EXR written by :func:`write_gbuffer_exr` or by another renderer.

    Parameters
    ----------
    path : str or path-like
        The EXR file (the first subimage/part is read).
    eye : (3,) array_like, optional
        The camera position. Required when the file has no ``manylights:eye``
        metadata (e.g. a Blender render); overrides the metadata when given.
    layer : str, optional
        Layer (channel-name prefix, e.g. ``"ViewLayer"``) to read when the file holds
        G-buffer passes of several layers; ``""`` selects unprefixed channels.

    Returns
    -------
    GBuffer
        Positions and normals as float32, ids as int32, eye as float64.

    Notes
    -----
    Accepted channel names, optionally prefixed by a layer (``ViewLayer.Position.X``):

    * position: ``P.X/Y/Z`` or ``Position.X/Y/Z`` (components ``XYZ`` or ``RGB``);
    * normal: ``N.X/Y/Z`` or ``Normal.X/Y/Z``;
    * id (optional; first found of): ``material_id``, ``IndexMA``, ``IndexOB``, either
      bare or with one component suffix (``IndexMA.X``). Float, half or integer
      channels are accepted; values must be integers >= -1.

    Without an id channel, pixels whose position is non-finite are background (-1)
    and all others material 0. Blender writes 0, not NaN, at background pixels, and
    0 in ``IndexMA``/``IndexOB`` for the background, so its background pixels read as
    material 0 unless the ids are remapped. Pixels outside the EXR data window (when
    it is smaller than the display window) are background with NaN position/normal.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    ValueError
        Unreadable/corrupt/truncated file; missing or ambiguous channels (the message
        lists the channels found and those expected); non-integer or < -1 ids; no eye
        (neither metadata nor ``eye=``); non-finite foreground positions/normals.

    Examples
    --------
    >>> import os, tempfile, numpy as np, OpenImageIO as oiio
    >>> from manylights.exr import read_gbuffer_exr
    >>> names = ("ViewLayer.Position.X", "ViewLayer.Position.Y", "ViewLayer.Position.Z",
    ...          "ViewLayer.Normal.X", "ViewLayer.Normal.Y", "ViewLayer.Normal.Z",
    ...          "ViewLayer.IndexMA.X")
    >>> spec = oiio.ImageSpec(2, 1, 7, oiio.FLOAT); spec.channelnames = names
    >>> path = os.path.join(tempfile.mkdtemp(), "blender.exr")
    >>> out = oiio.ImageOutput.create(path)
    >>> out.open(path, spec) and out.write_image(np.ones((1, 2, 7), np.float32)) and out.close()
    True
    >>> gb = read_gbuffer_exr(path, eye=(0, 0, 10))
    >>> gb.shape, gb.material_id.tolist()
    ((1, 2), [[1, 1]])
    """
    name = os.fspath(path)
    if not os.path.exists(name):
        raise FileNotFoundError(2, "G-buffer EXR file not found", name)
    inp = oiio.ImageInput.open(name)
    if inp is None:
        raise ValueError(
            f"cannot read G-buffer EXR {name!r} (not an image, corrupt or "
            f"truncated?): {oiio.geterror()}"
        )
    try:
        return _read_gbuffer(inp, name, eye, layer)
    finally:
        inp.close()


def _read_gbuffer(
    inp: oiio.ImageInput, name: str, eye: npt.ArrayLike | None, layer: str | None
) -> GBuffer:
    spec = inp.spec()
    names = list(spec.channelnames)
    if spec.deep or spec.depth != 1:
        raise ValueError(f"{name!r} is a deep or volume image; G-buffers must be flat 2-D")
    found = {
        "position": _vector_pass(names, _POSITION_PASSES),
        "normal": _vector_pass(names, _NORMAL_PASSES),
    }
    layers = sorted(found["position"])
    if layer is not None:
        prefix = layer + "." if layer and not layer.endswith(".") else layer
    elif len(layers) == 1:
        prefix = layers[0]
    elif not layers:
        prefix = ""
    else:
        shown = ", ".join(repr(lay[:-1]) for lay in layers)
        raise ValueError(
            f"{name!r} holds position passes of several layers ({shown}); pass layer= to choose one"
        )
    chans = {}
    for kind in ("position", "normal"):
        if prefix not in found[kind]:
            where = f" in layer {prefix[:-1]!r}" if prefix else ""
            raise ValueError(
                f"G-buffer EXR {name!r} has no {kind} channels{where}; expected "
                f"{_EXPECTED[kind]} (optionally prefixed by a layer name, e.g. "
                f"ViewLayer.Position.X) and optionally material_id/IndexMA/IndexOB; "
                f"found channels: {_describe(names)}"
            )
        chans[kind] = found[kind][prefix]
    id_chan = _id_channel(names, prefix)

    full_h, full_w = spec.full_height, spec.full_width
    pos = np.full((full_h, full_w, 3), np.nan, np.float32)
    nrm = np.full((full_h, full_w, 3), np.nan, np.float32)
    ids = np.full((full_h, full_w), -1.0)
    # Paste the data window into the display window (they are usually equal).
    y0, x0 = spec.y - spec.full_y, spec.x - spec.full_x
    ys = slice(max(y0, 0), max(min(y0 + spec.height, full_h), y0, 0))
    xs = slice(max(x0, 0), max(min(x0 + spec.width, full_w), x0, 0))
    src = (slice(ys.start - y0, ys.stop - y0), slice(xs.start - x0, xs.stop - x0))
    pos[ys, xs] = _read(inp, name, chans["position"], oiio.FLOAT)[src]
    nrm[ys, xs] = _read(inp, name, chans["normal"], oiio.FLOAT)[src]
    if id_chan is None:
        ids[ys, xs] = np.where(np.all(np.isfinite(pos[ys, xs]), axis=2), 0.0, -1.0)
    else:
        # Native type: an integer id channel must not be normalized to [0, 1].
        fmt = spec.channelformat(id_chan)
        ids[ys, xs] = _read(inp, name, [id_chan], fmt)[src][..., 0].astype(np.float64)
        bad = ~np.isfinite(ids) | (ids != np.round(ids)) | (ids < -1) | (ids > 2**31 - 1)
        if np.any(bad):
            r, c = (int(i) for i in np.argwhere(bad)[0])
            raise ValueError(
                f"{name!r}: id channel {names[id_chan]!r} must hold integers >= -1, got "
                f"{ids[r, c]!r} at row {r}, column {c} ({int(bad.sum())} bad pixels)"
            )

    if eye is None:
        eye = _parse_eye(name, spec)
        if eye is None:
            raise ValueError(
                f"{name!r} has no eye metadata ({EYE_ATTRIBUTE}); pass "
                "eye=(x, y, z) to read_gbuffer_exr"
            )
    try:
        return GBuffer(pos, nrm, ids.astype(np.int32), eye)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name!r}: invalid G-buffer: {exc}") from exc
