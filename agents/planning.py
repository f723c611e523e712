"""A person's planned hand path: a smooth curve through their via-points, minimum-jerk in time.

Point-to-point human reaching is well described by a minimum-jerk profile (Flash &
Hogan, 1985): a smooth geometric path traversed with the speed profile
s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ of the normalised time τ = t/T, which starts and ends at rest
with a bell-shaped speed. The geometric path here is a cubic spline through the
person's own via-points, parameterised by arc length.

Slow or cautious reaches are often not one smooth stroke but a series of overlapping or
separated sub-movements, each close to minimum-jerk (Milner, Exp. Brain Res. 1992; Novak,
Miller & Houk, Exp. Brain Res. 2002). :class:`SubMovementPath` is the separated case: the
same path cut into strokes with pauses between them, for the "stop_and_go" operators.

:class:`PlanStack` evaluates the single-stroke plans of many rows (copies of an env driven
at once) in one set of array operations; it and :meth:`PlannedPath.at` share
:func:`minimum_jerk`, :func:`progress` and :func:`interpolate`, elementwise on scalars or
arrays, so a row of the stack is the same numbers as its plan alone.
"""

from __future__ import annotations

from bisect import bisect_left
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

FloatArray = NDArray[np.float64]


SAMPLES = 400
"""Dense samples of every plan's spline (the same for all plans, so plans can be stacked)."""


def minimum_jerk(tau: Any) -> tuple[Any, Any]:
    """Fraction of the path done and its time derivative (per unit τ) at τ ∈ [0, 1].

    s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (Flash & Hogan 1985), τ clipped to [0, 1]; elementwise on a
    float or an array, with products only (no ``pow``), so the two agree bit for bit.
    """
    t = np.minimum(np.maximum(tau, 0.0), 1.0)
    s = t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
    ds = 30.0 * t * t * ((1.0 - t) * (1.0 - t))
    return s, ds


def progress(t: Any, start_time: Any, duration: Any) -> tuple[Any, Any]:
    """Fraction of a single-stroke plan done at ``t`` and its rate, 1/s (zero outside it).

    Elementwise on floats or arrays (one entry per plan of a :class:`PlanStack`).
    """
    tau = (t - start_time) / duration
    frac, dfrac = minimum_jerk(tau)
    moving = (tau > 0.0) & (tau < 1.0)
    return frac, np.where(moving, dfrac, 0.0) / duration


