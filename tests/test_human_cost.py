"""The human cost (agents.human_cost): every term by hand, the geodesic on a known scene.

* Each term is its formula on numbers worked out here.
* The geodesic distance is the straight one in free space and the way around a wall
  (within the grid's error, never shorter than the true shortest path).
* A step of HumanReward adds the terms of the env's state and the arm's force, and the
  defaults follow their stated normalisations.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.human_cost import (
    JERK_SHARE,
    PEOPLE_DURATION,
    PEOPLE_JERK,
    GeodesicField,
    HumanCost,
    HumanReward,
    collision_term,
    effort_term,
    jerk,
    jerk_term,
    progress_term,
    success_term,
    time_term,
)
from agents.person import PersonParams
from agents.scene_map import SceneMap


def test_terms_by_hand() -> None:
    assert progress_term(4.0, 0.50, 0.48) == pytest.approx(0.08)
    assert success_term(10.0, True) == 10.0 and success_term(10.0, False) == 0.0
    assert time_term(1.0, 0.02) == pytest.approx(-0.02)
    assert effort_term(1e-3, np.array([3.0, 4.0, 0.0]), 0.02) == pytest.approx(-1e-3 * 25 * 0.02)
    j = jerk(np.array([0.0, 0, 0]), np.array([0.1, 0, 0]), np.array([0.3, 0, 0]), 0.02)
    np.testing.assert_allclose(j, [(0.3 - 0.2 + 0.0) / 0.0004, 0, 0])  # 250 m/s³
    assert jerk_term(2e-4, j, 0.02) == pytest.approx(-2e-4 * 250.0**2 * 0.02)
    assert collision_term(5.0, 2) == -10.0


def test_defaults_follow_their_normalisations() -> None:
    c = HumanCost.defaults(PersonParams(speed=0.2, comfort_force=20.0))
    assert c.progress_weight == pytest.approx(5.0)  # 1 / speed
    assert c.effort_weight == pytest.approx(1 / 400)  # 1 / comfort_force²
    assert c.jerk_weight == pytest.approx(JERK_SHARE * PEOPLE_DURATION / PEOPLE_JERK)
    assert HumanCost.defaults(time_weight=2.0).time_weight == 2.0
    with pytest.raises(ValueError, match="unknown human cost weights"):
        HumanCost.defaults(speed_weight=1.0)
    with pytest.raises(ValueError, match="effort_weight=-1.0 must be a finite number >= 0"):
        HumanCost.defaults(effort_weight=-1.0)


def scene(boxes: list[tuple[list[float], list[float]]]) -> SceneMap:
    """A scene map of axis-aligned boxes (centre, half sizes), no held object offset."""
    c = np.array([b[0] for b in boxes], float).reshape(-1, 3)
    h = np.array([b[1] for b in boxes], float).reshape(-1, 3)
    r = np.repeat(np.eye(3)[None], len(c), axis=0)
    lower = (c - h).min(axis=0) if len(c) else np.zeros(3)
    upper = (c + h).max(axis=0) if len(c) else np.zeros(3)
    return SceneMap(c, r, h, np.zeros(3), lower, upper)


def test_geodesic_is_straight_in_free_space() -> None:
    m = scene([([0.0, 0.0, -2.0], [0.1, 0.1, 0.1])])  # far away
    goal, start = np.zeros(3), np.array([0.4, 0.3, 0.0])
    field = GeodesicField(m, goal, start)
    assert field(goal) == 0.0
    assert field(np.array([0.05, 0.0, 0.0])) == pytest.approx(0.05)  # the last, straight stretch
    d = field(start)
    assert 0.5 <= d <= 0.5 * 1.09, d  # a 26-connected grid overestimates by at most ~8 %


def test_geodesic_goes_around_a_wall() -> None:
    # A wall x in [-0.01, 0.01], y in [-0.2, 0.2], z in [-1, 1] between start and goal.
    m = scene([([0.0, 0.0, 0.0], [0.01, 0.2, 1.0])])
    goal, start = np.array([0.2, 0.0, 0.0]), np.array([-0.2, 0.0, 0.0])
    field = GeodesicField(m, goal, start)
    around = 2 * math.hypot(0.2, 0.2)  # via the wall's edge at y = ±0.2
    d = field(start)
    assert around <= d <= 1.15 * around, (d, around)
    assert d > 1.3 * np.linalg.norm(goal - start)


def test_a_step_adds_the_terms_of_the_state_and_the_force() -> None:
    m = scene([([0.0, 0.0, -2.0], [0.1, 0.1, 0.1])])
    cost = HumanCost(2.0, 1.0, 1e-3, 1e-4, 5.0, 10.0)
    reward = HumanReward(cost, m, 0.02)
    obs = np.zeros(15)
    obs[0:3] = [0.08, 0.0, 0.0]  # wrist, 8 cm from the goal at the origin
    reward.start(obs, {"n_collisions": 0})
    nxt = obs.copy()
    nxt[0:3] = [0.06, 0.0, 0.0]
    nxt[3:6] = [-1.0, 0.0, 0.0]
    terms = reward.step(nxt, {"n_collisions": 1, "success": False}, np.array([0.0, 6.0, 8.0]))
    assert terms["progress"] == pytest.approx(2.0 * 0.02)
    assert terms["time"] == pytest.approx(-0.02)
    assert terms["effort"] == pytest.approx(-1e-3 * 100 * 0.02)
    assert terms["jerk"] == pytest.approx(-1e-4 * (1.0 / 0.0004) ** 2 * 0.02)
    assert terms["collision"] == -5.0 and terms["success"] == 0.0
