"""The C OpenMP peer: ``brute_omp.c`` built with gcc at first use, loaded with ctypes.

The benchmark's "what hand-written native code reaches" line: a plain C loop compiled with
``gcc -O3 -march=native -ffast-math -fopenmp``. Two builds:

* runtime shininess: ``powf(x, s)`` per pixel-light (gcc calls glibc's vector ``powf``);
* ``constant_shininess=s``: ``-DSHININESS=s``, so gcc expands ``powf(x, s)`` for an integer
  ``s`` into a few multiplications. Valid only when every material used has shininess ``s``.

Shared objects are cached under ``$XDG_CACHE_HOME/manylights`` (default
``~/.cache/manylights``), keyed by a hash of the source, the flags and the gcc version.
Inputs come from :mod:`manylights.device.layout`, exactly as the OpenCL kernel gets them.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from ..conventions import ATTENUATION_CODES, SPECULAR_CODES, SPECULARS, check_choice
from ..device import layout
from ..device.runtime import kernel_dir, kernel_source
from ..records import GBuffer, Lights, Materials
from ..shading_inputs import check_shade_args

SOURCE = Path(__file__).with_name("brute_omp.c")
#: Compiler flags of the peer (the "hand-written native code" line).
CFLAGS: tuple[str, ...] = ("-O3", "-march=native", "-ffast-math", "-fopenmp", "-fPIC")
#: Link flags: deliberately without -ffast-math, which makes gcc 12 link crtfastmath.o
#: into the .so, whose constructor sets FTZ/DAZ for the whole Python process on load.
LDFLAGS: tuple[str, ...] = ("-shared", "-fopenmp")
GCC_HINT = "the C peer needs gcc with OpenMP: on Debian/Ubuntu `apt-get install gcc`"

_libs: dict[tuple[str, ...], ctypes.CDLL] = {}
_available: bool | None = None


def cache_dir() -> Path:
    """``$XDG_CACHE_HOME/manylights`` or ``~/.cache/manylights`` (created on demand)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "manylights"


def _gcc() -> str:
    gcc = shutil.which("gcc")
    if gcc is None:
        raise RuntimeError(f"gcc not found on PATH; {GCC_HINT}")
    return gcc


def _defines(constant_shininess: float | None) -> tuple[str, ...]:
    if constant_shininess is None:
        return ()
    return (f"-DSHININESS={float(constant_shininess)!r}f",)


def build(constant_shininess: float | None = None) -> Path:
    """Compile ``brute_omp.c`` (once per source, flags and gcc) and return the ``.so`` path.

    Raises
    ------
    RuntimeError
        If gcc is missing or the compilation fails (with gcc's output).
    """
    gcc = _gcc()
    flags = (*CFLAGS, "-I", kernel_dir(), *_defines(constant_shininess))
    link = (*LDFLAGS, "-lm")
    # The key names the compiler and what -march=native means here (`-###` prints cc1's
    # expanded -march/-m flags), so a shared home directory never loads another CPU's build.
    version = subprocess.run([gcc, "--version"], capture_output=True, text=True).stdout
    native = subprocess.run(
        [gcc, "-march=native", "-###", "-E", "-"], input="", capture_output=True, text=True
    ).stderr
    sources = [SOURCE.read_text(), kernel_source("layout.h")]  # (the path in flags may move)
    key_flags = [f for f in flags if f != kernel_dir()]
    key = hashlib.sha256(
        "\0".join([*sources, *key_flags, *link, version, native]).encode()
    ).hexdigest()[:16]
    out = cache_dir() / f"brute_omp-{key}.so"
    if out.exists():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent) as tmp:
        obj, so = os.path.join(tmp, "brute_omp.o"), os.path.join(tmp, "brute_omp.so")
        for cmd in ([gcc, *flags, "-c", str(SOURCE), "-o", obj], [gcc, obj, *link, "-o", so]):
            res = subprocess.run(cmd, capture_output=True, text=True)
            if res.returncode != 0:
                raise RuntimeError(f"`{' '.join(cmd)}` failed ({GCC_HINT}):\n{res.stderr}")
        os.replace(so, out)  # atomic: concurrent builders never see a partial file
    return out


