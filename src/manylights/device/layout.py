"""Host ↔ kernel data layout: the one place that packs records for the kernels.

Mirrors ``kernels/layout.h``, the one header of every host↔kernel record (lights,
materials, light-tree nodes, per-tile statistics; ``tests/test_layout.py`` checks that
both agree). Packing does the shared float64 preparation of
:mod:`manylights.shading_inputs` first and rounds to the kernel precision last.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..conventions import ATTENUATION_CODES, SPECULAR_CODES
from ..records import GBuffer, Lights, Materials
from ..shading_inputs import eye_relative_light_vectors, normalize_or_zero

#: Light kind codes (a light record's ``LIGHT_KIND`` field), by name.
LIGHT_KIND_POINT, LIGHT_KIND_DIRECTIONAL = 0, 1
LIGHT_KINDS = 2
#: Kinds whose records hold positions (taken relative to the eye), not directions.
POSITIONAL_KINDS = (LIGHT_KIND_POINT,)

LIGHT_STRIDE = 8
LIGHT_X, LIGHT_Y, LIGHT_Z = 0, 1, 2
LIGHT_KIND = 3
LIGHT_R, LIGHT_G, LIGHT_B = 4, 5, 6
LIGHT_INV_RADIUS = 7
#: Split positions (``POSITION_SPLIT`` builds): longer records with the low parts.
LIGHT_SPLIT_STRIDE = 12
LIGHT_X_LO, LIGHT_Y_LO, LIGHT_Z_LO = 8, 9, 10
#: Spread records (``LIGHT_SPREAD`` builds): point records with their cluster's covariance.
LIGHT_SPREAD_STRIDE = 21
LIGHT_COV_XX, LIGHT_COV_YY, LIGHT_COV_ZZ = 8, 9, 10
LIGHT_COV_XY, LIGHT_COV_XZ, LIGHT_COV_YZ = 11, 12, 13
LIGHT_BOX_DX, LIGHT_BOX_DY, LIGHT_BOX_DZ = 14, 15, 16
LIGHT_BOX_HX, LIGHT_BOX_HY, LIGHT_BOX_HZ = 17, 18, 19
LIGHT_SPREAD_MAX = 20
#: Window mixtures (``LIGHT_MIXTURE`` builds): a row per light record in an array of its own.
MIXTURE_STRIDE = 4
MIXTURE_INV_RADIUS_B, MIXTURE_FRACTION_B = 0, 1
MIXTURE_CURVATURE_A, MIXTURE_CURVATURE_B = 2, 3

MATERIAL_STRIDE = 12
MATERIAL_AMBIENT_R, MATERIAL_AMBIENT_G, MATERIAL_AMBIENT_B = 0, 1, 2
MATERIAL_DIFFUSE_R, MATERIAL_DIFFUSE_G, MATERIAL_DIFFUSE_B = 3, 4, 5
MATERIAL_SPECULAR_R, MATERIAL_SPECULAR_G, MATERIAL_SPECULAR_B = 6, 7, 8
MATERIAL_SHININESS = 9

#: Light-tree internal node (``lighttree.h``): ``NODE_STRIDE`` reals per node.
NODE_STRIDE = 32
NODE_LO, NODE_HI, NODE_RADIANCE = 0, 3, 6
NODE_CENTROID, NODE_CENTROID_INV_RADIUS = 9, 31
NODE_RATIO, NODE_MIN_INV_RADIUS, NODE_MAX_INV_RADIUS = 12, 13, 14
NODE_KIND = 15
NODE_STRATA_SPREAD = 16
NODE_REP_POS, NODE_REP_RGB, NODE_REP_INV_RADIUS = 17, 20, 23
NODE_CHILD_A, NODE_CHILD_B, NODE_REP, NODE_GRANDCHILD = 24, 25, 26, 27
#: Grandchild slot under a leaf child.
NO_STRATUM = int(np.iinfo(np.int32).min)

#: Per-tile statistics of ``lightcuts.cl`` (ints, ``LIGHTCUTS_STATS`` per tile or block).
LIGHTCUTS_STATS = 5
LIGHTCUTS_STAT_CUT, LIGHTCUTS_STAT_QUEUE, LIGHTCUTS_STAT_REKEYS = 0, 1, 2
LIGHTCUTS_STAT_UNMET, LIGHTCUTS_STAT_MEMBERS = 3, 4
#: Per-tile statistics of ``stochastic.cl``.
STOCHASTIC_STATS = 4
STOCHASTIC_STAT_CUT, STOCHASTIC_STAT_STRATA, STOCHASTIC_STAT_DEPTH = 0, 1, 2

#: ``-D ESTIMATE`` codes (``lighttree.h``): how an inner node is estimated.
ESTIMATE_REPRESENTATIVE, ESTIMATE_CENTROID = 0, 1
ESTIMATES = {"representative": ESTIMATE_REPRESENTATIVE, "centroid": ESTIMATE_CENTROID}

#: ``-D`` codes, named as in layout.h (``ATTENUATION_INVERSE_SQUARE`` etc.).
OPTION_CODES: dict[str, int] = {
    **{f"ATTENUATION_{k.upper()}": v for k, v in ATTENUATION_CODES.items()},
    **{f"SPECULAR_{k.upper().replace('-', '_')}": v for k, v in SPECULAR_CODES.items()},
}


def to_precision(name: str, values: np.ndarray, dtype) -> np.ndarray:
    """``values`` as a C-contiguous ``dtype`` array; refuse values it cannot represent.

    float64 values beyond float32's range (±3.4e38) would round to ±inf and turn into
    NaN or lost lights in the kernels: a ``ValueError`` names them instead.
    """
    limit = np.finfo(dtype).max
    big = np.abs(values) > limit
    if np.any(big):
        worst = float(np.abs(values[big]).max())
        raise ValueError(
            f"{name} has values up to {worst:.3g}, beyond the {np.dtype(dtype).name} range "
            f"(±{limit:.3g}); rescale the scene or use precision='float64'"
        )
    return np.ascontiguousarray(values, dtype=dtype)


def light_records(lights: Lights, eye: np.ndarray) -> np.ndarray:
    """``(N, LIGHT_STRIDE)`` float64 records of ``lights`` in their order (positions of
    positional kinds eye-relative, directions unit)."""
    rec = np.zeros((len(lights), LIGHT_STRIDE), dtype=np.float64)
    rec[:, LIGHT_X : LIGHT_Z + 1] = eye_relative_light_vectors(lights, eye)
    rec[:, LIGHT_KIND] = lights.kind
    rec[:, LIGHT_R : LIGHT_B + 1] = lights.radiance
    if lights.radius is not None:
        rec[:, LIGHT_INV_RADIUS] = 1.0 / lights.radius
    return rec


@dataclass(frozen=True)
class PackedLights:
    """Light records sorted by kind, ``(n, LIGHT_STRIDE)``, and each kind's
    ``(first, count)`` among them (``ranges``, ``(LIGHT_KINDS, 2)`` int32)."""

    records: np.ndarray
    ranges: np.ndarray

    def of_kind(self, kind: int) -> np.ndarray:
        """The records of one kind (a ``LIGHT_KIND_*`` code)."""
        first, count = self.ranges[kind]
        return self.records[first : first + count]


def kind_ranges(kinds: np.ndarray) -> np.ndarray:
    """``(LIGHT_KINDS, 2)`` int32 ``(first, count)`` of each kind in kind-sorted codes."""
    counts = np.bincount(kinds, minlength=LIGHT_KINDS)[:LIGHT_KINDS]
    first = np.r_[0, np.cumsum(counts)[:-1]]
    return np.ascontiguousarray(np.c_[first, counts], dtype=np.int32)


def split_low(values: np.ndarray, high: np.ndarray, dtype) -> np.ndarray:
    """The low parts ``values − high`` (float64 ``values``, their rounding ``high``) in
    ``dtype``: ``high + low`` is ``values`` to about ``2^-48`` relative in float32."""
    return np.ascontiguousarray(values - high.astype(np.float64), dtype=dtype)


def pack_lights(lights: Lights, eye: np.ndarray, dtype, *, split: bool = False) -> PackedLights:
    """Records of ``lights`` sorted by kind (stable: each kind keeps its order); ``split``:
    ``LIGHT_SPLIT_STRIDE`` records with the low parts of point lights' positions."""
    kinds = lights.kind
    order = np.argsort(kinds, kind="stable")
    rec = light_records(lights, eye)[order]
    high = to_precision("lights (positions relative to the eye, I·C)", rec, dtype)
    if split:
        low = np.zeros((len(rec), LIGHT_SPLIT_STRIDE - LIGHT_STRIDE), dtype=dtype)
        positional = np.isin(kinds[order], POSITIONAL_KINDS)
        xyz = slice(LIGHT_X, LIGHT_Z + 1)
        low[positional, :3] = split_low(rec[positional, xyz], high[positional, xyz], dtype)
        high = np.ascontiguousarray(np.c_[high, low])
    return PackedLights(high, kind_ranges(kinds[order]))


