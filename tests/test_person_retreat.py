"""A guided person carried away from their way goes back to the start and tries again.

* :meth:`Person._carried` by hand: only the hand's offset across the plan's motion counts,
  only while the plan moves, only in a guided episode.
* In the env: a person bound for the upper shelf in "single" with the lower shelf's guide
  (the guide leads elsewhere, every step) goes back to where they started, again after
  each retry, never pushes the load into the lower shelf, and touches nothing.
* People whose guide leads their way are never judged carried: over the default people
  in "single" on both shelves, the hand stays within :data:`CARRIED_DISTANCE` across the
  moving plan.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from agents.person import CARRIED_DISTANCE, NEAR_GOAL, Person, make_person, population_member
from pvf_gym.conventions import OBS_WRIST


@pytest.fixture(scope="module")
def env() -> Any:
    env = gym.make(pvf_gym.ENV_ID, assistance="single")
    yield env
    env.close()


def _started(env: Any, person: Person, info_task: str, env_task: str, seed: int) -> Any:
    """Reset the env with ``env_task``'s guide; the person is told ``info_task``."""
    obs, info = env.reset(seed=seed, options={"task": env_task})
    person.reset(seed)
    person(obs, {**info, "task": info_task})
    return obs, info


def test_carried_counts_only_the_offset_across_the_moving_plan_toward_another_goal(
    env: Any,
) -> None:
    """By hand, on the cupboard (goals: upper [0.865, 0, 0.525], lower [0.865, 0, 0.205]),
    a person bound for the upper shelf whose plan is at [0.7, -0.05, 0.45], moving along +y:
    a hand 11 cm below it is nearer the lower goal (0.219 m against 0.253); seen for one
    delay more, the person judges it carried elsewhere."""
    person = make_person(seed=1, env=env)
    _started(env, person, "upper", "upper", 3)
    assert person._guided[0] and person.tasks[int(person._final[0])] == "upper"
    plan = np.zeros((1, 12))
    plan[0, 0:3] = [0.7, -0.05, 0.45]
    plan[0, 6:9] = [0.0, 0.3, 0.0]
    still = np.zeros((1, 3))
    person._offset[:] = 0.0
    delay = person.params.delay

    def carried(wrist: list[float], at: float, velocity: Any = still, p: Any = plan) -> bool:
        return bool(person._carried(p, np.array([wrist]), velocity, np.array([at]))[0])

    below = [0.7, -0.05, 0.45 - (CARRIED_DISTANCE + 0.01)]
    assert not carried(below, 1.0)  # seen once: not yet
    assert carried(below, 1.0 + delay + 1e-9)  # seen for one more delay
    assert not carried([0.7, -0.05, 0.56], 2.0) and not carried(
        [0.7, -0.05, 0.56], 3.0
    )  # toward its own goal
    assert not carried([0.7, -0.20, 0.45], 4.0) and not carried(
        [0.7, -0.20, 0.45], 5.0
    )  # behind, along
    assert not carried([0.7, -0.25, 0.36], 6.0) and not carried(
        [0.7, -0.25, 0.36], 7.0
    )  # 9 cm across
    away = np.array([[0.0, 0.0, 0.3]])  # closing on the upper goal, not the lower one
    assert not carried(below, 8.0, away) and not carried(below, 9.0, away)
    resting = plan.copy()
    resting[0, 6:9] = [0.0, 0.01, 0.0]
    assert not carried(below, 10.0, p=resting) and not carried(below, 11.0, p=resting)
    person._guided[:] = False
    assert not carried(below, 12.0) and not carried(below, 13.0)  # unguided, nothing carries


def test_a_person_carried_to_the_wrong_shelf_goes_back_to_the_start(env: Any) -> None:
    """The lower guide (single, p = 1) holds a person bound for the upper shelf all episode."""
    person = population_member(0)
    person.bind(env)
    obs, info = _started(env, person, "upper", "lower", 11)
    origin = obs[OBS_WRIST].astype(np.float64)
    ends, backs, deepest = [], 0, -np.inf
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(person(obs, {**info, "task": "upper"}))
        end = person.route[-1]
        if not ends or np.linalg.norm(end - ends[-1]) > 1e-9:
            ends.append(end)
            backs += int(np.linalg.norm(end - origin) < 0.01)
        deepest = max(deepest, float(info["ee_position"][0]))
    assert backs >= 2  # back after the first reach and after a retry
    assert person._corrections[0] <= 3
    assert info["n_collisions"] == 0 and not info["success"]
    assert np.linalg.norm(obs[OBS_WRIST] - origin) < NEAR_GOAL + 0.2
    # never pushed into the lower shelf: the wrist stays well short of its goal's depth
    assert deepest < env.unwrapped.scene.goal_position("lower")[0] - 0.05


def test_people_whose_guide_leads_their_way_are_never_carried(env: Any) -> None:
    worst = 0.0
    for index in range(4):
        person = population_member(index)
        person.bind(env)
        for task in ("upper", "lower"):
            for seed in (5, 6, 7):
                obs, info = env.reset(seed=seed, options={"task": task})
                person.reset(seed)
                terminated = truncated = False
                while not (terminated or truncated):
                    obs, _, terminated, truncated, info = env.step(person(obs, info))
                    assert not person._retreating[0]
                    plan = person._plans.at(person._steps - 1)
                    speed = float(np.linalg.norm(plan[0, 6:9]))
                    if speed > 0.05:
                        along = plan[0, 6:9] / speed
                        off = info["ee_position"] - person.planned_point
                        worst = max(worst, float(np.linalg.norm(off - (off @ along) * along)))
                assert info["success"]
    assert worst < CARRIED_DISTANCE
