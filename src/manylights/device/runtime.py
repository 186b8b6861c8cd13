"""OpenCL device choice, contexts and program builds (cached per context and options).

Device choice, in order: the ``device=`` argument; ``PYOPENCL_CTX`` (pyopencl's own
syntax, e.g. ``"0"`` or ``"0:0"``); else the first CPU device of Debian's PoCL
(``pocl-opencl-icd``), else the first device found. Running on PyPI's
``pocl-binary-distribution`` (PoCL 3.0-rc2, no hardware FMA on these machines: about
10× slower) warns.
"""

from __future__ import annotations

import importlib.resources
import logging
import os
import warnings
from dataclasses import dataclass, field

import pyopencl as cl

log = logging.getLogger("manylights")

INSTALL_HINT = (
    "install an OpenCL driver: on Debian/Ubuntu `apt-get install pocl-opencl-icd` "
    "(CPU), or your GPU vendor's OpenCL ICD"
)


BUILD_FAILURE_HINT = (
    "If this device's OpenCL compiler is at fault, choose another device with device=... or "
    "PYOPENCL_CTX (`manylights info` lists them), or " + INSTALL_HINT
)


class SlowPlatformWarning(UserWarning):
    """Shading runs on an OpenCL platform known to be far slower than an alternative."""


def max_buffer_bytes(dc: DeviceContext) -> int:
    """The largest single buffer the device accepts (``CL_DEVICE_MAX_MEM_ALLOC_SIZE``)."""
    return int(dc.device.max_mem_alloc_size)


def kernel_dir() -> str:
    """The directory holding the shipped ``.cl``/``.h`` kernel sources."""
    path = importlib.resources.files("manylights") / "kernels"
    return str(path)


def kernel_source(name: str) -> str:
    return (importlib.resources.files("manylights") / "kernels" / name).read_text()


def is_slow_pocl(platform: cl.Platform) -> bool:
    """PyPI's pocl-binary-distribution (PoCL 3.0-rc*): no hardware FMA here."""
    return "pocl" in platform.name.lower() and "3.0-rc" in platform.version.lower()


def _platforms() -> list[cl.Platform]:
    try:
        platforms = cl.get_platforms()
    except cl.Error as exc:  # e.g. PLATFORM_NOT_FOUND_KHR when no ICD is installed
        raise RuntimeError(f"no OpenCL platform found ({exc}); {INSTALL_HINT}") from exc
    if not platforms:
        raise RuntimeError(f"no OpenCL platform found; {INSTALL_HINT}")
    return platforms


def all_devices() -> list[tuple[int, int, cl.Device]]:
    """``(platform index, device index, device)`` for every device of every platform."""
    out = []
    for pi, plat in enumerate(_platforms()):
        try:
            devs = plat.get_devices()
        except cl.Error:
            devs = []
        out.extend((pi, di, d) for di, d in enumerate(devs))
    return out


def _default_device() -> cl.Device:
    devs = all_devices()
    if not devs:
        raise RuntimeError(f"OpenCL platforms exist but none has a device; {INSTALL_HINT}")

    def rank(item):
        _, _, d = item
        plat = d.platform
        return (
            is_slow_pocl(plat),
            "pocl" not in plat.name.lower(),
            "debian" not in plat.version.lower(),
        )

    return sorted(devs, key=rank)[0][2]


def choose_device(device=None) -> cl.Device:
    """Resolve ``device=``: None, a ``pyopencl.Device``, or a string ``"P:D"`` / name part."""
    if isinstance(device, cl.Device):
        return device
    if device is None:
        spec = os.environ.get("PYOPENCL_CTX")
        if not spec:
            return _default_device()
        device = spec
    if not isinstance(device, str):
        raise TypeError(
            f"device must be None, a pyopencl.Device or a string like '0:0', "
            f"got {type(device).__name__}"
        )
    devs = all_devices()
    parts = device.split(":")
    if all(p.strip().isdigit() for p in parts if p.strip()) and parts[0].strip():
        pi = int(parts[0])
        di = int(parts[1]) if len(parts) > 1 and parts[1].strip() else 0
        for p, d, dev in devs:
            if (p, d) == (pi, di):
                return dev
    else:
        for _, _, dev in devs:
            if device.lower() in f"{dev.platform.name} {dev.name}".lower():
                return dev
    listing = "; ".join(f"{p}:{d} {dev.platform.name} / {dev.name}" for p, d, dev in devs)
    raise ValueError(f"device={device!r} matches no OpenCL device; available: {listing}")


