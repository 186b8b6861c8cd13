"""The narrow, validated records passed between stages: GBuffer, Lights, Materials.

Each record validates once, in its constructor; everything downstream trusts it. Records
own their data: arrays are copied at construction and exposed read-only (attributes are
properties), so a write through the caller's array, or to an attribute, can neither
bypass validation nor make a cache keyed on the record (the light tree) stale.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .conventions import ATTENUATIONS, check_choice
from .validation import all_finite_at, as_float_array


class GBuffer:
    """Per-pixel world-space positions, normals and material ids, plus the eye.

    Parameters
    ----------
    position, normal : (H, W, 3) array_like, float32 or float64
        World-space position and (not necessarily unit) normal of each pixel.
        Values at background pixels are ignored (NaN allowed there).
    material_id : (H, W) integer array_like
        Index into :class:`Materials`; ``-1`` marks background.
    eye : (3,) array_like
        The camera position (``V = normalize(eye - x)``).

    Examples
    --------
    >>> import numpy as np, manylights as ml
    >>> p = np.zeros((2, 2, 3), np.float32); n = np.tile(np.float32([0, 0, 1]), (2, 2, 1))
    >>> gb = ml.GBuffer(p, n, np.zeros((2, 2), np.int32), eye=(0, 0, 5))
    >>> gb.shape
    (2, 2)
    """

    def __init__(self, position, normal, material_id, eye) -> None:
        ids = np.asarray(material_id)
        if not np.issubdtype(ids.dtype, np.integer):
            raise TypeError(f"material_id must be an integer array, got dtype {ids.dtype}")
        if ids.ndim != 2 or ids.size == 0:
            raise ValueError(f"material_id must have shape (H, W) with H, W >= 1, got {ids.shape}")
        if np.any(ids < -1):
            raise ValueError(f"material_id must be >= -1 (-1 = background), got min {ids.min()}")
        if ids.size and ids.max() > np.iinfo(np.int32).max:
            raise ValueError("material_id values must fit in int32")
        h, w = ids.shape
        arrays = {}
        for name, value in (("position", position), ("normal", normal)):
            a = np.asarray(value)
            if a.dtype not in (np.float32, np.float64):
                raise TypeError(f"{name} must be float32 or float64, got dtype {a.dtype}")
            if a.shape != (h, w, 3):
                raise ValueError(
                    f"{name} must have shape {(h, w, 3)} to match material_id, got {a.shape}"
                )
            if not all_finite_at(a, ids >= 0):
                raise ValueError(f"{name} contains NaN or Inf at foreground pixels")
            arrays[name] = np.array(a, order="C", copy=True)  # owned (see Lights)
        self._position = arrays["position"]
        self._normal = arrays["normal"]
        self._material_id = np.array(ids, dtype=np.int32, order="C", copy=True)
        self._eye = as_float_array("eye", eye, (3,))
        for a in (self._position, self._normal, self._material_id, self._eye):
            a.flags.writeable = False
        self._exr_report = None

    position = property(lambda self: self._position, doc="(H, W, 3) world-space positions.")
    normal = property(lambda self: self._normal, doc="(H, W, 3) world-space normals.")
    material_id = property(lambda self: self._material_id, doc="(H, W) int32 ids, -1 background.")
    eye = property(lambda self: self._eye, doc="(3,) float64 eye position.")

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)``."""
        return self._material_id.shape  # type: ignore[return-value]

    @property
    def foreground(self) -> np.ndarray:
        """Boolean ``(H, W)`` mask of pixels that show geometry."""
        return self._material_id >= 0

    def __repr__(self) -> str:
        h, w = self.shape
        return (
            f"GBuffer({w}x{h}, {int(self.foreground.sum())} foreground pixels, "
            f"eye={self._eye.tolist()})"
        )

    @property
    def exr_report(self):
        """What :meth:`from_exr` found and did (:class:`manylights.io.exr.ExrReport`), or None."""
        return self._exr_report

    @property
    def background_source(self) -> str:
        """How background pixels were told apart: the rules applied and their counts."""
        if self._exr_report is not None:
            return self._exr_report.background_source
        return f"material_id = -1 (given): {int((~self.foreground).sum())} background pixels"

    def to_exr(self, path: str | Path) -> None:
        """Write one multi-channel EXR (``P.X P.Y P.Z N.X N.Y N.Z material_id``)."""
        from .io.exr import write_gbuffer_exr

        write_gbuffer_exr(self, path)

    @classmethod
    def from_exr(
        cls,
        path: str | Path,
        *,
        eye=None,
        layer: str | None = None,
        channels: dict | None = None,
        background="auto",
        max_pixels: int | None = None,
    ) -> GBuffer:
        """Read a G-buffer EXR written by :meth:`to_exr` or by another renderer.

        Parameters
        ----------
        path : str or path-like
            The EXR file (its first part).
        eye : (3,) array_like, optional
            The camera position. Taken, in this order, from ``eye=``, the file's standard
            ``worldToCamera`` header attribute, manylights' ``manylights:eye`` metadata;
            Blender and Mitsuba store none, so their files need ``eye=``.
        layer : str, optional
            The layer (channel-name prefix, e.g. ``"ViewLayer"``) when several layers
            hold position passes; ``""`` selects unprefixed channels.
        channels : dict, optional
            Channel names for renderers whose passes users name themselves:
            ``{"position": "P", "normal": ("nx", "ny", "nz"), "id": "obj.I",
            "depth": "Z", "alpha": "A", "object_index": "IndexOB.X"}``; a pass name
            stands for its ``.X/.Y/.Z`` channels; ``None`` ignores that kind. Kinds not
            given are recognized by name (:mod:`manylights.io.exr_channels`: Blender/Cycles,
            Mitsuba 3, manylights, ``P``/``N``, ``position``/``normal``).
        background : "auto", str or sequence of str
            The rules that mark background pixels (:mod:`manylights.io.exr_pixels`):
            ``"nan"`` (non-finite position), ``"id"`` (id < 0), ``"alpha"`` (alpha = 0),
            ``"depth"`` (depth >= 1e9 or <= 0), ``"object_index"`` (Blender's
            ``IndexOB`` or Mitsuba's ``shape_index`` = 0), ``"zero"``
            (position and normal all 0). ``"auto"`` applies all the file has channels
            for except ``"object_index"``; only ``"id"`` for manylights' own files.
        max_pixels : int, optional
            Largest display or data window read (default
            :data:`manylights.io.exr.MAX_PIXELS` = 2**25, 8K UHD fits): a header claiming
            more is refused before anything is allocated.

        Returns
        -------
        GBuffer
            float32 positions and normals, int32 ids; :attr:`exr_report` says which
            channels were read, where the eye came from, each background rule's pixel
            count (:attr:`background_source`), how many non-unit (filtered) normals were
            rescaled to unit length and how many foreground normals are zero (unlit:
            ambient only, :mod:`manylights.conventions`).

        Notes
        -----
        Material ids: manylights' ``material_id`` and Blender's ``IndexMA`` (material
        Pass Index, 0 by default) or ``IndexOB`` (object Pass Index, if there is no
        ``IndexMA``) are the material index as they are; Mitsuba's ``shape_index``
        (``S.I`` or ``shape_index.I``; 1, 2, ... in ``scene.shapes()`` order, 0 where no
        shape is hit) becomes ``shape_index - 1``, so 0 is background. No id channel:
        material 0 everywhere. Ids must be whole numbers: a filtered id pass (Mitsuba's
        default gaussian filter) is refused; render ids with 1 sample per pixel and a
        box filter, or pass ``channels={"id": None}``.

        Raises
        ------
        FileNotFoundError
            ``path`` does not exist.
        ValueError
            Unreadable, corrupt or truncated file (the message names it); a window over
            ``max_pixels``; missing, unknown or ambiguous channels or layers (the message
            lists the channels found); an unknown ``channels`` key or ``background``
            rule; non-integer ids; no eye; NaN/Inf at foreground pixels.
        TypeError
            ``channels``, ``layer``, ``background`` or ``max_pixels`` of the wrong type.

        Examples
        --------
        >>> import os, tempfile, numpy as np, OpenImageIO as oiio, manylights as ml
        >>> names = ["ViewLayer." + c for c in ("Combined.A", "Depth.Z", "IndexMA.X",
        ...     "Normal.X", "Normal.Y", "Normal.Z", "Position.X", "Position.Y", "Position.Z")]
        >>> pix = np.zeros((1, 3, 9), np.float32)  # Blender's empty pixel: zeros, depth 1e10
        >>> pix[0, :, 1] = 1e10
        >>> pix[0, 1] = [1, 4.5, 2, 0, 0, 1, 0.1, 0.2, 0]  # a surface with material 2
        >>> spec = oiio.ImageSpec(3, 1, 9, oiio.FLOAT); spec.channelnames = names
        >>> path = os.path.join(tempfile.mkdtemp(), "blender.exr")
        >>> out = oiio.ImageOutput.create(path)
        >>> out.open(path, spec) and out.write_image(pix) and out.close()
        True
        >>> gb = ml.GBuffer.from_exr(path, eye=(0, -5, 2))
        >>> gb.material_id.tolist()
        [[-1, 2, -1]]
        >>> gb.exr_report.background_rules  # pixels each rule marks as background
        {'nan': 0, 'id': 0, 'alpha': 2, 'depth': 2, 'zero': 2}
        """
        from .io.exr import MAX_PIXELS, read_gbuffer_exr

        read = read_gbuffer_exr(
            path,
            eye=eye,
            layer=layer,
            channels=channels,
            background=background,
            max_pixels=MAX_PIXELS if max_pixels is None else max_pixels,
        )
        try:
            gbuffer = cls(read.position, read.normal, read.material_id, read.eye)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{read.report.path!r}: invalid G-buffer: {exc}") from exc
        gbuffer._exr_report = read.report
        return gbuffer


