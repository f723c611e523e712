"""Visual-only markers: guide rails, virtual carts and goals drawn into a MuJoCo scene.

They are added to an ``MjvScene`` after ``mjv_updateScene`` (the renderer's scene or the
passive viewer's ``user_scn``), so they never enter the physics. A person watching sees
what the controller does: each rail as a tube, each cart as a sphere whose size and
opacity grow with its probability p_i, and the goal of the intended task.

Each capsule is a separate draw of some 900 triangles in every render pass, so on a
CPU-only OpenGL (EGL on llvmpipe) a rail drawn from its 200 sampled segments cost about
2 ms per segment, 80 % of an ``rgb_array`` frame. A rail is drawn instead from the fewest
segments that stay within :data:`RAIL_TOLERANCE` of the sampled polyline
(:func:`simplify_polyline`, Ramer-Douglas-Peucker): 6 per shipped guide, and the frames
look as before (0.2 % of the pixels of a 640x480 overview frame differ from the 200-segment
drawing, where the overlapping translucent caps made the tube look beaded). GL lines (``mjGEOM_LINE``) would be cheaper still, but they are
unlit, cast no shadow and keep their pixel width at any depth, so the rail's place in
space is harder to read.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

GUIDE_COLOURS = np.array(
    [
        [0.12, 0.47, 0.71, 1.0],
        [0.84, 0.37, 0.0, 1.0],
        [0.17, 0.63, 0.17, 1.0],
        [0.58, 0.40, 0.74, 1.0],
        [0.84, 0.15, 0.16, 1.0],
        [0.55, 0.34, 0.29, 1.0],
    ],
    dtype=np.float32,
)
_EYE = np.eye(3).ravel()
RAIL_TOLERANCE = 0.002
"""Largest distance (m) between a drawn rail and its sampled polyline: a third of the tube's
radius, about half a pixel of the overview camera's 640x480 frame at the cupboard."""


def guide_colour(i: int) -> NDArray[np.float32]:
    """The RGBA colour of guide i, shared by the 3-D markers and the 2-D figures."""
    return GUIDE_COLOURS[i % len(GUIDE_COLOURS)].copy()


def _add(scene: mujoco.MjvScene) -> mujoco.MjvGeom | None:
    """Reserve the next free geom of the scene, or None if the scene is full."""
    if scene.ngeom >= scene.maxgeom:
        return None
    geom = scene.geoms[scene.ngeom]
    scene.ngeom += 1
    return geom


def simplify_polyline(points: FloatArray, tolerance: float = RAIL_TOLERANCE) -> FloatArray:
    """The points of ``points`` (n, 3) a polyline within ``tolerance`` of it needs (RDP).

    Keeps both ends; between two kept points, the farthest point from their segment is kept
    too while it is farther than ``tolerance``, recursively.
    """
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) <= 2:
        return pts.copy()
    keep = np.zeros(len(pts), dtype=bool)
    keep[[0, -1]] = True
    spans = [(0, len(pts) - 1)]
    while spans:
        i, j = spans.pop()
        if j <= i + 1:
            continue
        a, ab = pts[i], pts[j] - pts[i]
        inner = pts[i + 1 : j] - a
        length2 = float(ab @ ab)
        t = np.clip(inner @ ab / length2, 0.0, 1.0) if length2 > 0.0 else np.zeros(len(inner))
        dist = np.linalg.norm(inner - t[:, None] * ab, axis=1)
        k = int(np.argmax(dist))
        if dist[k] > tolerance:
            keep[i + 1 + k] = True
            spans += [(i, i + 1 + k), (i + 1 + k, j)]
    return pts[keep]


def add_polyline(
    scene: mujoco.MjvScene, points: FloatArray, rgba: NDArray[np.float32], width: float = 0.006
) -> None:
    """Draw a polyline as thin capsules, one per segment (see :func:`simplify_polyline`)."""
    for a, b in zip(points[:-1], points[1:], strict=True):
        geom = _add(scene)
        if geom is None:
            return
        mujoco.mjv_initGeom(
            geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), _EYE, rgba
        )
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, width, a, b)


def add_sphere(
    scene: mujoco.MjvScene, pos: FloatArray, radius: float, rgba: NDArray[np.float32]
) -> None:
    """Draw one sphere at ``pos``."""
    geom = _add(scene)
    if geom is None:
        return
    mujoco.mjv_initGeom(
        geom, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([radius, radius, radius]), pos, _EYE, rgba
    )


def visible_guides(mode: str, n_guides: int, active: int) -> list[int]:
    """The guides a person may see in assistance ``mode``: the one owner of that rule.

    ``"none"`` is the unassisted condition of a user study: no guide acts, so none is shown
    (a rail or a probability would guide the person by eye); ``"single"`` shows the one
    guide that acts, the task's (``active``); any other mode shows every guide.
    """
    if mode == "none":
        return []
    if mode == "single":
        return [active]
    return list(range(n_guides))


def add_guides(
    scene: mujoco.MjvScene,
    rails: list[FloatArray],
    carts: FloatArray,
    probabilities: FloatArray,
    goal: FloatArray | None = None,
    shown: list[int] | None = None,
) -> None:
    """Draw the rails (pass them simplified), each cart sized by p_i, and the intended goal.

    ``shown`` lists the guides to draw (see :func:`visible_guides`); None draws all. Each
    guide keeps its own colour whichever others are hidden.
    """
    for i, rail in enumerate(rails):
        if shown is not None and i not in shown:
            continue
        colour = guide_colour(i)
        colour[3] = 0.6
        add_polyline(scene, rail, colour)
        cart = guide_colour(i)
        p = float(probabilities[i])
        cart[3] = 0.35 + 0.65 * p
        add_sphere(scene, carts[i], 0.012 + 0.018 * p, cart)
    if goal is not None:
        add_sphere(scene, goal, 0.015, np.array([0.1, 0.8, 0.1, 0.5], dtype=np.float32))
