"""Which EXR channels hold a G-buffer: names of Blender, Mitsuba 3, manylights and others.

A G-buffer needs a position and a normal triple; an id, a depth and an alpha channel are
used where present. Names are ``[LAYER.]PASS[.COMPONENT]``; the passes recognized, in
order of preference within one layer:

==========  ============================================================================
kind        passes (components)
==========  ============================================================================
position    ``P``, ``Position`` (Blender), ``position`` (Mitsuba) — ``.X/Y/Z``,
            ``.x/y/z`` or ``.R/G/B``
normal      ``N``, ``Normal`` (Blender), ``normal``, ``sh_normal``, ``geo_normal``
            (Mitsuba's shading and geometric normals)
id          ``material_id`` (manylights), ``IndexMA``, ``IndexOB`` (Blender: material
            and object pass index), ``shape_index`` (Mitsuba); bare or with one
            component (``IndexMA.X``, ``shape_index.I``); ``S.I`` (Mitsuba, as named in
            its docs)
depth       ``Depth`` (Blender ``Depth.Z``), ``depth`` (Mitsuba ``depth.T``), ``D.T``,
            ``Z`` (the OpenEXR standard name)
alpha       ``Combined.A`` (Blender), ``A``
object_     ``IndexOB`` (Blender), ``shape_index``, ``S.I`` (Mitsuba): only for the
index       ``object_index`` background rule (0 = no object)
==========  ============================================================================

``channels=`` names any of these explicitly (see :func:`find_channels`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

#: The keys ``channels=`` accepts.
KINDS: tuple[str, ...] = ("position", "normal", "id", "depth", "alpha", "object_index")
POSITION_PASSES = ("P", "Position", "position")
NORMAL_PASSES = ("N", "Normal", "normal", "sh_normal", "geo_normal")
COMPONENTS = (("X", "Y", "Z"), ("x", "y", "z"), ("R", "G", "B"), ("r", "g", "b"))
#: Scalar passes: (pass, allowed component suffixes; "" = bare name).
ID_PASSES = (
    ("material_id", ("",)),
    ("IndexMA", ("", ".X", ".V")),
    ("IndexOB", ("", ".X", ".V")),
    ("shape_index", ("", ".I")),
    ("S", (".I",)),
)
DEPTH_PASSES = (("Depth", ("", ".Z", ".V")), ("depth", ("", ".T")), ("D", (".T",)), ("Z", ("",)))
ALPHA_PASSES = (("Combined", (".A",)), ("A", ("",)))
#: Object indices whose 0 means "no object" (for the ``object_index`` background rule).
OBJECT_PASSES = (("IndexOB", ("", ".X", ".V")), ("shape_index", ("", ".I")), ("S", (".I",)))
#: How ids map to material indices, by the id pass (see ``GBuffer.from_exr``).
MITSUBA_ID_PASSES = ("shape_index", "S")


@dataclass(frozen=True)
class ChannelMap:
    """The channels one G-buffer is read from (names as in the file)."""

    layer: str  # "" or "Name." (the prefix shared by the passes found automatically)
    position: tuple[str, str, str]
    normal: tuple[str, str, str]
    id: str | None = None
    depth: str | None = None
    alpha: str | None = None
    object_index: str | None = None
    shape_index: bool = False  # the id is Mitsuba's shape_index (0 = no shape)
    own_format: bool = False  # manylights' own layout: material_id, -1 = background


def describe(names: Sequence[str]) -> str:
    """The channel names, abbreviated past 40."""
    shown = " ".join(names[:40])
    return shown + (f" ... ({len(names)} in all)" if len(names) > 40 else "")


def vector_layers(names: Sequence[str], passes: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
    """``{layer: (x, y, z)}``: the first ``[layer.]PASS.X/Y/Z`` triple of each layer."""
    present = set(names)
    found: dict[str, tuple[str, ...]] = {}
    for pass_ in passes:
        for name in names:
            for comps in COMPONENTS:
                tail = f"{pass_}.{comps[0]}"
                if name != tail and not name.endswith("." + tail):
                    continue
                layer = name[: -len(tail)]
                triple = tuple(f"{layer}{pass_}.{c}" for c in comps)
                if layer not in found and all(c in present for c in triple):
                    found[layer] = triple
    return found


def scalar_channel(
    names: Sequence[str], layer: str, passes: tuple[tuple[str, tuple[str, ...]], ...]
) -> tuple[str, str] | tuple[None, None]:
    """``(channel, pass)`` of the first of ``passes`` present in ``layer``, else Nones."""
    present = set(names)
    for pass_, suffixes in passes:
        for suffix in suffixes:
            if f"{layer}{pass_}{suffix}" in present:
                return f"{layer}{pass_}{suffix}", pass_
    return None, None


def _layer_prefix(layer: object) -> str:
    if not isinstance(layer, str):
        raise TypeError(f"layer must be a string (a channel-name prefix), got {layer!r}")
    return layer + "." if layer and not layer.endswith(".") else layer


def _explicit_vector(file: str, names: Sequence[str], kind: str, value: object) -> tuple:
    present = set(names)
    if isinstance(value, str):
        for comps in COMPONENTS:
            triple = tuple(f"{value}.{c}" for c in comps)
            if all(c in present for c in triple):
                return triple
        raise ValueError(
            f"channels[{kind!r}]={value!r}: {file!r} has no channels {value}.X/Y/Z (nor "
            f".x/y/z, .R/G/B); available channels: {describe(names)}"
        )
    if isinstance(value, Sequence) and len(value) == 3 and all(isinstance(v, str) for v in value):
        missing = [v for v in value if v not in present]
        if missing:
            raise ValueError(
                f"channels[{kind!r}]: {file!r} has no channel {missing[0]!r}; "
                f"available channels: {describe(names)}"
            )
        return tuple(value)
    raise TypeError(
        f"channels[{kind!r}] must be a pass name (e.g. 'P' for P.X/P.Y/P.Z) or three "
        f"channel names, got {value!r}"
    )


def _explicit_scalar(file: str, names: Sequence[str], kind: str, value: object) -> str | None:
    if value is None:
        return None
    if not isinstance(value, str):
        raise TypeError(f"channels[{kind!r}] must be a channel name or None, got {value!r}")
    if value not in names:
        raise ValueError(
            f"channels[{kind!r}]={value!r}: {file!r} has no such channel; "
            f"available channels: {describe(names)}"
        )
    return value


def _choose_layer(file: str, names: Sequence[str], layer: str | None, positions: dict) -> str:
    layers = sorted(positions)
    shown = ", ".join(repr(lay[:-1]) for lay in layers if lay) or "none"
    if layer is not None:
        prefix = _layer_prefix(layer)
        if prefix not in positions:
            where = f"in layer {prefix[:-1]!r}" if prefix else "without a layer prefix"
            raise ValueError(
                f"G-buffer EXR {file!r} has no position channels {where} (unknown layer?); "
                f"layers with position passes: {shown}; found channels: {describe(names)}"
            )
        return prefix
    if len(layers) > 1:
        raise ValueError(
            f"{file!r} holds position passes of several layers ({shown}); pass layer= to choose one"
        )
    if not layers:
        raise ValueError(
            f"G-buffer EXR {file!r} has no position channels; expected P.X P.Y P.Z, "
            "Position.X/Y/Z or position.X/Y/Z (optionally prefixed by a layer name, e.g. "
            f"ViewLayer.Position.X), or channels={{'position': ...}}; "
            f"found channels: {describe(names)}"
        )
    return layers[0]


def find_channels(
    file: str,
    names: Sequence[str],
    *,
    layer: str | None = None,
    channels: Mapping[str, object] | None = None,
    generator: str = "",
) -> ChannelMap:
    """Pick the G-buffer channels of ``names`` (an EXR's channel list).

    ``channels`` maps kinds (:data:`KINDS`) to names: ``position``/``normal`` take a pass
    name (``"P"`` for ``P.X/P.Y/P.Z``) or three channel names; ``id``, ``depth``,
    ``alpha`` and ``object_index`` take one channel name, or ``None`` to ignore that
    kind. Kinds not given are found automatically in ``layer`` (or the one layer that
    has a position pass).
    ``generator`` is the file's ``generatedBy`` header (Mitsuba's ids are recognized
    by it too). Raises ``ValueError`` naming the file, what is missing and what exists.
    """
    if channels is None:
        channels = {}
    if not isinstance(channels, Mapping):
        raise TypeError(f"channels must be a dict of kind -> channel name, got {channels!r}")
    unknown = [k for k in channels if k not in KINDS]
    if unknown:
        raise ValueError(f"channels has unknown key {unknown[0]!r}; valid keys: {', '.join(KINDS)}")
    positions = vector_layers(names, POSITION_PASSES)
    if "position" in channels:
        position = _explicit_vector(file, names, "position", channels["position"])
        prefix = _layer_prefix(layer) if layer is not None else ""
        if layer is None and isinstance(channels["position"], str):
            head, _, _ = channels["position"].rpartition(".")
            prefix = head + "." if head else ""
    else:
        prefix = _choose_layer(file, names, layer, positions)
        position = positions[prefix]
    if "normal" in channels:
        normal = _explicit_vector(file, names, "normal", channels["normal"])
    else:
        normals = vector_layers(names, NORMAL_PASSES)
        if prefix not in normals:
            where = f" in layer {prefix[:-1]!r}" if prefix else ""
            raise ValueError(
                f"G-buffer EXR {file!r} has no normal channels{where}; expected N.X N.Y N.Z, "
                "Normal.X/Y/Z, normal.X/Y/Z or sh_normal.X/Y/Z (optionally prefixed by a "
                "layer name, e.g. ViewLayer.Normal.X), or channels={'normal': ...}; "
                f"found channels: {describe(names)}"
            )
        normal = normals[prefix]
    found: dict[str, str | None] = {}
    id_pass = None
    scalar_kinds = (
        ("id", ID_PASSES),
        ("depth", DEPTH_PASSES),
        ("alpha", ALPHA_PASSES),
        ("object_index", OBJECT_PASSES),
    )
    for kind, passes in scalar_kinds:
        if kind in channels:
            found[kind] = _explicit_scalar(file, names, kind, channels[kind])
            pass_ = None
            if found[kind] is not None:
                pass_ = found[kind].removeprefix(prefix).split(".")[0]
        else:
            found[kind], pass_ = scalar_channel(names, prefix, passes)
        if kind == "id":
            id_pass = pass_
    id_name = found["id"]
    from_mitsuba = generator.startswith("Mitsuba") and bool(id_name) and id_name.endswith(".I")
    return ChannelMap(
        layer=prefix,
        position=position,  # type: ignore[arg-type]
        normal=normal,  # type: ignore[arg-type]
        id=id_name,
        depth=found["depth"],
        alpha=found["alpha"],
        object_index=found["object_index"],
        shape_index=id_name is not None and (id_pass in MITSUBA_ID_PASSES or from_mitsuba),
        own_format=id_pass == "material_id",
    )
