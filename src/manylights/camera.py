"""A pinhole camera: eye, focal point, up, vertical view angle and output resolution."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .validation import as_float_array


class Camera:
    """A pinhole camera.

    Parameters
    ----------
    position, focal_point : (3,) array_like
        Eye position and the point looked at (must differ).
    view_up : (3,) array_like, default (0, 1, 0)
        Up direction; must not be parallel to ``focal_point - position``.
    view_angle : float, default 30
        Vertical field of view in degrees, in (0, 180).
    resolution : (int, int), default (640, 480)
        ``(W, H)`` in pixels.

    Examples
    --------
    >>> from manylights.camera import Camera
    >>> cam = Camera((0, 0, 5), (0, 0, 0), resolution=(320, 240))
    >>> cam.resolution, cam.aspect
    ((320, 240), 1.3333333333333333)
    """

    def __init__(
        self,
        position: Sequence[float],
        focal_point: Sequence[float],
        view_up: Sequence[float] = (0, 1, 0),
        view_angle: float = 30.0,
        resolution: tuple[int, int] = (640, 480),
    ) -> None:
        self.position = as_float_array("position", position, (3,))
        self.focal_point = as_float_array("focal_point", focal_point, (3,))
        self.view_up = as_float_array("view_up", view_up, (3,))
        d = self.focal_point - self.position
        dist = np.linalg.norm(d)
        if dist == 0:
            raise ValueError(
                f"position and focal_point must differ, both are {self.position.tolist()}"
            )
        up_len = np.linalg.norm(self.view_up)
        if up_len == 0 or np.linalg.norm(np.cross(d, self.view_up)) <= 1e-9 * dist * up_len:
            raise ValueError(
                f"view_up {self.view_up.tolist()} must be non-zero and not parallel "
                f"to the view direction {(d / dist).tolist()}"
            )
        if (
            isinstance(view_angle, bool)
            or not isinstance(view_angle, (int, float, np.number))
            or not 0 < view_angle < 180
        ):
            raise ValueError(
                f"view_angle must be a number of degrees in (0, 180), got {view_angle!r}"
            )
        self.view_angle = float(view_angle)
        res = tuple(resolution) if isinstance(resolution, (tuple, list, np.ndarray)) else None
        if (
            res is None
            or len(res) != 2
            or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in res)
            or not all(1 <= v <= 16384 for v in res)
        ):
            raise ValueError(
                f"resolution must be (W, H), two ints in [1, 16384], got {resolution!r}"
            )
        self.resolution = (int(res[0]), int(res[1]))
        for a in (self.position, self.focal_point, self.view_up):
            a.flags.writeable = False

    @property
    def direction(self) -> np.ndarray:
        """Unit view direction ``normalize(focal_point - position)``."""
        d = self.focal_point - self.position
        return d / np.linalg.norm(d)

    @property
    def aspect(self) -> float:
        """``W / H``."""
        return self.resolution[0] / self.resolution[1]

    def __repr__(self) -> str:
        return (
            f"Camera(position={self.position.tolist()}, "
            f"focal_point={self.focal_point.tolist()}, view_up={self.view_up.tolist()}, "
            f"view_angle={self.view_angle}, resolution={self.resolution})"
        )
