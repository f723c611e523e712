"""What a person sees of a scene: its obstacles as boxes, and where each compartment opens.

A person planning a reach knows the furniture, not the guides. This module reads that
knowledge from any scene that meets ``pvf_gym.scene.SCENE_CONTRACT``: every geom the
robot can touch (``conaffinity != 0``) becomes an oriented box (its own box, or the
bounding box MuJoCo computes for any other shape), the held object's offset from the wrist
comes from the ``home`` keyframe, and the direction in which a goal can be entered is found
by casting rays from the object's placement point. Nothing here is specific to the shipped
cupboard: the three-shelf scene, the 6-DoF arm's scene and a user's own scene work alike.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

WRIST_CLEARANCE = 0.05
"""Half-width kept free around the wrist's path (the gripper's palm is 11 cm wide), m."""
OBJECT_CLEARANCE = 0.04
"""Half-width kept free around the held object's path (a 7 cm box plus 5 mm), m."""
RAY_LENGTH = 0.6
"""How far a direction must be free, from a placement point, to count as the opening, m."""
RAY_DIRECTIONS = 200
"""Directions sampled on the sphere (a Fibonacci lattice) to find an opening."""
EXIT_MARGIN = 0.03
"""How far beyond the obstacles' bounding box an approach point lies, m."""
EXIT_CACHE = 64
"""Wrists whose :meth:`SceneMap.exit_point` a scene map remembers (the goals among them)."""