def pack_materials(materials: Materials, ambient_light: np.ndarray, dtype) -> np.ndarray:
    """``(M, MATERIAL_STRIDE)`` records with the ambient term ``Ca ⊙ A`` premultiplied."""
    rec = np.zeros((len(materials), MATERIAL_STRIDE), dtype=np.float64)
    rec[:, MATERIAL_AMBIENT_R : MATERIAL_AMBIENT_B + 1] = materials.ambient * ambient_light
    rec[:, MATERIAL_DIFFUSE_R : MATERIAL_DIFFUSE_B + 1] = materials.diffuse
    rec[:, MATERIAL_SPECULAR_R : MATERIAL_SPECULAR_B + 1] = materials.specular
    rec[:, MATERIAL_SHININESS] = materials.shininess
    return to_precision("materials (Ca·A, Cd, Cs, shininess)", rec, dtype)


@dataclass(frozen=True)
class PackedPixels:
    """SoA planes for pixels ``[start, stop)`` of the flattened image, padded to ``stride``."""

    position: np.ndarray  # (3, stride) eye-relative; (6, stride) split: high, low parts
    normal: np.ndarray  # (3, stride) unit or zero
    material_id: np.ndarray  # (stride,) int32, padding = -1
    start: int
    stop: int

    @property
    def stride(self) -> int:
        return self.material_id.shape[0]


