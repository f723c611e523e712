"""The human cost: what a person's reach costs them, never measured along a guide.

The reward a learned operator is trained on (:class:`agents.body.HumanBody`). Optimal
feedback control models reaching as the minimum of a cost of effort and accuracy under
the body's noise and delay (Todorov & Jordan, Nat. Neurosci. 2002), with a cost of the
time the movement takes (Shadmehr et al., J. Neurosci. 2010) and of its jerk (Flash &
Hogan, J. Neurosci. 1985). Per env step of dt seconds (each term one function below):

* progress (:func:`progress_term`): ``progress_weight`` × the decrease of the wrist's
  geodesic distance to the goal *through the scene* (:class:`GeodesicField`, shortest paths
  on a grid of the free space of :class:`agents.scene_map.SceneMap`: the furniture only);
* success (:func:`success_term`): ``success_bonus`` on the step the object is placed;
* time (:func:`time_term`): −``time_weight`` × dt;
* effort (:func:`effort_term`): −``effort_weight`` × ‖F‖² dt, F the force the arm applies;
* jerk (:func:`jerk_term`): −``jerk_weight`` × ‖x⃛‖² dt, x⃛ from the wrist's velocity by
  finite differences;
* collision (:func:`collision_term`): −``collision_penalty`` per new collision event.

No term reads the guides, the rails or the library: progress is geodesic on the scene,
success and collisions are the env's scene events (object at its placement point, a
cupboard contact).

**Why in the agents layer, not the env.** Effort is the *arm's* force, which only the body
knows (the env's action may be any operator's), and the geodesic needs the scene map,
which lives in :mod:`agents.scene_map`. The env therefore keeps its own reward for other
users, and :class:`agents.body.HumanBody` replaces it; ``pvf_gym`` never imports ``agents``.

**Defaults** (:meth:`HumanCost.defaults`), in units of seconds of time (``time_weight`` = 1
per s), set by normalisations, not fitted (a fit on the unassisted column was not done):

* effort: pushing at the person's comfort force for a second costs a second,
  ``effort_weight`` = 1 / F_c² (F_c = ``comfort_force``: what a person chooses to push
  with, :class:`agents.person.PersonParams`);
* progress: a metre is worth the time it takes at the person's mean hand speed,
  ``progress_weight`` = 1 / ``speed`` s/m, so a reach at that speed breaks even on time;
* jerk: fitted on the unassisted column: the shipped people's unassisted reaches on
  ``Cupboard-v0`` (``python scripts/fit_human_cost.py``: 4 users, 2 tasks, 3 episodes,
  24 successes) last :data:`PEOPLE_DURATION` s with ∫‖x⃛‖² dt = :data:`PEOPLE_JERK`; the
  weight makes that jerk cost :data:`JERK_SHARE` of that time. (A minimum-jerk reach of
  0.5 m in 2 s has 720 A²/D⁵ = 5.6 m²/s⁵, Flash & Hogan 1985; an impedance-driven wrist
  sampled at 50 Hz has far more, so the ideal would not scale the measured term);
* success: :data:`SUCCESS_BONUS` s; collision: :data:`COLLISION_PENALTY` s per event.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from agents.person import NEAR_GOAL, PersonParams
from agents.scene_map import SceneMap, segments_hit_boxes
from pvf_gym.conventions import OBS_GOAL, OBS_VELOCITY, OBS_WRIST

FloatArray = NDArray[np.float64]

SUCCESS_BONUS = 10.0
"""The value of placing the object, in seconds of time (uncalibrated)."""
COLLISION_PENALTY = 5.0
"""The cost of one collision event, in seconds of time (uncalibrated)."""
PEOPLE_DURATION = 2.538
"""Mean duration of the people's successful unassisted reaches, s (``scripts/fit_human_cost.py``)."""
PEOPLE_JERK = 1061.5
"""Their mean ∫‖x⃛‖² dt, m²/s⁵ (``scripts/fit_human_cost.py``)."""
JERK_SHARE = 0.01
"""The share of the people's unassisted time their jerk costs (the jerk weight's fit).

A tenth was tried first: an exploring policy's jerk then cost about 40 s per episode
(against 10 s of time), and learning only made it still; at a hundredth the people's
reach pays 0.025 s for its jerk and an exploring policy about 4 s."""
GRID_SPACING = 0.03
"""The geodesic grid's spacing, m."""
GRID_PAD = 0.3
"""How far the grid reaches beyond the obstacles, the goal and the start, m."""


