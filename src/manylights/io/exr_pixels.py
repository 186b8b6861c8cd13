"""Background detection and normal clean-up for G-buffers read from EXR files.

Renderers mark empty pixels in different ways; :func:`background_rules` names each way,
:func:`background_mask` applies the ones a file supports. A pixel is background when
*any* applied rule says so:

==============  =========================================================================
rule            a pixel is background where
==============  =========================================================================
``nan``         a position component is NaN or infinite
``id``          the id is < 0 (manylights' ``-1``; Mitsuba's ``shape_index`` 0, which
                reads as ``-1``: see ``GBuffer.from_exr``)
``alpha``       alpha is exactly 0 (no sample of the pixel hit a surface)
``depth``       depth is >= :data:`FAR_DEPTH` (Blender writes 1e10), <= 0 (Mitsuba
                writes 0) or not finite
``object_index`` the object index (Blender ``IndexOB``, Mitsuba ``shape_index``) is 0 —
                only on request: Blender's default pass index is 0 for every object, so
                0 marks "no object" only where the user set every object's to 1 or more
``zero``        position and normal are all exactly 0 (Mitsuba and Blender write zeros
                at empty pixels; a real surface point at the origin has a normal)
==============  =========================================================================

``background="auto"`` applies every rule the file has channels for except
``object_index``; in manylights' own files (``material_id`` with ``-1``) only ``id``,
so every pixel the writer kept stays foreground.

With a pixel filter (Blender's default Blackman-Harris of 1.5 px) normals are averaged
over samples and come out shorter than 1 at silhouettes and edges; positions, depth and
ids are Blender's first sample. :func:`clean_normals` rescales such normals to unit
length and counts them; a foreground normal of exactly zero length stays zero: *unlit*
(ambient only), as :mod:`manylights.conventions` says.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .exr_channels import ChannelMap

#: The rule names ``background=`` accepts.
RULES: tuple[str, ...] = ("nan", "id", "alpha", "depth", "object_index", "zero")
#: Depths at or beyond this are "nothing hit" (Blender writes 1e10 there).
FAR_DEPTH = 1e9
#: Foreground normals whose length differs from 1 by more than this are rescaled
#: (float32 rounding of a unit vector is ~1e-7; filtered normals are off by 1e-3 and more).
NORMAL_TOLERANCE = 1e-4


def available_rules(chmap: ChannelMap) -> tuple[str, ...]:
    """The rules ``chmap``'s channels support."""
    rules = ["nan", "zero"]
    if chmap.id is not None:
        rules.append("id")
    if chmap.object_index is not None:
        rules.append("object_index")
    if chmap.alpha is not None:
        rules.append("alpha")
    if chmap.depth is not None:
        rules.append("depth")
    return tuple(r for r in RULES if r in rules)


def background_rules(file: str, chmap: ChannelMap, background: object) -> tuple[str, ...]:
    """The rules to apply for ``background=`` (``"auto"``, a rule name or a sequence)."""
    have = available_rules(chmap)
    if isinstance(background, str) and background == "auto":
        if chmap.own_format:
            return ("id",)
        return tuple(r for r in have if r != "object_index")
    rules = (background,) if isinstance(background, str) else background
    if not isinstance(rules, Sequence) or not all(isinstance(r, str) for r in rules):
        raise TypeError(
            f"background must be 'auto', a rule name or a sequence of them "
            f"({', '.join(RULES)}), got {background!r}"
        )
    for rule in rules:
        if rule not in RULES:
            raise ValueError(
                f"background={background!r}: unknown rule {rule!r}; expected 'auto' or "
                f"rules from {', '.join(RULES)}"
            )
        if rule not in have:
            need = {"id": "an id", "object_index": "an object index", "alpha": "an alpha"}
            raise ValueError(
                f"background rule {rule!r} needs {need.get(rule, 'a depth')} channel, and "
                f"{file!r} has none that manylights recognizes; name one with channels= "
                f"(rules this file supports: {', '.join(have)})"
            )
    return tuple(dict.fromkeys(rules))


def background_mask(
    rules: tuple[str, ...],
    position: np.ndarray,
    normal: np.ndarray,
    ids: np.ndarray | None,
    depth: np.ndarray | None,
    alpha: np.ndarray | None,
    object_index: np.ndarray | None,
) -> tuple[np.ndarray, dict[str, int]]:
    """Boolean ``(H, W)`` background mask (the union of ``rules``) and each rule's count.

    ``ids`` are material ids (``-1`` = no material); ids < 0 are background whatever
    the rules, since they index no material.
    """
    masks: dict[str, np.ndarray] = {}
    for rule in rules:
        if rule == "nan":
            masks[rule] = ~np.all(np.isfinite(position), axis=2)
        elif rule == "id":
            masks[rule] = ids < 0
        elif rule == "object_index":
            masks[rule] = object_index == 0
        elif rule == "alpha":
            masks[rule] = alpha == 0
        elif rule == "depth":
            with np.errstate(invalid="ignore"):
                masks[rule] = ~np.isfinite(depth) | (depth >= FAR_DEPTH) | (depth <= 0)
        else:  # zero
            masks[rule] = np.all(position == 0, axis=2) & np.all(normal == 0, axis=2)
    mask = np.zeros(position.shape[:2], bool) if ids is None else ids < 0
    for m in masks.values():
        mask |= m
    return mask, {rule: int(m.sum()) for rule, m in masks.items()}


def clean_normals(normal: np.ndarray, foreground: np.ndarray) -> tuple[np.ndarray, int, int]:
    """Rescale non-unit foreground normals to unit length (float64 maths, float32 result).

    Returns ``(normals, n_rescaled, n_zero)``; zero normals (unlit) and unit ones keep
    their bits, background pixels are untouched.
    """
    length = np.sqrt(np.sum(normal.astype(np.float64) ** 2, axis=2))
    with np.errstate(invalid="ignore"):
        off = foreground & (length > 0) & (np.abs(length - 1) > NORMAL_TOLERANCE)
    out = normal.copy()
    out[off] = (normal[off] / length[off, None]).astype(normal.dtype)
    return out, int(off.sum()), int((foreground & (length == 0)).sum())
