"""The shading protocol: one request record, one registry of methods, one ``stats`` schema.

:func:`manylights.shade` validates its arguments once into a :class:`ShadeRequest` and
hands it, with the method's own keyword options, to the registered :class:`Method`'s
``run(request, **options) -> Shaded``. Every method — brute force included — is one module
of this package that calls :func:`register` at import (:mod:`manylights.methods` imports
them all), so :data:`REGISTRY` is the one list of method names.

``stats`` schema
----------------
Every method reports the keys of :data:`COMMON_STATS`; its own keys are documented in its
:class:`Method` record: ``stats`` (reported whenever some pixel is lit) and
``extra_stats`` (only under the condition each description names).
``tests/test_methods_protocol.py`` checks both for every registered method.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..conventions import ATTENUATIONS, PRECISIONS, SPECULARS, check_choice
from ..device import layout
from ..device.kernel_config import KernelConfig, kernel_config
from ..device.runtime import DeviceContext, get_context
from ..records import GBuffer, Lights, Materials
from ..shading_inputs import check_shade_args
from .light_chunks import run_in_chunks
from .option_types import OptionType
from .radiance_range import range_scale, scaled_request, unscale_image

#: Keys every method reports in ``stats`` (with :func:`manylights.shade`'s ``stats={}``).
COMMON_STATS: dict[str, str] = {
    "method": "the method asked for (str)",
    "device": "the OpenCL device: platform, version and name (str)",
    "kernel": "the method's main kernel build, described (str)",
    "options": "that build's compiler options (tuple of str)",
    "shade_s": "seconds in the shading kernels, builds excluded (float)",
    "light_chunks": "parts the light set was shaded in, each fitting one device buffer "
    "(1 unless it did not; :mod:`.light_chunks`) (int)",
    "radiance_scale": "power of two intensities and ambient were scaled by for the kernels "
    "so that no sum overflows (1.0 unless needed; :mod:`.radiance_range`) (float)",
}

#: Where settings presets are used (:attr:`Preset.uses`).
PRESET_USES: tuple[str, ...] = ("auto", "bench", "stability")


class Shaded(NamedTuple):
    """A method's result: the ``(H, W, 3)`` image and its ``stats``."""

    image: np.ndarray
    stats: dict


@dataclass(frozen=True, eq=False)
class ShadeRequest:
    """Everything a shading method gets besides its own options, validated once.

    Built by :func:`manylights.shade`; ``dataclasses.replace`` (or :meth:`derive`) gives a
    variant (another G-buffer or precision) validated again.

    Attributes
    ----------
    gbuffer, lights, materials
        The scene records.
    ambient_light, background : (3,) float64
        ``A`` of the model and the colour of pixels with ``material_id < 0``.
    precision : {"float32", "float64"}
    specular : {"blinn-phong", "phong", "none"}
    device : DeviceContext
        Resolved from anything :func:`manylights.device.runtime.get_context` takes.
    progress : bool or None
        Show a progress bar (None: only for long work on a terminal).
    launch_work : int
        Pixel-light evaluations per kernel launch (progress and Ctrl-C granularity).
    pixel_tile : int
        Pixels per device-side tile of brute force (bounds device memory).
    """

    gbuffer: GBuffer
    lights: Lights
    materials: Materials
    ambient_light: object = (0, 0, 0)
    background: object = (0, 0, 0)
    precision: str = "float32"
    specular: str = "blinn-phong"
    device: object = None
    progress: bool | None = None
    launch_work: int = 1 << 27
    pixel_tile: int = 1 << 22

    def __post_init__(self) -> None:
        check_choice("precision", self.precision, PRECISIONS)
        check_choice("specular", self.specular, SPECULARS)
        ambient, background = check_shade_args(
            self.gbuffer, self.lights, self.materials, self.ambient_light, self.background
        )
        layout.to_precision("background", background, np.dtype(self.precision).type)
        dc = self.device if isinstance(self.device, DeviceContext) else get_context(self.device)
        if self.precision == "float64" and not dc.has_fp64:
            raise ValueError(
                f"precision='float64' needs fp64, which {dc.describe()} lacks; "
                "use precision='float32'"
            )
        for name, value in (("ambient_light", ambient), ("background", background), ("device", dc)):
            object.__setattr__(self, name, value)

    @property
    def dtype(self):
        """The kernels' scalar type, ``np.float32`` or ``np.float64``."""
        return np.float64 if self.precision == "float64" else np.float32

    def derive(self, **changes) -> ShadeRequest:
        """This request with ``changes`` (validated like a new one)."""
        return dataclasses.replace(self, **changes)

    def kernel_config(self, *, specialize: bool = True, compensated: bool = True) -> KernelConfig:
        """The brute-force kernel build for this scene (:func:`manylights.device.kernel_config`);
        ``specialize`` and ``compensated`` are the options of the methods that run it."""
        for name, value in (("specialize", specialize), ("compensated", compensated)):
            if not isinstance(value, (bool, np.bool_)):
                raise TypeError(f"{name} must be True or False, got {value!r}")
        return kernel_config(
            self.gbuffer,
            self.lights,
            self.materials,
            precision=self.precision,
            specular=self.specular,
            specialize=bool(specialize),
            compensated=bool(compensated),
        )

    def background_image(self) -> np.ndarray:
        """``(H, W, 3)`` of the background colour in the kernels' type (nothing to light)."""
        bg = self.background.astype(self.dtype)
        return np.broadcast_to(bg, self.gbuffer.shape + (3,)).copy()


