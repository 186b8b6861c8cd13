"""The Numba peer: the brute-force loop a Python user would write with Numba.

``@njit(parallel=True, fastmath=True)``, ``prange`` over pixels, an inner loop over the
lights, float32 arithmetic, the model of :mod:`manylights.conventions`. Inputs come from
:mod:`manylights.device.layout`, exactly as the OpenCL kernel gets them. Numba is optional
(``pip install numba``): it is imported on first use, and the kernel is compiled once per
process (a few seconds on 2 cores; one signature for every attenuation and specular model).
"""

from __future__ import annotations

import time

import numpy as np

from ..conventions import ATTENUATION_CODES, SPECULAR_CODES, SPECULARS, check_choice
from ..device import layout
from ..records import GBuffer, Lights, Materials
from ..shading_inputs import check_shade_args

INSTALL_HINT = "the Numba peer needs numba: `pip install numba`"

_kernel = None


def is_available() -> bool:
    """True if numba can be imported."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def _build():
    """Define and return the jitted kernel (compiled lazily, at its first call)."""
    try:
        from numba import njit, prange
    except ImportError as exc:
        raise ImportError(f"{INSTALL_HINT} ({exc})") from exc

    f32 = np.float32
    zero, one, two = f32(0), f32(1), f32(2)
    att_inv_sq = ATTENUATION_CODES["inverse_square"]
    att_windowed = ATTENUATION_CODES["windowed"]
    blinn, phong = SPECULAR_CODES["blinn-phong"], SPECULAR_CODES["phong"]

    @njit(fastmath=True, inline="always")
    def spec_power(x, s):
        # max(0, x)^s with pow(0, 0) = 1
        if x > zero:
            return x**s
        return one if s == zero else zero

    @njit(fastmath=True, inline="always")
    def light_term(nx, ny, nz, lx, ly, lz, vx, vy, vz, s, spec):
        """(diffuse, specular) for unit l; l = 0 where the light has no direction."""
        n_dot_l = nx * lx + ny * ly + nz * lz
        diff = max(n_dot_l, zero)
        lobe = zero
        if n_dot_l > zero:
            if spec == blinn:
                hx, hy, hz = lx + vx, ly + vy, lz + vz
                h2 = hx * hx + hy * hy + hz * hz
                if h2 > zero:
                    lobe = spec_power((nx * hx + ny * hy + nz * hz) / np.sqrt(h2), s)
            elif spec == phong:
                t = two * n_dot_l
                rv = (t * nx - lx) * vx + (t * ny - ly) * vy + (t * nz - lz) * vz
                lobe = spec_power(rv, s)
        return diff, lobe

    # record fields (closure constants to the jitted loop)
    LX, LY, LZ = layout.LIGHT_X, layout.LIGHT_Y, layout.LIGHT_Z
    LR, LG, LB, INV_R = layout.LIGHT_R, layout.LIGHT_G, layout.LIGHT_B, layout.LIGHT_INV_RADIUS
    AR, AG, AB = layout.MATERIAL_AMBIENT_R, layout.MATERIAL_AMBIENT_G, layout.MATERIAL_AMBIENT_B
    DR, DG, DB = layout.MATERIAL_DIFFUSE_R, layout.MATERIAL_DIFFUSE_G, layout.MATERIAL_DIFFUSE_B
    SR, SG, SB = layout.MATERIAL_SPECULAR_R, layout.MATERIAL_SPECULAR_G, layout.MATERIAL_SPECULAR_B
    SHINE = layout.MATERIAL_SHININESS

    @njit(parallel=True, fastmath=True)
    def kernel(pos, nrm, ids, mats, point, direc, att, spec, d_min2, bg, out):
        n = out.shape[0]
        for p in prange(n):
            m = ids[p]
            if m < 0:
                out[p, 0], out[p, 1], out[p, 2] = bg[0], bg[1], bg[2]
                continue
            x, y, z = pos[0, p], pos[1, p], pos[2, p]
            nx, ny, nz = nrm[0, p], nrm[1, p], nrm[2, p]
            cdr, cdg, cdb = mats[m, DR], mats[m, DG], mats[m, DB]
            csr, csg, csb = mats[m, SR], mats[m, SG], mats[m, SB]
            s = mats[m, SHINE]
            x2 = x * x + y * y + z * z
            inv_x = one / np.sqrt(x2) if x2 > zero else zero
            vx, vy, vz = -x * inv_x, -y * inv_x, -z * inv_x
            r = g = b = zero
            for i in range(point.shape[0]):
                lx, ly, lz = point[i, LX] - x, point[i, LY] - y, point[i, LZ] - z
                d2 = lx * lx + ly * ly + lz * lz
                if d2 == zero:
                    continue  # a light at the shaded point adds nothing
                inv_d = one / np.sqrt(d2)
                w = one
                if att == att_inv_sq:
                    w = one / max(d2, d_min2)
                elif att == att_windowed:
                    ratio2 = d2 * (point[i, INV_R] * point[i, INV_R])
                    window = min(max(one - ratio2 * ratio2, zero), one)
                    w = window * window / max(d2, d_min2)
                diff, lobe = light_term(
                    nx, ny, nz, lx * inv_d, ly * inv_d, lz * inv_d, vx, vy, vz, s, spec
                )
                r += w * point[i, LR] * (cdr * diff + csr * lobe)
                g += w * point[i, LG] * (cdg * diff + csg * lobe)
                b += w * point[i, LB] * (cdb * diff + csb * lobe)
            for i in range(direc.shape[0]):
                diff, lobe = light_term(
                    nx, ny, nz, direc[i, LX], direc[i, LY], direc[i, LZ], vx, vy, vz, s, spec
                )
                r += direc[i, LR] * (cdr * diff + csr * lobe)
                g += direc[i, LG] * (cdg * diff + csg * lobe)
                b += direc[i, LB] * (cdb * diff + csb * lobe)
            out[p, 0], out[p, 1], out[p, 2] = mats[m, AR] + r, mats[m, AG] + g, mats[m, AB] + b

    return kernel


def shade_numba(
    gbuffer: GBuffer,
    lights: Lights,
    materials: Materials,
    *,
    ambient_light=(0, 0, 0),
    specular: str = "blinn-phong",
    background=(0, 0, 0),
    stats: dict | None = None,
) -> np.ndarray:
    """Shade with the Numba brute force (float32, every light for every pixel).

    Parameters
    ----------
    gbuffer, lights, materials, ambient_light, specular, background
        As in :func:`manylights.shade`.
    stats : dict, optional
        Filled with ``pack_s`` (host packing, :mod:`manylights.device.layout`) and ``shade_s``
        (the jitted call alone; the first call in a process also compiles it).

    Returns
    -------
    (H, W, 3) float32 linear radiance.

    Raises
    ------
    ImportError
        If numba is not installed (the message says ``pip install numba``).
    """
    global _kernel
    check_choice("specular", specular, SPECULARS)
    ambient_light, background = check_shade_args(
        gbuffer, lights, materials, ambient_light, background
    )
    if _kernel is None:
        _kernel = _build()
    t0 = time.perf_counter()
    h, w = gbuffer.shape
    n = h * w
    pix = layout.pack_pixels(gbuffer, 0, n, 1, np.float32)
    packed = layout.pack_lights(lights, gbuffer.eye, np.float32)
    mats = layout.pack_materials(materials, ambient_light, np.float32)
    out = np.empty((n, 3), np.float32)
    t1 = time.perf_counter()
    _kernel(
        pix.position,
        pix.normal,
        pix.material_id,
        mats,
        packed.of_kind(layout.LIGHT_KIND_POINT),
        packed.of_kind(layout.LIGHT_KIND_DIRECTIONAL),
        ATTENUATION_CODES[lights.attenuation],
        SPECULAR_CODES[specular],
        np.float32(lights.d_min**2),
        background.astype(np.float32),
        out,
    )
    if stats is not None:
        stats.update(pack_s=t1 - t0, shade_s=time.perf_counter() - t1)
    return out.reshape(h, w, 3)