@dataclass(frozen=True)
class HumanCost:
    """The weights of the human cost (module docstring; ``pvf train`` options of the same names)."""

    progress_weight: float
    time_weight: float
    effort_weight: float
    jerk_weight: float
    collision_penalty: float
    success_bonus: float

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"human cost weight {name}={value!r} must be a finite number >= 0")

    @classmethod
    def defaults(cls, params: PersonParams | None = None, **given: float) -> HumanCost:
        """The default weights for a person (see the module docstring), ``given`` replacing them."""
        p = params or PersonParams()
        weights = {
            "progress_weight": 1.0 / p.speed,
            "time_weight": 1.0,
            "effort_weight": 1.0 / p.comfort_force**2,
            "jerk_weight": JERK_SHARE * PEOPLE_DURATION / PEOPLE_JERK,
            "collision_penalty": COLLISION_PENALTY,
            "success_bonus": SUCCESS_BONUS,
        }
        unknown = sorted(set(given) - set(weights))
        if unknown:
            raise ValueError(f"unknown human cost weights {unknown}; valid: {sorted(weights)}")
        return cls(**{**weights, **{k: float(v) for k, v in given.items()}})


def progress_term(weight: float, before: float, after: float) -> float:
    """``weight`` × (d_before − d_after): the geodesic distance to go that was covered."""
    return weight * (before - after)


def success_term(bonus: float, success: bool) -> float:
    """``bonus`` on the step the object is placed."""
    return bonus if success else 0.0


def time_term(weight: float, dt: float) -> float:
    """−``weight`` × dt: the cost of the time the step takes."""
    return -weight * dt


def effort_term(weight: float, force: FloatArray, dt: float) -> float:
    """−``weight`` × ‖F‖² dt: the step's share of ∫‖F‖² dt (F the arm's force, N)."""
    f = np.asarray(force, dtype=np.float64)
    return -weight * float(f @ f) * dt


def jerk(v0: FloatArray, v1: FloatArray, v2: FloatArray, dt: float) -> FloatArray:
    """x⃛ ≈ (v₂ − 2v₁ + v₀) / dt² from three successive velocities, m/s³."""
    return (np.asarray(v2) - 2.0 * np.asarray(v1) + np.asarray(v0)) / dt**2


def jerk_term(weight: float, jerk_now: FloatArray, dt: float) -> float:
    """−``weight`` × ‖x⃛‖² dt: the step's share of ∫‖x⃛‖² dt."""
    j = np.asarray(jerk_now, dtype=np.float64)
    return -weight * float(j @ j) * dt


def collision_term(penalty: float, new_events: int) -> float:
    """−``penalty`` per collision event that began during the step."""
    return -penalty * float(new_events)


def _points_clear(m: SceneMap, points: FloatArray, margin: float) -> NDArray[np.bool_]:
    """Which points lie outside every obstacle box grown by ``margin``, (P,) bool."""
    rel = points[:, None, :] - m.centers[None]  # (P, B, 3)
    local = np.einsum("pbi,bij->pbj", rel, m.rotations)
    inside = np.all(np.abs(local) <= m.halves[None] + margin, axis=2)
    return ~inside.any(axis=1)