@dataclass(frozen=True)
class Preset:
    """A setting of a method worth running, and which tools run it.

    Attributes
    ----------
    options : mapping
        Keyword arguments of :func:`manylights.shade`: the method's options and
        ``precision``.
    uses : tuple of {"auto", "bench", "stability"}
        ``"auto"``: a candidate of ``method="auto"`` (cheapest first); ``"bench"``: a
        setting of ``manylights bench`` (``--quick`` keeps the first); ``"stability"``: a
        column of ``manylights stability`` besides the method's defaults.
    label : str
        Column label in the stability table (after the method and precision).
    attenuations : tuple of str
        Light attenuations the preset is meant for (auto skips the others).
    relative : tuple of str
        Options given relative to the scene's RMS radiance (auto scales them by its pilot's).
    stated_error : bool
        Whether the method's stated error (:attr:`Method.error_option`, or
        ``stats["error_bound"]``) holds with this preset; if not, its error is measured only.
    """

    options: Mapping[str, object]
    uses: tuple[str, ...]
    label: str = ""
    attenuations: tuple[str, ...] = ATTENUATIONS
    relative: tuple[str, ...] = ()
    stated_error: bool = True


@dataclass(frozen=True)
class Method:
    """A shading method: its runner, keyword options with defaults, what it promises and
    reports, and its settings presets.

    ``run(request, **options) -> Shaded`` gets a :class:`ShadeRequest` and the options
    merged over :attr:`options` (:func:`resolve_options`).

    Attributes
    ----------
    exact : bool
        Every light at every pixel (float rounding only).
    error_option : str or None
        The option that states the method's per-pixel relative error, if one does.
    option_types : mapping of str to OptionType
        The type of each option (:mod:`.option_types`), one per key of :attr:`options`;
        :func:`resolve_options` checks every value with it.
    radiance_options, radiance_stats : tuple of str
        Options and ``stats`` keys in radiance units (an absolute ``epsilon``, an
        ``error_bound``): scaled with the lights when a sum would overflow
        (:mod:`.radiance_range`).
    exponent_share : float
        Share of the precision's exponent range the radiance bound may use before the
        scene is scaled (0.5 where the method's arithmetic squares radiance-sized values).
    stats, extra_stats : mapping of str to str
        The method's own ``stats`` keys (besides :data:`COMMON_STATS`) and what they
        mean: always reported when some pixel is lit, and only under a stated condition.
    presets : tuple of Preset
    """

    name: str
    run: Callable[..., Shaded]
    options: Mapping[str, object] = field(default_factory=dict)
    option_types: Mapping[str, OptionType] = field(default_factory=dict)
    radiance_options: tuple[str, ...] = ()
    radiance_stats: tuple[str, ...] = ()
    exponent_share: float = 1.0
    exact: bool = False
    summary: str = ""
    error_option: str | None = None
    stats: Mapping[str, str] = field(default_factory=dict)
    extra_stats: Mapping[str, str] = field(default_factory=dict)
    presets: tuple[Preset, ...] = ()

    def presets_for(self, use: str) -> list[Preset]:
        """The presets of ``use`` (one of :data:`PRESET_USES`), in order."""
        check_choice("use", use, PRESET_USES)
        return [p for p in self.presets if use in p.uses]