@dataclass
class DeviceContext:
    """A device with its context, queue and program cache."""

    device: cl.Device
    context: cl.Context
    queue: cl.CommandQueue
    programs: dict = field(default_factory=dict)

    @property
    def has_fp64(self) -> bool:
        return bool(self.device.double_fp_config)

    def describe(self) -> str:
        return f"{self.device.platform.name} {self.device.platform.version} / {self.device.name}"

    def program(self, name: str, options: tuple[str, ...]) -> cl.Program:
        """Build (once per options) the kernel file ``name``; raise with the log on failure."""
        key = (name, options)
        if key in self.programs:
            return self.programs[key]
        opts = [*options, "-I", kernel_dir()]
        prog = cl.Program(self.context, kernel_source(name))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", cl.CompilerWarning)
            try:
                prog.build(options=opts)
            except cl.RuntimeError as exc:
                raise RuntimeError(
                    f"building kernels/{name} with {' '.join(options)} failed on "
                    f"{self.describe()}:\n{exc}\n{BUILD_FAILURE_HINT}"
                ) from exc
        build_log = prog.get_build_info(self.device, cl.program_build_info.LOG).strip()
        if build_log or caught:
            log.info(
                "build log for kernels/%s %s on %s:\n%s",
                name,
                " ".join(options),
                self.describe(),
                build_log,
            )
        self.programs[key] = prog
        return prog


_contexts: dict[int, DeviceContext] = {}


def get_context(device=None) -> DeviceContext:
    """The cached :class:`DeviceContext` for ``device`` (see :func:`choose_device`)."""
    dev = choose_device(device)
    key = dev.int_ptr
    if key not in _contexts:
        if is_slow_pocl(dev.platform):
            warnings.warn(
                f"shading on {dev.platform.name} {dev.platform.version}: PyPI's "
                "pocl-binary-distribution has no hardware FMA here and runs ~10x slower "
                "than Debian's pocl-opencl-icd; select that with device= or PYOPENCL_CTX",
                SlowPlatformWarning,
                stacklevel=3,
            )
        ctx = cl.Context([dev])
        _contexts[key] = DeviceContext(dev, ctx, cl.CommandQueue(ctx))
    return _contexts[key]


def programs_built() -> int:
    """Kernel programs built so far in this process, over every device context (a call
    that raises it compiled a kernel; the benchmark then times another call)."""
    return sum(len(ctx.programs) for ctx in _contexts.values())


def info_lines() -> list[str]:
    """Human-readable platform/device listing, marking the default device."""
    lines = []
    try:
        chosen = choose_device(None)
    except (RuntimeError, ValueError) as exc:
        return [f"no usable OpenCL device: {exc}"]
    for pi, plat in enumerate(_platforms()):
        slow = "  [slow: PyPI pocl-binary-distribution]" if is_slow_pocl(plat) else ""
        lines.append(f"platform {pi}: {plat.name} | {plat.version}{slow}")
        for di, dev in enumerate(plat.get_devices()):
            mark = "  <- used" if dev.int_ptr == chosen.int_ptr else ""
            fp64 = "fp64" if dev.double_fp_config else "no fp64"
            lines.append(
                f"  device {pi}:{di}: {dev.name} | {dev.version} | driver "
                f"{dev.driver_version} | {dev.max_compute_units} CUs | "
                f"{dev.global_mem_size / 2**30:.1f} GiB | {fp64}{mark}"
            )
    lines.append(
        f"pyopencl {cl.VERSION_TEXT}; PYOPENCL_CTX={os.environ.get('PYOPENCL_CTX', '(unset)')}"
    )
    return lines
