"""The reference path of a task: tracking error and path length still to go.

The benchmark's tracking error must mean the same thing in all three assistance modes,
so it is measured against a fixed curve — the intended task's guide mean sampled once
at construction — and never against the moving carts, which exist only in some modes.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class PathArrays(NamedTuple):
    """A path's packed arrays, as :func:`closest_on_path` and the observation kernel read them.

    ``start`` (M-1, 3) segment starts, ``seg`` (M-1, 3) segment vectors, ``seg_len_sq`` and
    ``seg_len`` (M-1,) their squared lengths and lengths, ``to_go_after`` (M-1,) the arc
    length from each segment's end to the path's end.
    """

    start: FloatArray
    seg: FloatArray
    seg_len_sq: FloatArray
    seg_len: FloatArray
    to_go_after: FloatArray


class ReferencePath:
    """A polyline through ``points`` (M, 3) with point-to-path distance queries."""

    def __init__(self, points: FloatArray) -> None:
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 2:
            raise ValueError(f"reference path needs (M>=2, 3) points, got shape {points.shape}")
        self.points = points
        self._start = np.ascontiguousarray(points[:-1])
        self._seg = np.ascontiguousarray(points[1:] - points[:-1])
        self._seg_len_sq = np.maximum(np.einsum("ij,ij->i", self._seg, self._seg), 1e-18)
        seg_len = np.sqrt(self._seg_len_sq)
        # Arc length from the end of each segment to the end of the path.
        self._to_go_after = np.concatenate([np.cumsum(seg_len[::-1])[::-1][1:], [0.0]])
        self._seg_len = seg_len
        self.length = float(seg_len.sum())

    @property
    def arrays(self) -> PathArrays:
        """Segment starts, vectors, squared lengths, lengths and arc length after each end."""
        return PathArrays(self._start, self._seg, self._seg_len_sq, self._seg_len, self._to_go_after)

    def closest(self, x: FloatArray) -> tuple[float, float]:
        """Return (distance from x to the path, arc length from the closest point to the end)."""
        return closest_on_path(
            np.ascontiguousarray(x, dtype=np.float64), self._start, self._seg,
            self._seg_len_sq, self._seg_len, self._to_go_after,
        )  # fmt: skip


@njit(cache=True)
def closest_on_path(
    x: FloatArray,
    start: FloatArray,
    seg: FloatArray,
    seg_len_sq: FloatArray,
    seg_len: FloatArray,
    to_go_after: FloatArray,
) -> tuple[float, float]:
    """Nearest point on the polyline by projecting x on every segment (clamped)."""
    best = np.inf
    best_to_go = 0.0
    for i in range(start.shape[0]):
        r0 = x[0] - start[i, 0]
        r1 = x[1] - start[i, 1]
        r2 = x[2] - start[i, 2]
        t = (r0 * seg[i, 0] + r1 * seg[i, 1] + r2 * seg[i, 2]) / seg_len_sq[i]
        t = min(max(t, 0.0), 1.0)
        d0 = r0 - t * seg[i, 0]
        d1 = r1 - t * seg[i, 1]
        d2 = r2 - t * seg[i, 2]
        dist_sq = d0 * d0 + d1 * d1 + d2 * d2
        if dist_sq < best:
            best = dist_sq
            best_to_go = to_go_after[i] + (1.0 - t) * seg_len[i]
    return float(np.sqrt(best)), best_to_go