class GeodesicField:
    """The wrist's shortest-path distance to a goal through a scene's free space, m.

    Nodes of a grid of :data:`GRID_SPACING` around the obstacles are free when the wrist
    and the held object (at the scene map's offset) both lie outside every obstacle grown
    by half the grid's diagonal, so no edge between two free neighbours (26-connected)
    crosses an obstacle. Distances from the goal by Dijkstra's algorithm; at a point, the
    least over its cell's free corners of their distance plus the straight way to them
    (the Euclidean distance where no corner is free or the point is off the grid).
    """

    def __init__(self, scene_map: SceneMap, goal: FloatArray, start: FloatArray) -> None:
        self.goal = np.asarray(goal, dtype=np.float64)
        h = GRID_SPACING
        lo = np.minimum.reduce([scene_map.lower, self.goal, start]) - GRID_PAD
        hi = np.maximum.reduce([scene_map.upper, self.goal, start]) + GRID_PAD
        self.origin = lo
        self.shape = tuple(int(n) for n in np.ceil((hi - lo) / h).astype(int) + 1)
        idx = np.indices(self.shape).reshape(3, -1).T
        nodes = lo + h * idx
        margin = 0.5 * math.sqrt(3.0) * h
        free = _points_clear(scene_map, nodes, margin) & _points_clear(
            scene_map, nodes + scene_map.offset, margin
        )
        n = len(nodes)
        grid = np.arange(n).reshape(self.shape)
        rows, cols, weights = [], [], []
        steps = [s for s in np.ndindex(3, 3, 3) if s > (1, 1, 1)]
        for s in steps:
            d = np.array(s) - 1
            sl_a = tuple(slice(max(0, -k), self.shape[i] - max(0, k)) for i, k in enumerate(d))
            sl_b = tuple(slice(max(0, k), self.shape[i] - max(0, -k)) for i, k in enumerate(d))
            a, b = grid[sl_a].ravel(), grid[sl_b].ravel()
            both = free[a] & free[b]
            rows.append(a[both])
            cols.append(b[both])
            weights.append(np.full(int(both.sum()), h * float(np.linalg.norm(d))))
        self.scene_map = scene_map
        close = np.flatnonzero(free & (np.linalg.norm(nodes - self.goal, axis=1) <= NEAR_GOAL))
        near = close[self._straight(nodes[close])]
        source = n
        rows.append(np.full(len(near), source))
        cols.append(near)
        weights.append(np.linalg.norm(nodes[near] - self.goal, axis=1))
        r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
        graph = coo_matrix((w, (r, c)), shape=(n + 1, n + 1)).tocsr()
        dist = dijkstra(graph, directed=False, indices=source)[:n]
        self.distance = np.where(free, dist, np.inf).reshape(self.shape)

    def _straight(self, points: FloatArray) -> NDArray[np.bool_]:
        """Which wrists reach the goal in a straight line, wrist and object meeting nothing."""
        m = self.scene_map
        goal = np.broadcast_to(self.goal, points.shape)
        wrist = segments_hit_boxes(points, goal, m.centers, m.rotations, m.halves)
        held = segments_hit_boxes(points + m.offset, goal + m.offset, m.centers, m.rotations,
                                  m.halves)  # fmt: skip
        return ~(wrist | held)

    def __call__(self, point: FloatArray) -> float:
        """The geodesic distance from ``point`` (a wrist position) to the goal, m.

        Within :data:`agents.person.NEAR_GOAL` of the goal with nothing in between, the
        straight distance (the last stretch of a reach is a straight line).
        """
        p = np.asarray(point, dtype=np.float64)
        straight = float(np.linalg.norm(p - self.goal))
        if straight <= NEAR_GOAL and self._straight(p[None])[0]:
            return straight
        cell = np.floor((p - self.origin) / GRID_SPACING).astype(int)
        best = math.inf
        for corner in np.ndindex(2, 2, 2):
            k = cell + np.array(corner)
            if np.any(k < 0) or np.any(k >= np.array(self.shape)):
                continue
            d = float(self.distance[tuple(k)])
            if math.isfinite(d):
                node = self.origin + GRID_SPACING * k
                best = min(best, d + float(np.linalg.norm(p - node)))
        return best if math.isfinite(best) else float(np.linalg.norm(p - self.goal))