#: Every registered method, by name, in registration order.
REGISTRY: dict[str, Method] = {}


def register(method: Method) -> Method:
    """Add ``method`` to :data:`REGISTRY` (a method module calls this at import)."""
    if method.name in REGISTRY:
        raise ValueError(f"a method named {method.name!r} is registered already")
    if set(method.option_types) != set(method.options):
        raise ValueError(
            f"method {method.name!r}: option_types must declare exactly its options "
            f"{sorted(method.options)}, got {sorted(method.option_types)}"
        )
    REGISTRY[method.name] = method
    return method


def names() -> tuple[str, ...]:
    """Names of every registered method (``"brute"`` first)."""
    return tuple(REGISTRY)


def get(name: str) -> Method:
    """The registered method ``name``; ``ValueError`` listing the valid ones otherwise."""
    check_choice("method", name, names())
    return REGISTRY[name]


def resolve_options(method: Method, given: Mapping[str, object]) -> dict:
    """``given`` keyword options merged over the method's defaults, each checked by its
    declared type (:attr:`Method.option_types`, NumPy scalars made Python numbers); unknown
    names refused.

    A name that is an option of other methods only (``specialize=`` on a light-tree
    method, say) is refused all the same, with the methods that take it named.
    """
    unknown = sorted(set(given) - set(method.options))
    if unknown:
        valid = ", ".join(sorted(method.options)) or "none"
        elsewhere = [
            f"{name!r} is an option of {', '.join(owners)}"
            for name in unknown
            if (owners := [m.name for m in REGISTRY.values() if name in m.options])
        ]
        hint = f" ({'; '.join(elsewhere)})" if elsewhere else ""
        raise TypeError(
            f"method={method.name!r} takes no option {', '.join(map(repr, unknown))}; "
            f"its options are: {valid}{hint}"
        )
    merged = {**method.options, **given}
    return {name: method.option_types[name].check(name, v) for name, v in merged.items()}


def run_method(request: ShadeRequest, name: str, options: Mapping[str, object]) -> Shaded:
    """Run method ``name`` on ``request`` with ``options``; ``stats`` gets ``method`` and
    ``device`` (the other :data:`COMMON_STATS` come from the method)."""
    method = get(name)
    options = resolve_options(method, options)
    # one range policy for every method (.radiance_range)
    k = range_scale(request, method.exponent_share)
    if k:
        request = scaled_request(request, k)
        for key in method.radiance_options:
            if options.get(key) is not None:
                options[key] = math.ldexp(options[key], -k)
    image, stats = run_in_chunks(method.run, request, options)  # (.light_chunks)
    if k:
        image = unscale_image(request, image, k)
        radiance_stats = {key for m in REGISTRY.values() for key in m.radiance_stats}
        for key in radiance_stats & set(stats):
            stats[key] = math.ldexp(stats[key], k)
    stats = {**stats, "method": name, "device": request.device.describe()}
    return Shaded(image, {**stats, "radiance_scale": math.ldexp(1.0, -k)})