def _library(constant_shininess: float | None) -> ctypes.CDLL:
    key = _defines(constant_shininess)
    if key not in _libs:
        lib = ctypes.CDLL(str(build(constant_shininess)))
        f32 = np.ctypeslib.ndpointer(np.float32, flags="C_CONTIGUOUS")
        i32 = np.ctypeslib.ndpointer(np.int32, flags="C_CONTIGUOUS")
        c_int, c_float = ctypes.c_int, ctypes.c_float
        lib.ml_shade.argtypes = (
            [c_int] * 4 + [f32, f32, i32, f32, f32, c_int, f32, c_int] + [c_float] * 4 + [f32]
        )
        lib.ml_shade.restype = c_int
        lib.ml_block.argtypes = []
        lib.ml_block.restype = c_int
        _libs[key] = lib
    return _libs[key]


def is_available() -> bool:
    """True if gcc is on PATH and ``brute_omp.c`` compiles and loads (checked once)."""
    global _available
    if _available is None:
        try:
            _library(None)
            _available = True
        except (RuntimeError, OSError):
            _available = False
    return _available


def _light_planes(records: np.ndarray) -> np.ndarray:
    """``(n, LIGHT_STRIDE)`` records → ``(LIGHT_STRIDE, n)`` planes (one dummy if empty)."""
    planes = np.ascontiguousarray(records.T, dtype=np.float32)
    return planes if planes.size else np.zeros((layout.LIGHT_STRIDE, 1), np.float32)


def shade_c(
    gbuffer: GBuffer,
    lights: Lights,
    materials: Materials,
    *,
    ambient_light=(0, 0, 0),
    specular: str = "blinn-phong",
    background=(0, 0, 0),
    constant_shininess: float | None = None,
    stats: dict | None = None,
) -> np.ndarray:
    """Shade with the C OpenMP brute force (float32, every light for every pixel).

    Parameters
    ----------
    gbuffer, lights, materials, ambient_light, specular, background
        As in :func:`manylights.shade`.
    constant_shininess : float, optional
        Use the build with this shininess as a compile-time constant (one ``.so`` per
        value). Every material referenced by a foreground pixel must have exactly this
        shininess.
    stats : dict, optional
        Filled with ``pack_s`` (host packing, :mod:`manylights.device.layout`) and ``shade_s``
        (the C call alone), as :func:`manylights.shade` fills ``shade_s``.

    Returns
    -------
    (H, W, 3) float32 linear radiance.

    Raises
    ------
    ValueError
        If ``constant_shininess`` does not match the materials' shininess.
    RuntimeError
        If gcc is missing or the build fails.
    """
    check_choice("specular", specular, SPECULARS)
    ambient_light, background = check_shade_args(
        gbuffer, lights, materials, ambient_light, background
    )
    ids = gbuffer.material_id.reshape(-1)
    if constant_shininess is not None:
        used = np.unique(ids[ids >= 0])
        s = materials.shininess[used]
        if s.size and not np.all(s == float(constant_shininess)):
            raise ValueError(
                f"constant_shininess={constant_shininess!r} but the materials in "
                f"use have shininess {np.unique(s).tolist()}; the constant build "
                "is only valid when all of them share it"
            )
    lib = _library(constant_shininess)
    t0 = time.perf_counter()
    h, w = gbuffer.shape
    n = h * w
    pix = layout.pack_pixels(gbuffer, 0, n, lib.ml_block(), np.float32)
    packed = layout.pack_lights(lights, gbuffer.eye, np.float32)
    point = packed.of_kind(layout.LIGHT_KIND_POINT)
    directional = packed.of_kind(layout.LIGHT_KIND_DIRECTIONAL)
    mats = layout.pack_materials(materials, ambient_light, np.float32)
    out = np.empty((n, 3), np.float32)
    t1 = time.perf_counter()
    rc = lib.ml_shade(
        ATTENUATION_CODES[lights.attenuation],
        SPECULAR_CODES[specular],
        n,
        pix.stride,
        pix.position,
        pix.normal,
        pix.material_id,
        mats,
        _light_planes(point),
        len(point),
        _light_planes(directional),
        len(directional),
        np.float32(lights.d_min**2),
        *(float(c) for c in background),
        out,
    )
    if rc != 0:
        raise RuntimeError(
            f"ml_shade rejected attenuation={lights.attenuation!r}, specular={specular!r}"
        )
    if stats is not None:
        stats.update(pack_s=t1 - t0, shade_s=time.perf_counter() - t1)
    return out.reshape(h, w, 3)