_FIELDS: dict[tuple[bytes, bytes], GeodesicField] = {}
"""Geodesic fields by (scene map, goal): the same scene's fields are built once per process."""


def shared_field(scene_map: SceneMap, goal: FloatArray, start: FloatArray) -> GeodesicField:
    """The :class:`GeodesicField` of ``goal`` in ``scene_map``, built once per process.

    The key is the map's boxes and held-object offset, the goal and ``start`` (the point
    the grid must also span), exactly.
    """
    m = scene_map
    scene = b"".join(np.ascontiguousarray(a).tobytes()
                     for a in (m.centers, m.rotations, m.halves, m.offset))  # fmt: skip
    where = np.concatenate([np.asarray(goal, np.float64), np.asarray(start, np.float64)])
    key = (scene, where.tobytes())
    if key not in _FIELDS:
        _FIELDS[key] = GeodesicField(scene_map, goal, start)
    return _FIELDS[key]


class HumanReward:
    """The human cost's terms step by step for one env: :meth:`start`, then :meth:`step`.

    Geodesic fields are built once per goal (the goal is in the observation) and kept.
    """

    def __init__(self, cost: HumanCost, scene_map: SceneMap, dt: float) -> None:
        self.cost = cost
        self.scene_map = scene_map
        self.dt = float(dt)
        self._fields: dict[bytes, GeodesicField] = {}
        self._field: GeodesicField | None = None
        self._distance = 0.0
        self._velocities: list[FloatArray] = []
        self._collisions = 0

    def field(self, goal: FloatArray, start: FloatArray) -> GeodesicField:
        """The geodesic field of ``goal`` (built on first use, shared by every reward of the
        same scene in this process: the training envs, the teacher's and the evaluation's).

        Its grid spans the scene, the goal and the first episode's ``start`` toward it.
        """
        key = np.round(np.asarray(goal, dtype=np.float64), 6).tobytes()
        if key not in self._fields:
            self._fields[key] = shared_field(self.scene_map, goal, start)
        return self._fields[key]

    def start(self, obs: NDArray[Any], info: dict[str, Any]) -> None:
        """A new episode from its first observation and info."""
        wrist = np.asarray(obs[OBS_WRIST], dtype=np.float64)
        self._field = self.field(np.asarray(obs[OBS_GOAL], dtype=np.float64), wrist)
        self._distance = self._field(wrist)
        self._velocities = [np.asarray(obs[OBS_VELOCITY], dtype=np.float64)] * 2
        self._collisions = int(info.get("n_collisions", 0))

    def step(self, obs: NDArray[Any], info: dict[str, Any], force: FloatArray) -> dict[str, float]:
        """The terms of one step (each named as in the module docstring), from the env's
        current (undelayed) observation and info and the arm's applied force (N)."""
        assert self._field is not None, "HumanReward.start must come first"
        c, dt = self.cost, self.dt
        distance = self._field(np.asarray(obs[OBS_WRIST], dtype=np.float64))
        v = np.asarray(obs[OBS_VELOCITY], dtype=np.float64)
        j = jerk(self._velocities[0], self._velocities[1], v, dt)
        collisions = int(info.get("n_collisions", self._collisions))
        terms = {
            "progress": progress_term(c.progress_weight, self._distance, distance),
            "success": success_term(c.success_bonus, bool(info.get("success", False))),
            "time": time_term(c.time_weight, dt),
            "effort": effort_term(c.effort_weight, force, dt),
            "jerk": jerk_term(c.jerk_weight, j, dt),
            "collision": collision_term(c.collision_penalty, collisions - self._collisions),
        }
        self._distance = distance
        self._velocities = [self._velocities[1], v]
        self._collisions = collisions
        return terms