class Lights:
    """A set of point and directional lights sharing one attenuation mode.

    Parameters
    ----------
    position : (N, 4) array_like
        Homogeneous: ``w = 1`` point light at xyz; ``w = 0`` directional light whose
        xyz points towards the light (must be non-zero).
    color : (N, 3) array_like, >= 0
    intensity : (N,) array_like, >= 0, optional (default 1)
    attenuation : {"none", "inverse_square", "windowed"}
    radius : (N,) array_like, > 0, required for ``"windowed"``
    d_min : float, > 0
        Distance clamp of the inverse-square denominator.

    Examples
    --------
    >>> import manylights as ml
    >>> lights = ml.Lights([[0, 0, 2, 1], [0, 1, 1, 0]], [[1, 1, 1], [0.2, 0.2, 0.3]])
    >>> len(lights), int(lights.is_point.sum())
    (2, 1)
    """

    def __init__(
        self, position, color, intensity=None, attenuation="none", radius=None, d_min=1e-4
    ) -> None:
        self._attenuation = check_choice("attenuation", attenuation, ATTENUATIONS)
        pos = as_float_array("position", position, (None, 4))
        n = pos.shape[0]
        w = pos[:, 3]
        if not np.all((w == 0) | (w == 1)):
            i = int(np.argmax((w != 0) & (w != 1)))
            raise ValueError(
                f"position[:, 3] (w) must be 0 (directional) or 1 (point), "
                f"got {w[i]!r} at light {i}"
            )
        # zero-length means all components zero (a norm of (1e-200, 0, 0) underflows to 0)
        dir_zero = np.max(np.abs(pos[:, :3]), axis=1, initial=0.0) == 0
        if np.any((w == 0) & dir_zero):
            i = int(np.argmax((w == 0) & dir_zero))
            raise ValueError(
                f"position[{i}] is a directional light (w = 0) with a zero-length "
                "direction; xyz must point towards the light"
            )
        self._position = pos
        self._color = as_float_array("color", color, (n, 3), nonnegative=True)
        self._intensity = (
            np.ones(n)
            if intensity is None
            else as_float_array("intensity", intensity, (n,), nonnegative=True)
        )
        if attenuation == "windowed":
            if radius is None:
                raise ValueError(
                    'attenuation="windowed" needs radius, an (N,) array of positive light radii'
                )
            self._radius = as_float_array("radius", radius, (n,), nonnegative=True)
            if np.any(self._radius == 0):
                raise ValueError(
                    f"radius must be > 0, got 0 at light {int(np.argmax(self._radius == 0))}"
                )
        else:
            if radius is not None:
                raise ValueError(
                    f"radius is only used with attenuation='windowed', not {attenuation!r}"
                )
            self._radius = None
        if not (
            isinstance(d_min, (int, float, np.floating, np.integer))
            and np.isfinite(d_min)
            and d_min > 0
        ):
            raise ValueError(f"d_min must be a finite number > 0, got {d_min!r}")
        self._d_min = float(d_min)
        for a in (self._position, self._color, self._intensity, self._radius):
            if a is not None:
                a.flags.writeable = False

    # Read-only views of owned copies: a record cannot change after validation (caches
    # such as the light-tree's key on the record itself).
    position = property(lambda self: self._position, doc="(N, 4) float64 homogeneous positions.")
    color = property(lambda self: self._color, doc="(N, 3) float64 colours.")
    intensity = property(lambda self: self._intensity, doc="(N,) float64 intensities.")
    radius = property(lambda self: self._radius, doc="(N,) float64 radii, or None.")
    attenuation = property(lambda self: self._attenuation, doc="The attenuation mode (str).")
    d_min = property(lambda self: self._d_min, doc="Inverse-square distance clamp (float).")

    def __len__(self) -> int:
        return self.position.shape[0]

    @property
    def is_point(self) -> np.ndarray:
        """Boolean ``(N,)``: True for point lights (``w = 1``)."""
        return self.position[:, 3] == 1

    @property
    def kind(self) -> np.ndarray:
        """``(N,)`` int8 kind codes: the index in ``conventions.LIGHT_KINDS`` (0 point,
        1 directional)."""
        return np.where(self.is_point, 0, 1).astype(np.int8)

    @property
    def radiance(self) -> np.ndarray:
        """``(N, 3)`` float64 ``I_i · C_i``."""
        return self.color * self.intensity[:, None]

    def __repr__(self) -> str:
        return (
            f"Lights({len(self)}: {int(self.is_point.sum())} point, "
            f"{int((~self.is_point).sum())} directional, attenuation={self.attenuation!r})"
        )