def fibonacci_sphere(n: int) -> FloatArray:
    """``n`` nearly uniform unit vectors (the Fibonacci lattice), (n, 3)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = np.pi * (1.0 + 5.0**0.5) * i
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def segments_hit_boxes(
    a: FloatArray,
    b: FloatArray,
    centers: FloatArray,
    rotations: FloatArray,
    halves: FloatArray,
    margins: FloatArray | float = 0.0,
) -> NDArray[np.bool_]:
    """Which of the segments a[s]→b[s] meet any of the oriented boxes (slab test), (S,) bool.

    ``a``, ``b`` (S, 3); ``centers`` (B, 3), ``rotations`` (B, 3, 3) box-to-world, ``halves``
    (B, 3) half sizes, grown by ``margins`` (a scalar, or (S,): each segment's own). All
    S × B pairs at once: a person's planning casts hundreds of rays and candidate segments,
    and one array operation per step of the slab test is what makes that cheap. The arrays
    are laid out (axis, box, segment), so numpy's inner loops run over the segments; the
    change to box coordinates is written out (no BLAS reduction), so a segment's answer
    does not depend on which other segments share the call.
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
    n = len(a)
    if len(centers) == 0 or n == 0:
        return np.zeros(n, dtype=np.bool_)
    ends = np.ascontiguousarray(np.concatenate([a, b]).T)  # (3, 2S)
    rel = ends[:, None, :] - centers.T[:, :, None]  # (3, B, 2S)
    axes = rotations.transpose(1, 2, 0)[:, :, :, None]  # (j, i, B, 1): R[b, j, i]
    local = axes[0] * rel[0] + axes[1] * rel[1] + axes[2] * rel[2]  # (i, B, 2S)
    la = local[:, :, :n]
    d = local[:, :, n:] - la
    half = halves.T[:, :, None] + np.asarray(margins, dtype=np.float64)
    small = np.abs(d) < 1e-12
    safe = np.where(small, 1.0, d)
    t1 = (-half - la) / safe
    t2 = (half - la) / safe
    lo = np.minimum(t1, t2)
    hi = np.maximum(t1, t2)
    lo[small] = -np.inf
    hi[small] = np.inf
    outside = small & (np.abs(la) > half)
    t_in = np.maximum(np.maximum(lo[0], lo[1]), lo[2])
    t_out = np.minimum(np.minimum(hi[0], hi[1]), hi[2])
    parallel_out = outside[0] | outside[1] | outside[2]
    hit = (t_in <= t_out) & (t_out >= 0.0) & (t_in <= 1.0) & ~parallel_out  # (B, S)
    return np.asarray(hit.any(axis=0))


def segment_hits_boxes(
    a: FloatArray, b: FloatArray, centers: FloatArray, rotations: FloatArray, halves: FloatArray
) -> bool:
    """Whether the segment a→b meets any of the oriented boxes: :func:`segments_hit_boxes` of one."""
    return bool(segments_hit_boxes(a[None], b[None], centers, rotations, halves)[0])


def home_wrist(scene: object) -> FloatArray:
    """The wrist's position at the scene's ``home`` pose, m (a fresh MjData: no episode state)."""
    model: mujoco.MjModel = scene.model  # type: ignore[attr-defined]
    data = mujoco.MjData(model)
    data.qpos[scene.qpos_ids] = scene.home_qpos  # type: ignore[attr-defined]
    mujoco.mj_kinematics(model, data)
    return np.array(data.site_xpos[scene.wrist_site_id])  # type: ignore[attr-defined]


@dataclass(frozen=True)
class SceneMap:
    """The obstacles of a scene and the held object's offset from the wrist.

    Attributes:
        centers, rotations, halves: the obstacles as oriented boxes, (B, 3), (B, 3, 3), (B, 3).
        offset: object centre minus wrist at the home pose, m (the held orientation keeps it).
        lower, upper: corners of the box around all obstacles, m.
        up: the unit vector against gravity (world +z when the scene has no gravity).
    """

    centers: FloatArray
    rotations: FloatArray
    halves: FloatArray
    offset: FloatArray
    lower: FloatArray
    upper: FloatArray
    up: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    _exits: dict[bytes, FloatArray] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    @classmethod
    def from_scene(cls, scene: object) -> SceneMap:
        """Read a :class:`pvf_gym.scene.CupboardScene` (the env's ``unwrapped.scene``)."""
        model: mujoco.MjModel = scene.model  # type: ignore[attr-defined]
        data = mujoco.MjData(model)
        data.qpos[scene.qpos_ids] = scene.home_qpos  # type: ignore[attr-defined]
        mujoco.mj_kinematics(model, data)
        centers, rotations, halves = [], [], []
        for g in scene.cupboard_geom_ids:  # type: ignore[attr-defined]
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
                continue
            rot = data.geom_xmat[g].reshape(3, 3).copy()
            aabb = model.geom_aabb[g]
            centers.append(data.geom_xpos[g] + rot @ aabb[:3])
            rotations.append(rot)
            halves.append(aabb[3:].copy())
        c = np.array(centers).reshape(-1, 3)
        r = np.array(rotations).reshape(-1, 3, 3)
        h = np.array(halves).reshape(-1, 3)
        corners = np.abs(r) @ h[:, :, None] if len(c) else np.zeros((0, 3, 1))
        reach = corners[:, :, 0]
        lower = (c - reach).min(axis=0) if len(c) else np.zeros(3)
        upper = (c + reach).max(axis=0) if len(c) else np.zeros(3)
        wrist = data.site_xpos[scene.wrist_site_id].copy()  # type: ignore[attr-defined]
        obj = data.site_xpos[scene.object_site_id].copy()  # type: ignore[attr-defined]
        gravity = np.asarray(model.opt.gravity, dtype=np.float64)
        norm = float(np.linalg.norm(gravity))
        up = -gravity / norm if norm > 0.0 else np.array([0.0, 0.0, 1.0])
        return cls(c, r, h, obj - wrist, lower, upper, up)

    def clear_many(self, a: FloatArray, b: FloatArray) -> NDArray[np.bool_]:
        """:meth:`clear` of each segment a[s]→b[s], (S, 3) each, in one test: (S,) bool.

        The wrist's segments with the boxes grown by :data:`WRIST_CLEARANCE` and the held
        object's (offset from the wrist) with them grown by :data:`OBJECT_CLEARANCE`, in one
        :func:`segments_hit_boxes` call.
        """
        a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
        b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
        n = len(a)
        margins = np.repeat([WRIST_CLEARANCE, OBJECT_CLEARANCE], n)
        ends_a = np.concatenate([a, a + self.offset])
        ends_b = np.concatenate([b, b + self.offset])
        hit = segments_hit_boxes(ends_a, ends_b, self.centers, self.rotations, self.halves, margins)
        return ~(hit[:n] | hit[n:])

    def clear(self, a: FloatArray, b: FloatArray) -> bool:
        """Whether the wrist can move a→b in a straight line with the object clear of everything."""
        return bool(self.clear_many(a, b)[0])

    def route_clear(self, points: FloatArray) -> bool:
        """Whether every segment of a polyline of wrist positions is :meth:`clear`."""
        points = np.asarray(points, dtype=np.float64)
        return len(points) < 2 or bool(self.clear_many(points[:-1], points[1:]).all())

    def inside(self, wrist: FloatArray) -> NDArray[np.bool_]:
        """Whether the held object is within the box around the obstacles (in a compartment).

        ``wrist`` (..., 3); the answer has its leading shape (a 0-d array for one wrist,
        which is truthy as a bool is).
        """
        p = np.asarray(wrist, dtype=np.float64) + self.offset
        above = p > self.lower - EXIT_MARGIN
        below = p < self.upper + EXIT_MARGIN
        return np.asarray(np.all(above & below, axis=-1))

    def opening(self, wrist: FloatArray) -> FloatArray | None:
        """The unit direction out of the compartment the object is in, or None if all is shut.

        The mean of the directions in which a ray from the object's centre runs
        :data:`RAY_LENGTH` without meeting an obstacle (all rays in one test).
        """
        p = wrist + self.offset
        directions = fibonacci_sphere(RAY_DIRECTIONS)
        hit = segments_hit_boxes(np.broadcast_to(p, directions.shape), p + RAY_LENGTH * directions,
                                 self.centers, self.rotations, self.halves)  # fmt: skip
        free = directions[~hit]
        if len(free) == 0:
            return None
        mean = np.mean(free, axis=0)
        norm = float(np.linalg.norm(mean))
        return None if norm < 1e-9 else mean / norm

    def exit_point(self, wrist: FloatArray) -> FloatArray:
        """Where the wrist is once it has drawn the object straight out of its compartment.

        ``wrist`` itself if the object is not within the obstacles' box; else the wrist
        moved along :meth:`opening`, in 1 cm steps, until the object is
        :data:`EXIT_MARGIN` beyond that box (all steps tested at once). Remembered for the
        last :data:`EXIT_CACHE` wrists (by their exact value): every plan toward a goal asks
        for the goal's approach point, and casting the rays is most of a plan's cost.
        """
        wrist = np.asarray(wrist, dtype=np.float64)
        key = wrist.tobytes()
        known = self._exits.get(key)
        if known is None:
            known = self._exit_point(wrist)
            if len(self._exits) >= EXIT_CACHE:
                self._exits.pop(next(iter(self._exits)))
            self._exits[key] = known
        return known.copy()

    def _exit_point(self, wrist: FloatArray) -> FloatArray:
        """:meth:`exit_point`, worked out."""
        if not self.inside(wrist):
            return wrist.copy()
        out = self.opening(wrist)
        if out is None:
            return wrist.copy()
        candidates = wrist + np.arange(0.01, 1.0, 0.01)[:, None] * out
        outside = np.flatnonzero(~self.inside(candidates))
        return candidates[outside[0]] if len(outside) else wrist + out
