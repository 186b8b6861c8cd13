"""The narrow, validated records passed between stages: GBuffer, Lights, Materials.

Each record validates once, in its constructor; everything downstream trusts it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._validate import as_float_array
from .conventions import ATTENUATIONS, check_choice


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
            fg = a[ids >= 0]
            if not np.all(np.isfinite(fg)):
                raise ValueError(f"{name} contains NaN or Inf at foreground pixels")
            arrays[name] = np.ascontiguousarray(a)
        self._position = arrays["position"]
        self._normal = arrays["normal"]
        self._material_id = np.ascontiguousarray(ids, dtype=np.int32)
        self._eye = as_float_array("eye", eye, (3,))
        for a in (self._position, self._normal, self._material_id, self._eye):
            a.flags.writeable = False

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

    def to_exr(self, path: str | Path) -> None:
        """Write one multi-channel EXR (``P.X P.Y P.Z N.X N.Y N.Z material_id``)."""
        from .exr import write_gbuffer_exr

        write_gbuffer_exr(self, path)

    @classmethod
    def from_exr(cls, path: str | Path) -> GBuffer:
        """Read a G-buffer EXR written by :meth:`to_exr` or by another renderer."""
        from .exr import read_gbuffer_exr

        return read_gbuffer_exr(path)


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
        self.attenuation = check_choice("attenuation", attenuation, ATTENUATIONS)
        pos = as_float_array("position", position, (None, 4))
        n = pos.shape[0]
        w = pos[:, 3]
        if not np.all((w == 0) | (w == 1)):
            i = int(np.argmax((w != 0) & (w != 1)))
            raise ValueError(
                f"position[:, 3] (w) must be 0 (directional) or 1 (point), "
                f"got {w[i]!r} at light {i}"
            )
        dir_len = np.linalg.norm(pos[:, :3], axis=1)
        if np.any((w == 0) & (dir_len == 0)):
            i = int(np.argmax((w == 0) & (dir_len == 0)))
            raise ValueError(
                f"position[{i}] is a directional light (w = 0) with a zero-length "
                "direction; xyz must point towards the light"
            )
        self.position = pos
        self.color = as_float_array("color", color, (n, 3), nonnegative=True)
        self.intensity = (
            np.ones(n)
            if intensity is None
            else as_float_array("intensity", intensity, (n,), nonnegative=True)
        )
        if attenuation == "windowed":
            if radius is None:
                raise ValueError(
                    'attenuation="windowed" needs radius, an (N,) array of positive light radii'
                )
            self.radius = as_float_array("radius", radius, (n,), nonnegative=True)
            if np.any(self.radius == 0):
                raise ValueError(
                    f"radius must be > 0, got 0 at light {int(np.argmax(self.radius == 0))}"
                )
        else:
            if radius is not None:
                raise ValueError(
                    f"radius is only used with attenuation='windowed', not {attenuation!r}"
                )
            self.radius = None
        if not (
            isinstance(d_min, (int, float, np.floating, np.integer))
            and np.isfinite(d_min)
            and d_min > 0
        ):
            raise ValueError(f"d_min must be a finite number > 0, got {d_min!r}")
        self.d_min = float(d_min)
        for a in (self.position, self.color, self.intensity, self.radius):
            if a is not None:
                a.flags.writeable = False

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
        self.ambient = as_float_array("ambient", ambient, (None, 3), nonnegative=True)
        m = self.ambient.shape[0]
        if m == 0:
            raise ValueError("Materials needs at least one material, got M = 0")
        self.diffuse = as_float_array("diffuse", diffuse, (m, 3), nonnegative=True)
        self.specular = as_float_array("specular", specular, (m, 3), nonnegative=True)
        self.shininess = as_float_array("shininess", shininess, (m,), nonnegative=True)
        for a in (self.ambient, self.diffuse, self.specular, self.shininess):
            a.flags.writeable = False

    def __len__(self) -> int:
        return self.ambient.shape[0]

    def __repr__(self) -> str:
        return f"Materials({len(self)})"