def pack_pixels(
    gbuffer: GBuffer, start: int, stop: int, vec: int, dtype, *, split: bool = False
) -> PackedPixels:
    """Pack pixels ``[start, stop)`` (row-major) into planes padded to a multiple of ``vec``
    (``split``: 6 position planes, high then low parts, for ``POSITION_SPLIT`` builds)."""
    n = stop - start
    index = np.full(-(-n // vec) * vec, -1, dtype=np.int64)
    index[:n] = np.arange(start, stop)
    return pack_pixel_selection(gbuffer, index, dtype, start=start, stop=stop, split=split)


def pack_pixel_selection(
    gbuffer: GBuffer,
    index: np.ndarray,
    dtype,
    *,
    start: int = 0,
    stop: int = 0,
    split: bool = False,
) -> PackedPixels:
    """Pack the flat pixel indices ``index`` (``-1`` = padding, shaded as background)."""
    stride = index.shape[0]
    valid = index >= 0
    src = np.where(valid, index, 0)
    ids = np.where(valid, gbuffer.material_id.reshape(-1)[src], -1).astype(np.int32)
    background = ids < 0
    p = np.take(gbuffer.position.reshape(-1, 3), src, axis=0)  # (take: faster than [src])
    q = np.take(gbuffer.normal.reshape(-1, 3), src, axis=0).astype(np.float64)
    pos = np.zeros((6 if split else 3, stride), dtype=dtype)
    relative = p.T.astype(np.float64)
    relative -= np.asarray(gbuffer.eye, np.float64)[:, None]
    relative[:, background] = 0.0
    pos[:3] = to_precision("gbuffer.position (relative to the eye)", relative, dtype)
    if split:
        pos[3:] = split_low(relative, pos[:3], dtype)
    q[background] = 0.0
    nrm = np.ascontiguousarray(normalize_or_zero(q).T, dtype=dtype)
    return PackedPixels(pos, nrm, ids, start, stop)


def unpack_planes(planes: np.ndarray, n: int) -> np.ndarray:
    """``(3, stride)`` output planes → ``(n, 3)`` pixels."""
    return np.ascontiguousarray(planes[:, :n].T)