def interpolate(
    frac: Any, a0: Any, a1: Any, p0: FloatArray, p1: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Position at arc-length fraction ``frac`` between two dense samples, and the tangent.

    The samples are at fractions ``a0 < frac <= a1`` (or ``frac = a0`` at the start), at
    positions ``p0``, ``p1`` (..., 3); the tangent is d(position)/d(frac) on that piece.
    Elementwise: scalars and one sample pair, or arrays over rows and their pairs.
    """
    span = np.maximum(np.asarray(a1) - a0, 1e-12)
    w = np.asarray((frac - a0) / span)[..., None]
    pos = (1.0 - w) * p0 + w * p1
    tangent = (p1 - p0) / np.asarray(span)[..., None]
    return pos, tangent


class PlannedPath:
    """Desired hand position and velocity along a spline through ``via_points`` in ``duration`` s.

    The spline is first fitted by chord length, then resampled by arc length so that the
    minimum-jerk profile sets the actual speed along the curve.
    """

    def __init__(self, via_points: FloatArray, duration: float, start_time: float = 0.0) -> None:
        pts = np.asarray(via_points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
            raise ValueError(f"via_points must be (P>=2, 3), got shape {pts.shape}")
        if not duration > 0.0:
            raise ValueError(f"duration={duration!r} must be > 0")
        chord = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
        if chord[-1] <= 0.0:
            raise ValueError("via_points must not all coincide")
        curve = CubicSpline(chord / chord[-1], pts, bc_type="natural")
        u = np.linspace(0.0, 1.0, SAMPLES)
        dense = curve(u)
        arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))]
        self.length = float(arc[-1])
        self._arc = arc / arc[-1]
        self._arc_list = self._arc.tolist()
        self._dense = dense
        self.duration = float(duration)
        self.start_time = float(start_time)

    def _progress(self, t: float) -> tuple[float, float]:
        """Fraction of the path done at ``t`` and its rate, 1/s (zero outside the motion)."""
        frac, rate = progress(t, self.start_time, self.duration)
        return float(frac), float(rate)

    def point(self, frac: float) -> tuple[FloatArray, FloatArray]:
        """Position at arc-length fraction ``frac`` and the path's tangent d(position)/d(frac).

        The piece is found by bisection on a list (a scalar search, no array call).
        """
        i = min(max(bisect_left(self._arc_list, frac) - 1, 0), SAMPLES - 2)
        a = self._arc_list
        return interpolate(frac, a[i], a[i + 1], self._dense[i], self._dense[i + 1])

    def at(self, t: float) -> tuple[FloatArray, FloatArray]:
        """(position, velocity) desired at time ``t`` (held at the ends outside the motion)."""
        frac, rate = self._progress(t)
        pos, tangent = self.point(frac)
        return pos, tangent * rate

    @property
    def end_time(self) -> float:
        """When the planned motion is over."""
        return self.start_time + self.duration


class SubMovementPath(PlannedPath):
    """The same spline, traversed as separate minimum-jerk strokes with pauses in between.

    Args:
        via_points: as for :class:`PlannedPath`.
        breaks: arc-length fractions where strokes end, strictly increasing in (0, 1);
            ``K`` breaks make ``K + 1`` strokes.
        stroke_durations: ``K + 1`` durations, s, one per stroke.
        pauses: ``K`` rests, s, the hand held still after each of the first ``K`` strokes.
        start_time: when the first stroke starts, s.

    ``duration`` is the whole schedule, strokes and pauses, so ``end_time`` is when the
    last stroke ends.
    """

    def __init__(
        self,
        via_points: FloatArray,
        breaks: Sequence[float],
        stroke_durations: Sequence[float],
        pauses: Sequence[float],
        start_time: float = 0.0,
    ) -> None:
        cuts = np.asarray(breaks, dtype=np.float64)
        strokes = np.asarray(stroke_durations, dtype=np.float64)
        rests = np.asarray(pauses, dtype=np.float64)
        if cuts.ndim != 1 or len(strokes) != len(cuts) + 1 or len(rests) != len(cuts):
            raise ValueError(
                f"need K breaks, K+1 stroke durations and K pauses; got {len(cuts)}, "
                f"{len(strokes)}, {len(rests)}"
            )
        edges = np.r_[0.0, cuts, 1.0]
        if np.any(np.diff(edges) <= 0.0):
            raise ValueError(f"breaks={cuts.tolist()} must increase strictly inside (0, 1)")
        if np.any(strokes <= 0.0) or np.any(rests < 0.0):
            raise ValueError("stroke durations must be > 0 and pauses >= 0")
        super().__init__(via_points, float(strokes.sum() + rests.sum()), start_time)
        self._edges = edges
        self._strokes = strokes
        starts = np.r_[0.0, np.cumsum(strokes[:-1] + rests)]
        self._stroke_starts = starts
        self.pauses = rests

    def _progress(self, t: float) -> tuple[float, float]:
        local = t - self.start_time
        if local <= 0.0:
            return 0.0, 0.0
        i = int(np.searchsorted(self._stroke_starts, local, side="right") - 1)
        tau = (local - self._stroke_starts[i]) / self._strokes[i]
        s, ds = minimum_jerk(tau)
        span = self._edges[i + 1] - self._edges[i]
        rate = 0.0 if tau >= 1.0 else span * ds / self._strokes[i]
        return float(self._edges[i] + span * s), float(rate)


class PlanStack:
    """The single-stroke :class:`PlannedPath` of each of n rows, evaluated for all at once.

    A batched operator holds one plan per copy of the env; :meth:`at` gives every row's
    desired position and velocity in one set of elementwise array operations (every plan
    has :data:`SAMPLES` dense samples, so they stack). Row k's numbers depend only on row
    k's plan and time, and are those of its plan's own :meth:`PlannedPath.at`.
    """

    def __init__(self, n: int) -> None:
        self.arc = np.zeros((n, SAMPLES))
        self.arc[:, 1:] = 1.0
        self.dense = np.zeros((n, SAMPLES, 3))
        self.start_time = np.zeros(n)
        self.duration = np.ones(n)
        self._base = (np.arange(n) * SAMPLES)[:, None]

    def set(self, k: int, plan: PlannedPath) -> None:
        """Row ``k`` follows ``plan`` from now on (a single stroke: not a SubMovementPath)."""
        if type(plan)._progress is not PlannedPath._progress:
            raise TypeError(f"a PlanStack holds single-stroke plans, not {type(plan).__name__}")
        self.arc[k] = plan._arc
        self.dense[k] = plan._dense
        self.start_time[k] = plan.start_time
        self.duration[k] = plan.duration

    @property
    def end_time(self) -> FloatArray:
        """When each row's planned motion is over, (n,)."""
        return np.asarray(self.start_time + self.duration)

    def at(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(position, velocity) of every row at its time, ``t`` (m, n) → (m, n, 3) each.

        Several times per row (e.g. now and a delay ago) in one call, broadcast over rows.
        """
        frac, rate = progress(t, self.start_time, self.duration)
        below = self.arc[None] < frac[..., None]  # (m, n, SAMPLES)
        i = np.minimum(np.maximum(below.sum(axis=-1) - 1, 0), SAMPLES - 2)
        flat = (self._base[:, 0] + i).ravel()
        arc = self.arc.reshape(-1)
        dense = self.dense.reshape(-1, 3)
        shape = i.shape
        a0 = arc[flat].reshape(shape)
        a1 = arc[flat + 1].reshape(shape)
        p0 = dense[flat].reshape(*shape, 3)
        p1 = dense[flat + 1].reshape(*shape, 3)
        pos, tangent = interpolate(frac, a0, a1, p0, p1)
        return pos, tangent * np.asarray(rate)[..., None]
