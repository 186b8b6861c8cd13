"""``manylights.shade``: the lighting sum on an OpenCL device, by any registered method."""

from __future__ import annotations

import numpy as np

from . import methods
from .conventions import check_choice
from .records import GBuffer, Lights, Materials

#: Pixel-light evaluations per kernel launch: ~0.1–0.5 s on 2 CPU cores, so a long
#: shade shows progress and stops promptly on Ctrl-C (``ShadeRequest.launch_work``).
LAUNCH_WORK = 1 << 27
#: Pixels per device-side tile of brute force; bounds device memory (~48 bytes per pixel
#: in float32; ``ShadeRequest.pixel_tile``).
PIXEL_TILE = 1 << 22


def shade(
    gbuffer: GBuffer,
    lights: Lights,
    materials: Materials,
    *,
    ambient_light=(0, 0, 0),
    method: str = "brute",
    precision: str = "float32",
    specular: str = "blinn-phong",
    background=(0, 0, 0),
    device=None,
    progress: bool | None = None,
    stats: dict | None = None,
    **method_options,
) -> np.ndarray:
    """Shade a G-buffer with OpenCL kernels.

    Parameters
    ----------
    gbuffer, lights, materials
        The scene (see :class:`GBuffer`, :class:`Lights`, :class:`Materials`).
    ambient_light : (3,) array_like
        ``A`` in the model (:mod:`manylights.conventions`).
    method : str
        A registered method (:func:`manylights.methods.names`): ``"brute"`` (every light
        for every pixel, the default), ``"tiled"``, ``"clustered"``, ``"lightcuts"``,
        ``"stochastic"``, ``"auto"``; see :mod:`manylights.methods`.
    precision : {"float32", "float64"}
        Kernel arithmetic; float64 needs a device with fp64.
    specular : {"blinn-phong", "phong", "none"}
    background : (3,) array_like
        Colour of pixels with ``material_id < 0``.
    device : None, str or pyopencl.Device
        See :func:`manylights.device.runtime.choose_device` (``PYOPENCL_CTX`` is honoured).
    progress : bool, optional
        Show a progress bar; default: only for long renders on a terminal.
    stats : dict, optional
        Filled with what the method reports: ``method``, ``device``, ``kernel`` (the main
        build, described), ``options`` (its compiler options), ``shade_s`` and
        ``radiance_scale`` and ``light_chunks`` (see Notes) for every method, and the
        method's own keys (``Method.stats``; brute force: ``build_s``, ``upload_s``,
        ``download_s``, ``launches``).
    **method_options
        Options of ``method``; unknown names raise ``TypeError`` listing the valid ones.
        Brute force (and ``"tiled"``/``"clustered"``, which run its kernel over light
        lists) take ``specialize=True`` (build a kernel with only what this scene uses:
        light kinds, specular or not, a constant shininess as squarings; ``False`` runs
        the general kernel) and ``compensated=True`` (Kahan-compensated sums over light
        blocks and launches, a float32 error independent of the light count; ``False``
        sums naively, for comparison). Other methods refuse both.

    Returns
    -------
    (H, W, 3) linear radiance, float32 (float64 with ``precision="float64"``).

    Raises
    ------
    ValueError
        Bad arguments or option values (named); a result that does not fit the output
        precision (the pixel and its value are named: use ``precision="float64"``); a
        light set or image larger than one device buffer for a method that cannot split it.

    Notes
    -----
    Sums that might overflow the kernels' precision are computed on the scene scaled by a
    power of two and multiplied back in float64 (:mod:`manylights.methods.radiance_range`);
    ``stats["radiance_scale"]`` is that scale (1.0 for ordinary scenes, which run as
    they are). Options are checked by their declared types
    (:mod:`manylights.methods.option_types`); NumPy scalars work as Python numbers.

    Examples
    --------
    >>> import numpy as np, manylights as ml
    >>> gb = ml.GBuffer(np.zeros((1, 1, 3)), np.float64([[[0, 0, 1]]]), [[0]], eye=(0, 0, 1))
    >>> lights = ml.Lights([[0, 0, 2, 1]], [[1, 1, 1]], attenuation="inverse_square")
    >>> mats = ml.Materials([[0, 0, 0]], [[0.5, 0.5, 0.5]], [[0, 0, 0]], [1])
    >>> ml.shade(gb, lights, mats)[0, 0]
    array([0.125, 0.125, 0.125], dtype=float32)
    """
    check_choice("method", method, methods.names())
    if stats is not None and not isinstance(stats, dict):
        raise TypeError(f"stats must be a dict (it is filled in), got {type(stats).__name__}")
    request = methods.ShadeRequest(
        gbuffer,
        lights,
        materials,
        ambient_light=ambient_light,
        background=background,
        precision=precision,
        specular=specular,
        device=device,
        progress=progress,
        launch_work=LAUNCH_WORK,
        pixel_tile=PIXEL_TILE,
    )
    image, reported = methods.run_method(request, method, method_options)
    if stats is not None:
        stats.update(reported)
    return image