class Materials:
    """Material table indexed by ``material_id``.

    Parameters
    ----------
    ambient, diffuse, specular : (M, 3) array_like, >= 0
        ``Ca``, ``Cd``, ``Cs``.
    shininess : (M,) array_like, >= 0
        The exponent ``s`` (any non-negative real; ``0`` gives a constant lobe).

    Examples
    --------
    >>> import manylights as ml
    >>> m = ml.Materials([[0.1] * 3], [[0.8, 0.2, 0.2]], [[0.5] * 3], [32])
    >>> len(m)
    1
    """

    def __init__(self, ambient, diffuse, specular, shininess) -> None:
        self._ambient = as_float_array("ambient", ambient, (None, 3), nonnegative=True)
        m = self._ambient.shape[0]
        if m == 0:
            raise ValueError("Materials needs at least one material, got M = 0")
        self._diffuse = as_float_array("diffuse", diffuse, (m, 3), nonnegative=True)
        self._specular = as_float_array("specular", specular, (m, 3), nonnegative=True)
        self._shininess = as_float_array("shininess", shininess, (m,), nonnegative=True)
        for a in (self._ambient, self._diffuse, self._specular, self._shininess):
            a.flags.writeable = False

    ambient = property(lambda self: self._ambient, doc="(M, 3) float64 ``Ca``.")
    diffuse = property(lambda self: self._diffuse, doc="(M, 3) float64 ``Cd``.")
    specular = property(lambda self: self._specular, doc="(M, 3) float64 ``Cs``.")
    shininess = property(lambda self: self._shininess, doc="(M,) float64 ``s``.")

    def __len__(self) -> int:
        return self.ambient.shape[0]

    def __repr__(self) -> str:
        return f"Materials({len(self)})"
