"""``--transform DX,DY,DZ[,YAW_DEG]``: one placement of points and guides in a scene's frame.

A user's guides and goal points come in the frame they were recorded in; a scene wants them
in its own (the arm's base frame, see the shipped MJCF files). The placement is a
translation in metres, then optionally a rotation by ``YAW_DEG`` about the vertical axis
through the start point, so a library turned towards another side of the arm keeps its
start where the translation put it. ``pvf guides import`` and ``pvf scene new`` read the
same flag through :func:`parse_transform`, so points and guides placed with one text land
in one place.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Transform:
    """A translation ``(dx, dy, dz)`` in m, then a rotation of ``yaw_deg`` about z through the start."""

    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_deg: float = 0.0

    @property
    def rotation(self) -> FloatArray:
        """The 3x3 rotation about world z by ``yaw_deg`` (right-handed, counter-clockwise from above)."""
        c, s = np.cos(np.radians(self.yaw_deg)), np.sin(np.radians(self.yaw_deg))
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def apply(self, points: ArrayLike, start: ArrayLike) -> FloatArray:
        """Place ``points`` (..., 3): ``R (x - start) + start + d``, with ``start`` before the move.

        Translating first and then turning about the moved start is the same map, written so
        that the start itself goes exactly to ``start + d``.
        """
        x = np.asarray(points, dtype=np.float64)
        p = np.asarray(start, dtype=np.float64)
        return (x - p) @ self.rotation.T + p + np.asarray(self.translation)


def parse_transform(text: str) -> Transform:
    """``DX,DY,DZ`` or ``DX,DY,DZ,YAW_DEG`` as a :class:`Transform`; ValueError naming the text."""
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) not in (3, 4) or not all(np.isfinite(values)):
        raise ValueError(
            f"--transform {text!r}: give DX,DY,DZ (metres) or DX,DY,DZ,YAW_DEG, four finite "
            "numbers at most, e.g. 0.3,0,0.1,90"
        )
    return Transform((values[0], values[1], values[2]), values[3] if len(values) == 4 else 0.0)


def parse_point(text: str, flag: str) -> FloatArray:
    """``X,Y,Z`` in metres as a (3,) array; ValueError naming ``flag`` and the text."""
    try:
        values = [float(p) for p in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not all(np.isfinite(values)):
        raise ValueError(
            f"{flag} {text!r}: give three finite numbers X,Y,Z in metres, e.g. 0.6,-0.4,0.36"
        )
    return np.array(values)
